//! `jamflow analyze`: the paper's quasistatic observables of AQS runs.

use super::help;
use clap::Args;
use jamflow::analysis::summary::AnalysisParams;
use jamflow::run::spec::AqsSpec;
use std::path::PathBuf;

fn d() -> AnalysisParams {
    AnalysisParams::default()
}

#[derive(Args)]
#[command(allow_negative_numbers = true, after_help = help::examples(&[
    ("jamflow analyze runs/aqs_N900_phi0.86_seed1", "one run: analysis.json in the run"),
    ("jamflow analyze runs --out analysis", "every run in runs/, into analysis/<run>/"),
    ("jamflow analyze runs/x --transient 0.05 --bins 50", "a fixed transient"),
]))]
pub struct AnalyzeArgs {
    /// AQS run directories, or directories holding them one level below (a sweep's
    /// workspace/, a runs/ directory).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Write into DIR/<run name>/ instead of into each run directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long, allow_hyphen_values = true, help = help::unset(
        "Strain to discard as transient",
        "automatic, the first minimum whose stress reaches the mean of the run's second half"))]
    pub transient: Option<f64>,
    #[arg(long, default_value_t = d().bins, help = help::ranged("Bins per histogram", "bins", ">= 2"))]
    pub bins: usize,
    #[arg(long, allow_hyphen_values = true, help = help::unset(
        "Lower cut-off x_min of the stress-drop fit [unit: k] [range: > 0]",
        "the candidate of minimum KS distance"))]
    pub fit_xmin: Option<f64>,
    #[arg(long, allow_hyphen_values = true, hide_default_value = true, default_value_t = d().zero_pressure,
        help = help::opt("Pressure at or below which a minimum counts as freely flowing", "k", ">= 0", d().zero_pressure))]
    pub zero_pressure: f64,
}

/// The run directories among `dirs`: each one that holds a run.toml, else the AQS runs one
/// level below it (as `figures --analysis` takes a parent); a directory with neither is kept,
/// so its error names it.
fn expand_runs(dirs: &[PathBuf]) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for d in dirs {
        if d.join("run.toml").exists() {
            out.push(d.clone());
            continue;
        }
        let mut sub: Vec<PathBuf> = std::fs::read_dir(d)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|p| AqsSpec::read(&p.join("run.toml")).is_ok())
            .collect();
        sub.sort();
        if sub.is_empty() {
            out.push(d.clone());
        }
        out.extend(sub);
    }
    out
}

/// Runs the command.
pub fn run(a: AnalyzeArgs) -> anyhow::Result<()> {
    use jamflow::analysis::steady::Transient;
    use jamflow::analysis::summary::analyze_run;
    use jamflow::io::fmt_human as h;
    let params = AnalysisParams {
        transient: a.transient.map_or(Transient::Auto, Transient::Strain),
        bins: a.bins,
        fit_x_min: a.fit_xmin,
        zero_pressure: a.zero_pressure,
    };
    params.validate()?;
    let runs = expand_runs(&a.runs);
    for run in &runs {
        let out = a.out.as_ref().map(|o| {
            o.join(
                run.canonicalize()
                    .unwrap_or_else(|_| run.clone())
                    .file_name()
                    .unwrap_or_default(),
            )
        });
        let r = analyze_run(run, out.as_deref(), &params)?;
        eprintln!(
            "{}: N={} phi={} {} events (D > eps_D = {} k d^2; {} raise the stress), <sigma> {}, <p> {}, <sigma>/<p> {}, g_avg {}, Delta g {} (IQR/1.349), dsigma_avg {} (smallest drop resolved {}), dgamma_avg {} -> {}",
            run.display(),
            r.run.n,
            h(r.run.phi),
            r.run.events,
            h(r.run.dissipation_threshold),
            r.run.stress_raising_events,
            h(r.stress.mean.value),
            h(r.pressure.mean.value),
            jamflow::io::fmt_digits(r.stress.mean.value / r.pressure.mean.value, 3),
            h(r.g.mean.value),
            h(r.g_core.width.value),
            h(r.plasticity.stress_drop.mean.value),
            h(r.plasticity.smallest_drop),
            h(r.plasticity.branch_length.mean.value),
            out.as_deref().unwrap_or(run).join("analysis.json").display()
        );
        for w in &r.warnings {
            eprintln!("  warning: {w}");
        }
    }
    if let Some(first) = runs.first() {
        let dir = a.out.clone().unwrap_or_else(|| {
            if runs.len() > 1 {
                first.parent().map(|p| p.to_path_buf()).unwrap_or_default()
            } else {
                first.clone()
            }
        });
        eprintln!(
            "next: jamflow figures --analysis {} --out figures",
            dir.display()
        );
    }
    Ok(())
}
