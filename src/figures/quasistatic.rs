//! The paper's figures 1-6 (section "Quasistatic simulations") from analyzed runs.

use crate::analysis::rundata::RunData;
use crate::analysis::scaling::{Scaling, StatePoint};
use crate::analysis::summary::{read_table, Analysis, PAPER_BETA_G, PAPER_BETA_Z};
use crate::figures::panel::{
    color, draw, histogram_points, mix, DrawResult, Legend, Panel, Series, StateColors, Style,
};
use crate::run::layout as files;
use crate::run::table::Table;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What the figures are drawn from.
#[derive(Clone, Debug)]
pub struct FigureData {
    /// The analyses, each with the directory it was read from.
    pub runs: Vec<(PathBuf, Analysis)>,
    /// The scaling analysis of those runs.
    pub scaling: Scaling,
}

/// The jammed state points: the points the scaling fits use (an intermittent point's means
/// mix its freely flowing stretches in, so the scaling panels leave it out).
fn jammed(d: &FigureData) -> impl Iterator<Item = &StatePoint> {
    d.scaling.points.iter().filter(|p| p.jammed())
}

/// The jammed state points per N, by pressure.
fn by_n(d: &FigureData) -> BTreeMap<usize, Vec<&StatePoint>> {
    let mut m: BTreeMap<usize, Vec<&StatePoint>> = BTreeMap::new();
    for p in jammed(d) {
        m.entry(p.n).or_default().push(p);
    }
    for v in m.values_mut() {
        v.sort_by(|a, b| a.pressure.value.total_cmp(&b.pressure.value));
    }
    m
}

/// One series per N of y(p) against x(p), with errors.
fn per_n(
    d: &FigureData,
    x: impl Fn(&StatePoint) -> f64,
    y: impl Fn(&StatePoint) -> (f64, f64),
) -> Vec<Series> {
    by_n(d)
        .iter()
        .enumerate()
        .map(|(k, (n, ps))| Series {
            label: format!("N = {n}"),
            points: ps.iter().map(|p| (x(p), y(p).0)).collect(),
            yerr: ps.iter().map(|p| y(p).1).collect(),
            color: color(k),
            style: Style::Points,
        })
        .collect()
}

/// A curve y = f(x) on log-spaced x between the extremes of `xs`.
fn curve(label: &str, xs: &[f64], f: impl Fn(f64) -> f64, log: bool) -> Series {
    let lo = xs
        .iter()
        .copied()
        .filter(|v| !log || *v > 0.0)
        .fold(f64::INFINITY, f64::min);
    let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let points = if lo.is_finite() && hi > lo {
        (0..=40)
            .map(|k| {
                let t = k as f64 / 40.0;
                let x = if log {
                    (lo.ln() + t * (hi.ln() - lo.ln())).exp()
                } else {
                    lo + t * (hi - lo)
                };
                (x, f(x))
            })
            .collect()
    } else {
        Vec::new()
    };
    Series {
        label: label.into(),
        points,
        yerr: Vec::new(),
        color: BLACK,
        style: Style::Dashed,
    }
}

fn label(a: &Analysis) -> String {
    format!("N = {}, φ = {:.3}", a.run.n, a.run.phi)
}

/// Runs ordered by (N, phi), for stable colours and legends.
fn sorted_runs(d: &FigureData) -> Vec<&(PathBuf, Analysis)> {
    let mut r: Vec<&(PathBuf, Analysis)> = d.runs.iter().collect();
    r.sort_by(|a, b| {
        (a.1.run.n, a.1.run.phi)
            .partial_cmp(&(b.1.run.n, b.1.run.phi))
            .unwrap()
    });
    r
}

/// Which runs a collapse panel draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Members {
    /// Every run, an intermittent one marked: the scale is the run's own mean (drops,
    /// branch lengths).
    All,
    /// The runs of the jammed state points ([`StatePoint::jammed`], those of the fits): the
    /// scale is a power of the mean pressure (Delta g, Delta z), which an intermittent run's
    /// flowing stretches drag towards 0.
    Jammed,
}

/// The runs of a collapse, ordered by (N, phi).
fn members(d: &FigureData, m: Members) -> Vec<&(PathBuf, Analysis)> {
    let mut r = sorted_runs(d);
    if m == Members::Jammed {
        r.retain(|(_, a)| jammed(d).any(|p| p.n == a.run.n && (p.phi - a.run.phi).abs() < 5e-5));
    }
    r
}

