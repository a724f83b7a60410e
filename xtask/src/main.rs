//! Project tasks: `cargo xtask venv`, `validate`, `bench`, `paper`, `reference`,
//! `reference-md`.

mod bench;
mod bench_md;
mod lammps_env;
mod paper;
mod pool;
mod validate;

// bench.rs (kept on another branch) still names the old module paths `crate::lammps` and
// `crate::md::bench_md`; these two aliases keep it building until it says `lammps_env` and
// `bench_md`.
use bench_md as md;
use lammps_env as lammps;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    about = "jamflow project tasks",
    after_help = "The LAMMPS side runs in the project venv .venv/ (PyPI lammps[mpi] and numpy, and \
                  for the round-trip tier TR ovito, ase, pandas and signac). \
                  `cargo xtask venv` makes or updates it and prints its python; validate, \
                  reference and reference-md make it on first use; bench --vs-lammps needs \
                  it made. CI \
                  (.ci/run) calls `cargo xtask venv` before the tests, so that the LAMMPS tests \
                  find .venv/bin/lmp."
)]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Create or update the project venv (.venv: `lammps[mpi]`, numpy, ovito, ase, pandas,
    /// signac) and print its python path.
    ///
    /// Idempotent: a venv that already holds the pinned requirements is left alone, so CI
    /// calls it before every test run.
    Venv,
    /// Speed: jamflow alone, `--vs-lammps` side by side (AQS and MD, ratios), `--scaling`.
    Bench(bench::BenchArgs),
    /// Compare jamflow with LAMMPS on the same inputs (tiers T0-T8, TH, TR).
    Validate(validate::ValidateArgs),
    /// Regenerate the committed LAMMPS reference data (resumable; two LAMMPS runs at a time).
    Reference,
    /// Regenerate the committed LAMMPS side of T7 (walled MD flow curve) in reference/t7/.
    ReferenceMd,
    /// The paper's quasistatic results: AQS runs, analyze, scaling, figures and a report.
    Paper(paper::PaperArgs),
}

/// Exit 75 (jamflow's, EX_TEMPFAIL) after a stop at checkpoints ([`pool::Stopped`]): not a
/// failure, the same command resumes.
fn main() -> std::process::ExitCode {
    match task(Cli::parse().task) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) if pool::is_stopped(&e) => {
            eprintln!("{e:#}");
            std::process::ExitCode::from(jamflow::error::EXIT_STOPPED)
        }
        Err(e) => {
            eprintln!("Error: {e:?}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn task(task: Task) -> anyhow::Result<()> {
    match task {
        Task::Venv => {
            println!("{}", lammps_env::python()?.display());
            Ok(())
        }
        Task::Bench(a) => bench::run(a),
        Task::Validate(a) => validate::run(a),
        Task::Reference => validate::statistics::reference(&lammps_env::python()?),
        Task::ReferenceMd => validate::flow_curve::t7_reference(
            &lammps_env::python()?,
            &lammps_env::root().join("reference/t7"),
            false,
        ),
        Task::Paper(a) => paper::run(a),
    }
}
