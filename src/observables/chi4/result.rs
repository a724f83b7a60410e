//! The result: chi4 per window from the sums, its peaks, and runs merged exactly.

use super::{add_sums, check_compatible, chi4_from_sums, WindowSums};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Which path produced the sums.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Chi4Source {
    /// Streamed from `snapshots/` after the run.
    Snapshots,
    /// Accumulated during the AQS run (`[chi4] enabled = true`).
    InRun,
}

/// The raw sums: everything needed to merge runs exactly. Part of `chi4.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Chi4Sums {
    /// The path that produced the sums.
    pub source: Chi4Source,
    /// Run directories averaged.
    pub runs: Vec<PathBuf>,
    /// Number of discs N.
    pub n: usize,
    /// Box side L = sqrt(area), in d (None if unknown).
    pub box_length: Option<f64>,
    /// Origins below this cumulative strain were skipped (in a merge of runs, the largest of
    /// theirs: each run skipped below its own).
    pub transient: f64,
    /// Strain between consecutive frames.
    pub frame_dgamma: f64,
    /// Mean elastic branch length dgamma_avg (None if unknown).
    pub dgamma_avg: Option<f64>,
    /// The probing lengths a, in d.
    pub a: Vec<f64>,
    /// Sums per window.
    pub windows: Vec<WindowSums>,
}

/// chi4 of one window length: a row of figure 7.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Chi4Window {
    /// Window length in frames.
    pub lag: usize,
    /// Mean strain of the window, gamma.
    pub gamma: f64,
    /// Windows averaged.
    pub samples: u64,
    /// <Q(gamma, a)> per a.
    pub q_mean: Vec<f64>,
    /// chi4(a, gamma) per a.
    pub chi4: Vec<f64>,
    /// a*(gamma): the grid value of a where chi4 peaks, in d.
    pub a_star: f64,
    /// h(gamma) = chi4(a*, gamma).
    pub h: f64,
    /// True when a* is the first or last grid value: the true peak may lie outside the
    /// grid, and h is then a lower bound.
    pub peak_at_edge: bool,
}

/// The peak over gamma of chi4(gamma) at one a: the paper's chi_m = chi4(gamma_m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlicePeak {
    /// gamma_m, the window's mean strain.
    pub gamma: f64,
    /// chi_m = chi4(gamma_m, a).
    pub chi4: f64,
    /// The index of gamma_m among the windows with a finite chi4 at this a.
    pub window: usize,
    /// True when gamma_m is the first or last of those windows: the slice may peak outside
    /// the grid, so chi_m is then only a lower bound.
    pub at_edge: bool,
}

/// The absolute maximum of chi4 over a and gamma.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Chi4Peak {
    /// gamma at the maximum.
    pub gamma: f64,
    /// a* at the maximum, in d.
    pub a: f64,
    /// The maximum h.
    pub h: f64,
    /// h / N (the paper finds it independent of N).
    pub h_over_n: f64,
    /// gamma / dgamma_avg at the maximum (None without dgamma_avg).
    pub gamma_over_dgamma_avg: Option<f64>,
    /// xi = sqrt(h): h = xi^2 counts correlated *discs*, so xi is in units of the disc
    /// spacing.
    pub xi: f64,
    /// xi / L = sqrt(h / N), L = sqrt(N) in the same units (the paper: about 0.3).
    pub xi_over_l: f64,
}

/// The format of `chi4.json`. 2: `peak.xi_over_l` = sqrt(h / N) (1: sqrt(h) / L with L in
/// d, 12-15% smaller), and dgamma_avg from the dissipation event rule.
pub const FORMAT: u32 = 2;

fn format_1() -> u32 {
    1
}

/// Everything `chi4.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Chi4Result {
    /// [`FORMAT`] (files without it are format 1).
    #[serde(default = "format_1")]
    pub format: u32,
    /// The raw sums (merge runs from these).
    pub sums: Chi4Sums,
    /// chi4 per window.
    pub windows: Vec<Chi4Window>,
    /// The absolute maximum (None before any window is complete).
    pub peak: Option<Chi4Peak>,
}

