//! Fits with errors: the maximum-likelihood fit of the stress-drop distribution
//! P(dsigma) ~ dsigma^-1 exp(-dsigma / sigma_L), and weighted least squares (straight lines,
//! power laws) for the scaling laws across runs.

use crate::analysis::distribution::Estimate;
use serde::{Deserialize, Serialize};

/// The exponential integral E1(u) = int_u^inf e^-t / t dt, u > 0 (series below 1, Lentz's
/// continued fraction above; relative accuracy ~1e-15, Numerical Recipes `expint`).
pub fn exp_integral_e1(u: f64) -> f64 {
    e1_scaled(u) * (-u).exp()
}

/// e^u E1(u), finite for large u where E1 itself underflows.
fn e1_scaled(u: f64) -> f64 {
    if !(u > 0.0) {
        return f64::INFINITY;
    }
    const EULER: f64 = 0.577_215_664_901_532_9;
    if u <= 1.0 {
        let mut sum = 0.0;
        let mut term = 1.0;
        for k in 1..200 {
            term *= -u / k as f64;
            let t = term / k as f64;
            sum += t;
            if t.abs() < 1e-17 * sum.abs().max(1e-300) {
                break;
            }
        }
        (-EULER - u.ln() - sum) * u.exp()
    } else {
        let tiny = 1e-300;
        let mut b = u + 1.0;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..500 {
            let a = -((i * i) as f64);
            b += 2.0;
            d = 1.0 / (a * d + b);
            c = b + a / c;
            let del = c * d;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        h
    }
}

/// The maximum-likelihood fit of P(x) = x^-1 exp(-x / s) / E1(x_min / s) on x >= x_min
/// (the paper's form for the stress drops, fig. 5, with s = sigma_L).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CutoffPowerLawFit {
    /// The lower cut-off x_min (the form is not normalizable down to 0).
    pub x_min: f64,
    /// Samples at or above x_min.
    pub n: usize,
    /// The cut-off scale s = sigma_L, its error from the observed Fisher information
    /// 1 / sqrt(-d^2 lnL / ds^2), treating the samples as independent.
    pub scale: Estimate,
    /// Kolmogorov-Smirnov distance between the samples and the fitted distribution: a
    /// goodness-of-fit reading (about 1/sqrt(n) for a good fit).
    pub ks_distance: f64,
}

/// Fits x^-1 exp(-x/s) to the samples >= `x_min` by maximum likelihood. The likelihood
/// equation is mean(x) = s e^-u / E1(u), u = x_min / s; its left side is fixed and the right
/// grows monotonically in s, so bisection in ln s finds the unique root. None if fewer than
/// 3 samples or if mean(x) / x_min is too small for a finite s (all samples near x_min).
pub fn fit_cutoff_power_law(x: &[f64], x_min: f64) -> Option<CutoffPowerLawFit> {
    let xs: Vec<f64> = x.iter().copied().filter(|&v| v >= x_min).collect();
    let n = xs.len();
    if n < 3 || !(x_min > 0.0) {
        return None;
    }
    let mean = xs.iter().sum::<f64>() / n as f64;
    // model mean at scale s
    let m = |s: f64| s / e1_scaled(x_min / s);
    let (mut lo, mut hi) = (x_min * 1e-3, x_min * 1e12);
    if !(m(lo) < mean && m(hi) > mean) {
        return None;
    }
    for _ in 0..200 {
        let mid = (lo * hi).sqrt();
        if m(mid) < mean {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi / lo - 1.0 < 1e-14 {
            break;
        }
    }
    let s = (lo * hi).sqrt();
    let sum_x: f64 = xs.iter().sum();
    let log_l = |s: f64| {
        let u = x_min / s;
        -sum_x / s - n as f64 * (e1_scaled(u).ln() - u)
    };
    let h = s * 1e-3;
    let d2 = (log_l(s + h) - 2.0 * log_l(s) + log_l(s - h)) / (h * h);
    let se = if d2 < 0.0 {
        1.0 / (-d2).sqrt()
    } else {
        f64::NAN
    };
    // KS distance against the CDF F(x) = 1 - E1(x/s) / E1(x_min/s)
    let mut sorted = xs.clone();
    sorted.sort_by(f64::total_cmp);
    let z = e1_scaled(x_min / s);
    let ks = sorted
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            // E1(v/s) / E1(x_min/s), in scaled form
            let f = 1.0 - e1_scaled(v / s) / z * ((x_min - v) / s).exp();
            (f - i as f64 / n as f64)
                .abs()
                .max((f - (i + 1) as f64 / n as f64).abs())
        })
        .fold(0.0, f64::max);
    Some(CutoffPowerLawFit {
        x_min,
        n,
        scale: Estimate::new(s, se),
        ks_distance: ks,
    })
}

