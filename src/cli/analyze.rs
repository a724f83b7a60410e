//! `jamflow analyze`: the paper's quasistatic observables of AQS runs.

use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct AnalyzeArgs {
    /// AQS run directories.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Write into DIR/<run name>/ instead of into each run directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Strain to discard as transient (default: automatic, the first minimum whose stress
    /// reaches the mean of the run's second half).
    #[arg(long, allow_hyphen_values = true)]
    pub transient: Option<f64>,
    /// Bins per histogram.
    #[arg(long, default_value_t = 30)]
    pub bins: usize,
    /// Lower cut-off of the stress-drop fit, in k (default: minimum KS distance).
    #[arg(long, allow_hyphen_values = true)]
    pub fit_xmin: Option<f64>,
    /// Pressure (k) at or below which a minimum counts as freely flowing.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-7)]
    pub zero_pressure: f64,
}

/// Runs the command.
pub fn run(a: AnalyzeArgs) -> anyhow::Result<()> {
    use jamflow::analysis::steady::Transient;
    use jamflow::analysis::summary::{analyze_run, AnalysisParams};
    let params = AnalysisParams {
        transient: a.transient.map_or(Transient::Auto, Transient::Strain),
        bins: a.bins,
        fit_x_min: a.fit_xmin,
        zero_pressure: a.zero_pressure,
    };
    params.validate()?;
    for run in &a.runs {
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
            "{}: N={} phi={} {} events, <sigma> {:.4e}, <p> {:.4e}, g_avg {:.4e}, dsigma_avg {:.3e}, dgamma_avg {:.3e} -> {}",
            run.display(),
            r.run.n,
            r.run.phi,
            r.run.events,
            r.stress.mean.value,
            r.pressure.mean.value,
            r.g.mean.value,
            r.plasticity.stress_drop.mean.value,
            r.plasticity.branch_length.mean.value,
            out.as_deref().unwrap_or(run).join("analysis.json").display()
        );
        for w in &r.warnings {
            eprintln!("  warning: {w}");
        }
    }
    Ok(())
}
