//! Project tasks: `cargo xtask bench` (and, as they land, `validate`, `reference`).

mod bench;
mod lammps;
mod md;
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
    /// Compare jamflow with LAMMPS on the same inputs (tiers T0-T5, T8).
    Validate(validate::ValidateArgs),
    /// Regenerate the committed LAMMPS reference data (resumable; two LAMMPS runs at a time).
    Reference,
    /// MD microseconds per step, jamflow vs LAMMPS `lmp` on the same deck (N = 900, 2500).
    BenchMd {
        /// Steps timed per case.
        #[arg(long, default_value_t = 2000)]
        steps: u64,
    },
    /// Regenerate the committed LAMMPS side of T7 (walled MD flow curve) in reference/t7/.
    ReferenceMd,
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().task {
        Task::Bench(a) => bench::run(a),
        Task::Validate(a) => validate::run(a),
        Task::Reference => t4::reference(&lammps::python()?),
        Task::BenchMd { steps } => {
            lammps::python()?;
            md::bench_md_report(&[900, 2500], steps)
        }
        Task::ReferenceMd => md::t7_reference(
            &lammps::python()?,
            &lammps::root().join("reference/t7"),
            false,
        ),
    }
}
