//! Project tasks: `cargo xtask bench`, `validate`, `reference`, `reference-md`.

mod bench;
mod lammps;
mod md;
mod paper;
mod t4;
mod validate;
mod validate_hertzian;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(about = "jamflow project tasks")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Speed: jamflow alone, `--vs-lammps` side by side (AQS and MD, ratios), `--scaling`.
    Bench(bench::BenchArgs),
    /// Compare jamflow with LAMMPS on the same inputs (tiers T0-T8).
    Validate(validate::ValidateArgs),
    /// Regenerate the committed LAMMPS reference data (resumable; two LAMMPS runs at a time).
    Reference,
    /// Regenerate the committed LAMMPS side of T7 (walled MD flow curve) in reference/t7/.
    ReferenceMd,
    /// The paper's quasistatic results: AQS runs, analyze, scaling, figures and a report.
    Paper(paper::PaperArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().task {
        Task::Bench(a) => bench::run(a),
        Task::Validate(a) => validate::run(a),
        Task::Reference => t4::reference(&lammps::python()?),
        Task::ReferenceMd => md::t7_reference(
            &lammps::python()?,
            &lammps::root().join("reference/t7"),
            false,
        ),
        Task::Paper(a) => paper::run(a),
    }
}