/// One curve per run, coloured by state point ([`StateColors`]); the seeds of one state
/// point share its colour and legend entry.
fn collapse_series(d: &FigureData, table: &str, log: bool, m: Members) -> Vec<Series> {
    let runs = members(d, m);
    // phi to 1e-6: a run's phi (from its box) differs in the last bits between sizes;
    // colours from all runs, so that a state point has one colour in every figure
    let key = |a: &Analysis| (a.run.n, (a.run.phi * 1e6).round() as i64);
    let colors = StateColors::new(d.runs.iter().map(|(_, a)| key(a)));
    let mut out = Vec::new();
    for (k, (dir, a)) in runs.iter().enumerate() {
        let first = k == 0 || label(&runs[k - 1].1) != label(a);
        let Some(h) = read_table(dir, a, table) else {
            continue;
        };
        // an intermittent run mixes flowing stretches into its distributions: marked (in
        // the collapses of jammed points, only rare flowing minima are left)
        let label = match (first, a.jamming.intermittent, m) {
            (false, _, _) => String::new(),
            (true, true, Members::All) => format!("{} (intermittent)", label(a)),
            (true, true, Members::Jammed) => format!("{} (rare flowing minima)", label(a)),
            (true, false, _) => label(a),
        };
        out.push(Series {
            label,
            points: histogram_points(&h.centers(), &h.density, log),
            yerr: Vec::new(),
            color: colors.get(key(a).0, &key(a).1),
            style: Style::Line,
        });
    }
    out
}

fn gaussian(label: &str, sd: f64, span: f64) -> Series {
    Series {
        label: label.into(),
        points: (0..=80)
            .map(|k| {
                let x = -span + 2.0 * span * k as f64 / 80.0;
                (
                    x,
                    (-(x * x) / (2.0 * sd * sd)).exp() / (sd * (2.0 * std::f64::consts::PI).sqrt()),
                )
            })
            .collect(),
        yerr: Vec::new(),
        color: BLACK,
        style: Style::Dashed,
    }
}

fn halves<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    vertical: bool,
) -> (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>) {
    let (w, h) = root.dim_in_pixel();
    if vertical {
        root.split_vertically(h / 2)
    } else {
        root.split_horizontally(w / 2)
    }
}

/// Whether a run's stress trace can be read: its own `observables.csv` is on this machine,
/// or a `stress_strain.csv` lies beside its analysis in `dir` (exported compact results).
fn has_trace(dir: &Path, a: &Analysis) -> bool {
    a.run.dir.join(files::OBSERVABLES).exists() || dir.join(files::STRESS_STRAIN).exists()
}

/// The (strain, shear stress) trace of a run ([`has_trace`]): the exported one beside the
/// analysis first (it is that run's; the path the analysis recorded may hold another run by
/// now), else the run directory's; None when neither reads.
fn stress_trace(dir: &Path, a: &Analysis) -> Option<Vec<(f64, f64)>> {
    let exported = dir.join(files::STRESS_STRAIN);
    if exported.exists() {
        let t = Table::read(&exported).ok()?;
        let strain = t.column::<f64>("strain").ok()?;
        return Some(
            strain
                .into_iter()
                .zip(t.column::<f64>("shear_stress").ok()?)
                .collect(),
        );
    }
    let rd = RunData::read(&a.run.dir).ok()?;
    Some(rd.strain.into_iter().zip(rd.stress).collect())
}

