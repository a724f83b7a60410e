//! The `jamflow` command line: argument parsing only; the work is in the library.

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use jamflow::io::fmt_f64;
use jamflow::io::spec::AqsSpec;
use jamflow::minimize::MinimizerKind;
use std::path::PathBuf;
use std::process::ExitCode;

/// Shear flow of soft frictionless discs near jamming (Heussinger, Chaudhuri & Barrat 2010).
///
/// Units: length d (small-disc diameter), energy k d^2, stress k.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Random discs at phi, minimized to an inherent state, written as a LAMMPS data file.
    Prepare(PrepareArgs),
    /// Athermal quasistatic shear: affine strain steps, each followed by a minimization.
    Aqs(AqsArgs),
    /// Energy, stress and contacts of one configuration, without minimizing (LAMMPS `run 0`).
    Eval(EvalArgs),
    /// Dissipative MD at a finite strain rate, between rough walls or in a Lees-Edwards box.
    Md(MdArgs),
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct MdArgs {
    /// Run spec (TOML); flags below override it.
    #[arg(long)]
    spec: Option<PathBuf>,
    /// Continue the killed or finished run in this directory (takes no other flags).
    #[arg(long, conflicts_with_all = ["spec", "out", "n", "phi", "seed", "boundary", "strain_rate", "steps", "dt", "damping", "mass", "sample_every", "snapshot_every", "checkpoint_every", "force"])]
    resume: Option<PathBuf>,
    /// Number of mobile discs N.
    #[arg(long)]
    n: Option<usize>,
    /// Packing fraction (over the whole box, walls included).
    #[arg(long, allow_hyphen_values = true)]
    phi: Option<f64>,
    /// Seed of the quench.
    #[arg(long)]
    seed: Option<u64>,
    /// Boundary conditions.
    #[arg(long, value_enum)]
    boundary: Option<jamflow::protocol::md::Boundary>,
    /// Strain rate gamma_dot (top wall at V = gamma_dot * gap).
    #[arg(long, allow_hyphen_values = true)]
    strain_rate: Option<f64>,
    /// Timesteps.
    #[arg(long)]
    steps: Option<u64>,
    /// Timestep (default t_c/50).
    #[arg(long, allow_hyphen_values = true)]
    dt: Option<f64>,
    /// Damping coefficient b.
    #[arg(long, allow_hyphen_values = true)]
    damping: Option<f64>,
    /// Disc mass.
    #[arg(long, allow_hyphen_values = true)]
    mass: Option<f64>,
    /// Steps averaged into one output row.
    #[arg(long)]
    sample_every: Option<u64>,
    /// Steps between position snapshots.
    #[arg(long)]
    snapshot_every: Option<u64>,
    /// Steps between checkpoints.
    #[arg(long)]
    checkpoint_every: Option<u64>,
    /// Run directory (default runs/md_N<n>_phi<phi>_rate<rate>_seed<seed>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite an existing run directory.
    #[arg(long)]
    force: bool,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct PrepareArgs {
    /// Number of discs (even; half small, half large).
    #[arg(long, default_value_t = 900)]
    n: usize,
    /// Packing fraction.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.86)]
    phi: f64,
    /// Seed of the position stream.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Minimizer for the quench.
    #[arg(long, value_enum, default_value_t = MinimizerKind::Cg)]
    minimizer: MinimizerKind,
    /// Force tolerance |F|_2 of the quench.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-12)]
    ftol: f64,
    /// Output data file.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct AqsArgs {
    /// Run spec (TOML); flags below override it.
    #[arg(long)]
    spec: Option<PathBuf>,
    /// Continue the killed or finished run in this directory (takes no other flags).
    #[arg(long, conflicts_with_all = ["spec", "config", "out", "n", "phi", "seed", "steps", "dgamma", "ftol", "minimizer", "checkpoint_every", "dump_every", "snapshot_every", "force"])]
    resume: Option<PathBuf>,
    /// Start from this LAMMPS data file instead of a random quench.
    #[arg(long, conflicts_with_all = ["n", "phi", "seed"])]
    config: Option<PathBuf>,
    /// Number of discs.
    #[arg(long)]
    n: Option<usize>,
    /// Packing fraction.
    #[arg(long, allow_hyphen_values = true)]
    phi: Option<f64>,
    /// Seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Strain steps.
    #[arg(long)]
    steps: Option<u64>,
    /// Strain step.
    #[arg(long, allow_hyphen_values = true)]
    dgamma: Option<f64>,
    /// Force tolerance |F|_2.
    #[arg(long, allow_hyphen_values = true)]
    ftol: Option<f64>,
    /// Minimizer.
    #[arg(long, value_enum)]
    minimizer: Option<MinimizerKind>,
    /// Steps between checkpoints.
    #[arg(long)]
    checkpoint_every: Option<u64>,
    /// Steps between LAMMPS dump frames.
    #[arg(long)]
    dump_every: Option<u64>,
    /// Steps between position snapshots.
    #[arg(long)]
    snapshot_every: Option<u64>,
    /// Run directory (default runs/aqs_N<n>_phi<phi>_seed<seed>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite an existing run directory.
    #[arg(long)]
    force: bool,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct EvalArgs {
    /// LAMMPS data file.
    data: PathBuf,
    /// Print one flat JSON object (default: aligned text).
    #[arg(long)]
    json: bool,
    /// Also write per-disc forces (id fx fy) to this file.
    #[arg(long)]
    forces: Option<PathBuf>,
    /// Also write the rattler ids, one per line, to this file.
    #[arg(long)]
    rattlers: Option<PathBuf>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Prepare(a) => prepare(a),
        Command::Aqs(a) => aqs(a),
        Command::Eval(a) => eval(a),
        Command::Md(a) => md(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            let input = e
                .downcast_ref::<jamflow::Error>()
                .is_some_and(jamflow::Error::is_input_error);
            ExitCode::from(if input { 2 } else { 1 })
        }
    }
}

fn prepare(a: PrepareArgs) -> anyhow::Result<()> {
    let params = jamflow::minimize::MinimizeParams {
        minimizer: a.minimizer,
        ftol: a.ftol,
        ..Default::default()
    };
    let (state, out) = jamflow::protocol::prepare::prepare(a.n, a.phi, a.seed, params)?;
    jamflow::io::lammps::write_data(&a.out, &state)?;
    eprintln!(
        "wrote {}: N={} phi={} |F|={:.3e} after {} iterations ({} force evaluations)",
        a.out.display(),
        a.n,
        a.phi,
        out.residual,
        out.iterations,
        out.force_evals
    );
    Ok(())
}

fn aqs(a: AqsArgs) -> anyhow::Result<()> {
    if let Some(dir) = a.resume {
        let s = jamflow::protocol::aqs::resume(&dir, a.quiet)?;
        return report(&dir, &s);
    }
    let mut spec = match &a.spec {
        Some(p) => AqsSpec::read(p)?,
        None => AqsSpec::default(),
    };
    if let Some(c) = a.config {
        spec.config = Some(c);
    }
    // run.toml must work from any directory: record the data file's absolute path
    if let Some(c) = &spec.config {
        if let Ok(abs) = std::path::absolute(c) {
            spec.config = Some(abs);
        }
    }
    let sys = &mut spec.system;
    a.n.inspect(|&v| sys.n = v);
    a.phi.inspect(|&v| sys.phi = v);
    a.seed.inspect(|&v| sys.seed = v);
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
    let s = jamflow::protocol::aqs::run(&spec, &dir, a.force, a.quiet)?;
    report(&dir, &s)
}

fn report(dir: &std::path::Path, s: &jamflow::protocol::aqs::Summary) -> anyhow::Result<()> {
    eprintln!(
        "{}: {} steps, {:.1} s, {:.1} ms/step, {} force evaluations, {} unconverged",
        dir.display(),
        s.steps,
        s.seconds,
        1e3 * s.seconds / (s.steps.max(1) as f64),
        s.force_evals,
        s.unconverged
    );
    Ok(())
}

fn md(a: MdArgs) -> anyhow::Result<()> {
    let report = |dir: &std::path::Path, s: &jamflow::protocol::md::MdSummary| {
        eprintln!(
            "{}: {} steps, {:.1} s, {:.1} us/step",
            dir.display(),
            s.steps,
            s.seconds,
            1e6 * s.seconds / (s.steps_now.max(1) as f64)
        );
    };
    if let Some(dir) = a.resume {
        let s = jamflow::protocol::md::resume(&dir, a.quiet)?;
        report(&dir, &s);
        return Ok(());
    }
    let mut spec = match &a.spec {
        Some(p) => jamflow::io::spec::MdSpec::read(p)?,
        None => jamflow::io::spec::MdSpec::default(),
    };
    let sys = &mut spec.system;
    a.n.inspect(|&v| sys.n = v);
    a.phi.inspect(|&v| sys.phi = v);
    a.seed.inspect(|&v| sys.seed = v);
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
        PathBuf::from("runs").join(format!(
            "md_N{}_phi{}_rate{}_seed{}",
            spec.system.n, spec.system.phi, spec.md.strain_rate, spec.system.seed
        ))
    });
    let s = jamflow::protocol::md::run(&spec, &dir, a.force, a.quiet)?;
    report(&dir, &s);
    Ok(())
}

fn eval(a: EvalArgs) -> anyhow::Result<()> {
    let state = jamflow::io::lammps::read_data(&a.data)?;
    let r = jamflow::protocol::evaluate_state(state);
    if let Some(p) = &a.forces {
        let mut t = String::from("# id fx fy\n");
        for (i, f) in r.forces.iter().enumerate() {
            t.push_str(&format!("{} {} {}\n", i + 1, fmt_f64(f.x), fmt_f64(f.y)));
        }
        jamflow::io::write_atomic(p, t.as_bytes()).context("writing forces")?;
    }
    if let Some(p) = &a.rattlers {
        let t: String = r.rattler_ids.iter().map(|i| format!("{i}\n")).collect();
        jamflow::io::write_atomic(p, t.as_bytes()).context("writing rattlers")?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&r.summary)?);
    } else {
        let v = serde_json::to_value(&r.summary)?;
        for (k, x) in v.as_object().into_iter().flatten() {
            println!("{k:>14} {x}");
        }
    }
    Ok(())
}