impl Chi4Result {
    /// chi4, peaks and the absolute maximum from the sums.
    pub fn from_sums(sums: Chi4Sums) -> Chi4Result {
        let windows: Vec<Chi4Window> = sums
            .windows
            .iter()
            .filter(|w| w.samples > 0)
            .map(|w| {
                let m = w.samples as f64;
                let chi4: Vec<f64> = w
                    .sum_q
                    .iter()
                    .zip(&w.sum_q2)
                    .map(|(&q, &q2)| chi4_from_sums(sums.n, w.samples, q, q2))
                    .collect();
                let (k, h) = argmax(&chi4);
                Chi4Window {
                    lag: w.lag,
                    gamma: w.sum_gamma / m,
                    samples: w.samples,
                    q_mean: w.sum_q.iter().map(|q| q / m).collect(),
                    a_star: sums.a[k],
                    h,
                    peak_at_edge: sums.a.len() > 1 && (k == 0 || k + 1 == sums.a.len()),
                    chi4,
                }
            })
            .collect();
        let peak = windows
            .iter()
            .filter(|w| w.h.is_finite())
            .max_by(|x, y| x.h.total_cmp(&y.h))
            .map(|w| Chi4Peak {
                gamma: w.gamma,
                a: w.a_star,
                h: w.h,
                h_over_n: w.h / sums.n as f64,
                gamma_over_dgamma_avg: sums.dgamma_avg.map(|d| w.gamma / d),
                xi: w.h.max(0.0).sqrt(),
                xi_over_l: xi_over_l(w.h, sums.n),
            });
        Chi4Result {
            format: FORMAT,
            sums,
            windows,
            peak,
        }
    }

    /// The index of the grid value of a nearest to `a` (in log a).
    pub fn nearest_a(&self, a: f64) -> usize {
        let (mut best, mut d) = (0, f64::INFINITY);
        for (k, &x) in self.sums.a.iter().enumerate() {
            let e = (x.ln() - a.ln()).abs();
            if e < d {
                (best, d) = (k, e);
            }
        }
        best
    }

    /// The slice chi4(gamma) at the grid value of a nearest to `a` (the paper's MD figure 9
    /// uses a = 0.01): pairs (gamma, chi4), ascending in gamma.
    pub fn slice_at_a(&self, a: f64) -> Vec<(f64, f64)> {
        let k = self.nearest_a(a);
        self.windows.iter().map(|w| (w.gamma, w.chi4[k])).collect()
    }

    /// The peak of the slice at `a`: (gamma_m, chi_m = chi4(gamma_m)) (the paper's figure 10).
    pub fn chi_m_at_a(&self, a: f64) -> Option<(f64, f64)> {
        self.slice_peak_at_a(a).map(|p| (p.gamma, p.chi4))
    }

    /// The peak of the slice at `a` with where it lies on the window grid (see
    /// [`SlicePeak::at_edge`]).
    pub fn slice_peak_at_a(&self, a: f64) -> Option<SlicePeak> {
        let finite: Vec<(f64, f64)> = self
            .slice_at_a(a)
            .into_iter()
            .filter(|p| p.1.is_finite())
            .collect();
        let (window, &(gamma, chi4)) = finite
            .iter()
            .enumerate()
            .max_by(|x, y| x.1 .1.total_cmp(&y.1 .1))?;
        Some(SlicePeak {
            gamma,
            chi4,
            window,
            at_edge: window == 0 || window + 1 == finite.len(),
        })
    }

