//! `jamflow md`: dissipative MD at a finite strain rate, or the resume of a run.

use super::help::{self, Shown};
use super::progress::observer;
use super::SystemFlags;
use clap::Args;
use jamflow::run::spec::MdSpec;
use std::path::PathBuf;

/// The defaults `jamflow md` runs with (the spec's).
fn d() -> MdSpec {
    MdSpec::default()
}

/// What `--help` says after the options: the examples, and what a bare run does.
fn after_help() -> String {
    let s = d();
    format!(
        "{}\n\nTimes are in sqrt(m/k) (m the disc mass, k = 1), so rates are in sqrt(k/m). A bare \
         `jamflow md` starts a full run on the defaults: N = {}, phi = {}, {} boundary, rate {}, {} \
         steps, into runs/md_N{}_phi{}_rate{}_seed{}/.",
        help::examples(&[
            ("jamflow md --n 400 --phi 0.9 --steps 2000 --out runs/md_try", "a short walled run"),
            ("jamflow md --boundary lees-edwards --strain-rate 1e-4 --out runs/le", "no walls"),
            ("jamflow md --resume runs/md_try", "continue a killed run"),
        ]),
        s.system.n,
        s.system.phi,
        help::name(&s.md.boundary),
        s.md.strain_rate.shown(),
        s.md.steps,
        s.system.n,
        s.system.phi,
        s.md.strain_rate,
        s.system.seed,
    )
}

#[derive(Args)]
#[command(allow_negative_numbers = true, after_help = after_help())]
pub struct MdArgs {
    #[arg(long, help = help::unset("Run spec (TOML); the flags below override its keys", "the defaults shown"))]
    pub spec: Option<PathBuf>,
    /// Continue the killed or finished run in this directory (takes no other flags).
    #[arg(long, conflicts_with_all = ["spec", "config", "out", "n", "phi", "seed", "potential", "boundary", "strain_rate", "steps", "dt", "damping", "mass", "sample_every", "snapshot_every", "checkpoint_every", "force"])]
    pub resume: Option<PathBuf>,
    #[command(flatten)]
    pub system: SystemFlags,
    #[arg(long, value_enum, help = help::unset("Boundary conditions (md.boundary)", &help::name(&d().md.boundary)))]
    pub boundary: Option<jamflow::protocol::md::Boundary>,
    #[arg(long, allow_hyphen_values = true, help = help::opt("Strain rate gamma_dot; the top wall moves at V = gamma_dot * gap (md.strain_rate)", "sqrt(k/m)", "[0, 0.1]", d().md.strain_rate))]
    pub strain_rate: Option<f64>,
    #[arg(long, help = help::opt("Timesteps (md.steps)", "steps", ">= 0", d().md.steps))]
    pub steps: Option<u64>,
    #[arg(long, allow_hyphen_values = true, help = help::opt(
        "Timestep dt (md.dt; default t_c/50, t_c = (pi/2) sqrt(m/k) the contact time)", "sqrt(m/k)", "(0, t_c/10]",
        d().md.timestep(d().potential.contact_stiffness())))]
    pub dt: Option<f64>,
    #[arg(long, allow_hyphen_values = true, help = help::opt("Damping coefficient b of the pair force -b (v_ij . r_hat) r_hat (md.damping)", "sqrt(k m)", ">= 0", d().md.damping))]
    pub damping: Option<f64>,
    #[arg(long, allow_hyphen_values = true, help = help::opt("Disc mass m (md.mass)", "m", "> 0", d().md.mass))]
    pub mass: Option<f64>,
    #[arg(long, help = help::opt("Timesteps averaged into one observables row (output.sample_every)", "steps", ">= 1", d().output.sample_every))]
    pub sample_every: Option<u64>,
    #[arg(long, help = help::opt("Timesteps between position snapshots (output.snapshot_every; 0: never)", "steps", ">= 0", d().output.snapshot_every))]
    pub snapshot_every: Option<u64>,
    #[arg(long, help = help::opt("Timesteps between checkpoints (output.checkpoint_every; a multiple of sample_every)", "steps", ">= 0", d().output.checkpoint_every))]
    pub checkpoint_every: Option<u64>,
    #[arg(long, help = help::unset("Run directory", "runs/md_N<n>_phi<phi>_rate<rate>_seed<seed>"))]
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
    super::stoppable()?;
    let report = |dir: &std::path::Path, s: &jamflow::run::md::MdSummary| {
        eprintln!(
            "{}: {}",
            dir.display(),
            super::timing(
                s.steps,
                s.steps_now,
                (s.seconds, s.seconds_total),
                (1e6, "us")
            )
        );
        let d = dir.display();
        eprintln!("next:\n  jamflow chi4 {d}\n  jamflow eval {d}/final.data");
    };
    if let Some(dir) = a.resume {
        let s = jamflow::run::md::resume(&dir, &mut *observer(a.quiet))?;
        report(&dir, &s);
        return Ok(());
    }
    let mut spec = match &a.spec {
        Some(p) => MdSpec::read(p)?,
        None => MdSpec::default(),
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
    spec.check(a.spec.as_deref())?;
    let bytes = spec.output_bytes();
    super::before_run("md", &dir, a.spec.as_deref(), a.quiet, bytes);
    let s = jamflow::run::md::run(&spec, &dir, a.force, &mut *observer(a.quiet))?;
    report(&dir, &s);
    Ok(())
}
