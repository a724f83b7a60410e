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

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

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

/// One frame kept in the ring buffer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Frame {
    step: u64,
    strain: f64,
    y: Vec<f64>,
}

/// The running sums of one window length.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowSums {
    /// Window length in frames.
    pub lag: usize,
    /// Number of windows summed.
    pub samples: u64,
    /// Sum of the windows' strains (end minus origin), for the mean window gamma.
    pub sum_gamma: f64,
    /// Sum of Q per value of a.
    pub sum_q: Vec<f64>,
    /// Sum of Q^2 per value of a.
    pub sum_q2: Vec<f64>,
}

/// Streams frames (unwrapped y coordinates at equally spaced steps) and accumulates the sums
/// of Q and Q^2 per (window, a) over every steady-state window origin. Serializable, so an
/// AQS checkpoint carries it and a resumed run continues to the same bits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Chi4Accumulator {
    n: usize,
    a: Vec<f64>,
    transient: f64,
    frame_dgamma: f64,
    /// Steps between consecutive frames, fixed by the first two frames.
    stride: Option<u64>,
    /// Frames pushed so far.
    pushed: u64,
    ring: Vec<Frame>,
    windows: Vec<WindowSums>,
}

impl Chi4Accumulator {
    /// An empty accumulator for `n` discs whose frames are `frame_dgamma` apart in strain.
    pub fn new(n: usize, params: &Chi4Params, frame_dgamma: f64) -> Result<Chi4Accumulator> {
        params.validate("chi4.")?;
        if n == 0 {
            return Err(Error::invalid("n", n, "chi4 needs at least one disc"));
        }
        if !(frame_dgamma.is_finite() && frame_dgamma > 0.0) {
            return Err(Error::invalid(
                "frame_dgamma",
                frame_dgamma,
                "the strain between frames must be positive",
            ));
        }
        let a = log_grid(params.a_min, params.a_max, params.na);
        let lags = lag_grid(
            params.gamma_min,
            params.gamma_max,
            params.ngamma,
            frame_dgamma,
        );
        let windows = lags
            .into_iter()
            .map(|lag| WindowSums {
                lag,
                samples: 0,
                sum_gamma: 0.0,
                sum_q: vec![0.0; a.len()],
                sum_q2: vec![0.0; a.len()],
            })
            .collect();
        Ok(Chi4Accumulator {
            n,
            a,
            transient: params.transient,
            frame_dgamma,
            stride: None,
            pushed: 0,
            ring: Vec::new(),
            windows,
        })
    }

    /// Number of discs.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The ring buffer length W: the longest window in frames, plus the frame it ends on.
    pub fn ring_len(&self) -> usize {
        self.windows.last().map_or(1, |w| w.lag + 1)
    }

    /// Adds the frame at `step` (cumulative `strain`, unwrapped y coordinates `y` in d) and
    /// accumulates every window that ends on it and starts in steady state. Frames must come
    /// in order, equally spaced in steps.
    pub fn push(&mut self, step: u64, strain: f64, y: &[f64]) -> Result<()> {
        if y.len() != self.n {
            return Err(Error::invalid(
                "frame",
                format!("step {step}, {} discs", y.len()),
                &format!("every frame must hold the same {} discs", self.n),
            ));
        }
        let w = self.ring_len();
        if let Some(prev) = self.latest() {
            let d = step.checked_sub(prev.step).filter(|&d| d > 0);
            match (d, self.stride) {
                (None, _) => {
                    return Err(Error::invalid(
                        "frame",
                        format!("step {step}"),
                        &format!(
                            "frames must come in increasing step order (previous {})",
                            prev.step
                        ),
                    ))
                }
                (Some(d), Some(s)) if d != s => {
                    return Err(Error::invalid(
                        "frame",
                        format!("step {step}"),
                        &format!(
                        "frames must be equally spaced: {d} steps after the previous one, not {s}"
                    ),
                    ))
                }
                (Some(d), _) => self.stride = Some(d),
            }
        }
        let slot = (self.pushed % w as u64) as usize;
        let frame = Frame {
            step,
            strain,
            y: y.to_vec(),
        };
        if slot < self.ring.len() {
            self.ring[slot] = frame;
        } else {
            self.ring.push(frame);
        }
        self.pushed += 1;
        let mut u2 = vec![0.0; self.n];
        for win in &mut self.windows {
            if (win.lag as u64) >= self.pushed {
                break;
            }
            let origin = &self.ring[((self.pushed - 1 - win.lag as u64) % w as u64) as usize];
            if origin.strain < self.transient {
                continue;
            }
            for ((u, &y1), &y0) in u2.iter_mut().zip(y).zip(&origin.y) {
                let d = y1 - y0;
                *u = d * d;
            }
            win.samples += 1;
            win.sum_gamma += strain - origin.strain;
            for (k, &a) in self.a.iter().enumerate() {
                let q = overlap(&u2, a);
                win.sum_q[k] += q;
                win.sum_q2[k] += q * q;
            }
        }
        Ok(())
    }

