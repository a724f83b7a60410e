//! The overlap Q and the four-point dynamical susceptibility chi4 of the paper's section
//! "Dynamical correlations".
//!
//! For a strain window gamma starting at a steady-state origin, the overlap is
//!
//! Q(gamma, a) = (1/N) sum_i exp(-u_i^2 / (2 a^2))                          (paper Eq. 6)
//!
//! with u_i disc i's non-affine displacement in the gradient direction y over the window. The
//! shear is along x, so y carries no affine part: u_i is the change of the unwrapped y
//! coordinate, whatever the boundaries (Lees-Edwards in AQS, walls in MD: the paper takes
//! the y displacement "irrespective of the distance to the wall"). Then
//!
//! `chi4(a, gamma) = N (<Q^2> - <Q>^2)`                                      (paper Eq. 7)
//!
//! where `<.>` averages over window origins in steady state and over runs (population
//! moments: every window is one sample). For each gamma the peak over a gives a*(gamma) and
//! the height h(gamma) = chi4(a*, gamma); the paper relates it to a length by xi^2 = h and
//! reports xi / L.
//!
//! Both paths go through one [`Chi4Accumulator`]: the offline path
//! ([`crate::analysis::chi4::stream_run`]) pushes
//! the snapshots of a run directory one by one, the in-run path pushes every strain step of
//! an AQS run. The accumulator keeps a ring buffer of the last W frames' y coordinates
//! (W = the longest window, in frames) and running sums of Q and Q^2 per (window, a), so
//! memory is bounded by W N doubles whatever the length of the run, and the two paths give
//! the same bits when they see the same frames.

mod estimator;
mod result;

pub use estimator::{Chi4Accumulator, WindowSums};
pub use result::{
    xi_over_l, Chi4Peak, Chi4Result, Chi4Source, Chi4Sums, Chi4Window, SlicePeak, FORMAT,
};

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// The grids and the steady-state cut of a chi4 computation (`[chi4]` in `run.toml`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Chi4Params {
    /// Compute chi4 during an AQS run (in-run path; off by default). Ignored offline.
    pub enabled: bool,
    /// Smallest probing length a, in d (the paper's grid: about 1e-3..1). Windows of a
    /// few steps have a second, elastic maximum near a ~ dgamma d, below 1e-3 at the
    /// paper's dgamma; their a* then sits at this edge ([`Chi4Window::peak_at_edge`]), and
    /// a_min = 1e-4 resolves it.
    pub a_min: f64,
    /// Largest probing length a, in d.
    pub a_max: f64,
    /// Number of log-spaced values of a. With 10 per decade (the default 31 over 1e-3..1)
    /// the grid holds a = 0.01, the paper's MD slice, to rounding.
    pub na: usize,
    /// Shortest strain window gamma (the paper: 5e-5). Windows shorter than one frame are
    /// raised to one frame.
    pub gamma_min: f64,
    /// Longest strain window gamma (the paper: 2e-2). It sets the ring buffer length W.
    pub gamma_max: f64,
    /// Number of log-spaced windows; windows that round to the same number of frames merge.
    pub ngamma: usize,
    /// Window origins at cumulative strain below this are transient and skipped.
    pub transient: f64,
}

impl Default for Chi4Params {
    fn default() -> Self {
        Chi4Params {
            enabled: false,
            a_min: 1e-3,
            a_max: 1.0,
            na: 31,
            gamma_min: 5e-5,
            gamma_max: 2e-2,
            ngamma: 25,
            transient: 0.0,
        }
    }
}