    /// The merged result of several runs' results (their sums are added; N, the a grid, the
    /// frame spacing, the windows and the source must agree, the transients need not). L and dgamma_avg are averaged over
    /// the runs that have them.
    pub fn merge(results: &[Chi4Result]) -> Result<Chi4Result> {
        let Some(first) = results.first() else {
            return Err(Error::invalid("runs", "none", "no chi4 results to merge"));
        };
        let mut s = first.sums.clone();
        for r in &results[1..] {
            let o = &r.sums;
            check_compatible(
                (s.n, &s.a, s.frame_dgamma),
                (o.n, &o.a, o.frame_dgamma),
                s.windows
                    .iter()
                    .map(|w| w.lag)
                    .eq(o.windows.iter().map(|w| w.lag)),
                true,
            )?;
            // each run skipped its own transient (seeds reach their steady state apart)
            s.transient = s.transient.max(o.transient);
            for (w, x) in s.windows.iter_mut().zip(&o.windows) {
                add_sums(w, x);
            }
            s.runs.extend(o.runs.iter().cloned());
            if o.source != s.source {
                return Err(Error::invalid(
                    "runs",
                    format!("{:?} and {:?}", s.source, o.source),
                    "merge results of one source (in-run sums count every step, snapshots only some)",
                ));
            }
        }
        let mean = |f: &dyn Fn(&Chi4Sums) -> Option<f64>| {
            let v: Vec<f64> = results.iter().filter_map(|r| f(&r.sums)).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        s.box_length = mean(&|x| x.box_length);
        s.dgamma_avg = mean(&|x| x.dgamma_avg);
        Ok(Chi4Result::from_sums(s))
    }
}

/// xi / L = sqrt(h / N): the paper's xi^2 = h counts correlated discs, and the box holds N,
/// so xi and L = sqrt(N) are both in units of the disc spacing (NaN for h < 0 or N = 0).
pub fn xi_over_l(h: f64, n: usize) -> f64 {
    if h >= 0.0 && n > 0 {
        (h / n as f64).sqrt()
    } else {
        f64::NAN
    }
}

fn argmax(v: &[f64]) -> (usize, f64) {
    let mut best = (0, f64::NEG_INFINITY);
    for (k, &x) in v.iter().enumerate() {
        if x > best.1 {
            best = (k, x);
        }
    }
    if best.1 == f64::NEG_INFINITY {
        (0, f64::NAN)
    } else {
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Windows of two origins whose overlaps differ by `dq`: chi4 = N dq^2 / 4 at the one a.
    fn two_origin_windows(n: usize, dq: &[f64]) -> Chi4Result {
        let windows = dq
            .iter()
            .enumerate()
            .map(|(k, &d)| {
                let (q1, q2) = (0.5 + d / 2.0, 0.5 - d / 2.0);
                super::super::WindowSums {
                    lag: k + 1,
                    samples: 2,
                    sum_gamma: 2.0 * (k + 1) as f64,
                    sum_q: vec![q1 + q2],
                    sum_q2: vec![q1 * q1 + q2 * q2],
                }
            })
            .collect();
        Chi4Result::from_sums(Chi4Sums {
            source: Chi4Source::Snapshots,
            runs: vec![],
            n,
            box_length: None,
            transient: 0.0,
            frame_dgamma: 1.0,
            dgamma_avg: None,
            a: vec![0.01],
            windows,
        })
    }

    #[test]
    fn the_slice_peak_knows_whether_it_lies_inside_the_window_grid() {
        // chi4 = 100 dq^2 / 4 = 0.25, 2.25, 1.0: the peak at the middle window, inside
        let r = two_origin_windows(100, &[0.1, 0.3, 0.2]);
        let p = r.slice_peak_at_a(0.01).unwrap();
        assert_eq!((p.window, p.at_edge, p.gamma), (1, false, 2.0));
        assert!((p.chi4 - 2.25).abs() < 1e-12, "{}", p.chi4);
        // rising to the last window: a bound
        let p = two_origin_windows(100, &[0.1, 0.2, 0.3])
            .slice_peak_at_a(0.01)
            .unwrap();
        assert_eq!((p.window, p.at_edge), (2, true));
    }

    #[test]
    fn xi_over_l_counts_correlated_discs_against_the_n_in_the_box() {
        // h = xi^2 = 0.09 N correlated discs: xi is 0.3 of L = sqrt(N), whatever N
        for n in [400, 900, 2500] {
            let h = 0.09 * n as f64;
            assert!((xi_over_l(h, n) - 0.3).abs() < 1e-15);
        }
        // a region of h = N discs is the whole box
        assert_eq!(xi_over_l(900.0, 900), 1.0);
        assert!(xi_over_l(-1e-3, 900).is_nan() && xi_over_l(1.0, 0).is_nan());
    }
}