    fn latest(&self) -> Option<&Frame> {
        (self.pushed > 0).then(|| {
            let w = self.ring_len() as u64;
            &self.ring[((self.pushed - 1) % w) as usize]
        })
    }

    /// Adds the sums of another run (windows never span runs). The grids, N and the frame
    /// spacing must agree.
    pub fn merge(&mut self, other: &Chi4Accumulator) -> Result<()> {
        check_compatible(
            (self.n, &self.a, self.frame_dgamma, self.transient),
            (other.n, &other.a, other.frame_dgamma, other.transient),
            self.windows
                .iter()
                .map(|w| w.lag)
                .eq(other.windows.iter().map(|w| w.lag)),
        )?;
        for (w, o) in self.windows.iter_mut().zip(&other.windows) {
            add_sums(w, o);
        }
        Ok(())
    }

    /// The sums so far as a result (chi4, peaks); `box_length` L in d and `dgamma_avg` are
    /// attached for xi / L and gamma / dgamma_avg when known.
    pub fn result(
        &self,
        source: Chi4Source,
        runs: Vec<PathBuf>,
        box_length: Option<f64>,
        dgamma_avg: Option<f64>,
    ) -> Chi4Result {
        Chi4Result::from_sums(Chi4Sums {
            source,
            runs,
            n: self.n,
            box_length,
            transient: self.transient,
            frame_dgamma: self.frame_dgamma,
            dgamma_avg,
            a: self.a.clone(),
            windows: self.windows.clone(),
        })
    }
}

fn add_sums(w: &mut WindowSums, o: &WindowSums) {
    w.samples += o.samples;
    w.sum_gamma += o.sum_gamma;
    for (s, x) in w.sum_q.iter_mut().zip(&o.sum_q) {
        *s += x;
    }
    for (s, x) in w.sum_q2.iter_mut().zip(&o.sum_q2) {
        *s += x;
    }
}

fn check_compatible(
    a: (usize, &[f64], f64, f64),
    b: (usize, &[f64], f64, f64),
    same_lags: bool,
) -> Result<()> {
    if a.0 != b.0 {
        return Err(Error::invalid(
            "runs",
            format!("N = {} and N = {}", a.0, b.0),
            "chi4 averages runs of one system size only (chi4 scales with N)",
        ));
    }
    if a.1 != b.1 || !same_lags || a.2 != b.2 || a.3 != b.3 {
        return Err(Error::invalid(
            "runs",
            format!("frame strain {} and {}", a.2, b.2),
            "runs averaged together need the same frame spacing, a grid, windows and transient",
        ));
    }
    Ok(())
}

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
    /// Origins below this cumulative strain were skipped.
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
    /// xi = sqrt(h), in d.
    pub xi: f64,
    /// xi / L (the paper: about 0.3; None without L).
    pub xi_over_l: Option<f64>,
}

/// Everything `chi4.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Chi4Result {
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
                xi_over_l: sums.box_length.map(|l| w.h.max(0.0).sqrt() / l),
            });
        Chi4Result {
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
        self.slice_at_a(a)
            .into_iter()
            .filter(|p| p.1.is_finite())
            .max_by(|x, y| x.1.total_cmp(&y.1))
    }

    /// The merged result of several runs' results (their sums are added; see
    /// [`Chi4Accumulator::merge`] for what must agree). L and dgamma_avg are averaged over
    /// the runs that have them.
    pub fn merge(results: &[Chi4Result]) -> Result<Chi4Result> {
        let Some(first) = results.first() else {
            return Err(Error::invalid("runs", "none", "no chi4 results to merge"));
        };
        let mut s = first.sums.clone();
        for r in &results[1..] {
            let o = &r.sums;
            check_compatible(
                (s.n, &s.a, s.frame_dgamma, s.transient),
                (o.n, &o.a, o.frame_dgamma, o.transient),
                s.windows
                    .iter()
                    .map(|w| w.lag)
                    .eq(o.windows.iter().map(|w| w.lag)),
            )?;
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