impl Chi4Params {
    /// Checks ranges; `prefix` names the TOML table in errors (`chi4.a_min`), or is `--`
    /// for the command-line flags (`--a-min`).
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |k: &str| {
            if prefix == "--" {
                format!("--{}", k.replace('_', "-"))
            } else {
                format!("{prefix}{k}")
            }
        };
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.a_min) {
            return Err(Error::invalid(&f("a_min"), self.a_min, "must be positive"));
        }
        if !(pos(self.a_max) && self.a_max >= self.a_min) {
            return Err(Error::invalid(&f("a_max"), self.a_max, "must be >= a_min"));
        }
        if self.na == 0 || self.na > 1000 {
            return Err(Error::invalid(&f("na"), self.na, "must be in 1..=1000"));
        }
        if !pos(self.gamma_min) {
            return Err(Error::invalid(
                &f("gamma_min"),
                self.gamma_min,
                "must be positive",
            ));
        }
        if !(pos(self.gamma_max) && self.gamma_max >= self.gamma_min) {
            return Err(Error::invalid(
                &f("gamma_max"),
                self.gamma_max,
                "must be >= gamma_min",
            ));
        }
        if self.ngamma == 0 || self.ngamma > 1000 {
            return Err(Error::invalid(
                &f("ngamma"),
                self.ngamma,
                "must be in 1..=1000",
            ));
        }
        if !(self.transient.is_finite() && self.transient >= 0.0) {
            return Err(Error::invalid(
                &f("transient"),
                self.transient,
                "must be >= 0",
            ));
        }
        Ok(())
    }
}

/// `n` log-spaced values from `min` to `max` inclusive (one value, `min`, when n = 1).
pub fn log_grid(min: f64, max: f64, n: usize) -> Vec<f64> {
    if n <= 1 {
        return vec![min];
    }
    let (l0, l1) = (min.ln(), max.ln());
    (0..n)
        .map(|k| (l0 + (l1 - l0) * k as f64 / (n - 1) as f64).exp())
        .collect()
}

/// Window lengths in frames for a log grid of strain windows gamma_min..gamma_max, when
/// consecutive frames are `frame_dgamma` apart in strain: each gamma rounds to the nearest
/// whole number of frames (at least one), duplicates removed, ascending.
pub fn lag_grid(gamma_min: f64, gamma_max: f64, ngamma: usize, frame_dgamma: f64) -> Vec<usize> {
    let mut lags: Vec<usize> = log_grid(gamma_min, gamma_max, ngamma)
        .into_iter()
        .map(|g| ((g / frame_dgamma).round() as usize).max(1))
        .collect();
    lags.dedup();
    lags
}

/// The overlap Q = (1/N) sum_i exp(-u_i^2 / (2 a^2)) of one window (paper Eq. 6), from the
/// squared displacements `u2` (in d^2) and the probing length `a` (in d).
pub fn overlap(u2: &[f64], a: f64) -> f64 {
    let c = -0.5 / (a * a);
    u2.iter().map(|&u| (c * u).exp()).sum::<f64>() / u2.len() as f64
}

/// `chi4 = N (<Q^2> - <Q>^2)` from the sums of Q and Q^2 over `samples` windows (paper Eq. 7).
pub fn chi4_from_sums(n: usize, samples: u64, sum_q: f64, sum_q2: f64) -> f64 {
    if samples == 0 {
        return f64::NAN;
    }
    let m = samples as f64;
    let q = sum_q / m;
    n as f64 * (sum_q2 / m - q * q)
}

pub(crate) fn add_sums(w: &mut WindowSums, o: &WindowSums) {
    w.samples += o.samples;
    w.sum_gamma += o.sum_gamma;
    for (s, x) in w.sum_q.iter_mut().zip(&o.sum_q) {
        *s += x;
    }
    for (s, x) in w.sum_q2.iter_mut().zip(&o.sum_q2) {
        *s += x;
    }
}

