//! Random discs at a packing fraction, quenched to an inherent state.

use crate::cell::Cell;
use crate::error::{Error, Result};
use crate::state::{disc_area, Species, State};
use crate::vec2::Vec2;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

/// Largest packing fraction accepted. Harmonic discs can be compressed past phi = 1, but
/// beyond 1.2 typical overlaps exceed a fifth of a diameter, far outside the paper's range
/// (0.84 to 1.0) and the range the engine is validated on.
pub const MAX_PHI: f64 = 1.2;

/// How to make a configuration from scratch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SystemParams {
    /// Number of discs N (even: N/2 small, N/2 large).
    pub n: usize,
    /// Packing fraction phi = sum pi r^2 / L^2.
    pub phi: f64,
    /// Seed of the ChaCha8 stream that places the discs.
    pub seed: u64,
}

impl Default for SystemParams {
    fn default() -> Self {
        SystemParams {
            n: 900,
            phi: 0.86,
            seed: 1,
        }
    }
}

impl SystemParams {
    /// Checks ranges; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        if self.n < 2 || !self.n.is_multiple_of(2) {
            return Err(Error::invalid(
                &format!("{prefix}n"),
                self.n,
                "N must be even and at least 2 (a 50:50 mixture)",
            ));
        }
        if !(self.phi.is_finite() && self.phi > 0.0 && self.phi <= MAX_PHI) {
            return Err(Error::invalid(
                &format!("{prefix}phi"),
                self.phi,
                &format!("the packing fraction must lie in (0, {MAX_PHI}]"),
            ));
        }
        Ok(())
    }

    /// Side of the square box at this N and phi, L = sqrt(sum pi r^2 / phi).
    pub fn box_length(&self) -> f64 {
        (disc_area(self.n) / self.phi).sqrt()
    }
}

/// N discs at uniformly random positions in a square box at packing fraction phi, drawn from
/// a ChaCha8 stream seeded with `seed` (portable across platforms and crate versions). Discs
/// 0..N/2 are small, N/2..N large.
pub fn random_state(n: usize, phi: f64, seed: u64) -> Result<State> {
    let p = SystemParams { n, phi, seed };
    p.validate("")?;
    let l = p.box_length();
    let cell = Cell::new(l, l, 0.0)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let pos = (0..n)
        .map(|_| {
            let x = rng.random::<f64>() * l;
            let y = rng.random::<f64>() * l;
            Vec2::new(x, y)
        })
        .collect();
    let species = (0..n)
        .map(|i| {
            if i < n / 2 {
                Species::Small
            } else {
                Species::Large
            }
        })
        .collect();
    State::new(cell, pos, species)
}

/// Random discs at `phi`, quenched with `params` to an inherent state (|F|_2 <= ftol) of
/// harmonic contacts (the paper's). Returns the minimized state and what the minimizer did.
pub fn prepare(
    n: usize,
    phi: f64,
    seed: u64,
    params: crate::minimize::MinimizeParams,
) -> Result<(State, crate::minimize::Outcome)> {
    prepare_with(n, phi, seed, params, crate::potential::Harmonic::default())
}

/// [`prepare`], quenched to an inherent state of the pair potential `potential`.
pub fn prepare_with<P: crate::potential::PairPotential>(
    n: usize,
    phi: f64,
    seed: u64,
    params: crate::minimize::MinimizeParams,
    potential: P,
) -> Result<(State, crate::minimize::Outcome)> {
    params.validate("")?;
    let state = random_state(n, phi, seed)?;
    let mut sys =
        crate::system::System::new(state, potential, crate::neighbor::NeighborParams::default());
    let out = crate::minimize::Minimizer::new(params.for_quench()).minimize(&mut sys);
    Ok((sys.state, out))
}
