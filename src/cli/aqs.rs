//! `jamflow aqs`: an AQS run from flags, a spec or a data file, or the resume of one.

use super::progress::observer;
use super::SystemFlags;
use clap::Args;
use jamflow::minimize::MinimizerKind;
use jamflow::run::spec::AqsSpec;
use std::path::PathBuf;

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct AqsArgs {
    /// Run spec (TOML); flags below override it.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Continue the killed or finished run in this directory (takes no other flags).
    #[arg(long, conflicts_with_all = ["spec", "config", "out", "n", "phi", "seed", "potential", "steps", "dgamma", "ftol", "minimizer", "checkpoint_every", "dump_every", "snapshot_every", "force"])]
    pub resume: Option<PathBuf>,
    #[command(flatten)]
    pub system: SystemFlags,
    /// Strain steps.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Strain step.
    #[arg(long, allow_hyphen_values = true)]
    pub dgamma: Option<f64>,
    /// Force tolerance |F|_2.
    #[arg(long, allow_hyphen_values = true)]
    pub ftol: Option<f64>,
    /// Minimizer.
    #[arg(long, value_enum)]
    pub minimizer: Option<MinimizerKind>,
    /// Steps between checkpoints.
    #[arg(long)]
    pub checkpoint_every: Option<u64>,
    /// Steps between LAMMPS dump frames.
    #[arg(long)]
    pub dump_every: Option<u64>,
    /// Steps between position snapshots.
    #[arg(long)]
    pub snapshot_every: Option<u64>,
    /// Run directory (default runs/aqs_N<n>_phi<phi>_seed<seed>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite an existing run directory.
    #[arg(long)]
    pub force: bool,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `jamflow aqs`.
pub fn run(a: AqsArgs) -> anyhow::Result<()> {
    if let Some(dir) = a.resume {
        let s = jamflow::run::aqs::resume(&dir, &mut *observer(a.quiet))?;
        return report(&dir, &s);
    }
    let mut spec = match &a.spec {
        Some(p) => AqsSpec::read(p)?,
        None => AqsSpec::default(),
    };
    a.system
        .apply(&mut spec.system, &mut spec.config, &mut spec.potential);
    a.steps.inspect(|&v| spec.aqs.steps = v);
    a.dgamma.inspect(|&v| spec.aqs.dgamma = v);
    a.ftol.inspect(|&v| spec.minimize.ftol = v);
    a.minimizer.inspect(|&v| spec.minimize.minimizer = v);
    a.checkpoint_every
        .inspect(|&v| spec.output.checkpoint_every = v);
    a.dump_every.inspect(|&v| spec.output.dump_every = v);
    a.snapshot_every
        .inspect(|&v| spec.output.snapshot_every = v);
    let dir = a.out.unwrap_or_else(|| {
        let name = match &spec.config {
            Some(c) => format!(
                "aqs_{}",
                c.file_stem().unwrap_or_default().to_string_lossy()
            ),
            None => format!(
                "aqs_N{}_phi{}_seed{}",
                spec.system.n, spec.system.phi, spec.system.seed
            ),
        };
        PathBuf::from("runs").join(name)
    });
    let s = jamflow::run::aqs::run(&spec, &dir, a.force, &mut *observer(a.quiet))?;
    report(&dir, &s)
}

fn report(dir: &std::path::Path, s: &jamflow::run::aqs::Summary) -> anyhow::Result<()> {
    eprintln!(
        "{}: {} steps, {:.1} s, {:.1} ms/step, {} force evaluations, {} unconverged",
        dir.display(),
        s.steps,
        s.seconds,
        1e3 * s.seconds / (s.steps_now.max(1) as f64),
        s.force_evals,
        s.unconverged
    );
    Ok(())
}
