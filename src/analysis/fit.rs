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

/// The s in [lo, hi] with f(s) = target for f increasing in s (the likelihood equations of
/// the cut-off fits: the model's mean grows with its scale), by bisection in ln s until
/// hi / lo - 1 < `rel_tol`; None if the target is not bracketed.
fn solve_increasing(
    f: impl Fn(f64) -> f64,
    target: f64,
    mut lo: f64,
    mut hi: f64,
    rel_tol: f64,
) -> Option<f64> {
    if !(f(lo) < target && f(hi) > target) {
        return None;
    }
    for _ in 0..200 {
        let mid = (lo * hi).sqrt();
        if f(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi / lo - 1.0 < rel_tol {
            break;
        }
    }
    Some((lo * hi).sqrt())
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
    let s = solve_increasing(m, mean, x_min * 1e-3, x_min * 1e12, 1e-14)?;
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

/// The maximum-likelihood fit of P(x) ~ x^-tau exp(-x / s) on x >= x_min with the exponent
/// free: the test of the paper's intermediate power law P ~ dsigma^-1 (fig. 5).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FreeCutoffPowerLawFit {
    /// The lower cut-off x_min.
    pub x_min: f64,
    /// Samples at or above x_min.
    pub n: usize,
    /// The exponent tau (the paper: 1), its error from the observed Fisher information.
    pub exponent: Estimate,
    /// The cut-off scale s, in the unit of x.
    pub scale: Estimate,
}

/// ln of int_1^inf y^-tau e^(-y / sigma) dy (the normalization in units of x_min), by
/// Simpson's rule in t = ln y up to where e^(-y / sigma) < e^-60.
fn ln_norm(tau: f64, sigma: f64) -> f64 {
    const M: usize = 1600;
    let t_max = (60.0 * sigma).ln().max(1e-3);
    let h = t_max / M as f64;
    let f = |t: f64| (1.0 - tau) * t - t.exp() / sigma;
    let peak = (0..=M)
        .map(|i| f(i as f64 * h))
        .fold(f64::NEG_INFINITY, f64::max);
    let sum: f64 = (0..=M)
        .map(|i| {
            let w = if i == 0 || i == M {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            w * (f(i as f64 * h) - peak).exp()
        })
        .sum();
    peak + (sum * h / 3.0).ln()
}

/// Fits x^-tau exp(-x/s) to the samples >= `x_min` by maximum likelihood, tau free. For each
/// tau the likelihood equation in s is mean(x) = the model's mean, which grows monotonically
/// in s (bisection); the profile likelihood is then maximized over tau in [-1, 3] on a grid
/// of 0.05 and refined by golden sections. Errors from the numerical Hessian of ln L in
/// (tau, ln s). None below 10 samples, or if the maximum sits at the edge of the tau range.
pub fn fit_free_cutoff_power_law(x: &[f64], x_min: f64) -> Option<FreeCutoffPowerLawFit> {
    let ys: Vec<f64> = x
        .iter()
        .filter(|&&v| v >= x_min)
        .map(|v| v / x_min)
        .collect();
    let n = ys.len();
    if n < 10 || !(x_min > 0.0) {
        return None;
    }
    let nf = n as f64;
    let (sum_ln, sum_y) = (
        ys.iter().map(|y| y.ln()).sum::<f64>(),
        ys.iter().sum::<f64>(),
    );
    let log_l = |tau: f64, sigma: f64| -tau * sum_ln - sum_y / sigma - nf * ln_norm(tau, sigma);
    // the s of the likelihood equation at this tau (None: the data's mean is beyond the
    // model's at any s)
    let sigma_of = |tau: f64| -> Option<f64> {
        let mean = |sg: f64| (ln_norm(tau - 1.0, sg) - ln_norm(tau, sg)).exp();
        let target = sum_y / nf;
        solve_increasing(mean, target, 1e-3, 1e12, 1e-12)
    };
    let profile = |tau: f64| sigma_of(tau).map_or(f64::NEG_INFINITY, |sg| log_l(tau, sg));
    let (t_lo, t_hi, step) = (-1.0f64, 3.0f64, 0.05f64);
    let grid: Vec<f64> = (0..=((t_hi - t_lo) / step).round() as usize)
        .map(|i| t_lo + i as f64 * step)
        .collect();
    let on_grid: Vec<f64> = grid.iter().map(|&t| profile(t)).collect();
    let best = (0..grid.len()).max_by(|&a, &b| on_grid[a].total_cmp(&on_grid[b]))?;
    if best == 0 || best == grid.len() - 1 || !on_grid[best].is_finite() {
        return None;
    }
    let (mut a, mut b) = (grid[best - 1], grid[best + 1]);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..60 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if profile(c) > profile(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let tau = 0.5 * (a + b);
    let sigma = sigma_of(tau)?;
    // observed information in (tau, ln sigma)
    let f = |t: f64, l: f64| log_l(t, l.exp());
    let (l0, h) = (sigma.ln(), 1e-3);
    let f00 = f(tau, l0);
    let htt = (f(tau + h, l0) - 2.0 * f00 + f(tau - h, l0)) / (h * h);
    let hll = (f(tau, l0 + h) - 2.0 * f00 + f(tau, l0 - h)) / (h * h);
    let htl = (f(tau + h, l0 + h) - f(tau + h, l0 - h) - f(tau - h, l0 + h) + f(tau - h, l0 - h))
        / (4.0 * h * h);
    let det = htt * hll - htl * htl;
    let (var_t, var_l) = if det > 0.0 && htt < 0.0 {
        (-hll / det, -htt / det)
    } else {
        (f64::NAN, f64::NAN)
    };
    Some(FreeCutoffPowerLawFit {
        x_min,
        n,
        exponent: Estimate::new(tau, var_t.sqrt()),
        scale: Estimate::new(sigma * x_min, sigma * x_min * var_l.sqrt()),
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

/// A rate's power law in x shared by groups with prefactors of their own: counts
/// m_i ~ Poisson(e_i c_g x_i^a), e_i the exposure (what m_i counts out of) and g the group
/// of point i; e.g. the false share of events against N at fixed phi, one group per phi.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateSlopeFit {
    /// The exponent a, its error from the Fisher information scaled by sqrt(chi2 / dof)
    /// where that exceeds 1 (overdispersion).
    pub slope: Estimate,
    /// Pearson's chi2, sum (m - mu)^2 / mu, of the fitted means mu.
    pub chi2: f64,
    /// Degrees of freedom: points - groups - 1.
    pub dof: usize,
    /// Groups fitted (those with a count and two distinct x).
    pub groups: usize,
}

/// Fits [`RateSlopeFit`] to `groups` of (x > 0, count m >= 0, exposure e > 0) by maximum
/// likelihood. For a given a each prefactor has the closed form c_g = M_g / sum_g e x^a
/// (M_g the group's count), which leaves the profile score
/// U(a) = sum_g [sum_g m ln x - M_g mean_g(ln x)], mean_g and Var_g over the group weighted
/// by e x^a; U falls with a (its derivative is -sum_g M_g Var_g(ln x)), so bisection finds
/// the root, and
/// I = sum_g M_g Var_g(ln x) is the information. Zero counts enter as data, not as logs.
/// None without a group of two distinct x, or if the root lies beyond |a| = 20.
pub fn fit_rate_slope(groups: &[Vec<(f64, f64, f64)>]) -> Option<RateSlopeFit> {
    let used: Vec<Vec<(f64, f64, f64)>> = groups
        .iter()
        .map(|g| {
            g.iter()
                .filter(|p| p.0 > 0.0 && p.1 >= 0.0 && p.2 > 0.0)
                .map(|&(x, m, e)| (x.ln(), m, e))
                .collect::<Vec<_>>()
        })
        .filter(|g| {
            g.iter().map(|p| p.1).sum::<f64>() > 0.0
                && g.iter().any(|p| (p.0 - g[0].0).abs() > 1e-12)
        })
        .collect();
    if used.is_empty() {
        return None;
    }
    // per group at slope a: (M_g, <ln x>, Var(ln x)) under the weights e x^a, shifted by the
    // group's largest a ln x so that nothing overflows
    let moments = |g: &[(f64, f64, f64)], a: f64| {
        let top = g.iter().map(|p| a * p.0).fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = g.iter().map(|p| p.2 * (a * p.0 - top).exp()).collect();
        let sw: f64 = w.iter().sum();
        let mean = g.iter().zip(&w).map(|(p, w)| w * p.0).sum::<f64>() / sw;
        let var = g
            .iter()
            .zip(&w)
            .map(|(p, w)| w * (p.0 - mean).powi(2))
            .sum::<f64>()
            / sw;
        (g.iter().map(|p| p.1).sum::<f64>(), mean, var)
    };
    let score = |a: f64| -> f64 {
        used.iter()
            .map(|g| {
                let (m, mean, _) = moments(g, a);
                g.iter().map(|p| p.1 * p.0).sum::<f64>() - m * mean
            })
            .sum()
    };
    let (mut lo, mut hi) = (-20.0, 20.0);
    if !(score(lo) > 0.0 && score(hi) < 0.0) {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if score(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-13 {
            break;
        }
    }
    let a = 0.5 * (lo + hi);
    let mut info = 0.0;
    let mut chi2 = 0.0;
    for g in &used {
        let (m, _, var) = moments(g, a);
        info += m * var;
        // mu_i = e_i x_i^a M_g / sum_g e x^a
        let z: f64 = g.iter().map(|p| p.2 * (a * p.0).exp()).sum();
        chi2 += g
            .iter()
            .map(|p| {
                let mu = p.2 * (a * p.0).exp() * m / z;
                (p.1 - mu).powi(2) / mu
            })
            .sum::<f64>();
    }
    let dof = used.iter().map(Vec::len).sum::<usize>() - used.len() - 1;
    let scale = if dof > 0 {
        (chi2 / dof as f64).sqrt().max(1.0)
    } else {
        1.0
    };
    Some(RateSlopeFit {
        slope: Estimate::new(a, scale / info.sqrt()),
        chi2,
        dof,
        groups: used.len(),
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

    /// Draws from x^-tau exp(-x/s) on [x_min, inf), tau >= 0: propose x_min + Exp(s), accept
    /// with (x_min / x)^tau.
    fn sample_tau(n: usize, tau: f64, s: f64, x_min: f64, seed: u64) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let u: f64 = rng.random::<f64>();
            let x = x_min - s * (1.0 - u).ln();
            if rng.random::<f64>() < (x_min / x).powf(tau) {
                out.push(x);
            }
        }
        out
    }

    #[test]
    fn the_free_fit_recovers_the_exponent_and_the_cut_off() {
        // 2000 samples at s / x_min = 100 for tau = 1 (the paper's form) and tau = 0.7: the
        // MLE lands within 3 of its own standard errors of both, and on tau = 1 it agrees with
        // the fixed-exponent fit's sigma_L to within their errors
        for (tau, seed) in [(1.0, 1u64), (1.0, 2), (0.7, 3), (0.7, 4)] {
            let (s, x_min) = (1e-3, 1e-5);
            let x = sample_tau(2000, tau, s, x_min, seed);
            let f = fit_free_cutoff_power_law(&x, x_min).unwrap();
            assert!(
                (f.exponent.value - tau).abs() < 3.0 * f.exponent.stderr,
                "{tau}: {f:?}"
            );
            assert!(
                f.exponent.stderr > 0.005 && f.exponent.stderr < 0.05,
                "{f:?}"
            );
            assert!(
                (f.scale.value - s).abs() < 3.0 * f.scale.stderr,
                "{tau}: {f:?}"
            );
            if tau == 1.0 {
                let fixed = fit_cutoff_power_law(&x, x_min).unwrap();
                assert!((fixed.scale.value - f.scale.value).abs() < 3.0 * f.scale.stderr);
            }
        }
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

    #[test]
    fn a_shared_rate_slope_is_recovered() {
        // exact means m = e c_g x^0.5 in two groups and a third of one x: a = 0.5, chi2 = 0,
        // and the information sum_g M_g Var_g(ln x) by hand
        let g1 = vec![
            (100.0, 10.0, 1000.0),
            (400.0, 20.0, 1000.0),
            (1600.0, 40.0, 1000.0),
        ];
        let g2: Vec<_> = g1.iter().map(|&(x, m, e)| (x, 3.0 * m, e)).collect();
        let f = fit_rate_slope(&[g1.clone(), g2, vec![(900.0, 5.0, 1000.0)]]).unwrap();
        assert!(
            (f.slope.value - 0.5).abs() < 1e-10 && f.chi2 < 1e-18,
            "{f:?}"
        );
        assert_eq!((f.dof, f.groups), (3, 2));
        let lx: Vec<f64> = g1.iter().map(|p| p.0.ln()).collect();
        let w = [10.0, 20.0, 40.0];
        let mean = (0..3).map(|i| w[i] * lx[i]).sum::<f64>() / 70.0;
        let var = (0..3).map(|i| w[i] * (lx[i] - mean).powi(2)).sum::<f64>() / 70.0;
        let se = 1.0 / (4.0 * 70.0 * var).sqrt();
        assert!(
            (f.slope.stderr / se - 1.0).abs() < 1e-9,
            "{} {se}",
            f.slope.stderr
        );
        // a zero count is data: it pulls the slope down
        let mut g3 = g1.clone();
        g3.push((6400.0, 0.0, 1000.0));
        assert!(fit_rate_slope(&[g3]).unwrap().slope.value < 0.5);
        // no slope from one x per group
        assert!(fit_rate_slope(&[vec![(900.0, 5.0, 1000.0)]]).is_none());
    }

    #[test]
    fn the_rate_slope_of_poisson_draws_lies_within_its_error() {
        use rand_distr::{Distribution, Poisson};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        // 200 fits of 4 groups x 3 sizes, a = 0.3, means 2 to 60: the slope's error covers
        // the truth in about 68% of them (binomial sd 3.3%), and the fits are unbiased
        let (mut inside, mut sum) = (0, 0.0);
        for _ in 0..200 {
            let groups: Vec<Vec<(f64, f64, f64)>> = (1..=4)
                .map(|c| {
                    [900.0, 1600.0, 2500.0]
                        .iter()
                        .map(|&x: &f64| {
                            let mu = 0.5 * c as f64 * (x / 900.0).powf(0.3) * 4.0;
                            let m: f64 = Poisson::new(mu).unwrap().sample(&mut rng);
                            (x, m, 1000.0)
                        })
                        .collect()
                })
                .collect();
            if let Some(f) = fit_rate_slope(&groups) {
                inside += usize::from((f.slope.value - 0.3).abs() <= f.slope.stderr);
                sum += f.slope.value;
            }
        }
        assert!((0.58..=0.85).contains(&(inside as f64 / 200.0)), "{inside}");
        // the mean of 200 slopes of error ~0.3 each: within 3 of its standard errors
        assert!((sum / 200.0 - 0.3).abs() < 0.065, "{}", sum / 200.0);
    }
}
