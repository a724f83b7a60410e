//! `jamflow md`: dissipative MD at a finite strain rate, or the resume of a run.

use super::progress::observer;
use super::SystemFlags;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct MdArgs {
    /// Run spec (TOML); flags below override it.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Continue the killed or finished run in this directory (takes no other flags).
    #[arg(long, conflicts_with_all = ["spec", "config", "out", "n", "phi", "seed", "potential", "boundary", "strain_rate", "steps", "dt", "damping", "mass", "sample_every", "snapshot_every", "checkpoint_every", "force"])]
    pub resume: Option<PathBuf>,
    #[command(flatten)]
    pub system: SystemFlags,
    /// Boundary conditions.
    #[arg(long, value_enum)]
    pub boundary: Option<jamflow::protocol::md::Boundary>,
    /// Strain rate gamma_dot (top wall at V = gamma_dot * gap).
    #[arg(long, allow_hyphen_values = true)]
    pub strain_rate: Option<f64>,
    /// Timesteps.
    #[arg(long)]
    pub steps: Option<u64>,
    /// Timestep (default t_c/50).
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// Damping coefficient b.
    #[arg(long, allow_hyphen_values = true)]
    pub damping: Option<f64>,
    /// Disc mass.
    #[arg(long, allow_hyphen_values = true)]
    pub mass: Option<f64>,
    /// Steps averaged into one output row.
    #[arg(long)]
    pub sample_every: Option<u64>,
    /// Steps between position snapshots.
    #[arg(long)]
    pub snapshot_every: Option<u64>,
    /// Steps between checkpoints.
    #[arg(long)]
    pub checkpoint_every: Option<u64>,
    /// Run directory (default runs/md_N<n>_phi<phi>_rate<rate>_seed<seed>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite an existing run directory.
    #[arg(long)]
    pub force: bool,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `jamflow md`.
pub fn run(a: MdArgs) -> anyhow::Result<()> {
    let report = |dir: &std::path::Path, s: &jamflow::run::md::MdSummary| {
        eprintln!(
            "{}: {} steps, {:.1} s, {:.1} us/step",
            dir.display(),
            s.steps,
            s.seconds,
            1e6 * s.seconds / (s.steps_now.max(1) as f64)
        );
    };
    if let Some(dir) = a.resume {
        let s = jamflow::run::md::resume(&dir, &mut *observer(a.quiet))?;
        report(&dir, &s);
        return Ok(());
    }
    let mut spec = match &a.spec {
        Some(p) => jamflow::run::spec::MdSpec::read(p)?,
        None => jamflow::run::spec::MdSpec::default(),
    };
    a.system
        .apply(&mut spec.system, &mut spec.config, &mut spec.potential);
    let md = &mut spec.md;
    a.boundary.inspect(|&v| md.boundary = v);
    a.strain_rate.inspect(|&v| md.strain_rate = v);
    a.steps.inspect(|&v| md.steps = v);
    a.dt.inspect(|&v| md.dt = Some(v));
    a.damping.inspect(|&v| md.damping = v);
    a.mass.inspect(|&v| md.mass = v);
    let o = &mut spec.output;
    a.sample_every.inspect(|&v| o.sample_every = v);
    a.snapshot_every.inspect(|&v| o.snapshot_every = v);
    a.checkpoint_every.inspect(|&v| o.checkpoint_every = v);
    let dir = a.out.unwrap_or_else(|| {
        PathBuf::from("runs").join(match &spec.config {
            Some(c) => format!(
                "md_{}_rate{}",
                c.file_stem().unwrap_or_default().to_string_lossy(),
                spec.md.strain_rate
            ),
            None => format!(
                "md_N{}_phi{}_rate{}_seed{}",
                spec.system.n, spec.system.phi, spec.md.strain_rate, spec.system.seed
            ),
        })
    });
    let s = jamflow::run::md::run(&spec, &dir, a.force, &mut *observer(a.quiet))?;
    report(&dir, &s);
    Ok(())
}
