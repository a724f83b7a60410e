//! Segmentation of a stress-strain curve into elastic branches and plastic events.
//!
//! Step k (from minimum k-1 to minimum k over the strain step Delta gamma_k) dissipates
//!
//! D_k = A (sigma_{k-1} + sigma_k) Delta gamma_k / 2 - (E_k - E_{k-1})   (k d^2),
//!
//! the work the box did on the discs (trapezoid rule) minus the energy they stored, with A the
//! box area, sigma the shear stress (> 0 sheared forward, the `shear_stress` column) and E the
//! *total* energy (the `energy` column). On an elastic branch dE/dgamma = A sigma, so D_k is
//! only the trapezoid error -A Delta gamma^3 sigma'' / 12 (both signs); a plastic event
//! releases stored energy as heat, D_k > 0, whatever the sign of sigma or of its change. A
//! step is a plastic event when D_k > eps_D ([`EventRule`]); every other step is elastic.
//! Events that raise the stress are events too (they end a branch) but are not stress drops:
//! the paper's Delta sigma statistics use the drops, Delta sigma > 0. An elastic branch is a
//! maximal run of elastic steps, so a branch ends at every event, rising ones included.

use serde::{Deserialize, Serialize};

/// eps_D of the default threshold at Delta gamma = 5e-5 (the paper's step), in k d^2; it
/// scales as Delta gamma^3 ([`default_threshold`]).
///
/// Calibrated against an independent test of each step: the same step redone in 20
/// substeps, where the trapezoid error of an elastic step shrinks 400x and a rearrangement's
/// dissipation stays (runs from fresh quenches at phi = 0.86, N = 100 (3 seeds, 1500 steps
/// each, two starting at sigma < 0) and N = 400 (2 seeds, 1200 steps), Delta gamma = 5e-5).
/// The elastic steps whose substeps dissipate nothing reach D = 9.5e-8 at N = 100 and
/// 5.2e-8 at N = 400 (one at 1.1e-7 in 2400 steps); the rearrangements that dissipate least
/// give 1.3e-7 at N = 100 and 4.7e-8 to 1.3e-7 at N = 400. Between these sizes the tail
/// did not grow: it comes from localized soft spots just before instabilities, whose
/// A sigma'' (the trapezoid error is -A Delta gamma^3 sigma'' / 12) is set by the soft zone,
/// not by the box. 1e-7 sits at the top of that tail: at N = 400 it misses the ~15% of
/// rearrangements that dissipate 5e-8 to 1e-7 and admits about one elastic step in 2400.
/// At the paper's sizes the tail does grow, with N and phi (more soft spots per step): the
/// 99.9% quantile of -D over the elastic steps is 0.7e-7 to 2.7e-7 at N = 900 to 2500, and
/// the steps with D < -eps_D (the mirror of the elastic steps counted as events) are up to 6%
/// of a run's events; the paper report states them per run.
pub const THRESHOLD_AT_PAPER_STEP: f64 = 1e-7;

/// A minimum is unjammed (freely flowing) when its pressure is at or below this, in k: an
/// unjammed minimum at ftol = 1e-12 has p ~ 1e-13, the jammed states of the paper's runs
/// have p >= 1e-4, so 1e-7 separates the two by decades on either side. The analysis counts
/// jamming events with it; AQS minimizes from such a start along the Gauss-Newton matrix.
pub const UNJAMMED_PRESSURE: f64 = 1e-7;

/// Floor of the default threshold per disc, in k d^2: far above the rounding of E (a few ulp
/// of E ~ 1e-4 N .. 1e-2 N k d^2, so ~1e-18 N) and of the minimizer's energy error at
/// ftol = 1e-12 (|F|^2 / (2 lambda_min) ~ 1e-19), for steps so small that the scaled
/// threshold falls below it.
pub const THRESHOLD_FLOOR_PER_DISC: f64 = 1e-14;

