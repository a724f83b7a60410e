//! Where the steady state of an AQS run begins.
//!
//! A run starts from a quench, with the shear stress near zero; it builds up over a strain of
//! a few percent to its plateau. The automatic rule ([`Transient::Auto`]): the plateau level
//! is the mean shear stress over the second half of the run, and the transient ends at the
//! first minimum whose stress reaches that level. This is the first-passage rule of the
//! start-up curve; it needs no correlation time and never cuts more than the first half
//! unless the stress never rises, in which case the run is flagged as not steady.

use serde::{Deserialize, Serialize};

/// How the transient is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Transient {
    /// Discard the strain up to the first time sigma reaches the second-half mean.
    Auto,
    /// Discard this much strain from the run's start.
    Strain(f64),
}

/// The chosen steady window.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SteadyWindow {
    /// The rule that was applied: "auto: first sigma >= mean of second half" or "user".
    pub rule: Transient,
    /// The first index (minimum) of the steady window.
    pub first: usize,
    /// The strain discarded, `gamma[first] - gamma[0]`.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub transient_strain: f64,
    /// Minima in the window.
    pub samples: usize,
    /// False when the automatic rule found no crossing in the first half (the run may still
    /// be in its transient; its statistics are then suspect).
    pub reached: bool,
}

/// Applies `rule` to the series `strain`, `stress` (one entry per minimum).
pub fn steady_window(strain: &[f64], stress: &[f64], rule: Transient) -> SteadyWindow {
    let n = strain.len().min(stress.len());
    let (first, reached) = match rule {
        Transient::Strain(g) => {
            let g0 = strain.first().copied().unwrap_or(0.0);
            let k = strain[..n].partition_point(|&s| s - g0 < g - 1e-12);
            (k.min(n), k < n)
        }
        Transient::Auto => {
            if n < 4 {
                (0, false)
            } else {
                let half = &stress[n / 2..n];
                let plateau = half.iter().sum::<f64>() / half.len() as f64;
                match stress[..n].iter().position(|&s| s >= plateau) {
                    Some(k) => (k, k <= n / 2),
                    None => (n / 2, false),
                }
            }
        }
    };
    SteadyWindow {
        rule,
        first,
        transient_strain: if first < n {
            strain[first] - strain[0]
        } else {
            f64::NAN
        },
        samples: n - first,
        reached,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_automatic_rule_cuts_a_start_up_ramp() {
        // sigma = min(gamma / 0.05, 1) * 0.01 plus a small oscillation: plateau 0.01
        let strain: Vec<f64> = (0..2000).map(|k| k as f64 * 5e-5).collect();
        let stress: Vec<f64> = strain
            .iter()
            .enumerate()
            .map(|(k, g)| 0.01 * (g / 0.05).min(1.0) + 1e-4 * (k as f64 * 0.3).sin())
            .collect();
        let w = steady_window(&strain, &stress, Transient::Auto);
        assert!(w.reached);
        // the ramp reaches 0.01 - 1e-4 at gamma = 0.0495; with the wiggle, between 0.049
        // and 0.0501
        assert!((0.049..0.0502).contains(&w.transient_strain), "{w:?}");
        let u = steady_window(&strain, &stress, Transient::Strain(0.02));
        assert_eq!(u.first, 400);
        assert_eq!(u.samples, 1600);
    }
}
