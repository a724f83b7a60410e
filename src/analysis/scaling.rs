//! `jamflow scaling`: the paper's scaling laws across runs at several phi and N, with fit
//! errors, the collapses of the distributions, and phi_c from the count of jamming events.
//! Where the runs cannot support a number, the output says so (a `notes` entry) instead of
//! giving one.

use crate::analysis::distribution::{Estimate, Histogram};
use crate::analysis::fit::{fit_line, fit_power_law, LineFit, PowerLawFit};
use crate::analysis::summary::{read_table, Analysis, PAPER_BETA_G, PAPER_BETA_Z};
use crate::error::{Error, Result};
use crate::io::{fmt_f64, write_atomic};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The paper's phi_c (0.8433), used for delta phi only when the runs cannot estimate it
/// from [`PHI_C_SIZES_FOR_DELTA_PHI`] sizes.
pub const PAPER_PHI_C: f64 = crate::analysis::paper::get("phi_c").stated.value();
/// Bracketed sizes phi_c(L -> inf) needs before delta phi uses it instead of the paper's:
/// three, the fewest that test the 1/L form.
pub const PHI_C_SIZES_FOR_DELTA_PHI: usize = 3;

/// One (N, phi) state point: its runs combined.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StatePoint {
    /// Number of discs.
    pub n: usize,
    /// Packing fraction.
    pub phi: f64,
    /// Box length L, in d.
    pub box_length: f64,
    /// Runs combined (inverse-variance weighted means).
    pub runs: usize,
    /// Plastic events in all runs.
    pub events: usize,
    /// `<p>`, in k.
    pub pressure: Estimate,
    /// sigma_y, in k.
    pub yield_stress: Estimate,
    /// `<sigma>`, in k.
    pub stress: Estimate,
    /// `<(sigma - <sigma>)^2>`, in k^2.
    pub stress_variance: Estimate,
    /// z_avg.
    pub z: Estimate,
    /// z_nr avg.
    pub z_nr: Estimate,
    /// Delta z (std of z).
    pub delta_z: Estimate,
    /// g_avg, in k.
    pub g: Estimate,
    /// Delta g = IQR / 1.349 of P(g), the width of its Gaussian core (the paper's Delta g), in
    /// k.
    pub delta_g: Estimate,
    /// The mean analytic shear modulus G (Hessian), in k, when the runs recorded it.
    #[serde(default)]
    pub g_analytic: Option<Estimate>,
    /// dsigma_avg, in k.
    pub mean_drop: Estimate,
    /// dgamma_avg.
    pub mean_branch: Estimate,
    /// std / mean of the drops (the width of P(dsigma / dsigma_avg)).
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub drop_cv: f64,
    /// std / mean of the branch lengths.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub branch_cv: f64,
    /// sigma_L / dsigma_avg.
    pub sigma_l_over_mean_drop: Option<Estimate>,
    /// tau of the free fit P(dsigma) ~ dsigma^-tau exp(-dsigma / s) (the paper: 1), runs
    /// combined; None when a run has no fit.
    pub drop_exponent: Option<Estimate>,
    /// (dsigma_avg / dgamma_avg) / g_avg (fig. 6 caption: about 1).
    pub drop_branch_over_g: Estimate,
    /// The same with every event's stress change, rising ones negative
    /// ([`crate::analysis::summary::Plasticity::consistency_ratio`]).
    pub consistency_ratio: Estimate,
    /// std g / Delta g: 1 for a Gaussian P(g), larger with tails beside the core (mean
    /// over the runs).
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub g_tail: f64,
    /// The small-g tail's weight ([`crate::analysis::summary::SmallGTail`]), all elastic
    /// states (mean over the runs).
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub small_g_weight: f64,
    /// The same without the states close to events.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub small_g_weight_away: f64,
    /// Jamming events per unit strain.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub jamming_rate: f64,
    /// Jamming events counted (all runs), behind `jamming_rate`.
    #[serde(default)]
    pub jamming_events: usize,
    /// Fraction of freely flowing minima.
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub unjammed_fraction: f64,
    /// The analysis directories combined.
    pub sources: Vec<PathBuf>,
}

/// A state point with freely flowing minima still carries the scaling laws when they shift
/// its mean pressure by at most this fraction of the mean's standard error (and are at most
/// [`MAX_FLOWING_FRACTION`] of its minima). A flowing minimum has p ~ 0, so a fraction f of
/// them lowers the mean by f p: where f p is a third of the error or less, the fits cannot
/// tell the point from a jammed one. That keeps a rare unjamming far from phi_c (N = 900,
/// phi = 0.846: f = 8e-4 of one seed's minima, against an error of 8%) and leaves out the
/// intermittent regime (f = 0.02 to 1).
pub const MAX_FLOWING_BIAS: f64 = 1.0 / 3.0;
/// The largest fraction of freely flowing minima a jammed state point may have, whatever its
/// error: the passages in and out of flowing stretches also enter z and the event statistics,
/// which the bias test on p does not see; at 1% they touch a percent of the steps.
pub const MAX_FLOWING_FRACTION: f64 = 0.01;

impl StatePoint {
    /// Jammed: a positive pressure, and freely flowing minima (if any) too rare to bias it
    /// ([`MAX_FLOWING_BIAS`], [`MAX_FLOWING_FRACTION`]). The scaling laws are fitted over these points; an
    /// intermittent one mixes flowing stretches in.
    pub fn jammed(&self) -> bool {
        let p = self.pressure;
        p.value > 0.0
            && (self.unjammed_fraction == 0.0
                || (self.unjammed_fraction <= MAX_FLOWING_FRACTION
                    && self.unjammed_fraction * p.value <= MAX_FLOWING_BIAS * p.stderr))
    }
}

/// phi_c(L) of one size, from the maximum of the jamming-event rate over phi.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhiCOfL {
    /// N.
    pub n: usize,
    /// L, in d.
    pub box_length: f64,
    /// phi at the maximum (a parabola through the top three points when the maximum is
    /// inside the grid); the error combines half the local grid spacing with the spread of
    /// the maximum under the Poisson noise of the counts ([`PHI_C_RESAMPLES`]).
    pub phi_c: Estimate,
    /// The largest rate, per unit strain.
    pub max_rate: f64,
    /// The jamming rate (passages per unit strain) at each phi of this size, phi rising.
    #[serde(default)]
    pub rates: Vec<(f64, f64)>,
    /// phi_c(L) lies strictly inside the grid: the maximum is bracketed (else a bound).
    #[serde(default)]
    pub bracketed: bool,
}

