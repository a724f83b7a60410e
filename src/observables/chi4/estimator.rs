//! The estimator: a ring buffer of the last W frames and running sums of Q and Q^2 per
//! (window, a), so memory is bounded by W N doubles whatever the length of the run.

use super::{
    add_sums, check_compatible, lag_grid, log_grid, overlap, Chi4Params, Chi4Result, Chi4Source,
    Chi4Sums,
};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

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

    /// Adds the sums of another run (windows never span runs). The grids, N, the frame
    /// spacing and the transient must agree.
    pub fn merge(&mut self, other: &Chi4Accumulator) -> Result<()> {
        check_compatible(
            (self.n, &self.a, self.frame_dgamma),
            (other.n, &other.a, other.frame_dgamma),
            self.windows
                .iter()
                .map(|w| w.lag)
                .eq(other.windows.iter().map(|w| w.lag)),
            self.transient == other.transient,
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
