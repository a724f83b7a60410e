//! The events located below the strain step (`instabilities.csv`, `aqs.locate_events`):
//! what the finite step Delta gamma does to the drops, the branch lengths and the yield
//! stress (the paper's footnote on the strain step).
//!
//! A stepped drop sigma_{k-1} - sigma_k spans the whole step, so it is the drop at the
//! instability less the elastic loading on both sides of it, g Delta gamma on average; the
//! located drop sigma(gamma_-) - sigma(gamma_+) is taken across the instability alone. A
//! stepped branch runs from the minimum after one event to the minimum before the next, one
//! step short of the strain between the instabilities; a located branch runs from gamma_+ of
//! one event to gamma_- of the next, leaving out the steps whose branch held (elastic steps the
//! rule counted).

use crate::analysis::distribution::{quantile_sorted, Moments};
use crate::observables::events::{induced_dissipation, Instability, THRESHOLD_FLOOR_PER_DISC};
use serde::{Deserialize, Serialize};

/// An eigenvalue ratio lambda(gamma_-) / lambda(start) below this counts as a softened
/// branch: at a saddle-node lambda ~ (gamma* - gamma)^1/2, so over a bracket of 1e-3 of the
/// step the ratio falls to a few percent; a branch that ends where a contact changes keeps its
/// lowest eigenvalue.
pub const SOFTENED_RATIO: f64 = 0.5;

/// The located events of a run's steady window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Located {
    /// Events of the window with a row in `instabilities.csv`.
    pub events: usize,
    /// Of them, the steps that crossed an instability.
    pub located: usize,
    /// Of them, the steps whose branch held to gamma_k: no instability in the step.
    pub held: usize,
    /// Of the held steps, those whose run minimum at gamma_k is another than the branch's own
    /// (their energies apart by more than [`THRESHOLD_FLOOR_PER_DISC`] N,
    /// [`induced_dissipation`]): rearrangements
    /// the finite step induced, its affine jump carrying the discs out of a basin that still
    /// exists; the others ended on the branch, elastic steps the rule counted (false events).
    /// Null when a held row has no branch minimum (tables of an older jamflow).
    pub held_rearranged: Option<usize>,
    /// sigma(gamma_-) - sigma(gamma_+) of the located events that drop the stress, in k.
    pub stress_drop: Moments,
    /// The smallest located drop, in k (null without drops).
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub smallest_drop: f64,
    /// Located minus stepped stress change of each located event, in k: the elastic
    /// loading the stepped change leaves out.
    pub drop_shift: Moments,
    /// The median of `drop_shift`, in k: blind to the few events whose avalanche from gamma_-
    /// ends elsewhere than the one from the step's affine start.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub drop_shift_median: f64,
    /// g_avg Delta gamma, in k: the `drop_shift` of straight branches.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub expected_shift: f64,
    /// Located branch lengths gamma_-(next) - gamma_+ between consecutive located events.
    pub branch_length: Moments,
    /// sigma(gamma_-) of every located event: the stress at the top of each branch, in k.
    pub yield_stress: Moments,
    /// sigma(gamma_-) - sigma_{k-1} of every located event, in k: how far the top of a
    /// branch lies above its last stepped minimum (g (gamma* - gamma_{k-1}) on a straight
    /// branch, g Delta gamma / 2 on average).
    pub yield_shift: Moments,
    /// The median of `yield_shift`, in k.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub yield_shift_median: f64,
    /// Median of lambda(gamma_-) / lambda(start) over the located events.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub eigenvalue_ratio_median: f64,
    /// Fraction of located events with that ratio below [`SOFTENED_RATIO`].
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub softened_fraction: f64,
    /// Mean minimizations per event.
    pub trials: f64,
    /// Mean force evaluations per event.
    pub force_evals: f64,
}

