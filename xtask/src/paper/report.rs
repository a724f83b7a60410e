//! The report of `cargo xtask paper`: the runs, the paper's numbers (from
//! `jamflow::analysis::paper`) beside jamflow's, the strain-step study, the MD section and
//! the figures.

use super::plan::{AqsRun, Group, MD_SNAP_STRAIN};
use anyhow::Result;
use jamflow::analysis::distribution::Estimate;
use jamflow::analysis::paper;
use jamflow::analysis::rundata::RunData;
use jamflow::analysis::scaling::Scaling;
use jamflow::analysis::stats::ks_two_sample;
use jamflow::analysis::steady::{steady_window, Transient};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The report's MD section: chi_m per (N, phi, rate) and whether chi_m grows as the rate
/// falls and levels off (the paper: it grows towards the quasistatic value).
pub fn md_section(md_dirs: &[PathBuf], aqs_runs: &[PathBuf]) -> Result<String> {
    use jamflow::figures::md::{load_md, A_MD};
    let pts = load_md(md_dirs)?;
    let mut t = format!(
        "\n## MD (figures 9 and 10)\n\nWalled dissipative MD, chi4 from snapshots every \
         strain {MD_SNAP_STRAIN:e} (the tiny mode: 5e-3), chi_m = max over gamma of chi4(gamma, a = {A_MD}).\n\n\
         | N | phi | strain rate | gamma_m | chi_m |\n| --- | --- | --- | --- | --- |\n"
    );
    for p in &pts {
        let (g, c) = p.chi_m().unwrap_or((f64::NAN, f64::NAN));
        let _ = writeln!(
            t,
            "| {} | {} | {:e} | {g:.3e} | {c:.3} |",
            p.n, p.phi, p.rate
        );
    }
    // the AQS chi_m of the same N and phi: the quasistatic limit
    let aqs_chi = |n: usize, phi: f64| -> Option<f64> {
        aqs_runs.iter().find_map(|d| {
            let spec = jamflow::run::spec::AqsSpec::read(&d.join("run.toml")).ok()?;
            let r = jamflow::run::chi4::read(&d.join("chi4.json")).ok()?;
            (r.sums.n == n && spec.system.phi == phi)
                .then(|| r.chi_m_at_a(A_MD).map(|c| c.1))
                .flatten()
        })
    };
    let mut scans: Vec<(usize, f64)> = Vec::new();
    for p in &pts {
        if !scans.contains(&(p.n, p.phi)) {
            scans.push((p.n, p.phi));
        }
    }
    t.push('\n');
    for (n, phi) in scans {
        // highest rate first
        let mut s: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.n == n && p.phi == phi)
            .filter_map(|p| p.chi_m().map(|c| (p.rate, c.1)))
            .collect();
        if s.len() < 2 {
            continue;
        }
        s.sort_by(|a, b| b.0.total_cmp(&a.0));
        let grows = s.windows(2).all(|w| w[1].1 >= w[0].1);
        let net = s[s.len() - 1].1 > s[0].1;
        let growth = if grows {
            "grows monotonically as the rate falls"
        } else if net {
            "grows overall as the rate falls (not monotonically)"
        } else {
            "does not grow as the rate falls"
        };
        let sat = if s.len() < 3 {
            "saturation cannot be judged from two rates".to_string()
        } else {
            let (a, b) = (s[s.len() - 2].1, s[s.len() - 1].1);
            let rel = (b - a).abs() / a.abs().max(1e-300);
            if rel < 0.25 {
                format!(
                    "it levels off at the lowest rates (last step {:.0}%)",
                    100.0 * rel
                )
            } else {
                format!("no plateau yet (last step {:.0}%)", 100.0 * rel)
            }
        };
        let q = match aqs_chi(n, phi) {
            Some(c) => format!("; AQS chi_m at this N and phi = {c:.3}"),
            None => String::new(),
        };
        let _ = writeln!(
            t,
            "- N = {n}, phi = {phi}: chi_m {growth} ({} rates, {:e} to {:e}); {sat}{q}.",
            s.len(),
            s[0].0,
            s[s.len() - 1].0
        );
    }
    Ok(t)
}

