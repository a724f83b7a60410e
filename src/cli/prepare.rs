//! `jamflow prepare`: random discs at phi, minimized, written as a LAMMPS data file.

use clap::Args;
use jamflow::minimize::MinimizerKind;
use jamflow::potential::{PotentialKind, PotentialSpec};
use std::path::PathBuf;

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct PrepareArgs {
    /// Number of discs (even; half small, half large).
    #[arg(long, default_value_t = 900)]
    pub n: usize,
    /// Packing fraction.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.86)]
    pub phi: f64,
    /// Seed of the position stream.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Minimizer for the quench.
    #[arg(long, value_enum, default_value_t = MinimizerKind::Cg)]
    pub minimizer: MinimizerKind,
    /// Force tolerance |F|_2 of the quench.
    #[arg(long, allow_hyphen_values = true, default_value_t = 1e-12)]
    pub ftol: f64,
    /// Pair potential of the quench (k = 1).
    #[arg(long, value_enum, default_value_t = PotentialKind::Harmonic)]
    pub potential: PotentialKind,
    /// Output data file.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs the command.
pub fn run(a: PrepareArgs) -> anyhow::Result<()> {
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