/// The runs of fig. 1, among those with a stress trace: the run nearest phi = 0.847 and the
/// intermittent one (the paper's lower panel): the run with the most jamming events, or
/// without any, the lowest-phi run (nearest phi_c); each with what it stands for; one entry
/// when they are the same run (or there is one run).
fn fig1_runs(runs: &[&(PathBuf, Analysis)]) -> Vec<(usize, &'static str)> {
    let traced: Vec<usize> = (0..runs.len())
        .filter(|&k| has_trace(&runs[k].0, &runs[k].1))
        .collect();
    let near = |target: f64| {
        traced.iter().copied().min_by(|&i, &j| {
            let (a, b) = (&runs[i].1.run, &runs[j].1.run);
            ((a.phi - target).abs(), a.n)
                .partial_cmp(&((b.phi - target).abs(), b.n))
                .unwrap()
        })
    };
    let jamming = traced
        .iter()
        .copied()
        .filter(|&k| runs[k].1.jamming.events > 0)
        .max_by_key(|&k| runs[k].1.jamming.events);
    let (low, what) = match jamming {
        Some(k) => (Some(k), "the most jamming events"),
        None => (
            traced
                .iter()
                .copied()
                .min_by(|&i, &j| runs[i].1.run.phi.total_cmp(&runs[j].1.run.phi)),
            "lowest φ (nearest φc)",
        ),
    };
    let mut out: Vec<(usize, &'static str)> = Vec::new();
    for (k, what) in [(near(0.847), "φ ≈ 0.847"), (low, what)] {
        if let Some(k) = k.filter(|k| out.iter().all(|(j, _)| runs[*j].0 != runs[*k].0)) {
            out.push((k, what));
        }
    }
    out
}

/// Fig. 1: stress-strain curves of the run nearest phi = 0.847 and of the lowest-phi run
/// (nearest phi_c), one panel per distinct run.
pub fn fig1<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &FigureData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let runs = sorted_runs(d);
    let picks = fig1_runs(&runs);
    let areas = if picks.len() > 1 {
        let (top, bottom) = halves(root, true);
        vec![top, bottom]
    } else {
        vec![root.clone()]
    };
    let panels: Vec<(Option<usize>, &str)> = if picks.is_empty() {
        vec![(None, "no run with a stress trace")]
    } else {
        picks.iter().map(|&(k, w)| (Some(k), w)).collect()
    };
    for (area, (k, what)) in areas.iter().zip(panels) {
        let mut series = Vec::new();
        let mut title = format!("Stress-strain, {what}");
        if let Some((dir, a)) = k.map(|k| runs[k]) {
            title = format!("Stress-strain, {}", label(a));
            if let Some(points) = stress_trace(dir, a) {
                series.push(Series {
                    label: String::new(),
                    points,
                    yerr: Vec::new(),
                    color: color(0),
                    style: Style::Line,
                });
            }
        }
        draw(
            area,
            &Panel {
                title,
                xlabel: "strain γ".into(),
                ylabel: "shear stress σ [k]".into(),
                logx: false,
                logy: false,
                ..Default::default()
            },
            &series,
        )?;
    }
    Ok(())
}

/// Fig. 2: the yield stress against delta phi (left) and p (right), log-log.
pub fn fig2<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &FigureData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (left, right) = halves(root, false);
    let pc = d.scaling.phi_c_used.0;
    let sy = |p: &StatePoint| (p.yield_stress.value, p.yield_stress.stderr);
    let mut s1 = per_n(d, |p| p.phi - pc, sy);
    if let Some(f) = d.scaling.yield_vs_dphi {
        let xs: Vec<f64> = jammed(d).map(|p| p.phi - pc).collect();
        s1.push(curve(
            &format!("fit ∝ δφ^{:.2}", f.exponent.value),
            &xs,
            |x| f.prefactor.value * x.powf(f.exponent.value),
            true,
        ));
    }
    draw(
        &left,
        &Panel {
            title: format!(
                "Yield stress vs δφ (φc = {pc:.4}, {})",
                d.scaling.phi_c_used.1
            ),
            xlabel: "δφ = φ - φc".into(),
            ylabel: "σy [k]".into(),
            logx: true,
            logy: true,
            ..Default::default()
        },
        &s1,
    )?;
    let mut s2 = per_n(d, |p| p.pressure.value, sy);
    let ps: Vec<f64> = jammed(d).map(|p| p.pressure.value).collect();
    s2.push(curve("σy = 0.1 p (paper)", &ps, |x| 0.1 * x, true));
    draw(
        &right,
        &Panel {
            title: "Yield stress vs pressure".into(),
            xlabel: "pressure p [k]".into(),
            ylabel: "σy [k]".into(),
            logx: true,
            logy: true,
            ..Default::default()
        },
        &s2,
    )?;
    Ok(())
}