fn est(e: Option<Estimate>) -> String {
    match e {
        Some(e) if e.value.is_finite() => {
            if e.stderr.is_finite() && !e.converged {
                // a blocked error short of its plateau bounds the error from below only
                format!(
                    "{:.3} ± >{:.3} (one run, blocking unconverged: a lower bound)",
                    e.value, e.stderr
                )
            } else if e.stderr.is_finite() {
                format!("{:.3} ± {:.3}", e.value, e.stderr)
            } else {
                format!("{:.3} (no error)", e.value)
            }
        }
        _ => "n/a".into(),
    }
}

/// xi / L = sqrt(h_max / N) of each main run's chi4.json, as "min-max (N = .., phi = ..)".
pub fn xi_over_l(runs: &[PathBuf]) -> Result<String> {
    let mut best: Option<(f64, String)> = None;
    let mut all = Vec::new();
    for d in runs {
        let r = jamflow::run::chi4::read(&d.join("chi4.json"))?;
        if let Some(x) = r
            .peak
            .as_ref()
            .map(|p| p.xi_over_l)
            .filter(|x| x.is_finite())
        {
            all.push(x);
            let name = d.file_name().unwrap().to_string_lossy().into_owned();
            if best.as_ref().is_none_or(|b| x > b.0) {
                best = Some((x, name));
            }
        }
    }
    Ok(match best {
        None => "not estimated (no chi4 peak)".into(),
        Some((x, name)) => {
            let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
            format!(
                "{lo:.2} to {x:.2} over {} runs (largest: {name})",
                all.len()
            )
        }
    })
}

/// The paper's numbers (from [`paper::PAPER`]) beside jamflow's estimates, then the
/// strain-step study `conv`.
fn table(s: &Scaling, quick: bool, conv: &str, xi: &str) -> String {
    let q = |why: &str| {
        if quick {
            format!(" — quick: {why}")
        } else {
            String::new()
        }
    };
    let dphi_note = if s.phi_c_used.1 == "paper" {
        " (δφ from the paper's φc)"
    } else {
        ""
    };
    let exp = |f: Option<jamflow::analysis::fit::PowerLawFit>| est(f.map(|f| f.exponent));
    let mut drop_exps: Vec<String> = s
        .mean_drop_vs_p
        .iter()
        .map(|(n, f)| format!("N={n}: {}", est(Some(f.exponent))))
        .collect();
    if drop_exps.is_empty() {
        drop_exps.push("n/a".into());
    }
    let z0 = s.z_vs_sqrt_p.map(|f| f.intercept);
    // (key of the paper's value, jamflow's estimate, what a quick run cannot support)
    let rows = [
        (
            "pressure_vs_dphi",
            format!("{}{dphi_note}", exp(s.pressure_vs_dphi)),
            q("δφ needs φc, which needs runs near φc"),
        ),
        ("g_vs_p", exp(s.g_vs_p), String::new()),
        (
            "beta_g",
            exp(s.delta_g_vs_p),
            q("two sizes and short runs: widths are rough"),
        ),
        (
            "beta_z",
            exp(s.delta_z_vs_p),
            q("two sizes and short runs: widths are rough"),
        ),
        ("yield_vs_p", exp(s.yield_vs_p), String::new()),
        ("mean_drop_vs_p", drop_exps.join("; "), String::new()),
        ("yield_over_p", est(s.yield_over_p), String::new()),
        (
            "sigma_l_over_mean_drop",
            est(s.sigma_l_over_mean_drop),
            q("tens of events per run: large errors"),
        ),
        ("z0", est(z0), String::new()),
        (
            "xi_over_l",
            xi.into(),
            q("windows start at 10 steps (snapshots every 10 steps)"),
        ),
        (
            "phi_c",
            est(s.phi_c),
            q("cannot estimate: needs runs in the intermittent regime at several sizes"),
        ),
    ];
    let mut t = String::from("| quantity | paper | jamflow | note |\n| --- | --- | --- | --- |\n");
    for (key, ours, note) in rows {
        let p = paper::get(key);
        let _ = writeln!(t, "| {} | {} | {ours} | {note} |", p.what, p.shown());
    }
    t.push_str(conv);
    t
}

