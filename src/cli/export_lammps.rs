//! `jamflow export-lammps`: a LAMMPS job directory of the same AQS protocol.

use super::help;
use clap::Args;
use jamflow::minimize::MinimizerKind;
use jamflow::potential::{PotentialKind, PotentialSpec};
use jamflow::run::lammps::ExportStart;
use jamflow::run::spec::AqsSpec;
use std::path::PathBuf;

fn d() -> AqsSpec {
    AqsSpec::default()
}

#[derive(Args)]
#[command(allow_negative_numbers = true, after_help = help::examples(&[
    ("jamflow export-lammps --out job", "the default AQS run, as a LAMMPS job"),
    ("jamflow export-lammps --n 2500 --steps 20000 --out big", "a bigger one, for a cluster"),
    ("cd job && mpiexec -np 2 lmp -in job.in", "run it"),
]))]
pub struct ExportLammpsArgs {
    /// Start from this LAMMPS data file instead of a random configuration.
    #[arg(long, conflicts_with_all = ["n", "phi", "seed"])]
    pub config: Option<PathBuf>,
    #[arg(long, default_value_t = d().system.n, help = help::ranged("Number of discs N", "discs", "even, >= 2"))]
    pub n: usize,
    #[arg(long, allow_hyphen_values = true, default_value_t = d().system.phi, help = help::ranged(
        "Packing fraction phi", "1", &format!("(0, {}]", jamflow::protocol::prepare::MAX_PHI)))]
    pub phi: f64,
    #[arg(long, default_value_t = d().system.seed, help = help::ranged("Seed of the random configuration", "1", "any u64"))]
    pub seed: u64,
    #[arg(long, default_value_t = d().aqs.steps, help = help::ranged("Strain steps", "steps", ">= 0"))]
    pub steps: u64,
    #[arg(long, allow_hyphen_values = true, hide_default_value = true, default_value_t = d().aqs.dgamma,
        help = help::opt("Strain step Delta gamma", "strain", "(0, 1e-2]", d().aqs.dgamma))]
    pub dgamma: f64,
    #[arg(long, allow_hyphen_values = true, hide_default_value = true, default_value_t = d().minimize.ftol,
        help = help::opt("Force tolerance on |F|_2", "k d", "> 0", d().minimize.ftol))]
    pub ftol: f64,
    /// Minimizer.
    #[arg(long, value_enum, default_value_t = d().minimize.minimizer)]
    pub minimizer: MinimizerKind,
    /// Pair potential (k = 1): `harmonic/cut`, or `lepton` for hertzian.
    #[arg(long, value_enum, default_value_t = PotentialKind::Harmonic)]
    pub potential: PotentialKind,
    /// The configuration start.data holds.
    #[arg(long, value_enum, default_value_t = ExportStart::Minimized)]
    pub start: ExportStart,
    /// Job directory to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Overwrite an existing directory.
    #[arg(long)]
    pub force: bool,
}

/// Runs the command.
pub fn run(a: ExportLammpsArgs) -> anyhow::Result<()> {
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
    jamflow::run::lammps::export_aqs_job(&spec, &a.out, a.force, a.start)?;
    eprintln!(
        "wrote {}: run it with `cd {} && mpiexec -np 2 lmp -in job.in` (or `lmp -in job.in`)",
        a.out.display(),
        a.out.display()
    );
    Ok(())
}