/// Everything `jamflow scaling` reports (`scaling.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scaling {
    /// "jamflow-scaling/7" (2: the flow strain, relative fluctuations, drop / branch over g,
    /// the tails of P(g); 3: the fits across p per N; 4: the fits over the lowest decade of
    /// p; 5: the jamming rates behind phi_c(L); 6: drop / branch against p; 7: the tails of
    /// P(g) per N and the small-g tail weight against p).
    pub schema: String,
    /// The state points, by N then phi.
    pub points: Vec<StatePoint>,
    /// phi_c(L) per size with jamming events.
    pub phi_c_of_l: Vec<PhiCOfL>,
    /// phi_c(L -> inf) from phi_c(L) = phi_c + a / L (needs two sizes; an error needs three).
    pub phi_c: Option<Estimate>,
    /// The phi_c used for delta phi, and where it came from ("jamming count" or "paper").
    pub phi_c_used: (f64, String),
    /// p = c delta phi^b, all points.
    pub pressure_vs_dphi: Option<PowerLawFit>,
    /// z = z0 + A p^1/2 (intercept z0, slope A), all points.
    pub z_vs_sqrt_p: Option<LineFit>,
    /// z_nr = z0 + A p^1/2.
    pub z_nr_vs_sqrt_p: Option<LineFit>,
    /// g_avg = c p^b.
    pub g_vs_p: Option<PowerLawFit>,
    /// Delta g N^1/2 = c p^beta (the paper: beta = 0.25).
    pub delta_g_vs_p: Option<PowerLawFit>,
    /// Delta z N^1/2 = c p^beta (the paper: beta = -0.35).
    pub delta_z_vs_p: Option<PowerLawFit>,
    /// sigma_y = c delta phi^b.
    pub yield_vs_dphi: Option<PowerLawFit>,
    /// sigma_y = c p^b (the paper's effective exponent 0.95).
    pub yield_vs_p: Option<PowerLawFit>,
    /// sigma_y / p over all points, inverse-variance weighted (the paper: about 0.1).
    pub yield_over_p: Option<Estimate>,
    /// sigma_L / dsigma_avg over all points (the paper: about 5).
    pub sigma_l_over_mean_drop: Option<Estimate>,
    /// sigma_y / g_avg = c delta phi^b, the "flow strain" (the paper: b = 1/2).
    pub flow_strain_vs_dphi: Option<PowerLawFit>,
    /// dsigma_avg / sigma_y = c p^b (the paper: b < 0, from 0.8-0.9 against 0.95).
    pub relative_drop_vs_p: Option<PowerLawFit>,
    /// `<(sigma - <sigma>)^2>^1/2 / sigma_y` = c p^b (the paper: the same trend, b < 0).
    pub relative_stress_std_vs_p: Option<PowerLawFit>,
    /// tau of the free stress-drop fit per N (jammed points), inverse-variance combined.
    pub drop_exponent: BTreeMap<usize, Estimate>,
    /// (dsigma_avg / dgamma_avg) / g_avg over all points (1 if the events' modulus is g_avg).
    pub drop_branch_over_g: Option<Estimate>,
    /// dsigma_avg / dgamma_avg = c p^b, the modulus the events define (the paper: consistent
    /// with the scaling of g, b = 1/2).
    #[serde(default)]
    pub drop_over_branch_vs_p: Option<PowerLawFit>,
    /// The consistency ratio over all points (1 for straight branches, every event resolved).
    pub consistency_ratio: Option<Estimate>,
    /// std g / Delta g = c p^b, unweighted (the paper: tails grow near phi_c, b < 0).
    pub g_tail_vs_p: Option<PowerLawFit>,
    /// The small-g tail weight = c p^b, unweighted, over the points whose tail is not empty
    /// (a log fit takes no zero): the paper's "pronounced small-g tail" alone, which std g /
    /// Delta g mixes with the shape of the core.
    pub small_g_weight_vs_p: Option<PowerLawFit>,
    /// Small-g tail weight without the states close to events over that with them, mean and
    /// standard error over the points whose tail is not empty (the paper: below 1).
    pub small_g_tail_ratio: Option<Estimate>,
    /// `g_vs_p`, `delta_g_vs_p` and `yield_vs_p` for each N: the fits over all points mix
    /// sizes, and a finite-size correction shows as exponents that differ between N.
    pub by_n: BTreeMap<usize, ExponentsOfN>,
    /// The same fits over the points within a decade of the lowest pressure (p <= 10 p_min,
    /// every N): an effective exponent that drifts with p shows as a difference from the fit
    /// over all points.
    pub low_p: ExponentsOfN,
    /// dsigma_avg = c p^b for each N (the paper: b = 0.8-0.9).
    pub mean_drop_vs_p: BTreeMap<usize, PowerLawFit>,
    /// dgamma_avg = c p^b for each N.
    pub mean_branch_vs_p: BTreeMap<usize, PowerLawFit>,
    /// dsigma_avg = c N^b at each phi (the paper: b weaker than -1/2).
    pub mean_drop_vs_n: BTreeMap<String, PowerLawFit>,
    /// dgamma_avg = c N^b at each phi.
    pub mean_branch_vs_n: BTreeMap<String, PowerLawFit>,
    /// dsigma_avg / p^x = c N^b at each phi, x the mean over N of the exponents of
    /// `mean_drop_vs_p`: at fixed phi the pressure changes with N too (phi_c(L) shifts), and
    /// this takes that part out of the N dependence.
    pub mean_drop_vs_n_fixed_p: BTreeMap<String, PowerLawFit>,
    /// Collapse readings: name -> (the rescaled widths of each point, their relative spread).
    pub collapses: BTreeMap<String, Collapse>,
    /// What the runs cannot support.
    pub notes: Vec<String>,
}

/// The fits across pressure of a subset of the state points (one system size, or one
/// decade of p).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExponentsOfN {
    /// g_avg = c p^b.
    pub g_vs_p: Option<PowerLawFit>,
    /// Delta g N^1/2 = c p^beta.
    pub delta_g_vs_p: Option<PowerLawFit>,
    /// sigma_y = c p^b.
    pub yield_vs_p: Option<PowerLawFit>,
    /// std g / Delta g = c p^b, unweighted ([`Scaling::g_tail_vs_p`]).
    pub g_tail_vs_p: Option<PowerLawFit>,
}

/// How well one family of distributions collapses: after the paper's rescaling each
/// distribution should have the same width.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Collapse {
    /// The rescaling applied.
    pub rescaling: String,
    /// Rescaled width of each point, in the order of `points` (null in JSON where a point
    /// has none, e.g. no branches near phi_c).
    #[serde(with = "crate::analysis::distribution::nullable_vec")]
    pub widths: Vec<f64>,
    /// std / mean of the rescaled widths (0 for a perfect collapse).
    #[serde(with = "crate::analysis::distribution::nullable")]
    pub spread: f64,
    /// The collapsed table written beside scaling.json.
    pub table: String,
}