/// The default eps_D = max(1e-7 (Delta gamma / 5e-5)^3, 1e-14 N), in k d^2, for `n` discs
/// sheared in steps of `dgamma` (see [`THRESHOLD_AT_PAPER_STEP`] for the calibration): the
/// elastic trapezoid error grows as Delta gamma^3, so coarse steps resolve only larger
/// events (the paper's footnote on finite Delta gamma).
pub fn default_threshold(n: usize, dgamma: f64) -> f64 {
    (THRESHOLD_AT_PAPER_STEP * (dgamma / 5e-5).powi(3)).max(THRESHOLD_FLOOR_PER_DISC * n as f64)
}

/// The dissipation D = A (sigma_prev + sigma) dgamma / 2 - (e - e_prev) of one step, in
/// k d^2 (`area` A in d^2, stresses in k, total energies in k d^2).
pub fn dissipation(
    area: f64,
    dgamma: f64,
    sigma_prev: f64,
    e_prev: f64,
    sigma: f64,
    e: f64,
) -> f64 {
    area * 0.5 * (sigma_prev + sigma) * dgamma - (e - e_prev)
}

/// The one event rule: a step is a plastic event when it dissipates more than `threshold`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventRule {
    /// Box area A, in d^2.
    pub area: f64,
    /// eps_D, in k d^2.
    pub threshold: f64,
}

/// What the rule says of one step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepClass {
    /// D, in k d^2.
    pub dissipation: f64,
    /// D > eps_D.
    pub event: bool,
    /// An event whose stress did not fall (sigma_k >= sigma_{k-1}): not a stress drop.
    pub rising: bool,
}

impl EventRule {
    /// The rule for a box of `area` (d^2) with `n` discs, strain step `dgamma`: eps_D is
    /// `threshold` when given (a spec's `aqs.dissipation_threshold`), else
    /// [`default_threshold`].
    pub fn new(area: f64, n: usize, dgamma: f64, threshold: Option<f64>) -> EventRule {
        EventRule {
            area,
            threshold: threshold.unwrap_or_else(|| default_threshold(n, dgamma)),
        }
    }

    /// Classifies the step from (sigma_prev, e_prev) to (sigma, e) over the strain `dgamma`.
    pub fn classify(
        &self,
        dgamma: f64,
        sigma_prev: f64,
        e_prev: f64,
        sigma: f64,
        e: f64,
    ) -> StepClass {
        let d = dissipation(self.area, dgamma, sigma_prev, e_prev, sigma, e);
        let event = d > self.threshold;
        StepClass {
            dissipation: d,
            event,
            rising: event && sigma >= sigma_prev,
        }
    }
}

/// A minimum: its strain, shear stress (k) and energy (k d^2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Cumulative strain.
    pub strain: f64,
    /// Shear stress sigma, in k.
    pub stress: f64,
    /// Total energy E, in k d^2.
    pub energy: f64,
}

/// One event step, located: a row of `instabilities.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Instability {
    /// The event's step.
    pub step: u64,
    /// The step crossed an instability (false: its branch held to gamma_k).
    pub located: bool,
    /// The last stable minimum, at gamma_- (just before the instability; where the branch
    /// held, the last bisection point).
    pub before: Point,
    /// The avalanche's end at gamma_+ = gamma_- + at most
    /// [`crate::protocol::instability::RESOLUTION`] Delta gamma; where the branch held, the
    /// branch's own minimum at gamma_k. Its energy against the run's minimum at gamma_k tells
    /// the rule's false events (the same minimum) from rearrangements the finite step induced
    /// (a lower one: [`induced_dissipation`]).
    pub after: Point,
    /// D of the substep gamma_- -> gamma_+ (where the branch held, of the last substep), in
    /// k d^2: the event's dissipation at its strain.
    pub dissipation: f64,
    /// Lowest non-trivial Hessian eigenvalue (rattler-free, in k) at the step's start.
    pub eigenvalue_start: f64,
    /// The same at gamma_-: near zero at a saddle-node, about sqrt(1e-3 Delta gamma /
    /// (gamma* - gamma_{k-1})) times `eigenvalue_start`.
    pub eigenvalue_before: f64,
    /// Minimizations the location took.
    pub trials: u64,
    /// Force evaluations the location took.
    pub force_evals: u64,
}