/// The Gaussian width of a collapse: the median over runs of IQR / 1.349 read off each
/// collapsed histogram, so the far tails (soft steps before instabilities) do not widen it.
fn core_width(d: &FigureData, table: &str, m: Members) -> f64 {
    let mut w: Vec<f64> = members(d, m)
        .iter()
        .filter_map(|(dir, a)| {
            let h = read_table(dir, a, table)?;
            let total: f64 = (0..h.counts.len())
                .map(|k| h.density[k] * (h.edges[k + 1] - h.edges[k]))
                .sum();
            let q = |f: f64| {
                let mut acc = 0.0;
                for k in 0..h.counts.len() {
                    let m = h.density[k] * (h.edges[k + 1] - h.edges[k]) / total;
                    if acc + m >= f && m > 0.0 {
                        return Some(h.edges[k] + (f - acc) / m * (h.edges[k + 1] - h.edges[k]));
                    }
                    acc += m;
                }
                None
            };
            let iqr = q(0.75)? - q(0.25)?;
            (iqr > 0.0).then_some(iqr / 1.349)
        })
        .collect();
    w.sort_by(f64::total_cmp);
    w.get(w.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Fig. 3: g_avg against p (top) and the P(g) collapse (bottom).
pub fn fig3<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &FigureData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (top, bottom) = halves(root, true);
    let mut s = per_n(d, |p| p.pressure.value, |p| (p.g.value, p.g.stderr));
    let ps: Vec<f64> = jammed(d).map(|p| p.pressure.value).collect();
    // the analytic G of the Hessian beside the slopes, when the runs recorded it
    for (k, (n, pts)) in by_n(d).iter().enumerate() {
        let with: Vec<&&StatePoint> = pts.iter().filter(|p| p.g_analytic.is_some()).collect();
        if with.is_empty() {
            continue;
        }
        s.push(Series {
            label: format!("G (Hessian), N = {n}"),
            points: with
                .iter()
                .map(|p| (p.pressure.value, p.g_analytic.unwrap().value))
                .collect(),
            yerr: with.iter().map(|p| p.g_analytic.unwrap().stderr).collect(),
            // the slope's N, paler: the two estimates of one N read as a pair
            color: mix(color(k), WHITE, 0.55),
            style: Style::Points,
        });
    }
    if let Some(f) = d.scaling.g_vs_p {
        s.push(curve(
            &format!("fit ∝ p^{:.2}", f.exponent.value),
            &ps,
            |x| f.prefactor.value * x.powf(f.exponent.value),
            true,
        ));
    }
    draw(
        &top,
        &Panel {
            title: "Nonlinear shear modulus g_avg vs pressure".into(),
            xlabel: "pressure p [k]".into(),
            ylabel: "g_avg [k]".into(),
            logx: true,
            logy: true,
            ..Default::default()
        },
        &s,
    )?;
    let mut c = collapse_series(d, "g_collapse", false, Members::Jammed);
    let sd = core_width(d, "g_collapse", Members::Jammed);
    if sd.is_finite() && sd > 0.0 {
        c.push(gaussian(
            "Gaussian (width: median IQR / 1.349)",
            sd,
            4.0 * sd,
        ));
    }
    draw(
        &bottom,
        &Panel {
            title: format!("P(g) collapse, Δg = p^{PAPER_BETA_G} N^-1/2"),
            xlabel: "(g - median g) / Δg".into(),
            ylabel: "Δg P(g)".into(),
            logx: false,
            logy: false,
            legend: Legend::UpperRight,
            xrange: (sd > 0.0).then_some((-6.0 * sd, 6.0 * sd)),
        },
        &c,
    )?;
    Ok(())
}

/// Fig. 4: z against p with the fit z0 + A p^1/2 (top) and the P(z) collapse (bottom).
pub fn fig4<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &FigureData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (top, bottom) = halves(root, true);
    let mut s = per_n(d, |p| p.pressure.value, |p| (p.z.value, p.z.stderr));
    let ps: Vec<f64> = jammed(d).map(|p| p.pressure.value).collect();
    if let Some(f) = d.scaling.z_vs_sqrt_p {
        s.push(curve(
            &format!(
                "z0 + A p^1/2, z0 = {:.3} ± {:.3}",
                f.intercept.value, f.intercept.stderr
            ),
            &ps,
            |x| f.intercept.value + f.slope.value * x.sqrt(),
            true,
        ));
    }
    draw(
        &top,
        &Panel {
            title: "Contact number z vs pressure".into(),
            xlabel: "pressure p [k]".into(),
            ylabel: "z".into(),
            logx: true,
            logy: false,
            ..Default::default()
        },
        &s,
    )?;
    let mut c = collapse_series(d, "z_collapse", false, Members::Jammed);
    let sd = core_width(d, "z_collapse", Members::Jammed);
    if sd.is_finite() && sd > 0.0 {
        c.push(gaussian(
            "Gaussian (width: median IQR / 1.349)",
            sd,
            4.0 * sd,
        ));
    }
    draw(
        &bottom,
        &Panel {
            title: format!("P(z) collapse, Δz = p^{PAPER_BETA_Z} N^-1/2"),
            xlabel: "(z - z_avg) / Δz".into(),
            ylabel: "Δz P(z)".into(),
            logx: false,
            logy: false,
            legend: Legend::UpperRight,
            xrange: (sd > 0.0).then_some((-6.0 * sd, 6.0 * sd)),
        },
        &c,
    )?;
    Ok(())
}