/// One estimate from independent estimates (the runs of a state point, or state points).
/// Every error converged: the inverse-variance mean. A blocked error that did not converge
/// is only a lower bound, so with two or more runs (independent seeds, as T4 uses) the error
/// is the spread of their values, sd / sqrt(runs), which needs no blocking; a single run
/// keeps its bound, flagged `converged = false`. The spread of a few seeds is itself
/// uncertain (by ~70% for two), and seeds that agree by chance would give the point a weight
/// no run supports; the runs' bounds bound the mean's error from below too,
/// sqrt(sum se_i^2) / runs, so that is its floor, flagged as a bound where it decides.
/// Runs without a finite value are left out; none: NaN.
fn combine(xs: &[Estimate]) -> Estimate {
    let good: Vec<&Estimate> = xs
        .iter()
        .filter(|e| e.value.is_finite() && e.stderr.is_finite() && e.stderr > 0.0)
        .collect();
    let all_converged = xs.iter().all(|e| e.converged);
    if good.len() == xs.len() && !good.is_empty() && all_converged {
        let w: f64 = good.iter().map(|e| 1.0 / (e.stderr * e.stderr)).sum();
        let m = good
            .iter()
            .map(|e| e.value / (e.stderr * e.stderr))
            .sum::<f64>()
            / w;
        Estimate::new(m, w.sqrt().recip())
    } else {
        let finite: Vec<&Estimate> = xs.iter().filter(|e| e.value.is_finite()).collect();
        match finite[..] {
            [] => return Estimate::new(f64::NAN, f64::NAN),
            [one] => return *one,
            _ => {}
        }
        let k = finite.len() as f64;
        let m = finite.iter().map(|e| e.value).sum::<f64>() / k;
        let spread =
            (finite.iter().map(|e| (e.value - m).powi(2)).sum::<f64>() / (k - 1.0) / k).sqrt();
        let bound = finite
            .iter()
            .filter(|e| e.stderr.is_finite())
            .map(|e| e.stderr * e.stderr)
            .sum::<f64>()
            .sqrt()
            / k;
        Estimate {
            converged: spread >= bound,
            ..Estimate::new(m, spread.max(bound))
        }
    }
}

fn key(phi: f64) -> String {
    format!("{phi:.4}")
}

/// Groups analyses (with the directory each was read from) into state points.
pub fn state_points(analyses: &[(PathBuf, Analysis)]) -> Vec<StatePoint> {
    let mut groups: BTreeMap<(usize, String), Vec<&(PathBuf, Analysis)>> = BTreeMap::new();
    for a in analyses {
        groups
            .entry((a.1.run.n, key(a.1.run.phi)))
            .or_default()
            .push(a);
    }
    groups
        .values()
        .map(|g| {
            let c = |f: &dyn Fn(&Analysis) -> Estimate| {
                combine(&g.iter().map(|a| f(&a.1)).collect::<Vec<_>>())
            };
            let mean = |f: &dyn Fn(&Analysis) -> f64| {
                g.iter().map(|a| f(&a.1)).sum::<f64>() / g.len() as f64
            };
            let a0 = &g[0].1;
            let ratios: Vec<Estimate> = g
                .iter()
                .filter_map(|a| a.1.plasticity.sigma_l_over_mean_drop)
                .collect();
            StatePoint {
                n: a0.run.n,
                phi: mean(&|a| a.run.phi),
                box_length: a0.run.box_length,
                runs: g.len(),
                events: g.iter().map(|a| a.1.run.events).sum(),
                pressure: c(&|a| a.pressure.mean),
                yield_stress: c(&|a| a.plasticity.yield_stress.mean),
                stress: c(&|a| a.stress.mean),
                stress_variance: c(&|a| a.stress.variance),
                z: c(&|a| a.z.mean),
                z_nr: c(&|a| a.z_nr.mean),
                delta_z: c(&|a| a.z.std),
                g: c(&|a| a.g.mean),
                delta_g: c(&|a| a.g_core.width),
                g_analytic: {
                    let v: Vec<Estimate> = g
                        .iter()
                        .filter_map(|a| a.1.g_analytic.map(|m| m.mean))
                        .collect();
                    (v.len() == g.len()).then(|| combine(&v))
                },
                mean_drop: c(&|a| a.plasticity.stress_drop.mean),
                mean_branch: c(&|a| a.plasticity.branch_length.mean),
                drop_cv: mean(&|a| {
                    a.plasticity.stress_drop.std.value / a.plasticity.stress_drop.mean.value
                }),
                branch_cv: mean(&|a| {
                    a.plasticity.branch_length.std.value / a.plasticity.branch_length.mean.value
                }),
                sigma_l_over_mean_drop: (!ratios.is_empty()).then(|| combine(&ratios)),
                drop_exponent: {
                    let v: Vec<Estimate> = g
                        .iter()
                        .filter_map(|a| a.1.plasticity.drop_fit_free.map(|f| f.exponent))
                        .collect();
                    (v.len() == g.len()).then(|| combine(&v))
                },
                drop_branch_over_g: c(&|a| a.plasticity.mean_drop_over_mean_branch.ratio(a.g.mean)),
                consistency_ratio: c(&|a| a.plasticity.consistency_ratio),
                g_tail: mean(&|a| a.g.std.value / a.g_core.width.value),
                small_g_weight: mean(&|a| a.g_small_tail.weight),
                small_g_weight_away: mean(&|a| a.g_small_tail.weight_away),
                jamming_rate: mean(&|a| a.jamming.rate),
                jamming_events: g.iter().map(|a| a.1.jamming.events).sum(),
                unjammed_fraction: mean(&|a| a.jamming.unjammed_fraction),
                sources: g.iter().map(|a| a.0.clone()).collect(),
            }
        })
        .collect()
}

fn power(
    pts: &[&StatePoint],
    x: impl Fn(&StatePoint) -> f64,
    y: impl Fn(&StatePoint) -> Estimate,
) -> Option<PowerLawFit> {
    let xs: Vec<f64> = pts.iter().map(|p| x(p)).collect();
    let ys: Vec<Estimate> = pts.iter().map(|p| y(p)).collect();
    if xs.iter().filter(|v| **v > 0.0).count() < 2 {
        return None;
    }
    fit_power_law(
        &xs,
        &ys.iter().map(|e| e.value).collect::<Vec<_>>(),
        Some(&ys.iter().map(|e| e.stderr).collect::<Vec<_>>()),
    )
}

