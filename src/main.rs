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
    /// Start the job in DIR from its run.toml, or resume it from its checkpoint.
    Run(RunArgs),
    /// Sweeps: a workspace of jobs, run locally, with row or with a Slurm job array.
    #[command(subcommand)]
    Sweep(SweepCommand),
    /// A LAMMPS job directory (data file + AQS deck) for `mpirun lmp -in job.in`.
    ExportLammps(ExportLammpsArgs),
}

#[derive(Args)]
struct RunArgs {
    /// Job directory holding run.toml (a sweep job, or any jamflow run directory).
    dir: PathBuf,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Expand a grid spec into job directories (adds new points, keeps existing ones).
    Init {
        /// Sweep spec (TOML: [grid] lists and a [base] run spec).
        spec: PathBuf,
        /// Workspace root (created if missing).
        #[arg(long)]
        workspace: PathBuf,
    },
    /// Run the pending jobs of a workspace on this machine, K at a time.
    Run {
        /// Workspace root.
        workspace: PathBuf,
        /// Jobs at a time.
        #[arg(long, short = 'j', default_value_t = 1)]
        jobs: usize,
        /// Also run the jobs that failed before.
        #[arg(long)]
        retry_failed: bool,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
    /// Print a table of the jobs and their states.
    Status {
        /// Workspace root.
        workspace: PathBuf,
    },
    /// Write a Slurm job-array script, one array task per pending job.
    Slurm {
        /// Workspace root.
        workspace: PathBuf,
        /// Script file (default WORKSPACE/sweep.sbatch).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Wall time of each task.
        #[arg(long, default_value = "04:00:00")]
        time: String,
        /// Slurm partition.
        #[arg(long)]
        partition: Option<String>,
        /// At most this many tasks at once.
        #[arg(long)]
        max_running: Option<usize>,
        /// Also include the jobs that failed before.
        #[arg(long)]
        retry_failed: bool,
    },
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct ExportLammpsArgs {
    /// Start from this LAMMPS data file instead of a random configuration.
    #[arg(long, conflicts_with_all = ["n", "phi", "seed"])]
    config: Option<PathBuf>,
    /// Number of discs.
    #[arg(long, default_value_t = 900)]
    n: usize,
    /// Packing fraction.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.86)]
    phi: f64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Strain steps.
    #[arg(long, default_value_t = 2000)]
    steps: u64,
    /// Strain step.
    #[arg(long, allow_hyphen_values = true, default_value_t = 5e-5)]
    dgamma: f64,
    /// Force tolerance |F|_2.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-12)]
    ftol: f64,
    /// Minimizer.
    #[arg(long, value_enum, default_value_t = MinimizerKind::Cg)]
    minimizer: MinimizerKind,
    /// Job directory to write.
    #[arg(long)]
    out: PathBuf,
    /// Overwrite an existing directory.
    #[arg(long)]
    force: bool,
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
        Command::Run(a) => run_job(a),
        Command::Sweep(c) => sweep(c),
        Command::ExportLammps(a) => export_lammps(a),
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

fn run_job(a: RunArgs) -> anyhow::Result<()> {
    match jamflow::sweep::job::run_job(&a.dir, a.quiet)? {
        jamflow::sweep::job::JobOutcome::AlreadyDone => {
            eprintln!("{}: done already (done.json)", a.dir.display())
        }
        jamflow::sweep::job::JobOutcome::Finished(r) => eprintln!(
            "{}: done, {} steps{}, {:.1} s",
            a.dir.display(),
            r.steps,
            if r.resumed { " (resumed)" } else { "" },
            r.seconds
        ),
    }
    Ok(())
}

fn sweep(c: SweepCommand) -> anyhow::Result<()> {
    use jamflow::sweep::{local, slurm, spec::SweepSpec, workspace};
    let exe = || std::env::current_exe().context("finding the jamflow binary");
    match c {
        SweepCommand::Init {
            spec,
            workspace: ws,
        } => {
            let spec = SweepSpec::read(&spec)?;
            let r = workspace::init(&spec, &ws, &exe()?)?;
            eprintln!(
                "{}: {} jobs created, {} existing kept{}",
                ws.display(),
                r.created.len(),
                r.existing.len(),
                if r.wrote_workflow {
                    "; wrote workflow.toml (row)"
                } else {
                    ""
                }
            );
        }
        SweepCommand::Run {
            workspace: ws,
            jobs,
            retry_failed,
            quiet,
        } => {
            let p = local::LocalParams {
                jobs,
                retry_failed,
                quiet,
            };
            let r = local::run(&ws, &exe()?, p)?;
            eprintln!("{}: {}", ws.display(), r.counts);
            if !r.failed.is_empty() {
                anyhow::bail!(
                    "{} jobs failed (their error.txt and job.log say why): {}",
                    r.failed.len(),
                    r.failed.join(" ")
                );
            }
        }
        SweepCommand::Status { workspace: ws } => {
            let st: Vec<_> = workspace::jobs(&ws)?
                .iter()
                .map(workspace::status)
                .collect();
            print!("{}", workspace::status_table(&st));
        }
        SweepCommand::Slurm {
            workspace: ws,
            out,
            time,
            partition,
            max_running,
            retry_failed,
        } => {
            let p = slurm::SlurmParams {
                time,
                partition,
                max_running,
                retry_failed,
            };
            let (text, n) = slurm::script(&ws, &exe()?, &p)?;
            if n == 0 {
                eprintln!("{}: no pending jobs, no script written", ws.display());
                return Ok(());
            }
            let out = out.unwrap_or_else(|| ws.join("sweep.sbatch"));
            jamflow::io::write_atomic(&out, text.as_bytes())?;
            eprintln!(
                "wrote {}: {n} array tasks; submit with `sbatch {}`",
                out.display(),
                out.display()
            );
        }
    }
    Ok(())
}

fn export_lammps(a: ExportLammpsArgs) -> anyhow::Result<()> {
    let mut spec = AqsSpec::default();
    spec.system.n = a.n;
    spec.system.phi = a.phi;
    spec.system.seed = a.seed;
    spec.config = a.config;
    spec.aqs.steps = a.steps;
    spec.aqs.dgamma = a.dgamma;
    spec.minimize.ftol = a.ftol;
    spec.minimize.minimizer = a.minimizer;
    jamflow::io::lammps::export_aqs_job(&spec, &a.out, a.force)?;
    eprintln!(
        "wrote {}: run it with `cd {} && mpirun -np 4 lmp -in job.in` (or `lmp -in job.in`)",
        a.out.display(),
        a.out.display()
    );
    Ok(())
}