/// A straight-line fit y = a + b x by weighted least squares.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LineFit {
    /// Intercept a.
    pub intercept: Estimate,
    /// Slope b.
    pub slope: Estimate,
    /// Number of points.
    pub n: usize,
    /// chi^2 / (n - 2) (NaN, null in JSON, for 2 points). The parameter errors are scaled
    /// up by sqrt(chi2_red) when it exceeds 1, so that scatter beyond the error bars shows.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub chi2_red: f64,
}

/// Fits y = a + b x with weights 1 / sigma^2 (all ones when `sigma` is None or a sigma is
/// not positive and finite). None with fewer than 2 distinct x.
pub fn fit_line(x: &[f64], y: &[f64], sigma: Option<&[f64]>) -> Option<LineFit> {
    let pts: Vec<(f64, f64, f64)> = (0..x.len().min(y.len()))
        .filter(|&i| x[i].is_finite() && y[i].is_finite())
        .map(|i| {
            let s = sigma.map_or(1.0, |s| s[i]);
            let w = if s.is_finite() && s > 0.0 {
                1.0 / (s * s)
            } else {
                f64::NAN
            };
            (x[i], y[i], w)
        })
        .collect();
    // a point with an unusable error gets the median weight of the others
    let mut ws: Vec<f64> = pts.iter().map(|p| p.2).filter(|w| w.is_finite()).collect();
    ws.sort_by(f64::total_cmp);
    let wdef = if ws.is_empty() { 1.0 } else { ws[ws.len() / 2] };
    let pts: Vec<(f64, f64, f64)> = pts
        .into_iter()
        .map(|(a, b, w)| (a, b, if w.is_finite() { w } else { wdef }))
        .collect();
    let n = pts.len();
    if n < 2 {
        return None;
    }
    let (mut s, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(xi, yi, w) in &pts {
        s += w;
        sx += w * xi;
        sy += w * yi;
        sxx += w * xi * xi;
        sxy += w * xi * yi;
    }
    let det = s * sxx - sx * sx;
    if !(det.abs() > 1e-300) || pts.iter().all(|p| p.0 == pts[0].0) {
        return None;
    }
    let a = (sxx * sy - sx * sxy) / det;
    let b = (s * sxy - sx * sy) / det;
    let chi2: f64 = pts
        .iter()
        .map(|&(xi, yi, w)| w * (yi - a - b * xi).powi(2))
        .sum();
    let chi2_red = if n > 2 {
        chi2 / (n - 2) as f64
    } else {
        f64::NAN
    };
    let scale = if sigma.is_none() {
        // no error bars: the scatter itself sets the error
        if n > 2 {
            chi2_red.sqrt()
        } else {
            f64::NAN
        }
    } else if chi2_red > 1.0 {
        chi2_red.sqrt()
    } else {
        1.0
    };
    Some(LineFit {
        intercept: Estimate::new(a, (sxx / det).sqrt() * scale),
        slope: Estimate::new(b, (s / det).sqrt() * scale),
        n,
        chi2_red,
    })
}

/// A power law y = c x^b, fitted as a line in (ln x, ln y) with the errors of ln y
/// (sigma_y / y).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PowerLawFit {
    /// Prefactor c (its error propagated from that of ln c).
    pub prefactor: Estimate,
    /// Exponent b.
    pub exponent: Estimate,
    /// Number of points.
    pub n: usize,
    /// Reduced chi^2 of the log-log line (null for 2 points).
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub chi2_red: f64,
}

