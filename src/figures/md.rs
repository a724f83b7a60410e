//! The paper's MD figures 9 and 10 from the chi4.json of MD run directories
//! (`jamflow md` + `jamflow chi4`), at the probing length a = 0.01 the paper uses:
//! figure 9 is chi4(gamma) at several strain rates beside the quasistatic (AQS) curve,
//! figure 10 the peak chi_m = max_gamma chi4(gamma) against the strain rate (left, one curve
//! per N) and against phi (right, at one rate).

use super::panel::{color, draw, DrawResult, Legend, Panel, Series, StateColors, Style};
use super::{save, WIDE};
use crate::error::{Error, Result};
use crate::observables::chi4::Chi4Result;
use crate::protocol::md::Boundary;
use crate::run::chi4::md_spec_of_run;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The probing length a of figures 9 and 10, in d (the paper's value).
pub const A_MD: f64 = 0.01;

/// The strain rate figure 10 (right) prefers, in 1/time (the paper's phi scan).
pub const PHI_SCAN_RATE: f64 = 1e-4;

/// The chi4 results of one MD state point (N, phi, gamma_dot, boundaries): its runs, seeds
/// of one spec, each and merged.
#[derive(Clone, Debug)]
pub struct MdPoint {
    /// Mobile discs N.
    pub n: usize,
    /// Packing fraction phi (over the whole box, walls included).
    pub phi: f64,
    /// Strain rate gamma_dot, in 1/time (time unit d sqrt(m/k)).
    pub rate: f64,
    /// Walls or Lees-Edwards: runs of the two are never merged.
    pub boundary: Boundary,
    /// Contact damping b of eq. (2), in sqrt(m k): runs of two dampings are never merged.
    pub damping: f64,
    /// The runs' directories.
    pub dirs: Vec<PathBuf>,
    /// Their seeds (`[system] seed`), distinct, in the order of `dirs`.
    pub seeds: Vec<u64>,
    /// chi4 of each run, in the order of `dirs`.
    pub runs: Vec<Chi4Result>,
    /// chi4 of the runs, merged ([`Chi4Result::merge`]): the curves of figure 9.
    pub result: Chi4Result,
}

impl MdPoint {
    /// (gamma_m, chi_m): the peak over gamma of chi4(gamma, a = [`A_MD`]), averaged over the
    /// runs that have one (none: None). The mean of the seeds' peaks, not the peak of their
    /// merged chi4, so a state point of several seeds has the bias of one run's peak, as
    /// one of a single seed has.
    pub fn chi_m(&self) -> Option<(f64, f64)> {
        let peaks: Vec<(f64, f64)> = self
            .runs
            .iter()
            .filter_map(|r| r.chi_m_at_a(A_MD))
            .collect();
        let k = peaks.len() as f64;
        (!peaks.is_empty()).then(|| {
            let (g, c) = peaks.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
            (g / k, c / k)
        })
    }

    /// xi = sqrt(h) at the absolute maximum of chi4 over a and gamma, in d, averaged over the
    /// runs (NaN if one has no maximum).
    pub fn xi_peak(&self) -> f64 {
        self.runs
            .iter()
            .map(|r| r.peak.as_ref().map_or(f64::NAN, |k| k.xi))
            .sum::<f64>()
            / self.runs.len() as f64
    }
}

/// The MD run directories under `dirs`: each dir with an MD `run.toml` and a chi4.json,
/// else its immediate subdirectories that have both (sorted).
pub fn find_md_runs(dirs: &[PathBuf]) -> Vec<PathBuf> {
    let is_run =
        |d: &Path| d.join(crate::run::layout::CHI4_JSON).exists() && md_spec_of_run(d).is_some();
    let mut out = Vec::new();
    for d in dirs {
        if is_run(d) {
            out.push(d.clone());
        } else if let Ok(rd) = std::fs::read_dir(d) {
            let mut sub: Vec<PathBuf> = rd
                .flatten()
                .map(|e| e.path())
                .filter(|p| is_run(p))
                .collect();
            sub.sort();
            out.extend(sub);
        }
    }
    out
}

/// Reads the MD runs under `dirs` ([`find_md_runs`]) and merges those of one (N, phi,
/// gamma_dot, boundary, damping); sorted by boundary (walls first), N, phi, rate, damping.
/// An error names a dir without any MD chi4 result, and two runs of one state point with
/// the same seed (the same run twice: as seeds they would count twice).
pub fn load_md(dirs: &[PathBuf]) -> Result<Vec<MdPoint>> {
    let found = find_md_runs(dirs);
    if found.is_empty() && !dirs.is_empty() {
        return Err(Error::invalid(
            "--md",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            "no MD run (run.toml with [md] and chi4.json) there or one level below: run `jamflow md` and `jamflow chi4` first",
        ));
    }
    // ((N, phi, rate, boundary, damping), [(run dir, its seed, its result)])
    type Key = (usize, f64, f64, Boundary, f64);
    type Run = (PathBuf, u64, Chi4Result);
    let mut groups: Vec<(Key, Vec<Run>)> = Vec::new();
    for d in found {
        let spec = md_spec_of_run(&d).expect("found runs have an MD spec");
        let r = crate::run::chi4::read(&d.join(crate::run::layout::CHI4_JSON))?;
        let key = (
            r.sums.n,
            spec.system.phi,
            spec.md.strain_rate,
            spec.md.boundary,
            spec.md.damping,
        );
        let seed = spec.system.seed;
        match groups.iter_mut().find(|g| g.0 == key) {
            Some((_, runs)) => {
                if let Some(twin) = runs.iter().find(|x| x.1 == seed) {
                    return Err(Error::invalid(
                        "--md",
                        d.display(),
                        &format!(
                            "the run of {} again (seed {seed} of the same state point): pass \
                             each run once",
                            twin.0.display()
                        ),
                    ));
                }
                runs.push((d, seed, r));
            }
            None => groups.push((key, vec![(d, seed, r)])),
        }
    }
    let mut pts = groups
        .into_iter()
        .map(|((n, phi, rate, boundary, damping), g)| {
            let (mut dirs, mut seeds, mut runs) = (Vec::new(), Vec::new(), Vec::new());
            for (d, seed, r) in g {
                dirs.push(d);
                seeds.push(seed);
                runs.push(r);
            }
            Ok(MdPoint {
                n,
                phi,
                rate,
                boundary,
                damping,
                dirs,
                seeds,
                result: Chi4Result::merge(&runs)?,
                runs,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let walls_first = |b: Boundary| (b != Boundary::Walls) as u8;
    pts.sort_by(|a, b| {
        (walls_first(a.boundary), a.n, a.phi, a.rate, a.damping)
            .partial_cmp(&(walls_first(b.boundary), b.n, b.phi, b.rate, b.damping))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    Ok(pts)
}

/// The points at the paper's contact damping (jamflow md's default b), or all when there
/// are none: figures 9 and 10 draw rate and phi scans, which a damping scan would mix.
pub fn paper_damping(md: &[MdPoint]) -> Vec<MdPoint> {
    let b = crate::protocol::md::MdParams::default().damping;
    let w: Vec<MdPoint> = md.iter().filter(|p| p.damping == b).cloned().collect();
    if w.is_empty() {
        md.to_vec()
    } else {
        w
    }
}

/// The points of the paper's boundaries: the walled ones, or all when there are none.
fn walled(md: &[MdPoint]) -> Vec<MdPoint> {
    let w: Vec<MdPoint> = md
        .iter()
        .filter(|p| p.boundary == Boundary::Walls)
        .cloned()
        .collect();
    if w.is_empty() {
        md.to_vec()
    } else {
        w
    }
}

/// The (N, phi) with the most strain rates (ties: the larger N, then phi nearest 0.9).
fn rate_scan(md: &[MdPoint]) -> Option<(usize, f64)> {
    let mut best: Option<((usize, f64), usize)> = None;
    for p in md {
        let k = md.iter().filter(|q| q.n == p.n && q.phi == p.phi).count();
        let better = match best {
            None => true,
            Some(((n, phi), c)) => {
                k > c
                    || (k == c
                        && (p.n > n || (p.n == n && (p.phi - 0.9).abs() < (phi - 0.9).abs())))
            }
        };
        if better {
            best = Some(((p.n, p.phi), k));
        }
    }
    best.map(|b| b.0)
}

/// The phi of most MD runs (ties: nearest 0.9): figure 10 (left) draws its rate scans.
fn main_phi(md: &[MdPoint]) -> Option<f64> {
    rate_scan(md).map(|(_, phi)| phi)
}

/// The rate with the most distinct phi (ties: nearest [`PHI_SCAN_RATE`] in log).
fn phi_scan_rate(md: &[MdPoint]) -> Option<f64> {
    let mut best: Option<(f64, usize)> = None;
    for p in md {
        let mut phis: Vec<f64> = md
            .iter()
            .filter(|q| q.rate == p.rate)
            .map(|q| q.phi)
            .collect();
        phis.sort_by(f64::total_cmp);
        phis.dedup();
        let k = phis.len();
        let dist = |r: f64| (r.ln() - PHI_SCAN_RATE.ln()).abs();
        let better = match best {
            None => true,
            Some((r, c)) => k > c || (k == c && dist(p.rate) < dist(r)),
        };
        if better {
            best = Some((p.rate, k));
        }
    }
    best.map(|b| b.0)
}

/// The x range of `xs` widened by a margin, so that end points clear the axes and legend.
fn padded(xs: impl Iterator<Item = f64>, log: bool) -> Option<(f64, f64)> {
    let v: Vec<f64> = xs.filter(|x| x.is_finite() && (!log || *x > 0.0)).collect();
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() {
        return None;
    }
    Some(if log {
        (lo / 1.6, hi * 1.6)
    } else {
        let m = ((hi - lo) * 0.08).max(0.01);
        (lo - m, hi + m)
    })
}

/// Markers joined by an unlabelled line of the same colour (sorted in x).
fn joined(label: String, mut points: Vec<(f64, f64)>, k: usize) -> [Series; 2] {
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    [
        Series {
            label,
            points: points.clone(),
            yerr: vec![],
            color: color(k),
            style: Style::Points,
        },
        Series {
            label: String::new(),
            points,
            yerr: vec![],
            color: color(k),
            style: Style::Line,
        },
    ]
}

fn distinct<T: PartialEq + Copy>(v: impl Iterator<Item = T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for x in v {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

/// Fig. 9: chi4(gamma) at a = 0.01 of the rate scan (left: walled MD as the paper's, one
/// curve per rate) and of the quasistatic runs `aqs` (right: one curve per label, e.g. phi),
/// log gamma.
pub fn fig9<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    md: &[MdPoint],
    aqs: &[(String, Chi4Result)],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();
    let (left, right) = root.split_horizontally(w / 2);
    let mut s = Vec::new();
    let mut title = "MD: χ4(γ) at a = 0.01".to_string();
    let md = &walled(md);
    if let Some((n, phi)) = rate_scan(md) {
        title = format!("MD, N = {n}, φ = {phi}: χ4(γ) at a = 0.01");
        for (k, p) in md
            .iter()
            .filter(|p| p.n == n && p.phi == phi)
            .rev()
            .enumerate()
        {
            s.push(Series {
                label: format!("dγ/dt = {:e}", p.rate),
                points: p.result.slice_at_a(A_MD),
                yerr: vec![],
                color: color(k),
                style: Style::Line,
            });
        }
    }
    draw(
        &left,
        &Panel {
            title,
            xlabel: "strain window γ".into(),
            ylabel: "χ4(γ, a = 0.01)".into(),
            logx: true,
            legend: Legend::UpperLeft,
            ..Default::default()
        },
        &s,
    )?;
    let colors = StateColors::new(aqs.iter().map(|(l, r)| (r.sums.n, l.as_str())));
    let s: Vec<Series> = aqs
        .iter()
        .map(|(l, r)| Series {
            label: format!("AQS {l}, N = {}", r.sums.n),
            points: r.slice_at_a(A_MD),
            yerr: vec![],
            color: colors.get(r.sums.n, &l.as_str()),
            style: Style::Line,
        })
        .collect();
    draw(
        &right,
        &Panel {
            title: "Quasistatic (AQS): χ4(γ) at a = 0.01".into(),
            xlabel: "strain window γ".into(),
            ylabel: "χ4(γ, a = 0.01)".into(),
            logx: true,
            legend: Legend::UpperLeft,
            ..Default::default()
        },
        &s,
    )?;
    Ok(())
}

/// Fig. 10: chi_m against the strain rate for each N and boundaries at the main phi (left,
/// log rate; the AQS chi_m of the same N and phi (label `φ = <phi>`), when given, as a
/// dashed line: the quasistatic limit), and chi_m of the walled runs against phi at one
/// rate (right, one curve per N).
pub fn fig10<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    md: &[MdPoint],
    aqs: &[(String, Chi4Result)],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (w, _) = root.dim_in_pixel();
    let (left, right) = root.split_horizontally(w / 2);
    let phi = main_phi(&walled(md));
    let mut s = Vec::new();
    let at_phi: Vec<&MdPoint> = md.iter().filter(|p| Some(p.phi) == phi).collect();
    let rates: Vec<f64> = at_phi.iter().map(|p| p.rate).collect();
    let sizes = distinct(at_phi.iter().map(|p| p.n));
    for (k, n) in sizes.iter().copied().enumerate() {
        for (j, b) in distinct(at_phi.iter().map(|p| p.boundary))
            .into_iter()
            .enumerate()
        {
            let pts: Vec<(f64, f64)> = at_phi
                .iter()
                .filter(|p| p.n == n && p.boundary == b)
                .filter_map(|p| p.chi_m().map(|c| (p.rate, c.1)))
                .collect();
            let label = match b {
                Boundary::Walls => format!("MD walls N = {n}"),
                Boundary::LeesEdwards => format!("MD Lees-Edwards N = {n}"),
            };
            // the walled curve takes N's colour (the AQS line's), other boundaries the next
            s.extend(joined(label, pts, k + j * sizes.len()));
        }
        // the quasistatic limit: AQS chi_m of the same N, across the rates drawn
        let q: Vec<f64> = aqs
            .iter()
            .filter(|(l, r)| r.sums.n == n && phi.is_some_and(|p| *l == format!("φ = {p}")))
            .filter_map(|(_, r)| r.chi_m_at_a(A_MD).map(|c| c.1))
            .collect();
        let lo = rates.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = rates.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if !q.is_empty() && lo.is_finite() {
            let c = q.iter().sum::<f64>() / q.len() as f64;
            s.push(Series {
                label: format!("AQS N = {n}"),
                points: vec![(lo, c), (hi, c)],
                yerr: vec![],
                color: color(k),
                style: Style::Dashed,
            });
        }
    }
    draw(
        &left,
        &Panel {
            title: match phi {
                Some(phi) => format!("χm vs strain rate, φ = {phi}"),
                None => "χm vs strain rate".into(),
            },
            xlabel: "strain rate dγ/dt".into(),
            ylabel: "χm = max_γ χ4(γ, a = 0.01)".into(),
            logx: true,
            legend: Legend::UpperRight,
            xrange: padded(rates.iter().copied(), true),
            ..Default::default()
        },
        &s,
    )?;
    let md = &walled(md);
    let rate = phi_scan_rate(md);
    let at_rate: Vec<&MdPoint> = md.iter().filter(|p| Some(p.rate) == rate).collect();
    let s: Vec<Series> = distinct(at_rate.iter().map(|p| p.n))
        .into_iter()
        .enumerate()
        .flat_map(|(k, n)| {
            let pts = at_rate
                .iter()
                .filter(|p| p.n == n)
                .filter_map(|p| p.chi_m().map(|c| (p.phi, c.1)))
                .collect();
            joined(format!("MD walls N = {n}"), pts, k)
        })
        .collect();
    draw(
        &right,
        &Panel {
            title: match rate {
                Some(r) => format!("χm vs φ, dγ/dt = {r:e}"),
                None => "χm vs φ".into(),
            },
            xlabel: "packing fraction φ".into(),
            ylabel: "χm = max_γ χ4(γ, a = 0.01)".into(),
            // chi_m rises with phi in the runs seen so far: keep the corner it leaves free
            legend: Legend::UpperLeft,
            xrange: padded(at_rate.iter().map(|p| p.phi), false),
            ..Default::default()
        },
        &s,
    )?;
    Ok(())
}

/// Draws figures 9 and 10 into `out` (`fig9_md_chi4`, `fig10_md_chi_m`, PNG and SVG) from the
/// MD points `md` and the quasistatic results `aqs` (label, chi4; may be empty; a label
/// `φ = <phi>` equal to the MD rate scan's phi marks figure 10's quasistatic limit of that
/// N). Nothing is drawn without MD points. Returns the files written.
pub fn draw_md(out: &Path, md: &[MdPoint], aqs: &[(String, Chi4Result)]) -> Result<Vec<PathBuf>> {
    if md.is_empty() {
        return Ok(Vec::new());
    }
    let mut files = save(
        out,
        "fig9_md_chi4",
        WIDE,
        |r| fig9(r, md, aqs),
        |r| fig9(r, md, aqs),
    )?;
    files.extend(save(
        out,
        "fig10_md_chi_m",
        WIDE,
        |r| fig10(r, md, aqs),
        |r| fig10(r, md, aqs),
    )?);
    Ok(files)
}