/// Whether two runs' chi4 sums can be added: one N, a grid, frame spacing (a.2, b.2) and
/// window grid (`same_lags`); `same_transient` also (accumulators, which go on skipping origins
/// below their own transient; finished results of different runs need not share one).
pub(crate) fn check_compatible(
    a: (usize, &[f64], f64),
    b: (usize, &[f64], f64),
    same_lags: bool,
    same_transient: bool,
) -> Result<()> {
    if a.0 != b.0 {
        return Err(Error::invalid(
            "runs",
            format!("N = {} and N = {}", a.0, b.0),
            "chi4 averages runs of one system size only (chi4 scales with N)",
        ));
    }
    if a.1 != b.1 || !same_lags || a.2 != b.2 || !same_transient {
        return Err(Error::invalid(
            "runs",
            format!("frame strain {} and {}", a.2, b.2),
            "runs averaged together need the same frame spacing, a grid and windows (accumulators, which go on skipping origins, one transient too)",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn params(na: usize, ngamma: usize) -> Chi4Params {
        Chi4Params {
            a_min: 0.01,
            a_max: 1.0,
            na,
            gamma_min: 1.0,
            gamma_max: 4.0,
            ngamma,
            ..Default::default()
        }
    }

    /// Frames whose lag-1 increments move exactly `mobile[t]` discs by `big` in y.
    fn frames(n: usize, mobile: &[usize], big: f64) -> Vec<Vec<f64>> {
        let mut y = vec![0.0; n];
        let mut out = vec![y.clone()];
        for &m in mobile {
            for (i, v) in y.iter_mut().enumerate() {
                if i < m {
                    *v += big;
                }
            }
            out.push(y.clone());
        }
        out
    }

    #[test]
    fn a_fluctuating_mobile_fraction_gives_n_times_its_variance() {
        // In each lag-1 window a fraction f_t of the discs moves by U, the rest stays. Then
        // Q_t = 1 - f_t (1 - e) with e = exp(-U^2 / 2a^2), so <Q> = 1 - <f>(1 - e) and
        // chi4 = N (1 - e)^2 var(f) exactly (population variance over the windows).
        let n = 200;
        let mobile = [10, 50, 0, 120, 30, 30, 200, 5];
        let big = 0.3;
        let p = Chi4Params {
            ngamma: 1,
            ..params(5, 1)
        };
        let mut acc = Chi4Accumulator::new(n, &p, 1.0).unwrap();
        for (t, y) in frames(n, &mobile, big).iter().enumerate() {
            acc.push(t as u64, t as f64, y).unwrap();
        }
        let r = acc.result(Chi4Source::Snapshots, vec![], None, None);
        assert_eq!(r.windows.len(), 1);
        let w = &r.windows[0];
        assert_eq!((w.lag, w.samples), (1, mobile.len() as u64));
        let f: Vec<f64> = mobile.iter().map(|&m| m as f64 / n as f64).collect();
        let fm = f.iter().sum::<f64>() / f.len() as f64;
        let var = f.iter().map(|x| (x - fm) * (x - fm)).sum::<f64>() / f.len() as f64;
        for (k, &a) in r.sums.a.iter().enumerate() {
            let e = (-big * big / (2.0 * a * a)).exp();
            let want = n as f64 * (1.0 - e).powi(2) * var;
            // sums of 8 terms of order 1: a few ulps, far below the 1e-3 scale of chi4 here
            assert!(
                (w.chi4[k] - want).abs() < 1e-10,
                "a={a}: {} vs {want}",
                w.chi4[k]
            );
            assert!((w.q_mean[k] - (1.0 - fm * (1.0 - e))).abs() < 1e-14);
        }
        // chi4 rises with a to the plateau N var(f) once every mobile disc has e ~ 0
        assert!((w.h - n as f64 * var).abs() < 1e-3 * n as f64 * var);
    }

    #[test]
    fn independent_discs_give_chi4_of_order_one_and_correlated_ones_of_order_n() {
        // Each disc moves (by U >> a) with probability p in each window. Independent discs:
        // f is binomial, var(f) = p(1-p)/N, so chi4 -> p(1-p). All discs together:
        // var(f) = p(1-p), so chi4 -> N p(1-p). Statistical test over 4000 windows: the
        // sample variance of a Bernoulli has relative standard error ~ sqrt(2/4000) ~ 2 %,
        // so 10 % can only fail for a wrong estimator.
        let (n, windows, p) = (100, 4000, 0.3);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let cp = Chi4Params {
            a_min: 0.01,
            a_max: 0.01,
            na: 1,
            ..params(1, 1)
        };
        for correlated in [false, true] {
            let mut acc = Chi4Accumulator::new(n, &cp, 1.0).unwrap();
            let mut y = vec![0.0; n];
            acc.push(0, 0.0, &y).unwrap();
            for t in 1..=windows {
                let all = rng.random_bool(p);
                for v in y.iter_mut() {
                    let moves = if correlated { all } else { rng.random_bool(p) };
                    if moves {
                        *v += 1.0;
                    }
                }
                acc.push(t, t as f64, &y).unwrap();
            }
            let r = acc.result(Chi4Source::Snapshots, vec![], None, None);
            let want = p * (1.0 - p) * if correlated { n as f64 } else { 1.0 };
            let got = r.windows[0].chi4[0];
            assert!(
                (got / want - 1.0).abs() < 0.1,
                "correlated={correlated}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn windows_of_several_frames_and_the_transient() {
        // y_i(t) = c_i t: a window of lag L moves disc i by c_i L, and Q is the same for every
        // origin, so chi4 = 0 and <Q> is the closed form; origins below the transient are
        // skipped.
        let n = 4;
        let c = [0.0, 0.01, 0.02, 0.05];
        let p = Chi4Params {
            gamma_min: 1.0,
            gamma_max: 3.0,
            ngamma: 3,
            transient: 2.0,
            ..params(3, 3)
        };
        let mut acc = Chi4Accumulator::new(n, &p, 1.0).unwrap();
        assert_eq!(acc.ring_len(), 4);
        for t in 0..10u64 {
            let y: Vec<f64> = c.iter().map(|ci| ci * t as f64).collect();
            acc.push(t, t as f64, &y).unwrap();
        }
        let r = acc.result(Chi4Source::Snapshots, vec![], None, None);
        let lags: Vec<usize> = r.windows.iter().map(|w| w.lag).collect();
        assert_eq!(lags, vec![1, 2, 3]);
        for w in &r.windows {
            // origins 2..=9-lag
            assert_eq!(w.samples, 8 - w.lag as u64);
            assert!((w.gamma - w.lag as f64).abs() < 1e-12);
            for (k, &a) in r.sums.a.iter().enumerate() {
                let u2: Vec<f64> = c.iter().map(|ci| (ci * w.lag as f64).powi(2)).collect();
                assert!((w.q_mean[k] - overlap(&u2, a)).abs() < 1e-14);
                assert!(w.chi4[k].abs() < 1e-12);
            }
        }
    }

    #[test]
    fn merging_runs_equals_one_stream_of_their_windows_and_rejects_mixed_n() {
        let n = 50;
        let p = params(4, 2);
        let runs = [
            frames(n, &[3, 7, 1, 9], 0.2),
            frames(n, &[20, 0, 5, 5], 0.05),
        ];
        let mut accs = Vec::new();
        for fr in &runs {
            let mut a = Chi4Accumulator::new(n, &p, 1.0).unwrap();
            for (t, y) in fr.iter().enumerate() {
                a.push(t as u64, t as f64, y).unwrap();
            }
            accs.push(a);
        }
        let mut m = accs[0].clone();
        m.merge(&accs[1]).unwrap();
        let rs: Vec<Chi4Result> = accs
            .iter()
            .map(|a| a.result(Chi4Source::Snapshots, vec![], Some(10.0), Some(1.0)))
            .collect();
        let merged = Chi4Result::merge(&rs).unwrap();
        let direct = m.result(Chi4Source::Snapshots, vec![], Some(10.0), Some(1.0));
        assert_eq!(merged.windows, direct.windows);
        assert_eq!(merged.windows[0].samples, 8);
        let other = Chi4Accumulator::new(n + 2, &p, 1.0).unwrap();
        assert!(m
            .merge(&other)
            .unwrap_err()
            .to_string()
            .contains("system size"));
    }

    #[test]
    fn results_of_runs_with_their_own_transients_merge_as_the_sum_of_their_windows() {
        // two seeds reach their steady states apart: each skips its own transient, and the
        // merge (a state point's chi4) holds every window either run kept
        let n = 50;
        let runs = [
            (frames(n, &[3, 7, 1, 9, 4, 2], 0.2), 1.0),
            (frames(n, &[20, 0, 5, 5, 8, 1], 0.05), 2.0),
        ];
        let rs: Vec<Chi4Result> = runs
            .iter()
            .map(|(fr, transient)| {
                let p = Chi4Params {
                    transient: *transient,
                    ..params(4, 2)
                };
                let mut a = Chi4Accumulator::new(n, &p, 1.0).unwrap();
                for (t, y) in fr.iter().enumerate() {
                    a.push(t as u64, t as f64, y).unwrap();
                }
                a.result(Chi4Source::Snapshots, vec![], Some(10.0), Some(1.0))
            })
            .collect();
        let merged = Chi4Result::merge(&rs).unwrap();
        assert_eq!(merged.sums.transient, 2.0);
        for (k, w) in merged.sums.windows.iter().enumerate() {
            let (a, b) = (&rs[0].sums.windows[k], &rs[1].sums.windows[k]);
            assert_eq!(w.samples, a.samples + b.samples);
            assert!(
                a.samples != b.samples,
                "the transients skip different origins"
            );
            assert_eq!(w.sum_q2[0], a.sum_q2[0] + b.sum_q2[0]);
        }
        // an accumulator, which goes on skipping below its own transient, still refuses
        let p = params(4, 2);
        let mut a = Chi4Accumulator::new(n, &p, 1.0).unwrap();
        let other = Chi4Accumulator::new(
            n,
            &Chi4Params {
                transient: 1.0,
                ..p
            },
            1.0,
        )
        .unwrap();
        assert!(a.merge(&other).is_err());
    }

    #[test]
    fn bad_frames_are_refused() {
        let p = params(2, 2);
        let mut acc = Chi4Accumulator::new(3, &p, 1.0).unwrap();
        acc.push(0, 0.0, &[0.0; 3]).unwrap();
        assert!(acc.push(1, 1.0, &[0.0; 2]).is_err());
        acc.push(2, 1.0, &[0.0; 3]).unwrap();
        assert!(acc
            .push(3, 1.5, &[0.0; 3])
            .unwrap_err()
            .to_string()
            .contains("equally spaced"));
        assert!(acc.push(2, 1.5, &[0.0; 3]).is_err());
        let e = Chi4Accumulator::new(3, &Chi4Params { a_min: -1.0, ..p }, 1.0).unwrap_err();
        assert!(e.to_string().contains("chi4.a_min"), "{e}");
    }

    #[test]
    fn the_a_slice_and_its_peak_for_the_md_figures() {
        // windows of lag 1 and 2 with mobile fractions whose chi4 plateaus differ: the
        // slice at a = 0.01 (on the 10-per-decade grid) returns one value per window
        let n = 100;
        let p = Chi4Params {
            a_min: 1e-3,
            a_max: 1.0,
            na: 31,
            gamma_max: 2.0,
            ..params(31, 2)
        };
        let mut acc = Chi4Accumulator::new(n, &p, 1.0).unwrap();
        for (t, y) in frames(n, &[0, 40, 0, 40, 0, 40], 1.0).iter().enumerate() {
            acc.push(t as u64, t as f64, y).unwrap();
        }
        let r = acc.result(Chi4Source::Snapshots, vec![], None, None);
        assert!((r.sums.a[r.nearest_a(0.01)] - 0.01).abs() < 1e-15);
        let s = r.slice_at_a(0.01);
        assert_eq!(s.len(), 2);
        // lag 1: f alternates 0, 0.4 -> var 0.04, chi4 = 4; lag 2: every window moves the
        // same 40 discs by 1 -> chi4 = 0
        assert!((s[0].1 - 4.0).abs() < 1e-9 && s[1].1.abs() < 1e-9, "{s:?}");
        let (g, c) = r.chi_m_at_a(0.01).unwrap();
        assert!((g - 1.0).abs() < 1e-12 && (c - 4.0).abs() < 1e-9);
        // the peak at the first window of the grid: chi_m only bounds the true peak
        let peak = r.slice_peak_at_a(0.01).unwrap();
        assert_eq!((peak.window, peak.at_edge), (0, true));
        // the plateau: (1 - e)^2 = 1 to rounding for every a <= 0.05 (e <= exp(-200))
        for (k, &a) in r.sums.a.iter().enumerate().filter(|p| *p.1 <= 0.05) {
            assert!((r.windows[0].chi4[k] - 4.0).abs() < 1e-9, "a = {a}");
        }
    }

    #[test]
    fn lag_grid_rounds_to_whole_frames() {
        assert_eq!(lag_grid(5e-5, 2e-2, 25, 5e-5)[0], 1);
        assert_eq!(*lag_grid(5e-5, 2e-2, 25, 5e-5).last().unwrap(), 400);
        assert_eq!(lag_grid(5e-5, 2e-2, 25, 5e-4)[0], 1);
        let g = log_grid(1e-3, 1.0, 31);
        assert!((g[10] - 0.01).abs() < 1e-15);
    }
}