/// phi_c(L) of each size from the jamming-event rates.
pub fn phi_c_of_l(points: &[StatePoint]) -> Vec<PhiCOfL> {
    use rand::SeedableRng;
    use rand_distr::Distribution;
    let mut by_n: BTreeMap<usize, Vec<&StatePoint>> = BTreeMap::new();
    for p in points {
        by_n.entry(p.n).or_default().push(p);
    }
    let mut out = Vec::new();
    for (n, mut ps) in by_n {
        ps.sort_by(|a, b| a.phi.total_cmp(&b.phi));
        let phis: Vec<f64> = ps.iter().map(|p| p.phi).collect();
        let rates: Vec<f64> = ps.iter().map(|p| p.jamming_rate).collect();
        let Some((k, phi, grid_err)) = rate_maximum(&phis, &rates) else {
            continue;
        };
        // the counts' Poisson noise: the maximum of rates redrawn as Poisson(k) / strain
        // (a fixed seed: the same points give the same bits)
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(n as u64);
        let mut resampled = Vec::with_capacity(PHI_C_RESAMPLES);
        for _ in 0..PHI_C_RESAMPLES {
            let r: Vec<f64> = ps
                .iter()
                .map(|p| match p.jamming_events {
                    0 => 0.0,
                    k => {
                        let draw = rand_distr::Poisson::new(k as f64)
                            .map_or(k as f64, |d| d.sample(&mut rng));
                        p.jamming_rate * draw / k as f64
                    }
                })
                .collect();
            if let Some((_, v, _)) = rate_maximum(&phis, &r) {
                resampled.push(v);
            }
        }
        let m = resampled.iter().sum::<f64>() / resampled.len().max(1) as f64;
        let noise = (resampled.iter().map(|v| (v - m).powi(2)).sum::<f64>()
            / (resampled.len().max(2) - 1) as f64)
            .sqrt();
        let best = ps[k];
        out.push(PhiCOfL {
            n,
            box_length: best.box_length,
            phi_c: Estimate::new(phi, grid_err.hypot(noise)),
            max_rate: best.jamming_rate,
            rates: phis.iter().copied().zip(rates.iter().copied()).collect(),
            // ps is sorted by phi
            bracketed: phi > phis[0] && phi < phis[phis.len() - 1],
        });
    }
    out
}

/// Redraws of the jamming counts behind each phi_c(L) error.
pub const PHI_C_RESAMPLES: usize = 2000;

/// The index of the largest of `rates` (over `phis`, rising), the phi of the maximum and
/// half the local grid spacing: the vertex of the parabola through the top three points
/// when the maximum is inside the grid, else the grid point itself. None when no rate is
/// positive.
fn rate_maximum(phis: &[f64], rates: &[f64]) -> Option<(usize, f64, f64)> {
    let (k, &top) = rates.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    if !(top > 0.0) {
        return None;
    }
    if k > 0 && k + 1 < phis.len() {
        let (x0, x1, x2) = (phis[k - 1], phis[k], phis[k + 1]);
        let (y0, y1, y2) = (rates[k - 1], rates[k], rates[k + 1]);
        // vertex of the parabola through three points
        let num = (x1 - x0).powi(2) * (y1 - y2) - (x1 - x2).powi(2) * (y1 - y0);
        let den = (x1 - x0) * (y1 - y2) - (x1 - x2) * (y1 - y0);
        let v = if den.abs() > 0.0 {
            x1 - 0.5 * num / den
        } else {
            x1
        };
        Some((k, v.clamp(x0, x2), 0.25 * (x2 - x0)))
    } else {
        let h = if phis.len() > 1 {
            (phis[1] - phis[0])
                .abs()
                .max((phis[phis.len() - 1] - phis[phis.len() - 2]).abs())
        } else {
            f64::NAN
        };
        Some((k, phis[k], 0.5 * h))
    }
}

