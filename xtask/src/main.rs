//! Project tasks: `cargo xtask bench` (and, as they land, `validate`, `reference`).

mod bench;
mod lammps;
mod paper;
mod t4;
mod validate;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(about = "jamflow project tasks")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Time force evaluations and AQS steps (medians) at N = 900 and 2500.
    Bench(bench::BenchArgs),
    /// Compare jamflow with LAMMPS on the same inputs (tiers T1-T5).
    Validate(validate::ValidateArgs),
    /// Regenerate the committed LAMMPS reference data (resumable; two LAMMPS runs at a time).
    Reference,
    /// The paper's quasistatic results: AQS runs, analyze, scaling, figures and a report.
    Paper(paper::PaperArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().task {
        Task::Bench(a) => bench::run(a),
        Task::Validate(a) => validate::run(a),
        Task::Reference => t4::reference(&lammps::python()?),
        Task::Paper(a) => paper::run(a),
    }
}