/// Per analyzed run: its events by the dissipation rule, the smallest stress drop it
/// resolves (sigma_L / dsigma_avg = ln(sigma_L / dsigma_min) - 0.58 for the fitted form, so the
/// ratio measures the resolution too), Delta g (core width) beside the plain std, and whether
/// it is intermittent (marked in figures 3-6, left out of the fits).
pub fn events_section(analysis: &Path) -> Result<String> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(analysis)?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("analysis.json").exists())
        .collect();
    dirs.sort();
    let mut t = String::from(
        "\n## Events, resolution and widths per run\n\nEvents: steps that dissipate \
         D = A (sigma_{k-1} + sigma_k) dgamma / 2 - dE > eps_D (steady window); the stress drops \
         are the events that lower the stress. sigma_L / dsigma_avg from the fit, and what the fitted \
         form predicts from the smallest drop resolved alone, ln(sigma_L / dsigma_min) - 0.58.\n\n\
         | run | events | raising sigma | eps_D | smallest drop | sigma_L / dsigma_avg | ln(sigma_L / dsigma_min) - 0.58 | Delta g (IQR/1.349) | std g | intermittent |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for d in dirs {
        let a = jamflow::analysis::summary::read_analysis(&d.join("analysis.json"))?;
        let pl = &a.plasticity;
        let _ = writeln!(
            t,
            "| {} | {} | {} | {:.1e} | {:.2e} | {} | {} | {} | {:.3e} | {} |",
            d.file_name().unwrap().to_string_lossy(),
            a.run.events,
            a.run.stress_raising_events,
            a.run.dissipation_threshold,
            pl.smallest_drop,
            est(pl.sigma_l_over_mean_drop),
            pl.sigma_l_over_mean_drop_predicted
                .map_or("n/a".into(), |v| format!("{v:.2}")),
            est(Some(a.g_core.width)),
            a.g.std.value,
            if a.jamming.intermittent { "yes" } else { "no" },
        );
    }
    Ok(t)
}

/// The strain-step study: dsigma_avg, dgamma_avg and the KS test of P(dsigma) against the
/// dgamma = 5e-5 run.
pub fn convergence(run_dirs: &[PathBuf], runs: &[AqsRun]) -> Result<String> {
    let (conv, conv_dirs): (Vec<&AqsRun>, Vec<&PathBuf>) = runs
        .iter()
        .zip(run_dirs)
        .filter(|(r, _)| r.group == Group::Convergence)
        .unzip();
    if conv.is_empty() {
        return Ok("\nStrain-step study: not part of `--quick` (it runs in `--full`).\n".into());
    }
    let mut rows = Vec::new();
    for (r, dir) in conv.iter().zip(&conv_dirs) {
        let d = RunData::read(dir)?;
        let w = steady_window(&d.strain, &d.stress, Transient::Auto);
        let seg = d.segmentation();
        let drops = seg.stress_drops(&d.stress, w.first + 1);
        let br = seg.branch_lengths(&d.strain, w.first + 1);
        rows.push((r.dgamma, drops, br));
    }
    let reference = rows
        .iter()
        .find(|r| (r.0 - 5e-5).abs() < 1e-12)
        .or(rows.get(rows.len() / 2))
        .map(|r| r.1.clone())
        .unwrap_or_default();
    let mut t = format!(
        "\nStrain-step study (N = {}, phi = {}, the same strain; KS p-value of P(dsigma) \
         against dgamma = 5e-5, or the middle step):\n\n| dgamma | events | dsigma_avg | \
         dgamma_avg | KS p of P(dsigma) |\n| --- | --- | --- | --- | --- |\n",
        conv[0].n, conv[0].phi
    );
    for (dg, drops, br) in rows {
        let m = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let ks = if reference.is_empty() || drops.is_empty() {
            f64::NAN
        } else {
            ks_two_sample(&drops, &reference).1
        };
        let _ = writeln!(
            t,
            "| {dg:e} | {} | {:.3e} | {:.3e} | {ks:.3} |",
            drops.len(),
            m(&drops),
            m(&br)
        );
    }
    Ok(t)
}