/// The scaling analysis of `points`, with `phi_c_only`: further state points that count
/// for phi_c(L) (their jamming rates) but not in the fits and collapses (sizes outside the
/// scaling set, as the paper's phi_c runs near phi_c at more sizes than its scaling laws).
pub fn scaling(points: Vec<StatePoint>, phi_c_only: &[StatePoint]) -> Scaling {
    let mut notes = Vec::new();
    let every: Vec<StatePoint> = points.iter().chain(phi_c_only).cloned().collect();
    let pcl = phi_c_of_l(&every);
    if pcl.is_empty() {
        notes.push(
            "phi_c: no run has jamming events (passages free -> jammed -> free); runs in the \
             intermittent regime near phi_c are needed"
                .into(),
        );
    }
    for p in &pcl {
        if !p.bracketed {
            notes.push(format!(
                "phi_c(L) at N = {}: the largest jamming rate is at the edge of the phi grid, \
                 so the maximum is not bracketed (phi_c(L) is a bound, not an estimate)",
                p.n
            ));
        }
    }
    let good: Vec<&PhiCOfL> = pcl.iter().filter(|p| p.bracketed).collect();
    let phi_c = if good.len() >= 2 {
        let x: Vec<f64> = good.iter().map(|p| 1.0 / p.box_length).collect();
        let y: Vec<f64> = good.iter().map(|p| p.phi_c.value).collect();
        let s: Vec<f64> = good.iter().map(|p| p.phi_c.stderr).collect();
        let f = fit_line(&x, &y, Some(&s));
        if good.len() == 2 {
            notes.push("phi_c(L -> inf) from two sizes: no check of the 1/L form".into());
        }
        f.map(|f| f.intercept)
    } else {
        if !pcl.is_empty() {
            notes.push("phi_c(L -> inf) needs bracketed maxima at two sizes or more".into());
        }
        None
    };
    // two sizes fix the 1/L line without checking it, and their phi_c error (a few 1e-3
    // from grids of 0.002) is the size of the paper's smallest delta phi: delta phi then
    // takes the paper's value, and phi_c stays reported
    let phi_c_used = match phi_c {
        Some(e) if good.len() >= PHI_C_SIZES_FOR_DELTA_PHI => {
            (e.value, "jamming count".to_string())
        }
        _ => {
            notes.push(format!(
                "delta phi uses the paper's phi_c = {PAPER_PHI_C} (not estimated from \
                 {PHI_C_SIZES_FOR_DELTA_PHI} sizes of these runs)"
            ));
            (PAPER_PHI_C, "paper".to_string())
        }
    };
    // the jammed points (no freely flowing minima) carry the scaling laws
    let jammed: Vec<&StatePoint> = points.iter().filter(|p| p.jammed()).collect();
    if jammed.len() < points.len() {
        notes.push(format!(
            "{} intermittent state point(s) (freely flowing minima) left out of the fits",
            points.len() - jammed.len()
        ));
    }
    let rare: Vec<String> = jammed
        .iter()
        .filter(|p| p.unjammed_fraction > 0.0)
        .map(|p| {
            format!(
                "N = {}, phi = {:.3}: {:.1e} of its minima, shifting p by {:.2} of its error",
                p.n,
                p.phi,
                p.unjammed_fraction,
                p.unjammed_fraction * p.pressure.value / p.pressure.stderr
            )
        })
        .collect();
    if !rare.is_empty() {
        notes.push(format!(
            "kept in the fits, with rare freely flowing minima (at most {MAX_FLOWING_FRACTION} \
             of the minima, shifting p by at most {MAX_FLOWING_BIAS:.2} of its error): {}",
            rare.join("; ")
        ));
    }
    if jammed.len() < 3 {
        notes.push(format!(
            "only {} jammed state point(s): fits across phi have no error or none at all",
            jammed.len()
        ));
    }
    let pc = phi_c_used.0;
    let dphi = |p: &StatePoint| p.phi - pc;
    let sqrt_p: Vec<f64> = jammed.iter().map(|p| p.pressure.value.sqrt()).collect();
    let line = |y: &dyn Fn(&StatePoint) -> Estimate| {
        fit_line(
            &sqrt_p,
            &jammed.iter().map(|p| y(p).value).collect::<Vec<_>>(),
            Some(&jammed.iter().map(|p| y(p).stderr).collect::<Vec<_>>()),
        )
    };
    let root_n = |p: &StatePoint| (p.n as f64).sqrt();
    let scaled = |e: Estimate, f: f64| Estimate::new(e.value * f, e.stderr * f);
    let ns: Vec<usize> = {
        let mut v: Vec<usize> = jammed.iter().map(|p| p.n).collect();
        v.dedup();
        v.sort();
        v.dedup();
        v
    };
    let phis: Vec<String> = {
        let mut v: Vec<String> = jammed.iter().map(|p| key(p.phi)).collect();
        v.sort();
        v.dedup();
        v
    };
    let mut mean_drop_vs_p = BTreeMap::new();
    let mut mean_branch_vs_p = BTreeMap::new();
    let mut by_n = BTreeMap::new();
    for &n in &ns {
        let pts: Vec<&StatePoint> = jammed.iter().copied().filter(|p| p.n == n).collect();
        by_n.insert(n, exponents(&pts));
        if let Some(f) = power(&pts, |p| p.pressure.value, |p| p.mean_drop) {
            mean_drop_vs_p.insert(n, f);
        }
        if let Some(f) = power(&pts, |p| p.pressure.value, |p| p.mean_branch) {
            mean_branch_vs_p.insert(n, f);
        }
    }
    // the exponent of dsigma_avg ~ p^x, averaged over N, for the N dependence at fixed p
    let x_drop = (!mean_drop_vs_p.is_empty()).then(|| {
        mean_drop_vs_p
            .values()
            .map(|f: &PowerLawFit| f.exponent.value)
            .sum::<f64>()
            / mean_drop_vs_p.len() as f64
    });
    let mut mean_drop_vs_n = BTreeMap::new();
    let mut mean_branch_vs_n = BTreeMap::new();
    let mut mean_drop_vs_n_fixed_p = BTreeMap::new();
    for k in &phis {
        let pts: Vec<&StatePoint> = jammed
            .iter()
            .copied()
            .filter(|p| &key(p.phi) == k)
            .collect();
        if let Some(f) = power(&pts, |p| p.n as f64, |p| p.mean_drop) {
            mean_drop_vs_n.insert(k.clone(), f);
        }
        if let Some(f) = power(&pts, |p| p.n as f64, |p| p.mean_branch) {
            mean_branch_vs_n.insert(k.clone(), f);
        }
        if let Some(x) = x_drop {
            let at_p = |p: &StatePoint| {
                let f = p.pressure.value.powf(-x);
                Estimate::new(p.mean_drop.value * f, p.mean_drop.stderr * f)
            };
            if let Some(f) = power(&pts, |p| p.n as f64, at_p) {
                mean_drop_vs_n_fixed_p.insert(k.clone(), f);
            }
        }
    }
    if ns.len() < 2 {
        notes.push("one system size: no N dependence of dsigma_avg, dgamma_avg".into());
    }
    let ratio = |f: &dyn Fn(&StatePoint) -> Option<Estimate>| {
        let v: Vec<Estimate> = jammed.iter().filter_map(|p| f(p)).collect();
        (!v.is_empty()).then(|| combine(&v))
    };
    let mut collapses = BTreeMap::new();
    let width_spread = |w: &[f64]| {
        let m = w.iter().sum::<f64>() / w.len().max(1) as f64;
        let v = w.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (w.len().max(2) - 1) as f64;
        v.sqrt() / m
    };
    // the spread of a collapse is read over the jammed points: an intermittent point's P(g)
    // mixes flowing stretches in (its width is still listed)
    let is_jammed: Vec<bool> = points.iter().map(StatePoint::jammed).collect();
    for (name, rescaling, widths) in [
        (
            "g",
            format!("(g - median g) / (p^{PAPER_BETA_G} N^-1/2)"),
            points
                .iter()
                .map(|p| p.delta_g.value / (p.pressure.value.powf(PAPER_BETA_G) / root_n(p)))
                .collect::<Vec<f64>>(),
        ),
        (
            "z",
            format!("(z - z_avg) / (p^{PAPER_BETA_Z} N^-1/2)"),
            points
                .iter()
                .map(|p| p.delta_z.value / (p.pressure.value.powf(PAPER_BETA_Z) / root_n(p)))
                .collect(),
        ),
        (
            "stress_drop",
            "dsigma / dsigma_avg".to_string(),
            points.iter().map(|p| p.drop_cv).collect(),
        ),
        (
            "branch_length",
            "dgamma / dgamma_avg".to_string(),
            points.iter().map(|p| p.branch_cv).collect(),
        ),
    ] {
        let kept: Vec<f64> = widths
            .iter()
            .zip(&is_jammed)
            .filter(|(_, &j)| j)
            .map(|(&w, _)| w)
            .collect();
        let spread = width_spread(&kept);
        collapses.insert(
            name.to_string(),
            Collapse {
                rescaling,
                widths,
                spread,
                table: format!("collapse_{name}.csv"),
            },
        );
    }
    let all = exponents(&jammed);
    Scaling {
        schema: "jamflow-scaling/7".into(),
        pressure_vs_dphi: pressure_vs_dphi(&jammed, pc),
        z_vs_sqrt_p: line(&|p| p.z),
        z_nr_vs_sqrt_p: line(&|p| p.z_nr),
        g_vs_p: all.g_vs_p,
        delta_g_vs_p: all.delta_g_vs_p,
        delta_z_vs_p: power(
            &jammed,
            |p| p.pressure.value,
            |p| scaled(p.delta_z, root_n(p)),
        ),
        yield_vs_dphi: power(&jammed, dphi, |p| p.yield_stress),
        yield_vs_p: all.yield_vs_p,
        yield_over_p: ratio(&|p| Some(p.yield_stress.ratio(p.pressure))),
        sigma_l_over_mean_drop: ratio(&|p| p.sigma_l_over_mean_drop),
        flow_strain_vs_dphi: flow_strain_vs_dphi(&jammed, pc),
        relative_drop_vs_p: power(
            &jammed,
            |p| p.pressure.value,
            |p| p.mean_drop.ratio(p.yield_stress),
        ),
        relative_stress_std_vs_p: power(
            &jammed,
            |p| p.pressure.value,
            |p| {
                let v = p.stress_variance;
                Estimate::new(v.value.sqrt(), 0.5 * v.stderr / v.value.sqrt()).ratio(p.yield_stress)
            },
        ),
        drop_exponent: ns
            .iter()
            .filter_map(|&n| {
                let v: Vec<Estimate> = jammed
                    .iter()
                    .filter(|p| p.n == n)
                    .filter_map(|p| p.drop_exponent)
                    .collect();
                (!v.is_empty()).then(|| (n, combine(&v)))
            })
            .collect(),
        drop_branch_over_g: ratio(&|p| Some(p.drop_branch_over_g)),
        drop_over_branch_vs_p: power(
            &jammed,
            |p| p.pressure.value,
            |p| p.mean_drop.ratio(p.mean_branch),
        ),
        consistency_ratio: ratio(&|p| Some(p.consistency_ratio)),
        g_tail_vs_p: unweighted(&jammed, |p| p.g_tail),
        small_g_weight_vs_p: unweighted(
            &jammed
                .iter()
                .copied()
                .filter(|p| p.small_g_weight > 0.0)
                .collect::<Vec<_>>(),
            |p| p.small_g_weight,
        ),
        small_g_tail_ratio: {
            let r: Vec<f64> = jammed
                .iter()
                .filter(|p| p.small_g_weight > 0.0)
                .map(|p| p.small_g_weight_away / p.small_g_weight)
                .collect();
            (r.len() >= 2).then(|| {
                let m = r.iter().sum::<f64>() / r.len() as f64;
                let var = r.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (r.len() - 1) as f64;
                Estimate::new(m, (var / r.len() as f64).sqrt())
            })
        },
        by_n,
        low_p: {
            let p_min = jammed
                .iter()
                .map(|p| p.pressure.value)
                .fold(f64::INFINITY, f64::min);
            let low: Vec<&StatePoint> = jammed
                .iter()
                .copied()
                .filter(|p| p.pressure.value <= 10.0 * p_min)
                .collect();
            exponents(&low)
        },
        mean_drop_vs_p,
        mean_branch_vs_p,
        mean_drop_vs_n,
        mean_branch_vs_n,
        mean_drop_vs_n_fixed_p,
        collapses,
        phi_c_of_l: pcl,
        phi_c,
        phi_c_used,
        points,
        notes,
    }
}

