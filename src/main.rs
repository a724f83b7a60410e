//! The `jamflow` command line: argument parsing only; the work is in the library.

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use jamflow::io::fmt_f64;
use jamflow::io::spec::AqsSpec;
use jamflow::minimize::MinimizerKind;
use jamflow::potential::{PotentialKind, PotentialSpec};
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
    /// Dynamical susceptibility chi4(a, gamma) of run directories (paper Eqs. 6-7).
    Chi4(Chi4Args),
    /// Dissipative MD at a finite strain rate, between rough walls or in a Lees-Edwards box.
    Md(MdArgs),
    /// The paper's quasistatic observables of AQS runs: analysis.json + histogram tables.
    Analyze(AnalyzeArgs),
    /// Scaling laws, collapses and phi_c across analyzed runs: scaling.json + tables.
    Scaling(ScalingArgs),
    /// The paper's figures 1-6 (PNG and SVG) from analyzed runs.
    Figures(FiguresArgs),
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
    /// Pair potential (k = 1): `harmonic/cut`, or `lepton` for hertzian.
    #[arg(long, value_enum, default_value_t = PotentialKind::Harmonic)]
    potential: PotentialKind,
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
    /// Pair potential of the quench (k = 1).
    #[arg(long, value_enum, default_value_t = PotentialKind::Harmonic)]
    potential: PotentialKind,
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
    #[arg(long, conflicts_with_all = ["spec", "config", "out", "n", "phi", "seed", "potential", "steps", "dgamma", "ftol", "minimizer", "checkpoint_every", "dump_every", "snapshot_every", "force"])]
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
    /// Pair potential (overrides the spec's `[potential] kind`, keeping its k).
    #[arg(long, value_enum)]
    potential: Option<PotentialKind>,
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
    /// LAMMPS data file: atom_style atomic, or an MD file (atom_style sphere: every disc,
    /// walls included, as a plain disc in the periodic box; contact forces only).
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
    /// Pair potential (k = 1).
    #[arg(long, value_enum, default_value_t = PotentialKind::Harmonic)]
    potential: PotentialKind,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct Chi4Args {
    /// Run directories (snapshots/ with unwrapped positions, or an in-run chi4.json).
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Write one result averaged over all runs into this directory (default: one result
    /// per run, into each run directory).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Where the sums come from.
    #[arg(long, value_enum, default_value_t = jamflow::analysis::chi4::Chi4Input::Auto)]
    source: jamflow::analysis::chi4::Chi4Input,
    /// Skip window origins below this cumulative strain (default 0).
    #[arg(long, allow_hyphen_values = true)]
    transient: Option<f64>,
    /// Smallest probing length a, in d [default 1e-3].
    #[arg(long, allow_hyphen_values = true)]
    a_min: Option<f64>,
    /// Largest probing length a, in d [default 1].
    #[arg(long, allow_hyphen_values = true)]
    a_max: Option<f64>,
    /// Number of log-spaced a [default 31].
    #[arg(long)]
    na: Option<usize>,
    /// Shortest strain window [default 5e-5].
    #[arg(long, allow_hyphen_values = true)]
    gamma_min: Option<f64>,
    /// Longest strain window [default 2e-2].
    #[arg(long, allow_hyphen_values = true)]
    gamma_max: Option<f64>,
    /// Number of log-spaced windows [default 25].
    #[arg(long)]
    ngamma: Option<usize>,
    /// Mean elastic branch length, instead of the one from observables.csv and events.csv.
    #[arg(long, allow_hyphen_values = true)]
    dgamma_avg: Option<f64>,
    /// Box side L in d, instead of the one from initial.data.
    #[arg(long, allow_hyphen_values = true)]
    box_length: Option<f64>,
    /// Also draw figures 7 (chi4 against a) and 8 (h/N against gamma/dgamma_avg, one curve
    /// per phi and N, its runs averaged) as PNG and SVG next to chi4.json (of the first run
    /// without --out).
    #[arg(long)]
    plot: bool,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
struct MdArgs {
    /// Run spec (TOML); flags below override it.
    #[arg(long)]
    spec: Option<PathBuf>,
    /// Continue the killed or finished run in this directory (takes no other flags).
    #[arg(long, conflicts_with_all = ["spec", "config", "out", "n", "phi", "seed", "potential", "boundary", "strain_rate", "steps", "dt", "damping", "mass", "sample_every", "snapshot_every", "checkpoint_every", "force"])]
    resume: Option<PathBuf>,
    /// Start from this walled MD data file (e.g. a run's final.data) instead of a quench.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Number of mobile discs N.
    #[arg(long)]
    n: Option<usize>,
    /// Packing fraction (over the whole box, walls included).
    #[arg(long, allow_hyphen_values = true)]
    phi: Option<f64>,
    /// Seed of the quench.
    #[arg(long)]
    seed: Option<u64>,
    /// Pair potential (overrides the spec's `[potential] kind`, keeping its k).
    #[arg(long, value_enum)]
    potential: Option<PotentialKind>,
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
struct AnalyzeArgs {
    /// AQS run directories.
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Write into DIR/<run name>/ instead of into each run directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Strain to discard as transient (default: automatic, the first minimum whose stress
    /// reaches the mean of the run's second half).
    #[arg(long, allow_hyphen_values = true)]
    transient: Option<f64>,
    /// Bins per histogram.
    #[arg(long, default_value_t = 30)]
    bins: usize,
    /// Lower cut-off of the stress-drop fit, in k (default: minimum KS distance).
    #[arg(long, allow_hyphen_values = true)]
    fit_xmin: Option<f64>,
    /// Pressure (k) at or below which a minimum counts as freely flowing.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-7)]
    zero_pressure: f64,
}

#[derive(Args)]
struct ScalingArgs {
    /// Analyzed run directories (each with an analysis.json; see `jamflow analyze`).
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Output directory for scaling.json and the collapse tables.
    #[arg(long, default_value = "scaling")]
    out: PathBuf,
}

#[derive(Args)]
struct FiguresArgs {
    /// Analyzed run directories, or directories holding them one level below.
    #[arg(long, num_args = 1.., default_value = ".")]
    analysis: Vec<PathBuf>,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// MD run directories with chi4.json (or directories holding them one level below):
    /// also draw figures 9 and 10.
    #[arg(long, num_args = 1..)]
    md: Vec<PathBuf>,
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
        Command::Chi4(a) => chi4(a),
        Command::Md(a) => md(a),
        Command::Analyze(a) => analyze(a),
        Command::Scaling(a) => scaling(a),
        Command::Figures(a) => figures(a),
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
    let potential = PotentialSpec::new(a.potential, 1.0);
    let (state, out) = jamflow::with_potential!(potential, |p| {
        jamflow::protocol::prepare::prepare_with(a.n, a.phi, a.seed, params, p)
    })?;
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
    set_config(&mut spec.config, a.config);
    let sys = &mut spec.system;
    a.n.inspect(|&v| sys.n = v);
    a.phi.inspect(|&v| sys.phi = v);
    a.seed.inspect(|&v| sys.seed = v);
    set_potential(&mut spec.potential, a.potential);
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
    let state = jamflow::io::lammps::read_any_data(&a.data)?;
    let potential = PotentialSpec::new(a.potential, 1.0);
    let r = jamflow::with_potential!(potential, |p| {
        jamflow::protocol::evaluate_state_with(state, p)
    });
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
    spec.potential = PotentialSpec::new(a.potential, 1.0);
    jamflow::io::lammps::export_aqs_job(&spec, &a.out, a.force)?;
    eprintln!(
        "wrote {}: run it with `cd {} && mpirun -np 4 lmp -in job.in` (or `lmp -in job.in`)",
        a.out.display(),
        a.out.display()
    );
    Ok(())
}

fn chi4(a: Chi4Args) -> anyhow::Result<()> {
    use jamflow::analysis::chi4::{analyze_run, Chi4Options, Chi4Result, Chi4Source};
    let mut p = jamflow::analysis::chi4::Chi4Params::default();
    a.transient.inspect(|&v| p.transient = v);
    a.a_min.inspect(|&v| p.a_min = v);
    a.a_max.inspect(|&v| p.a_max = v);
    a.na.inspect(|&v| p.na = v);
    a.gamma_min.inspect(|&v| p.gamma_min = v);
    a.gamma_max.inspect(|&v| p.gamma_max = v);
    a.ngamma.inspect(|&v| p.ngamma = v);
    p.validate("--")?;
    for (name, v) in [
        ("--dgamma-avg", a.dgamma_avg),
        ("--box-length", a.box_length),
    ] {
        if let Some(x) = v.filter(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(jamflow::Error::invalid(name, x, "must be positive").into());
        }
    }
    let opts = Chi4Options {
        params: p,
        transient_set: a.transient.is_some(),
        input: a.source,
        dgamma_avg: a.dgamma_avg,
        box_length: a.box_length,
    };
    let show = |where_: &std::path::Path, r: &Chi4Result| {
        match &r.peak {
            Some(k) => eprintln!(
                "{}: N={} {} windows; max chi4 h={:.4} (h/N={:.3e}) at gamma={:.3e}, a*={:.3e}; xi/L={}",
                where_.display(),
                r.sums.n,
                r.windows.len(),
                k.h,
                k.h_over_n,
                k.gamma,
                k.a,
                k.xi_over_l.map_or("?".into(), |x| format!("{x:.3}"))
            ),
            None => eprintln!("{}: no complete window", where_.display()),
        }
    };
    let per_run = a
        .runs
        .iter()
        .map(|d| analyze_run(d, &opts))
        .collect::<Result<Vec<_>, _>>()?;
    let labels: Vec<String> = a
        .runs
        .iter()
        .map(|d| jamflow::analysis::chi4::run_label(d))
        .collect();
    let (fig_dir, combined) = match &a.out {
        Some(out) => {
            let r = Chi4Result::merge(&per_run)?;
            std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
            r.write(out)?;
            show(out, &r);
            (out.clone(), r)
        }
        None => {
            for (dir, r) in a.runs.iter().zip(&per_run) {
                // in-run sums cannot be made again: never replace them with a snapshot result
                let json = dir.join(jamflow::analysis::chi4::files::JSON);
                if r.sums.source == Chi4Source::Snapshots && json.exists() {
                    let old = Chi4Result::read(&json)?;
                    if old.sums.source == Chi4Source::InRun {
                        return Err(jamflow::Error::invalid(
                            "--source",
                            "snapshots",
                            &format!("{} holds the run's in-run sums; pass --out DIR to write the snapshot result elsewhere", json.display()),
                        )
                        .into());
                    }
                }
            }
            for (dir, r) in a.runs.iter().zip(&per_run) {
                r.write(dir)?;
                show(dir, r);
            }
            (a.runs[0].clone(), per_run[0].clone())
        }
    };
    if a.plot {
        use jamflow::figures::chi4::{draw_grouped, Labeled};
        let label7 = if a.out.is_some() && a.runs.len() > 1 {
            format!("{} runs", a.runs.len())
        } else {
            labels[0].clone()
        };
        let runs: Vec<(String, Chi4Result)> = labels.iter().cloned().zip(per_run).collect();
        let files = draw_grouped(
            &fig_dir,
            Some(Labeled {
                label: &label7,
                result: &combined,
            }),
            &runs,
        )?;
        for f in files {
            eprintln!("wrote {}", f.display());
        }
    }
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
    set_config(&mut spec.config, a.config);
    let sys = &mut spec.system;
    a.n.inspect(|&v| sys.n = v);
    a.phi.inspect(|&v| sys.phi = v);
    a.seed.inspect(|&v| sys.seed = v);
    set_potential(&mut spec.potential, a.potential);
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
    let s = jamflow::protocol::md::run(&spec, &dir, a.force, a.quiet)?;
    report(&dir, &s);
    Ok(())
}

fn analyze(a: AnalyzeArgs) -> anyhow::Result<()> {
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

fn scaling(a: ScalingArgs) -> anyhow::Result<()> {
    use jamflow::analysis::scaling;
    let analyses = scaling::read_analyses(&a.runs)?;
    let s = scaling::scaling(scaling::state_points(&analyses));
    scaling::write_scaling(&a.out, &s)?;
    eprintln!(
        "{} runs, {} state points -> {}",
        analyses.len(),
        s.points.len(),
        a.out.join("scaling.json").display()
    );
    for n in &s.notes {
        eprintln!("  note: {n}");
    }
    Ok(())
}

fn figures(a: FiguresArgs) -> anyhow::Result<()> {
    let d = jamflow::figures::load(&a.analysis)?;
    let files = jamflow::figures::draw_all_with_md(&d, &a.out, &a.md)?;
    eprintln!(
        "{} runs -> {} files in {}",
        d.runs.len(),
        files.len(),
        a.out.display()
    );
    Ok(())
}

/// `--config` overrides the spec's data file; run.toml must work from any directory, so the
/// data file's absolute path is recorded.
/// The `--potential` override: another kind with the spec's k.
fn set_potential(spec: &mut PotentialSpec, flag: Option<PotentialKind>) {
    if let Some(kind) = flag {
        *spec = PotentialSpec::new(kind, spec.k());
    }
}

fn set_config(config: &mut Option<PathBuf>, flag: Option<PathBuf>) {
    if flag.is_some() {
        *config = flag;
    }
    if let Some(abs) = config.as_ref().and_then(|c| std::path::absolute(c).ok()) {
        *config = Some(abs);
    }
}