/// What the report is made of: the runs and the outputs of analyze, chi4, scaling and figures.
pub struct Report<'a> {
    /// The mode as the report names it, e.g. "--quick".
    pub mode: &'a str,
    /// A `--quick` set: the table says what it cannot estimate.
    pub quick: bool,
    /// The AQS runs.
    pub runs: &'a [AqsRun],
    /// Their directories, in the same order.
    pub run_dirs: &'a [PathBuf],
    /// The directories of the main group (chi4 per run).
    pub main_runs: &'a [PathBuf],
    /// The MD run directories.
    pub md_dirs: &'a [PathBuf],
    /// xi / L over the main runs ([`xi_over_l`]).
    pub xi: &'a str,
    /// The directory of `scaling.json`.
    pub scaling: &'a Path,
    /// The directory `jamflow analyze` wrote (one `<run name>/analysis.json` each).
    pub analysis: &'a Path,
    /// The directory `jamflow figures` wrote.
    pub figures: &'a Path,
    /// When this invocation started.
    pub started: Instant,
}

impl Report<'_> {
    /// Writes the report to `report`, its figures copied into `figures/` beside it.
    pub fn write(&self, report: &Path) -> Result<()> {
        let s: Scaling =
            serde_json::from_str(&std::fs::read_to_string(self.scaling.join("scaling.json"))?)?;
        // the report, with its figures copied beside it
        let rdir = report.parent().unwrap_or(Path::new(".")).to_path_buf();
        std::fs::create_dir_all(rdir.join("figures"))?;
        let mut figure_md = String::new();
        let mut names: Vec<String> = std::fs::read_dir(self.figures)?
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".png") || n.ends_with(".svg"))
            .collect();
        names.sort();
        for n in &names {
            if self.figures != rdir.join("figures") {
                std::fs::copy(self.figures.join(n), rdir.join("figures").join(n))?;
            }
            if n.ends_with(".png") {
                let _ = writeln!(figure_md, "![{n}](figures/{n})\n");
            }
        }
        let conv = convergence(self.run_dirs, self.runs)?;
        let mut md = String::new();
        let _ = writeln!(
            md,
            "# jamflow: the paper's quasistatic results\n\nMade by `cargo xtask paper {}` \
             (jamflow {}), {} runs; this invocation took {:.0} s (runs finished by an earlier \
             invocation are only resumed, so a re-run is quick). Paper: Heussinger, Chaudhuri & \
             Barrat, Soft Matter 2010, section \"Quasistatic simulations\".\n",
            self.mode,
            env!("CARGO_PKG_VERSION"),
            self.runs.len(),
            self.started.elapsed().as_secs_f64()
        );
        let _ = writeln!(
            md,
            "## Runs\n\n| N | phi | dgamma | steps | group |\n| --- | --- | --- | --- | --- |"
        );
        for r in self.runs {
            let _ = writeln!(
                md,
                "| {} | {} | {:e} | {} | {:?} |",
                r.n, r.phi, r.dgamma, r.steps, r.group
            );
        }
        let _ = writeln!(
            md,
            "\n## The paper's numbers beside jamflow's\n\nErrors are one standard error: blocked \
             means where blocking converged, else the spread of independent seeds of the state \
             point (sd / sqrt(seeds)); a single run whose blocking did not converge is marked \
             as a lower bound. Fit errors are scaled by sqrt(chi2_red) when it exceeds 1. Delta g \
             is the core width IQR / 1.349 of P(g); xi / L = sqrt(h / N); events are steps that \
             dissipate D > eps_D.\n\n{}",
            table(&s, self.quick, &conv, self.xi)
        );
        md.push_str(&events_section(self.analysis)?);
        if !s.notes.is_empty() {
            let _ = writeln!(md, "\nWhat these runs cannot support:\n");
            for n in &s.notes {
                let _ = writeln!(md, "- {n}");
            }
        }
        md.push_str(&md_section(self.md_dirs, self.main_runs)?);
        let _ = writeln!(md, "\n## Figures\n\n{figure_md}");
        jamflow::io::write_atomic(report, md.as_bytes())?;
        eprintln!(
            "paper {}: {} in {:.0} s",
            self.mode,
            report.display(),
            self.started.elapsed().as_secs_f64()
        );
        Ok(())
    }
}