/// The energy a held event step released against the branch it started from, in k d^2:
/// E(branch at gamma_k) - E_k, with `e_run` the run's minimum at gamma_k. About zero (within
/// [`THRESHOLD_FLOOR_PER_DISC`] N) when the run's step ended on the branch, so the rule
/// counted an elastic step (a false event); positive when the step's affine jump carried the
/// discs out of the branch's basin into a lower minimum (a rearrangement that smaller steps
/// would not have made); negative when that other minimum lies higher than the branch (a
/// rearrangement too). NaN for a located event.
pub fn induced_dissipation(i: &Instability, e_run: f64) -> f64 {
    if i.located {
        f64::NAN
    } else {
        i.after.energy - e_run
    }
}

/// The elastic branches and plastic events of a recorded curve.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Segmentation {
    /// Indices k (into the series) of the minima reached by a plastic event, ascending.
    pub events: Vec<usize>,
    /// Per event: the stress did not fall over it (a stress-raising dissipative step).
    pub rising: Vec<bool>,
    /// Per event: its dissipation D, in k d^2.
    pub dissipation: Vec<f64>,
}

impl Segmentation {
    /// Segments the series `strain[k]`, `stress[k]`, `energy[k]` (one entry per minimum, in
    /// strain order) by `rule`.
    pub fn new(strain: &[f64], stress: &[f64], energy: &[f64], rule: &EventRule) -> Segmentation {
        let mut s = Segmentation::default();
        let n = strain.len().min(stress.len()).min(energy.len());
        for k in 1..n {
            let c = rule.classify(
                strain[k] - strain[k - 1],
                stress[k - 1],
                energy[k - 1],
                stress[k],
                energy[k],
            );
            if c.event {
                s.events.push(k);
                s.rising.push(c.rising);
                s.dissipation.push(c.dissipation);
            }
        }
        s
    }