/// p = c (phi - phi_c)^b over `pts` (the points below phi_c left out).
pub fn pressure_vs_dphi(pts: &[&StatePoint], phi_c: f64) -> Option<PowerLawFit> {
    power(pts, |p| p.phi - phi_c, |p| p.pressure)
}

/// sigma_y / g_avg = c (phi - phi_c)^b over `pts`, the flow strain (the points below phi_c
/// left out).
pub fn flow_strain_vs_dphi(pts: &[&StatePoint], phi_c: f64) -> Option<PowerLawFit> {
    power(pts, |p| p.phi - phi_c, |p| p.yield_stress.ratio(p.g))
}

/// g_avg, Delta g N^1/2 and sigma_y against p over `pts`.
fn exponents(pts: &[&StatePoint]) -> ExponentsOfN {
    let pressure = |p: &StatePoint| p.pressure.value;
    ExponentsOfN {
        g_vs_p: power(pts, pressure, |p| p.g),
        delta_g_vs_p: power(pts, pressure, |p| {
            let root_n = (p.n as f64).sqrt();
            Estimate::new(p.delta_g.value * root_n, p.delta_g.stderr * root_n)
        }),
        yield_vs_p: power(pts, pressure, |p| p.yield_stress),
        g_tail_vs_p: unweighted(pts, |p| p.g_tail),
    }
}

/// y = c p^b over `pts`, unweighted: the error is the scatter about the line.
fn unweighted(pts: &[&StatePoint], y: impl Fn(&StatePoint) -> f64) -> Option<PowerLawFit> {
    fit_power_law(
        &pts.iter().map(|p| p.pressure.value).collect::<Vec<_>>(),
        &pts.iter().map(|p| y(p)).collect::<Vec<_>>(),
        None,
    )
}

/// Reads the analyses in `dirs` (each holds an analysis.json).
pub fn read_analyses(dirs: &[PathBuf]) -> Result<Vec<(PathBuf, Analysis)>> {
    dirs.iter()
        .map(|d| {
            let p = d.join("analysis.json");
            if !p.exists() {
                return Err(Error::invalid(
                    "RUN_DIR",
                    d.display(),
                    "has no analysis.json: run `jamflow analyze` on it first",
                ));
            }
            Ok((d.clone(), crate::analysis::summary::read_analysis(&p)?))
        })
        .collect()
}

/// The collapsed tables: for each state point the rescaled histogram, as rows
/// `n,phi,x,density`.
pub fn collapse_tables(s: &Scaling) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for (name, table) in [
        ("g", "g_collapse"),
        ("z", "z_collapse"),
        ("stress_drop", "stress_drop_scaled"),
        ("branch_length", "branch_length_scaled"),
    ] {
        let mut t = String::from("n,phi,x,density\n");
        for p in &s.points {
            for src in &p.sources {
                let Ok(a) = crate::analysis::summary::read_analysis(&src.join("analysis.json"))
                else {
                    continue;
                };
                let Some(h): Option<Histogram> = read_table(src, &a, table) else {
                    continue;
                };
                for (x, d) in h.centers().iter().zip(&h.density) {
                    t.push_str(&format!(
                        "{},{},{},{}\n",
                        p.n,
                        fmt_f64(p.phi),
                        fmt_f64(*x),
                        fmt_f64(*d)
                    ));
                }
            }
        }
        out.insert(s.collapses[name].table.clone(), t);
    }
    out
}

/// Writes scaling.json and the collapse tables into `out`, atomically.
pub fn write_scaling(out: &Path, s: &Scaling) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    for (f, t) in collapse_tables(s) {
        write_atomic(&out.join(f), t.as_bytes())?;
    }
    let json = serde_json::to_string_pretty(s).expect("scaling serializes");
    write_atomic(&out.join("scaling.json"), json.as_bytes())
}

#[cfg(test)]
mod tests {
    /// A point without a width (a run near phi_c without branches) is written as null and read
    /// back as NaN: `jamflow figures` reads scaling.json.
    #[test]
    fn a_collapse_with_a_point_without_width_round_trips() {
        let c = super::Collapse {
            rescaling: "x".into(),
            widths: vec![f64::NAN, 0.5],
            spread: f64::NAN,
            table: "t.csv".into(),
        };
        let json = serde_json::to_string(&c).unwrap();
        assert!(json.contains("[null,0.5]"), "{json}");
        let back: super::Collapse = serde_json::from_str(&json).unwrap();
        assert!(back.widths[0].is_nan() && back.widths[1] == 0.5 && back.spread.is_nan());
    }