/// Fig. 5: P(dsigma / dsigma_avg), linear with a log-log inset and the fitted form, and
/// dsigma_avg against p.
pub fn fig5<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &FigureData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (top, bottom) = halves(root, true);
    let c = collapse_series(d, "stress_drop_scaled", false, Members::All);
    draw(
        &top,
        &Panel {
            title: "P(Δσ / Δσ_avg)".into(),
            xlabel: "Δσ / Δσ_avg".into(),
            ylabel: "P".into(),
            logx: false,
            logy: false,
            legend: Legend::UpperRight,
            ..Default::default()
        },
        &c,
    )?;
    // the inset: between the peak at small drops (left) and the legend (right, one entry
    // per state point: it can fill the panel's height), above the tail along P = 0
    let (w, h) = top.dim_in_pixel();
    let inset = top.shrink(
        ((w as f64 * 0.25) as u32, (h as f64 * 0.08) as u32),
        ((w as f64 * 0.45) as u32, (h as f64 * 0.55) as u32),
    );
    inset.fill(&WHITE)?;
    let mut cl = collapse_series(d, "stress_drop_scaled_log", true, Members::All);
    for s in &mut cl {
        s.label.clear();
    }
    if let Some(r) = d.scaling.sigma_l_over_mean_drop {
        // the fitted shape x^-1 exp(-x / r), r = sigma_L / dsigma_avg, matched to the
        // pooled data between x = 0.5 and 2 (each run's fit holds above its own x_min)
        let xs: Vec<f64> = cl
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .collect();
        let shape = |x: f64| (-x / r.value).exp() / x;
        let logs: Vec<f64> = cl
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0 > 0.5 && p.0 < 2.0 && p.1 > 0.0)
            .map(|p| (p.1 / shape(p.0)).ln())
            .collect();
        if !logs.is_empty() {
            let a = (logs.iter().sum::<f64>() / logs.len() as f64).exp();
            let mut f = curve("", &xs, |x| a * shape(x), true);
            f.label = format!("∝ x^-1 exp(-x/{:.1})", r.value);
            cl.push(f);
        }
    }
    draw(
        &inset,
        &Panel {
            title: "log-log".into(),
            xlabel: "Δσ / Δσ_avg".into(),
            ylabel: "P".into(),
            logx: true,
            logy: true,
            legend: Legend::UpperRight,
            ..Default::default()
        },
        &cl,
    )?;
    let s = per_n(
        d,
        |p| p.pressure.value,
        |p| (p.mean_drop.value, p.mean_drop.stderr),
    );
    draw(
        &bottom,
        &Panel {
            title: "Mean stress drop vs pressure".into(),
            xlabel: "pressure p [k]".into(),
            ylabel: "Δσ_avg [k]".into(),
            logx: true,
            logy: true,
            ..Default::default()
        },
        &s,
    )?;
    Ok(())
}

/// Fig. 6: P(dgamma / dgamma_avg) and dgamma_avg against p.
pub fn fig6<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, d: &FigureData) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (top, bottom) = halves(root, true);
    draw(
        &top,
        &Panel {
            title: "P(Δγ / Δγ_avg), elastic branch lengths".into(),
            xlabel: "Δγ / Δγ_avg".into(),
            ylabel: "P".into(),
            logx: false,
            logy: false,
            legend: Legend::UpperRight,
            ..Default::default()
        },
        &collapse_series(d, "branch_length_scaled", false, Members::All),
    )?;
    let s = per_n(
        d,
        |p| p.pressure.value,
        |p| (p.mean_branch.value, p.mean_branch.stderr),
    );
    draw(
        &bottom,
        &Panel {
            title: "Mean branch length vs pressure".into(),
            xlabel: "pressure p [k]".into(),
            ylabel: "Δγ_avg".into(),
            logx: true,
            logy: true,
            ..Default::default()
        },
        &s,
    )?;
    Ok(())
}