impl Located {
    /// From the rows `rows` (in step order), the run's steps, stresses and step `dgamma`, the
    /// first index `from` of the window's events, g_avg (k), and the energies `energy` of the
    /// run's minima (k d^2) of `n` discs.
    #[allow(clippy::too_many_arguments)]
    pub fn of(
        rows: &[Instability],
        steps: &[u64],
        stress: &[f64],
        energy: &[f64],
        n: usize,
        from: usize,
        g_avg: f64,
        dgamma: f64,
    ) -> Located {
        // each row's index k into the series (step k: minimum k-1 -> k)
        let window: Vec<(usize, &Instability)> = rows
            .iter()
            .filter_map(|r| steps.binary_search(&r.step).ok().map(|k| (k, r)))
            .filter(|&(k, _)| k >= from && k >= 1)
            .collect();
        let located: Vec<(usize, &Instability)> =
            window.iter().copied().filter(|(_, r)| r.located).collect();
        let change = |r: &Instability| r.before.stress - r.after.stress;
        let drops: Vec<f64> = located
            .iter()
            .map(|(_, r)| change(r))
            .filter(|&d| d > 0.0)
            .collect();
        let shift: Vec<f64> = located
            .iter()
            .map(|&(k, r)| change(r) - (stress[k - 1] - stress[k]))
            .collect();
        let branches: Vec<f64> = located
            .windows(2)
            .map(|w| w[1].1.before.strain - w[0].1.after.strain)
            .collect();
        let tops: Vec<f64> = located.iter().map(|(_, r)| r.before.stress).collect();
        let lift: Vec<f64> = located
            .iter()
            .map(|&(k, r)| r.before.stress - stress[k - 1])
            .collect();
        let median = |v: &[f64]| {
            let mut v = v.to_vec();
            v.sort_by(f64::total_cmp);
            if v.is_empty() {
                f64::NAN
            } else {
                quantile_sorted(&v, 0.5)
            }
        };
        let ratio: Vec<f64> = located
            .iter()
            .map(|(_, r)| r.eigenvalue_before / r.eigenvalue_start)
            .filter(|v| v.is_finite())
            .collect();
        let mean = |v: &mut dyn Iterator<Item = u64>| {
            let (s, n) = v.fold((0u64, 0usize), |(s, n), x| (s + x, n + 1));
            s as f64 / n.max(1) as f64
        };
        Located {
            events: window.len(),
            located: located.len(),
            held: window.len() - located.len(),
            held_rearranged: {
                let d: Vec<f64> = window
                    .iter()
                    .filter(|(_, r)| !r.located)
                    .map(|&(k, r)| induced_dissipation(r, energy[k]))
                    .collect();
                let floor = THRESHOLD_FLOOR_PER_DISC * n as f64;
                d.iter()
                    .all(|v| v.is_finite())
                    .then(|| d.iter().filter(|&&v| v.abs() > floor).count())
            },
            smallest_drop: drops.iter().copied().fold(f64::NAN, f64::min),
            stress_drop: Moments::of(&drops),
            drop_shift: Moments::of(&shift),
            drop_shift_median: median(&shift),
            yield_shift: Moments::of(&lift),
            yield_shift_median: median(&lift),
            expected_shift: g_avg * dgamma,
            branch_length: Moments::of(&branches),
            yield_stress: Moments::of(&tops),
            eigenvalue_ratio_median: median(&ratio),
            softened_fraction: if ratio.is_empty() {
                f64::NAN
            } else {
                ratio.iter().filter(|&&v| v < SOFTENED_RATIO).count() as f64 / ratio.len() as f64
            },
            trials: mean(&mut window.iter().map(|(_, r)| r.trials)),
            force_evals: mean(&mut window.iter().map(|(_, r)| r.force_evals)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observables::events::Point;

    fn point(strain: f64, stress: f64) -> Point {
        Point {
            strain,
            stress,
            energy: 0.0,
        }
    }

    /// A sawtooth sigma(gamma) = 0.01 + g gamma - drop (events up to gamma), sampled in
    /// steps of dg, with its instabilities at known strains inside their steps.
    #[test]
    fn a_sawtooth_gives_the_drops_at_the_instability_and_the_shift_g_dgamma() {
        let (g, dg, drop) = (0.1, 1e-3, 2e-3);
        let stars = [0.0105, 0.0203, 0.0302, 0.0407];
        let sigma = |x: f64| 0.01 + g * x - drop * stars.iter().filter(|&&s| s <= x).count() as f64;
        let steps: Vec<u64> = (0..45).collect();
        let stress: Vec<f64> = steps.iter().map(|&k| sigma(k as f64 * dg)).collect();
        let rows: Vec<Instability> = stars
            .iter()
            .map(|&s| Instability {
                step: (s / dg).ceil() as u64,
                located: true,
                before: point(s, sigma(s) + drop),
                after: point(s + 1e-6, sigma(s + 1e-6)),
                dissipation: 1.0,
                eigenvalue_start: 1.0,
                eigenvalue_before: 0.04,
                trials: 10,
                force_evals: 100,
            })
            .collect();
        let energy = vec![0.0; steps.len()];
        let l = Located::of(&rows, &steps, &stress, &energy, 100, 1, g, dg);
        assert_eq!((l.events, l.located, l.held), (4, 4, 0));
        // the located drop less the loading over 1e-6 of strain
        assert!((l.stress_drop.mean.value - (drop - g * 1e-6)).abs() < 1e-12);
        // the stepped drop is drop - g dg: it leaves out g dgamma of loading
        assert!((l.drop_shift.mean.value - (g * dg - g * 1e-6)).abs() < 1e-12);
        assert!((l.drop_shift_median - (g * dg - g * 1e-6)).abs() < 1e-12);
        assert!((l.expected_shift - g * dg).abs() < 1e-15);
        // the top of each branch lies g (gamma* - gamma_{k-1}) above its last stepped minimum
        let lift: Vec<f64> = stars
            .iter()
            .map(|&s| g * (s - (s / dg).floor() * dg))
            .collect();
        let mean_lift = lift.iter().sum::<f64>() / 4.0;
        assert!((l.yield_shift.mean.value - mean_lift).abs() < 1e-12);
        let mean_branch = (stars[3] - stars[0]) / 3.0 - 1e-6;
        assert!((l.branch_length.mean.value - mean_branch).abs() < 1e-12);
        assert_eq!(l.softened_fraction, 1.0);
        assert_eq!(l.trials, 10.0);
    }

    #[test]
    fn held_steps_count_apart_and_do_not_end_a_located_branch() {
        let mk = |step: u64, located: bool, at: f64| Instability {
            step,
            located,
            before: point(at, 0.02),
            after: point(at + 1e-6, 0.01),
            dissipation: 1.0,
            eigenvalue_start: 1.0,
            eigenvalue_before: 1.0,
            trials: 11,
            force_evals: 50,
        };
        let mut rows = [
            mk(10, true, 0.0095),
            mk(20, false, 0.0195),
            mk(30, true, 0.0295),
        ];
        // the held step's branch minimum at gamma_k = 0.02, energy 1
        rows[1].after = point(0.02, 0.01);
        rows[1].after.energy = 1.0;
        let steps: Vec<u64> = (0..40).collect();
        let stress = vec![0.0; 40];
        // the held step 20 ends at E = 1 on its branch; the run's minimum there
        let mut energy = vec![1.0; 40];
        // (above the floor 1e-14 N = 1e-12 either way: another minimum, lower or higher)
        for (e_run, rearranged) in [(1.0 - 1e-9, 1), (1.0 - 1e-13, 0), (1.0 + 1e-9, 1)] {
            energy[20] = e_run;
            let l = Located::of(&rows, &steps, &stress, &energy, 100, 1, 0.1, 1e-3);
            assert_eq!((l.events, l.located, l.held), (3, 2, 1));
            assert_eq!(l.held_rearranged, Some(rearranged), "E_run = {e_run}");
            assert_eq!(l.branch_length.n, 1);
            assert!((l.branch_length.mean.value - (0.02 - 1e-6)).abs() < 1e-12);
        }
        // a held row without its branch minimum (an older table): unknown
        let mut old = rows;
        old[1].after.energy = f64::NAN;
        let l = Located::of(&old, &steps, &stress, &energy, 100, 1, 0.1, 1e-3);
        assert_eq!(l.held_rearranged, None);
        let l = Located::of(&rows, &steps, &stress, &energy, 100, 1, 0.1, 1e-3);
        assert_eq!(l.softened_fraction, 0.0);
    }
}