    use super::*;

    fn point(n: usize, phi: f64, rate: f64) -> StatePoint {
        let e = |v: f64| Estimate::new(v, 0.01 * v.abs().max(1e-12));
        // a jammed point built on the paper's laws: p = 0.1 dphi^1.1, z = 3.8 + 2 sqrt(p),
        // g = 0.5 sqrt(p), Delta g = 0.3 p^0.25 / sqrt(N), Delta z = 0.2 p^-0.35 / sqrt(N);
        // sigma_y = 0.1 p, the stress std 0.2 sigma_y p^-0.05, std g / Delta g = 1.5 p^-0.1
        let p = 0.1 * (phi - PAPER_PHI_C).powf(1.1);
        let rn = (n as f64).sqrt();
        StatePoint {
            n,
            phi,
            box_length: (n as f64).sqrt() * 1.1,
            runs: 1,
            events: 100,
            pressure: e(p),
            yield_stress: e(0.1 * p),
            stress: e(0.09 * p),
            stress_variance: e((0.2 * 0.1 * p * p.powf(-0.05)).powi(2)),
            z: e(3.8 + 2.0 * p.sqrt()),
            z_nr: e(4.0 + 2.0 * p.sqrt()),
            delta_z: e(0.2 * p.powf(-0.35) / rn),
            g: e(0.5 * p.sqrt()),
            delta_g: e(0.3 * p.powf(0.25) / rn),
            g_analytic: None,
            mean_drop: e(0.01 * p.powf(0.85) * (n as f64).powf(-0.4)),
            mean_branch: e(0.02 * p.powf(0.35) * (n as f64).powf(-0.4)),
            drop_cv: 1.2,
            branch_cv: 0.9,
            sigma_l_over_mean_drop: Some(e(5.0)),
            drop_exponent: Some(e(1.0)),
            drop_branch_over_g: e(1.0),
            consistency_ratio: e(1.0),
            g_tail: 1.5 * p.powf(-0.1),
            small_g_weight: 0.02,
            small_g_weight_away: 0.01 + 0.001 * phi,
            jamming_rate: rate,
            jamming_events: (rate * 0.25).round() as usize,
            unjammed_fraction: 0.0,
            sources: Vec::new(),
        }
    }

    #[test]
    fn phi_c_of_l_errors_grow_with_the_counts_poisson_noise_and_repeat_exactly() {
        // rates 0, 40, 10, 0 per unit strain over phi 0.838..0.844, from k passages each
        let at = |scale: f64| -> Vec<StatePoint> {
            [(0.838, 0.0), (0.840, 40.0), (0.842, 10.0), (0.844, 0.0)]
                .iter()
                .map(|&(phi, rate)| StatePoint {
                    jamming_events: (rate * scale) as usize,
                    ..point(400, phi, rate)
                })
                .collect()
        };
        let many = phi_c_of_l(&at(100.0)); // 4000 and 1000 passages
        let few = phi_c_of_l(&at(0.1)); // 4 and 1
        let (m, f) = (many[0].phi_c, few[0].phi_c);
        // the same vertex: the parabola through (0.838, 0), (0.840, 40), (0.842, 10)
        assert!((m.value - f.value).abs() < 1e-15 && (0.838..0.842).contains(&m.value));
        // many counts: the grid's half spacing alone (0.001) to within 0.1%
        assert!(m.stderr >= 1e-3 && m.stderr < 1.001e-3, "{}", m.stderr);
        // few counts: the vertex moves by ~4e-4 between redraws, added in quadrature
        assert!(f.stderr > 1.05e-3, "{}", f.stderr);
        assert_eq!(
            phi_c_of_l(&at(0.1))[0].phi_c,
            f,
            "a fixed seed: the same bits"
        );
    }

    #[test]
    fn rare_flowing_minima_keep_a_point_jammed_the_intermittent_regime_does_not() {
        // point(): p has a 1% error, so a third of it is f <= 1/300
        let mut q = point(900, 0.86, 0.0);
        assert!(q.jammed());
        q.unjammed_fraction = 8e-4; // N = 900, phi = 0.846, one seed of three
        assert!(q.jammed());
        q.unjammed_fraction = 0.004;
        assert!(!q.jammed());
        q.unjammed_fraction = 0.24; // phi = 0.844
        assert!(!q.jammed());
        // N = 400, phi = 0.843: 2.5% flowing, too many whatever the error
        q.pressure.stderr = 0.5 * q.pressure.value;
        q.unjammed_fraction = 0.025;
        assert!(!q.jammed());
        q.unjammed_fraction = 0.009;
        assert!(q.jammed());
        // an unknown error keeps only a point without flowing minima
        q.pressure.stderr = f64::NAN;
        assert!(!q.jammed());
        q.unjammed_fraction = 0.0;
        assert!(q.jammed());
        q.pressure.value = 0.0;
        assert!(!q.jammed());
    }

    #[test]
    fn unconverged_errors_are_replaced_by_the_seed_spread_or_stay_flagged() {
        let blocked = |v: f64, se: f64, converged: bool| Estimate {
            value: v,
            stderr: se,
            block: Some(64),
            converged,
        };
        // converged: inverse-variance weights
        let c = combine(&[blocked(1.0, 0.1, true), blocked(2.0, 0.1, true)]);
        assert!((c.value - 1.5).abs() < 1e-12 && (c.stderr - 0.1 / 2f64.sqrt()).abs() < 1e-12);
        assert!(c.converged);
        // an unconverged bound of 0.002 on values 1.0, 1.2, 1.4: the seeds' spread
        // sd / sqrt(3) = 0.2 / sqrt(3), far above the floor sqrt(3) 0.002 / 3
        let c = combine(&[
            blocked(1.0, 0.002, false),
            blocked(1.2, 0.002, false),
            blocked(1.4, 0.002, true),
        ]);
        assert!((c.value - 1.2).abs() < 1e-12);
        assert!((c.stderr - 0.2 / 3f64.sqrt()).abs() < 1e-12, "{c:?}");
        assert!(c.converged);
        // two seeds that agree by chance, 1.0 and 1.0001 with bounds 0.03 and 0.04: the
        // spread 5e-5 is below what either run allows, so the floor sqrt(0.03^2 + 0.04^2) / 2
        let c = combine(&[blocked(1.0, 0.03, false), blocked(1.0001, 0.04, false)]);
        assert!((c.stderr - 0.025).abs() < 1e-12 && !c.converged, "{c:?}");
        // a run without a value is left out: the other run, its flags and all
        let c = combine(&[blocked(f64::NAN, 0.01, true), blocked(1.0, 0.002, false)]);
        assert!(c.value == 1.0 && c.stderr == 0.002 && !c.converged, "{c:?}");
        assert!(combine(&[blocked(f64::NAN, 0.01, false)]).value.is_nan());
        // one run: its bound, still flagged
        let c = combine(&[blocked(1.0, 0.002, false)]);
        assert!(!c.converged && c.stderr == 0.002);
    }

