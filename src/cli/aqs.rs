//! `jamflow aqs`: an AQS run from flags, a spec or a data file, or the resume of one.

use super::help::{self, Shown};
use super::progress::observer;
use super::SystemFlags;
use clap::Args;
use jamflow::minimize::MinimizerKind;
use jamflow::run::spec::AqsSpec;
use std::path::PathBuf;

/// The defaults `jamflow aqs` runs with (the spec's).
fn d() -> AqsSpec {
    AqsSpec::default()
}

/// What `--help` says after the options: the examples, and that a bare run is a full one.
fn after_help() -> String {
    let s = d();
    format!(
        "{}\n\nA bare `jamflow aqs` starts a full run on the defaults: N = {}, phi = {}, seed {}, \
         {} steps of {} (strain {}), about a minute on an idle two-core machine (several when it is shared), into \
         runs/aqs_N{}_phi{}_seed{}/. Pass --steps 200 for a first look.",
        help::examples(&[
            (
                "jamflow aqs --n 256 --steps 200 --out runs/try",
                "a small run, a few seconds"
            ),
            (
                "jamflow aqs --config init.data --dgamma 1e-4 --out runs/x",
                "from a data file"
            ),
            (
                "jamflow aqs --spec run.toml --steps 5000",
                "a spec, one key overridden"
            ),
            ("jamflow aqs --resume runs/x", "continue a killed run"),
        ]),
        s.system.n,
        s.system.phi,
        s.system.seed,
        s.aqs.steps,
        s.aqs.dgamma.shown(),
        (s.aqs.steps as f64 * s.aqs.dgamma).shown(),
        s.system.n,
        s.system.phi,
        s.system.seed,
    )
}

#[derive(Args)]
#[command(allow_negative_numbers = true, after_help = after_help())]
pub struct AqsArgs {
    #[arg(long, help = help::unset("Run spec (TOML); the flags below override its keys", "the defaults shown"))]
    pub spec: Option<PathBuf>,
    /// Continue the killed or finished run in this directory (takes no other flags).
    #[arg(long, conflicts_with_all = ["spec", "config", "out", "n", "phi", "seed", "potential", "steps", "dgamma", "ftol", "minimizer", "checkpoint_every", "dump_every", "snapshot_every", "locate_events", "force"])]
    pub resume: Option<PathBuf>,
    #[command(flatten)]
    pub system: SystemFlags,
    #[arg(long, help = help::opt("Strain steps (aqs.steps)", "steps", ">= 0", d().aqs.steps))]
    pub steps: Option<u64>,
    #[arg(long, allow_hyphen_values = true, help = help::opt("Strain step Delta gamma (aqs.dgamma)", "strain", "(0, 1e-2]", d().aqs.dgamma))]
    pub dgamma: Option<f64>,
    #[arg(long, allow_hyphen_values = true, help = help::opt("Force tolerance on |F|_2, the two-norm of the global force vector (minimize.ftol)", "k d", "> 0", d().minimize.ftol))]
    pub ftol: Option<f64>,
    #[arg(long, value_enum, help = help::unset("Minimizer (minimize.minimizer)", &help::name(&d().minimize.minimizer)))]
    pub minimizer: Option<MinimizerKind>,
    #[arg(long, help = help::opt("Steps between checkpoints (output.checkpoint_every; 0: never)", "steps", ">= 0", d().output.checkpoint_every))]
    pub checkpoint_every: Option<u64>,
    #[arg(long, help = help::opt("Steps between trajectory.lammpstrj frames (output.dump_every; 0: never)", "steps", ">= 0", d().output.dump_every))]
    pub dump_every: Option<u64>,
    #[arg(long, help = help::opt("Steps between snapshots/pos_<step>.npy (output.snapshot_every; 0: never)", "steps", ">= 0", d().output.snapshot_every))]
    pub snapshot_every: Option<u64>,
    #[arg(long, help = help::unset("Locate each plastic event below the strain step, to 1e-3 dgamma, into instabilities.csv (aqs.locate_events; about ten minimizations per event; off when unset)", "unset"))]
    pub locate_events: bool,
    #[arg(long, help = help::unset("Run directory", "runs/aqs_N<n>_phi<phi>_seed<seed>, or runs/aqs_<data file stem>"))]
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
    super::stoppable()?;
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
    spec.aqs.locate_events |= a.locate_events;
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
    spec.check(a.spec.as_deref())?;
    let bytes = spec.output_bytes();
    super::before_run("aqs", &dir, a.spec.as_deref(), a.quiet, bytes);
    if !a.quiet && !spec.aqs.eigenvalue {
        eprintln!(
            "observables.csv: lowest_eigenvalue is NaN: aqs.eigenvalue is off by default (its \
             inverse iteration costs 15-90 solves a step); set aqs.eigenvalue = true for it"
        );
    }
    let s = jamflow::run::aqs::run(&spec, &dir, a.force, &mut *observer(a.quiet))?;
    report(&dir, &s)
}

fn report(dir: &std::path::Path, s: &jamflow::run::aqs::Summary) -> anyhow::Result<()> {
    eprintln!(
        "{}: {}, {} force evaluations, {} unconverged",
        dir.display(),
        super::timing(
            s.steps,
            s.steps_now,
            (s.seconds, s.seconds_total),
            (1e3, "ms")
        ),
        s.force_evals,
        s.unconverged
    );
    eprintln!("{}", next_steps(dir));
    Ok(())
}

/// The commands that follow a run: its analysis, the figures, and one configuration.
fn next_steps(dir: &std::path::Path) -> String {
    let d = dir.display();
    format!(
        "next:\n  jamflow analyze {d}\n  jamflow figures --analysis {d} --out {d}/figures\n  \
         jamflow eval {d}/final.data"
    )
}