    /// The events at index >= `from` that drop the stress (Delta sigma > 0), in k.
    fn drops(&self, from: usize) -> impl Iterator<Item = usize> + '_ {
        self.events
            .iter()
            .zip(&self.rising)
            .filter(move |(&k, &r)| k >= from && !r)
            .map(|(&k, _)| k)
    }

    /// The elastic steps k >= `from` (k < `len`, the series length), ascending: step k goes
    /// from minimum k-1 to minimum k.
    pub fn elastic_steps(&self, len: usize, from: usize) -> Vec<usize> {
        let mut ev = self.events.iter().peekable();
        let mut out = Vec::new();
        for k in from.max(1)..len {
            while ev.next_if(|&&e| e < k).is_some() {}
            if ev.peek() != Some(&&k) {
                out.push(k);
            }
        }
        out
    }

    /// Local slopes g = (sigma_k - sigma_{k-1}) / (gamma_k - gamma_{k-1}) of every elastic step
    /// k >= `from` (the paper's nonlinear modulus on elastic branches), in k.
    pub fn elastic_slopes(&self, strain: &[f64], stress: &[f64], from: usize) -> Vec<f64> {
        self.elastic_steps(stress.len(), from)
            .into_iter()
            .map(|k| (stress[k] - stress[k - 1]) / (strain[k] - strain[k - 1]))
            .collect()
    }

    /// The complete elastic branches that start at or after index `from`, as the indices
    /// (first, last) of their minima: first the minimum after one event, last the one before
    /// the next (rising events included).
    pub fn branches(&self, from: usize) -> Vec<(usize, usize)> {
        self.events
            .windows(2)
            .filter(|w| w[0] >= from)
            .map(|w| (w[0], w[1] - 1))
            .collect()
    }

    /// Lengths (in strain) of complete elastic branches that start at or after index `from`:
    /// the strain from the minimum after one event to the minimum before the next, rising
    /// events included.
    pub fn branch_lengths(&self, strain: &[f64], from: usize) -> Vec<f64> {
        self.branches(from)
            .into_iter()
            .map(|(a, b)| strain[b] - strain[a])
            .collect()
    }

    /// Stress drops sigma_{k-1} - sigma_k (> 0) of the stress-dropping events at index >=
    /// `from`, in k.
    pub fn stress_drops(&self, stress: &[f64], from: usize) -> Vec<f64> {
        self.drops(from)
            .map(|k| stress[k - 1] - stress[k])
            .collect()
    }

    /// Signed stress changes sigma_{k-1} - sigma_k of every event at index >= `from` (rising
    /// events negative), in k: their mean over the mean branch length is g_avg for straight
    /// branches.
    pub fn event_stress_changes(&self, stress: &[f64], from: usize) -> Vec<f64> {
        self.events
            .iter()
            .filter(|&&k| k >= from)
            .map(|&k| stress[k - 1] - stress[k])
            .collect()
    }

    /// Energy drops E_{k-1} - E_k of the stress-dropping events at index >= `from`, in k d^2
    /// (negative when the work of the step exceeded what the event released).
    pub fn energy_drops(&self, energy: &[f64], from: usize) -> Vec<f64> {
        self.drops(from)
            .map(|k| energy[k - 1] - energy[k])
            .collect()
    }

    /// Dissipations D (> eps_D) of every event at index >= `from`, in k d^2.
    pub fn dissipations(&self, from: usize) -> Vec<f64> {
        self.events
            .iter()
            .zip(&self.dissipation)
            .filter(|(&k, _)| k >= from)
            .map(|(_, &d)| d)
            .collect()
    }

    /// Events at index >= `from`, and how many of them raise the stress.
    pub fn counts(&self, from: usize) -> (usize, usize) {
        let n = self.events.iter().filter(|&&k| k >= from).count();
        (n, n - self.drops(from).count())
    }

    /// Stress at the top of each branch that ends in a stress drop (just before each
    /// dropping event at index >= `from`): the samples of the paper's yield stress sigma_y.
    pub fn yield_stresses(&self, stress: &[f64], from: usize) -> Vec<f64> {
        self.drops(from).map(|k| stress[k - 1]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A curve that obeys dE = A sigma dgamma exactly on elastic steps (linear sigma: no
    /// trapezoid error), with the given steps replaced by (delta sigma, delta E) jumps.
    fn curve(
        a: f64,
        dg: f64,
        n: usize,
        g: f64,
        s0: f64,
        jumps: &[(usize, f64, f64)],
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (mut x, mut s, mut e) = (vec![0.0], vec![s0], vec![0.0]);
        for k in 1..n {
            let (ds, de) = match jumps.iter().find(|j| j.0 == k) {
                Some(&(_, ds, de)) => (ds, de),
                None => {
                    let ds = g * dg;
                    (ds, a * (s[k - 1] + 0.5 * ds) * dg)
                }
            };
            x.push(k as f64 * dg);
            s.push(s[k - 1] + ds);
            e.push(e[k - 1] + de);
        }
        (x, s, e)
    }

    #[test]
    fn dissipation_is_the_trapezoid_work_minus_the_stored_energy() {
        // A = 100 d^2, sigma 0.01 -> 0.02 k over 1e-3: work 1.5e-3 k d^2; E rises 1e-3
        let d = dissipation(100.0, 1e-3, 0.01, 0.5, 0.02, 0.501);
        assert!((d - 5e-4).abs() < 1e-15, "{d}");
        // a quadratic branch sigma = c gamma^2 with E = A c gamma^3 / 3 exactly: D is the
        // trapezoid error -A dgamma^3 sigma'' / 12 = -A c dgamma^3 / 6
        let (a, c, g0, dg) = (50.0, 3.0, 0.2, 1e-2);
        let e = |g: f64| a * c * g * g * g / 3.0;
        let s = |g: f64| c * g * g;
        let d = dissipation(a, dg, s(g0), e(g0), s(g0 + dg), e(g0 + dg));
        assert!((d - a * c * dg.powi(3) / 6.0).abs() < 1e-15, "{d}");
    }

    #[test]
    fn the_default_threshold_scales_with_dgamma_cubed_above_a_floor() {
        assert_eq!(default_threshold(900, 5e-5), 1e-7);
        assert!((default_threshold(900, 1e-4) / 1e-7 - 8.0).abs() < 1e-12);
        assert_eq!(default_threshold(900, 1e-8), 9e-12);
        let r = EventRule::new(1000.0, 900, 5e-5, Some(1e-3));
        assert_eq!(r.threshold, 1e-3);
        assert_eq!(EventRule::new(1000.0, 900, 5e-5, None).threshold, 1e-7);
    }

    #[test]
    fn a_falling_stress_with_rising_energy_that_dissipates_is_an_event() {
        // the case the old rule (sigma falls *and* E falls) missed: at sigma = 2e-3 in a box of
        // A = 1000 the step of 5e-5 does 1e-4 of work; E rises 9e-5 while sigma falls 1e-5,
        // so 1e-5 k d^2 was dissipated
        let r = EventRule {
            area: 1000.0,
            threshold: 1e-7,
        };
        let c = r.classify(5e-5, 2e-3, 1.0, 1.99e-3, 1.0 + 9e-5);
        assert!(c.event && !c.rising, "{c:?}");
        // to the rounding of E = 1 (2e-16)
        assert!((c.dissipation - (1000.0 * 0.5 * (2e-3 + 1.99e-3) * 5e-5 - 9e-5)).abs() < 1e-15);
    }

    #[test]
    fn an_elastic_step_at_negative_stress_lowers_e_and_is_no_event() {
        // the spurious events of the old rule: at sigma < 0 an elastic step lowers both
        // sigma and E (dE = A sigma dgamma < 0), yet dissipates nothing
        let r = EventRule {
            area: 1000.0,
            threshold: 1e-7,
        };
        let (s0, s1, dg) = (-2e-3, -2.01e-3, 5e-5);
        let de = 1000.0 * 0.5 * (s0 + s1) * dg; // -1.0e-4
        let c = r.classify(dg, s0, 1.0, s1, 1.0 + de);
        assert!(!c.event, "{c:?}");
        assert!(c.dissipation.abs() < 1e-15); // the rounding of E = 1
                                              // a drop at sigma < 0 that releases energy is one
        let c = r.classify(dg, s0, 1.0, s0 - 1e-4, 1.0 + de - 1e-5);
        assert!(c.event && !c.rising, "{c:?}");
    }

    #[test]
    fn a_sawtooth_segments_into_its_teeth_with_a_rising_event_ending_a_branch() {
        // straight branches of slope 2 in a box of A = 100; drops at k = 4 and 8 dissipate;
        // k = 6 raises the stress by 0.05 while dissipating 1e-3 (an event, not a drop)
        let (a, dg) = (100.0, 0.1);
        let jumps = [
            (4, -0.5, -1.0),
            (6, 0.05, a * 0.325 * dg - 1e-3),
            (8, -0.45, -1.0),
        ];
        let (x, s, e) = curve(a, dg, 11, 2.0, 0.0, &jumps);
        let r = EventRule {
            area: a,
            threshold: 1e-9,
        };
        let seg = Segmentation::new(&x, &s, &e, &r);
        assert_eq!(seg.events, vec![4, 6, 8]);
        assert_eq!(seg.rising, vec![false, true, false]);
        assert_eq!(seg.counts(0), (3, 1));
        let g = seg.elastic_slopes(&x, &s, 0);
        assert_eq!(g.len(), 7);
        assert!(g.iter().all(|v| (v - 2.0).abs() < 1e-9), "{g:?}");
        let drops = seg.stress_drops(&s, 0);
        assert_eq!(drops.len(), 2);
        assert!((drops[0] - 0.5).abs() < 1e-12 && (drops[1] - 0.45).abs() < 1e-12);
        // branches: 4..5 (one step), 6..7 (one step)
        assert_eq!(seg.branches(0), vec![(4, 5), (6, 7)]);
        assert_eq!(seg.elastic_steps(11, 5), vec![5, 7, 9, 10]);
        let l = seg.branch_lengths(&x, 0);
        assert_eq!(l.len(), 2);
        assert!(l.iter().all(|v| (v - dg).abs() < 1e-12), "{l:?}");
        assert_eq!(seg.yield_stresses(&s, 5), vec![s[7]]);
        let d = seg.dissipations(0);
        assert!((d[1] - 1e-3).abs() < 1e-12, "{d:?}");
    }
}