    #[test]
    fn a_known_collapse_and_known_laws_are_recovered() {
        let mut pts = Vec::new();
        for n in [400, 900] {
            for phi in [0.846, 0.85, 0.86, 0.9] {
                pts.push(point(n, phi, 0.0));
            }
        }
        let s = scaling(pts, &[]);
        let z = s.z_vs_sqrt_p.unwrap();
        assert!((z.intercept.value - 3.8).abs() < 1e-9, "{z:?}");
        assert!((s.g_vs_p.unwrap().exponent.value - 0.5).abs() < 1e-9);
        assert!((s.delta_g_vs_p.unwrap().exponent.value - 0.25).abs() < 1e-9);
        assert!((s.delta_z_vs_p.unwrap().exponent.value + 0.35).abs() < 1e-9);
        // delta phi uses the paper's phi_c here (no jamming events), so p ~ dphi^1.1 exactly
        assert_eq!(s.phi_c_used.1, "paper");
        assert!((s.pressure_vs_dphi.unwrap().exponent.value - 1.1).abs() < 1e-9);
        assert!((s.yield_over_p.unwrap().value - 0.1).abs() < 1e-9);
        assert!((s.mean_drop_vs_p[&900].exponent.value - 0.85).abs() < 1e-9);
        for n in [400, 900] {
            let e = &s.by_n[&n];
            assert!((e.g_vs_p.unwrap().exponent.value - 0.5).abs() < 1e-9);
            assert!((e.delta_g_vs_p.unwrap().exponent.value - 0.25).abs() < 1e-9);
            // the points have sigma_y = 0.1 p
            assert!((e.yield_vs_p.unwrap().exponent.value - 1.0).abs() < 1e-9);
        }
        assert!((s.mean_drop_vs_n["0.9000"].exponent.value + 0.4).abs() < 1e-9);
        // the points' pressure does not depend on N, so dividing out p^0.85 leaves N^-0.4
        assert!((s.mean_drop_vs_n_fixed_p["0.9000"].exponent.value + 0.4).abs() < 1e-9);
        // sigma_y / g = 0.2 p^1/2 ~ dphi^0.55; dsigma_avg / sigma_y ~ p^-0.15
        assert!((s.flow_strain_vs_dphi.unwrap().exponent.value - 0.55).abs() < 1e-9);
        assert!((s.relative_drop_vs_p.unwrap().exponent.value + 0.15).abs() < 1e-9);
        assert!((s.relative_stress_std_vs_p.unwrap().exponent.value + 0.05).abs() < 1e-9);
        assert!((s.g_tail_vs_p.unwrap().exponent.value + 0.1).abs() < 1e-9);
        assert!((s.drop_branch_over_g.unwrap().value - 1.0).abs() < 1e-12);
        let r = s.small_g_tail_ratio.unwrap();
        assert!(r.value > 0.5 && r.value < 0.55 && r.stderr > 0.0, "{r:?}");
        // the paper's rescaling collapses these widths exactly
        assert!(s.collapses["g"].spread < 1e-9 && s.collapses["z"].spread < 1e-9);
        assert!(s.phi_c.is_none() && s.notes.iter().any(|n| n.starts_with("phi_c")));
    }

    #[test]
    fn the_lowest_decade_of_pressure_keeps_an_exponent_that_bends_above_it() {
        // sigma_y = 0.1 p up to phi = 0.86 (p within a factor 7.4 of the lowest), 0.08 p at
        // phi = 0.9 (p 28 times the lowest): the fit over all points bends below 1, the
        // fit over the lowest decade does not
        let mut pts = Vec::new();
        for n in [400, 900] {
            for phi in [0.846, 0.85, 0.86, 0.9] {
                let mut p = point(n, phi, 0.0);
                if phi == 0.9 {
                    p.yield_stress =
                        Estimate::new(0.08 * p.pressure.value, 1e-3 * p.pressure.value);
                }
                pts.push(p);
            }
        }
        let s = scaling(pts, &[]);
        let all = s.yield_vs_p.unwrap().exponent.value;
        let low = s.low_p.yield_vs_p.unwrap().exponent.value;
        assert!(all < 0.95, "all points: {all}");
        assert!((low - 1.0).abs() < 1e-9, "lowest decade: {low}");
        assert!((s.low_p.g_vs_p.unwrap().exponent.value - 0.5).abs() < 1e-9);
        assert!((s.low_p.delta_g_vs_p.unwrap().exponent.value - 0.25).abs() < 1e-9);
    }

    #[test]
    fn phi_c_comes_from_the_jamming_maximum_and_extrapolates_in_one_over_l() {
        // rates peak at phi_c(L) = 0.8433 + 0.3 / L on each grid (a parabola in phi)
        let mut pts = Vec::new();
        for n in [400usize, 900, 1600] {
            let l = (n as f64).sqrt() * 1.1;
            let peak = 0.8433 + 0.3 / l;
            for k in 0..9 {
                let phi = 0.838 + 0.003 * k as f64;
                let rate = (100.0 - 1e6 * (phi - peak).powi(2)).max(0.0);
                let mut p = point(n, phi.max(0.8434), rate);
                p.phi = phi;
                p.box_length = l;
                pts.push(p);
            }
        }
        let s = scaling(pts, &[]);
        assert_eq!(s.phi_c_of_l.len(), 3);
        for p in &s.phi_c_of_l {
            let want = 0.8433 + 0.3 / p.box_length;
            assert!((p.phi_c.value - want).abs() < 1e-9, "{p:?}");
        }
        let pc = s.phi_c.unwrap();
        assert!((pc.value - 0.8433).abs() < 1e-6, "{pc:?}");
        assert_eq!(s.phi_c_used.1, "jamming count");
        assert_eq!(s.phi_c_of_l[0].rates.len(), 9);
        // the N = 400 points counted for phi_c only: the same phi_c, and not fitted
        let (small, rest): (Vec<StatePoint>, Vec<StatePoint>) =
            s.points.iter().cloned().partition(|p| p.n == 400);
        let t = scaling(rest.clone(), &small);
        assert_eq!((t.phi_c_of_l, t.phi_c), (s.phi_c_of_l, s.phi_c));
        assert!(t.points.iter().all(|p| p.n != 400));
        // two sizes: phi_c is estimated, but delta phi keeps the paper's
        let two = scaling(rest, &[]);
        assert!((two.phi_c.unwrap().value - 0.8433).abs() < 1e-6);
        assert_eq!(two.phi_c_used, (PAPER_PHI_C, "paper".to_string()));
    }
}
