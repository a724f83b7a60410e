//! The `jamflow` command line: clap only. Each command parses its flags, calls the library,
//! and maps errors to exit codes (2: the user's input, 1: a runtime failure).

mod analyze;
mod aqs;
mod chi4;
mod eval;
mod export_lammps;
mod figures;
mod help;
mod job;
mod md;
mod prepare;
mod progress;
mod scaling;
mod sweep;

use anyhow::Context as _;
use clap::{Args, Parser, Subcommand};
use jamflow::potential::{PotentialKind, PotentialSpec};
use jamflow::protocol::prepare::SystemParams;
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
    Prepare(prepare::PrepareArgs),
    /// Athermal quasistatic shear: affine strain steps, each followed by a minimization.
    Aqs(aqs::AqsArgs),
    /// Energy, stress and contacts of one configuration, without minimizing (LAMMPS `run 0`).
    Eval(eval::EvalArgs),
    /// Start the job in DIR from its run.toml, or resume it from its checkpoint.
    Run(job::RunArgs),
    /// Sweeps: a workspace of jobs, run locally, with row or with a Slurm job array.
    #[command(subcommand)]
    Sweep(sweep::SweepCommand),
    /// A LAMMPS job directory (data file + AQS deck) for `mpirun lmp -in job.in`.
    ExportLammps(export_lammps::ExportLammpsArgs),
    /// Dynamical susceptibility chi4(a, gamma) of run directories (paper Eqs. 6-7).
    Chi4(chi4::Chi4Args),
    /// Dissipative MD at a finite strain rate, between rough walls or in a Lees-Edwards box.
    Md(md::MdArgs),
    /// The paper's quasistatic observables of AQS runs: analysis.json + histogram tables.
    Analyze(analyze::AnalyzeArgs),
    /// Scaling laws, collapses and phi_c across analyzed runs: scaling.json + tables.
    Scaling(scaling::ScalingArgs),
    /// The paper's figures 1-6 (PNG and SVG) from analyzed runs.
    Figures(figures::FiguresArgs),
}

/// Parses the command line, runs the command, and maps its error to an exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Prepare(a) => prepare::run(a),
        Command::Aqs(a) => aqs::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Run(a) => job::run(a),
        Command::Sweep(c) => sweep::run(c),
        Command::ExportLammps(a) => export_lammps::run(a),
        Command::Chi4(a) => chi4::run(a),
        Command::Md(a) => md::run(a),
        Command::Analyze(a) => analyze::run(a),
        Command::Scaling(a) => scaling::run(a),
        Command::Figures(a) => figures::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let code = e
                .downcast_ref::<jamflow::Error>()
                .map_or(1, jamflow::Error::exit_code);
            if code == jamflow::error::EXIT_STOPPED {
                eprintln!("{e:#}");
            } else {
                eprintln!("error: {e:#}");
            }
            ExitCode::from(code)
        }
    }
}

/// Makes SIGTERM and SIGINT stop this process's runs at a step boundary, checkpointed
/// ([`jamflow::run::interrupt`]): for the commands that drive runs.
fn stoppable() -> anyhow::Result<()> {
    jamflow::run::interrupt::install().context("installing the SIGTERM and SIGINT handlers")
}

/// "S steps, T s, R unit/step" of a finished run (the rate in `unit` = s / `scale`, left
/// out when this invocation did no step); after a resume, the steps and time of this
/// invocation and the time over every invocation.
fn timing(
    steps: u64,
    steps_now: u64,
    (seconds, seconds_total): (f64, f64),
    (scale, unit): (f64, &str),
) -> String {
    let rate = if steps_now > 0 {
        format!(", {:.1} {unit}/step", scale * seconds / steps_now as f64)
    } else {
        String::new()
    };
    if steps_now >= steps {
        return format!("{steps} steps, {seconds:.1} s{rate}");
    }
    format!(
        "{steps} steps ({steps_now} in this invocation, {seconds:.1} s; {}){rate}",
        over_every_invocation(seconds_total)
    )
}