/// Fits y = c x^b to the points with x, y > 0; `sigma` are the errors of y.
pub fn fit_power_law(x: &[f64], y: &[f64], sigma: Option<&[f64]>) -> Option<PowerLawFit> {
    let idx: Vec<usize> = (0..x.len().min(y.len()))
        .filter(|&i| x[i] > 0.0 && y[i] > 0.0)
        .collect();
    let lx: Vec<f64> = idx.iter().map(|&i| x[i].ln()).collect();
    let ly: Vec<f64> = idx.iter().map(|&i| y[i].ln()).collect();
    let ls: Option<Vec<f64>> = sigma.map(|s| idx.iter().map(|&i| s[i] / y[i]).collect());
    let f = fit_line(&lx, &ly, ls.as_deref())?;
    let c = f.intercept.value.exp();
    Some(PowerLawFit {
        prefactor: Estimate::new(c, c * f.intercept.stderr),
        exponent: f.slope,
        n: f.n,
        chi2_red: f.chi2_red,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn e1_matches_tabulated_values() {
        // Abramowitz & Stegun table 5.1
        for (u, want) in [
            (0.01, 4.037_929_576_538),
            (0.5, 0.559_773_594_776),
            (1.0, 0.219_383_934_395),
            (2.0, 0.048_900_510_708),
            (10.0, 4.156_968_929_685e-6),
        ] {
            let got = exp_integral_e1(u);
            assert!(
                (got / want - 1.0).abs() < 1e-10,
                "E1({u}) = {got}, want {want}"
            );
        }
    }

    /// Draws from x^-1 exp(-x/s) on [x_min, inf): propose x_min + Exp(s), accept with x_min / x.
    fn sample(n: usize, s: f64, x_min: f64, seed: u64) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let u: f64 = rng.random::<f64>();
            let x = x_min - s * (1.0 - u).ln();
            if rng.random::<f64>() < x_min / x {
                out.push(x);
            }
        }
        out
    }

    #[test]
    fn the_stress_drop_fit_recovers_sigma_l() {
        // 2000 samples, s / x_min = 100 (the paper's range: sigma_L ~ 5 <dsigma>): the MLE
        // is unbiased to O(1/n), so it must land within 3 of its own standard errors, and its
        // error must match the spread over independent samples to ~20%.
        let (s, x_min) = (1e-3, 1e-5);
        let fits: Vec<CutoffPowerLawFit> = (0..20)
            .map(|seed| fit_cutoff_power_law(&sample(2000, s, x_min, seed), x_min).unwrap())
            .collect();
        for f in &fits {
            assert!(
                (f.scale.value - s).abs() < 3.0 * f.scale.stderr,
                "{:?}",
                f.scale
            );
            assert!(f.ks_distance < 1.63 / (2000f64).sqrt()); // KS at 1%
        }
        let m = fits.iter().map(|f| f.scale.value).sum::<f64>() / 20.0;
        let spread = (fits
            .iter()
            .map(|f| (f.scale.value - m).powi(2))
            .sum::<f64>()
            / 19.0)
            .sqrt();
        let se = fits[0].scale.stderr;
        assert!(
            (spread / se - 1.0).abs() < 0.4,
            "spread {spread} vs se {se}"
        );
        // a pure exponential with the same mean is a worse fit: the KS distance tells
        let exp: Vec<f64> = {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
            (0..2000)
                .map(|_| x_min - 3e-4 * (1.0 - rng.random::<f64>()).ln())
                .collect()
        };
        assert!(fit_cutoff_power_law(&exp, x_min).unwrap().ks_distance > 0.1);
    }

    #[test]
    fn line_and_power_law_fits_recover_their_parameters() {
        let x: Vec<f64> = (1..=8).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = x.iter().map(|v| 0.1 * v.powf(0.25)).collect();
        let f = fit_power_law(&x, &y, None).unwrap();
        assert!((f.exponent.value - 0.25).abs() < 1e-12);
        assert!((f.prefactor.value - 0.1).abs() < 1e-12);
        let l = fit_line(&[0.0, 1.0, 2.0], &[1.0, 2.9, 5.2], Some(&[0.1, 0.1, 0.1])).unwrap();
        // slope (5.2 - 1) / 2 = 2.1; the middle point misses by 0.13 = 1.3 sigma: chi2_red 2.7
        assert!((l.slope.value - 2.1).abs() < 1e-12);
        assert!(l.slope.stderr > 0.0 && l.chi2_red > 1.0);
    }
}
