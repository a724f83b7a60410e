//! The MD protocol's parameters, the contact time that sets its time step, and its output
//! intervals.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Boundary conditions of an MD run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Boundary {
    /// Rough walls of frozen discs at both y-ends, periodic in x (the paper's MD).
    Walls,
    /// Lees-Edwards periodic box with the tilt advanced at gamma_dot (the AQS boundaries).
    LeesEdwards,
}

/// What a disc does in a walled run; its index is the LAMMPS wall group
/// ([`crate::io::lammps::sphere_type`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Role {
    /// Integrated with velocity Verlet.
    Mobile,
    /// Frozen, at rest.
    BottomWall,
    /// Frozen, moving at V in x.
    TopWall,
}

/// The MD protocol's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MdParams {
    /// Walls (the paper) or Lees-Edwards.
    pub boundary: Boundary,
    /// Nominal strain rate gamma_dot, in 1/time (time unit sqrt(m/k)); V = gamma_dot * gap.
    pub strain_rate: f64,
    /// Number of timesteps.
    pub steps: u64,
    /// Timestep, in sqrt(m/k); unset means [`default_timestep`] (t_c / 50).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Damping coefficient b of eq. (2), in sqrt(m k) (the paper: 1).
    pub damping: f64,
    /// Mass of every disc, in m (1 by default, both species).
    pub mass: f64,
}

impl Default for MdParams {
    fn default() -> Self {
        MdParams {
            boundary: Boundary::Walls,
            strain_rate: 1e-3,
            steps: 10_000,
            dt: None,
            damping: 1.0,
            mass: 1.0,
        }
    }
}

/// Contact time t_c = pi sqrt(m / (2 k_c)) of two discs of mass `mass` joined by a contact
/// of stiffness `stiffness` = k_c = V'' (on the reduced mass m/2), in sqrt(m/k): half a
/// period of the linearized contact. For the harmonic potential k_c = 2k, so
/// t_c = (pi/2) sqrt(m/k); for a nonlinear one k_c is
/// [`crate::potential::PairPotential::contact_stiffness`], the stiffness at the reference overlap.
pub fn contact_time(mass: f64, stiffness: f64) -> f64 {
    std::f64::consts::PI * (mass / (2.0 * stiffness)).sqrt()
}

/// The default timestep t_c / 50 (0.0314 for harmonic contacts at m = k = 1).
pub fn default_timestep(mass: f64, stiffness: f64) -> f64 {
    contact_time(mass, stiffness) / 50.0
}

impl MdParams {
    /// The timestep in use, for contacts of stiffness `stiffness`
    /// ([`crate::potential::PairPotential::contact_stiffness`]).
    pub fn timestep(&self, stiffness: f64) -> f64 {
        self.dt
            .unwrap_or_else(|| default_timestep(self.mass, stiffness))
    }

    /// Checks ranges, the timestep against the contact time of contacts of stiffness
    /// `stiffness`; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str, stiffness: f64) -> Result<()> {
        let f = |k: &str| format!("{prefix}{k}");
        if !(self.strain_rate.is_finite() && self.strain_rate >= 0.0 && self.strain_rate <= 0.1) {
            return Err(Error::invalid(
                &f("strain_rate"),
                self.strain_rate,
                "the strain rate must lie in [0, 0.1] (the paper: 1e-5 to 1e-2)",
            ));
        }
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return Err(Error::invalid(&f("mass"), self.mass, "must be positive"));
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err(Error::invalid(&f("damping"), self.damping, "must be >= 0"));
        }
        if let Some(dt) = self.dt {
            let tc = contact_time(self.mass, stiffness);
            if !(dt.is_finite() && dt > 0.0 && dt <= tc / 10.0) {
                return Err(Error::invalid(
                    &f("dt"),
                    dt,
                    &format!(
                        "the timestep must be positive and resolve a contact (<= t_c/10 = {:.4})",
                        tc / 10.0
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Output intervals of an MD run, in timesteps.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MdOutputParams {
    /// Steps averaged into one row of observables.csv and profile.csv.
    pub sample_every: u64,
    /// Steps between position snapshots (0: never).
    pub snapshot_every: u64,
    /// Steps between checkpoints (a multiple of `sample_every`; 0: only at the end).
    pub checkpoint_every: u64,
    /// Bins of the velocity profile v_x(y) across the gap (walls) or the box (Lees-Edwards).
    pub profile_bins: usize,
}

impl Default for MdOutputParams {
    fn default() -> Self {
        MdOutputParams {
            sample_every: 100,
            snapshot_every: 1000,
            checkpoint_every: 10_000,
            profile_bins: 24,
        }
    }
}

impl MdOutputParams {
    /// Checks ranges; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        if self.sample_every == 0 {
            return Err(Error::invalid(
                &format!("{prefix}sample_every"),
                0,
                "must be >= 1",
            ));
        }
        if !self.checkpoint_every.is_multiple_of(self.sample_every) {
            return Err(Error::invalid(
                &format!("{prefix}checkpoint_every"),
                self.checkpoint_every,
                "must be a multiple of sample_every (checkpoints fall between averaging windows)",
            ));
        }
        if !(1..=10_000).contains(&self.profile_bins) {
            return Err(Error::invalid(
                &format!("{prefix}profile_bins"),
                self.profile_bins,
                "must lie in 1..=10000",
            ));
        }
        Ok(())
    }
}
