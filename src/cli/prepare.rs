//! `jamflow prepare`: random discs at phi, minimized, written as a LAMMPS data file.

use super::help;
use clap::Args;
use jamflow::minimize::{MinimizeParams, MinimizerKind};
use jamflow::potential::{PotentialKind, PotentialSpec};
use jamflow::protocol::prepare::SystemParams;
use std::path::PathBuf;

fn sys() -> SystemParams {
    SystemParams::default()
}

fn min() -> MinimizeParams {
    MinimizeParams::default()
}

#[derive(Args)]
#[command(allow_negative_numbers = true, after_help = help::examples(&[
    ("jamflow prepare --out init.data", "N = 900, phi = 0.86, seed 1"),
    ("jamflow prepare --n 256 --phi 0.9 --seed 2 --out small.data", "another state point"),
    ("jamflow prepare --out init.data && jamflow aqs --config init.data", "then shear it"),
]))]
pub struct PrepareArgs {
    #[arg(long, default_value_t = sys().n, help = help::ranged("Number of discs N, half small (d = 1), half large (d = 1.4)", "discs", "even, >= 2"))]
    pub n: usize,
    #[arg(long, allow_hyphen_values = true, default_value_t = sys().phi, help = help::ranged(
        "Packing fraction phi = sum pi r^2 / L^2", "1", &format!("(0, {}]", jamflow::protocol::prepare::MAX_PHI)))]
    pub phi: f64,
    #[arg(long, default_value_t = sys().seed, help = help::ranged("Seed of the position stream (ChaCha8)", "1", "any u64"))]
    pub seed: u64,
    /// Minimizer for the quench.
    #[arg(long, value_enum, default_value_t = min().minimizer)]
    pub minimizer: MinimizerKind,
    #[arg(long, allow_hyphen_values = true, hide_default_value = true, default_value_t = min().ftol,
        help = help::opt("Force tolerance on |F|_2 of the quench", "k d", "> 0", min().ftol))]
    pub ftol: f64,
    /// Pair potential of the quench (k = 1).
    #[arg(long, value_enum, default_value_t = PotentialKind::Harmonic)]
    pub potential: PotentialKind,
    /// Output data file (LAMMPS, atom_style atomic).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs the command.
pub fn run(a: PrepareArgs) -> anyhow::Result<()> {
    let params = MinimizeParams {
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
