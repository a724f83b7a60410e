//! `jamflow export-lammps`: a LAMMPS job directory of the same AQS protocol.

use clap::Args;
use jamflow::minimize::MinimizerKind;
use jamflow::potential::{PotentialKind, PotentialSpec};
use jamflow::run::spec::AqsSpec;
use std::path::PathBuf;

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct ExportLammpsArgs {
    /// Start from this LAMMPS data file instead of a random configuration.
    #[arg(long, conflicts_with_all = ["n", "phi", "seed"])]
    pub config: Option<PathBuf>,
    /// Number of discs.
    #[arg(long, default_value_t = 900)]
    pub n: usize,
    /// Packing fraction.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.86)]
    pub phi: f64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Strain steps.
    #[arg(long, default_value_t = 2000)]
    pub steps: u64,
    /// Strain step.
    #[arg(long, allow_hyphen_values = true, default_value_t = 5e-5)]
    pub dgamma: f64,
    /// Force tolerance |F|_2.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-12)]
    pub ftol: f64,
    /// Minimizer.
    #[arg(long, value_enum, default_value_t = MinimizerKind::Cg)]
    pub minimizer: MinimizerKind,
    /// Pair potential (k = 1): `harmonic/cut`, or `lepton` for hertzian.
    #[arg(long, value_enum, default_value_t = PotentialKind::Harmonic)]
    pub potential: PotentialKind,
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
    jamflow::run::lammps::export_aqs_job(&spec, &a.out, a.force)?;
    eprintln!(
        "wrote {}: run it with `cd {} && mpirun -np 4 lmp -in job.in` (or `lmp -in job.in`)",
        a.out.display(),
        a.out.display()
    );
    Ok(())
}