/// The time over every invocation of a resumed run, or why it is unknown.
fn over_every_invocation(seconds_total: f64) -> String {
    if seconds_total.is_finite() {
        format!("{seconds_total:.1} s over every invocation")
    } else {
        "the time before the resume unknown: an older jamflow started the run".into()
    }
}

/// The system overrides shared by `aqs` and `md`: a data file to start from, or N, phi and the
/// seed of a fresh configuration.
#[derive(Args)]
pub struct SystemFlags {
    #[arg(long, conflicts_with_all = ["n", "phi", "seed"], help = help::unset(
        "Start from this LAMMPS data file instead of a random quench (`md`: a walled MD data file, e.g. a run's final.data)",
        "a fresh quench of --n, --phi, --seed"))]
    pub config: Option<PathBuf>,
    #[arg(long, help = help::opt("Number of discs N, half small (d = 1), half large (d = 1.4) (`md`: mobile discs)", "discs", "even, >= 2", SystemParams::default().n))]
    pub n: Option<usize>,
    #[arg(long, allow_hyphen_values = true, help = help::opt(
        "Packing fraction phi = sum pi r^2 / L^2 (`md`: over the whole box, walls included)",
        "1", &format!("(0, {}]", jamflow::protocol::prepare::MAX_PHI), SystemParams::default().phi))]
    pub phi: Option<f64>,
    #[arg(long, help = help::opt("Seed of the random configuration (ChaCha8)", "1", "any u64", SystemParams::default().seed))]
    pub seed: Option<u64>,
    /// Pair potential (overrides the spec's `[potential] kind`, keeping its k).
    #[arg(long, value_enum)]
    pub potential: Option<PotentialKind>,
}

impl SystemFlags {
    /// Applies the flags given to a spec's `[system]` table, `config` and `[potential]`.
    pub fn apply(
        self,
        system: &mut SystemParams,
        config: &mut Option<PathBuf>,
        potential: &mut PotentialSpec,
    ) {
        set_config(config, self.config);
        self.n.inspect(|&v| system.n = v);
        self.phi.inspect(|&v| system.phi = v);
        self.seed.inspect(|&v| system.seed = v);
        if let Some(kind) = self.potential {
            *potential = PotentialSpec::new(kind, potential.k());
        }
    }
}

/// `--config` overrides the spec's data file; run.toml must work from any directory, so the
/// data file's absolute path is recorded.
pub fn set_config(config: &mut Option<PathBuf>, flag: Option<PathBuf>) {
    if flag.is_some() {
        *config = flag;
    }
    if let Some(abs) = config.as_ref().and_then(|c| std::path::absolute(c).ok()) {
        *config = Some(abs);
    }
}

/// What a fresh run of `jamflow CMD` into `dir` says first: that it runs on the built-in
/// defaults (no `spec`, or a spec file that sets no key; unless `quiet`), and a warning when
/// its estimated output, `bytes`, exceeds the free disk space there.
pub fn before_run(
    cmd: &str,
    dir: &std::path::Path,
    spec: Option<&std::path::Path>,
    quiet: bool,
    bytes: f64,
) {
    if !quiet {
        match spec {
            None => eprintln!("{}", defaults_notice(cmd, dir)),
            Some(p) if sets_no_key(p) => eprintln!(
                "{} sets no key: every value no flag sets is jamflow's built-in default (listed \
                 by `jamflow {cmd} --help`); {} will hold every value used",
                p.display(),
                dir.join(jamflow::run::layout::SPEC).display()
            ),
            Some(_) => {}
        }
    }
    if let Some(w) = jamflow::run::disk_warning(dir, bytes) {
        eprintln!("warning: {w}");
    }
}

/// True if the TOML file at `path` parses and holds no key at all (an empty spec).
fn sets_no_key(path: &std::path::Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .is_some_and(|t| t.is_empty())
}

/// The first line of a run of `jamflow CMD` without `--spec`: which values it runs with, and
/// where to see and override them.
pub fn defaults_notice(cmd: &str, dir: &std::path::Path) -> String {
    format!(
        "no --spec given: the keys no flag sets take jamflow's built-in defaults (listed by \
         `jamflow {cmd} --help`; override them with flags or a --spec file); {} will hold \
         every value used",
        dir.join(jamflow::run::layout::SPEC).display()
    )
}
