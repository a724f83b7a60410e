//! Protocols: preparation of inherent states, one-shot evaluation and athermal quasistatic
//! shear.

pub mod aqs;
pub mod instability;
pub mod md;
pub mod prepare;
pub mod walls;

use crate::contacts::contact_stats;
use crate::neighbor::NeighborParams;
use crate::potential::{Harmonic, PairPotential};
use crate::state::State;
use crate::system::System;
use crate::vec2::Vec2;
use serde::Serialize;

/// The scalars of one configuration (`jamflow eval --json`), stresses in k, energy in k d^2.
#[derive(Clone, Debug, Serialize)]
pub struct EvalSummary {
    /// Number of discs.
    pub n: usize,
    /// Packing fraction.
    pub phi: f64,
    /// Box tilt strain.
    pub tilt: f64,
    /// Potential energy E.
    pub energy: f64,
    /// Pressure p = (pxx + pyy)/2.
    pub pressure: f64,
    /// P_xx.
    pub pxx: f64,
    /// P_yy.
    pub pyy: f64,
    /// P_xy (LAMMPS sign).
    pub pxy: f64,
    /// sigma = -P_xy.
    pub shear_stress: f64,
    /// Contacts.
    pub contacts: usize,
    /// z = 2 contacts / N.
    pub z: f64,
    /// z without rattlers.
    pub z_nr: f64,
    /// Rattlers.
    pub rattlers: usize,
    /// |F|_2.
    pub force_norm: f64,
    /// G_Born, G and the lowest non-trivial Hessian eigenvalue, in k (null where the
    /// rattler-free Hessian is not positive definite: not a strict minimum).
    #[serde(flatten)]
    pub response: crate::hessian::Response,
}

/// Everything `jamflow eval` reports.
#[derive(Clone, Debug)]
pub struct EvalReport {
    /// The scalars.
    pub summary: EvalSummary,
    /// Force on each disc (index = id - 1), in k d.
    pub forces: Vec<Vec2>,
    /// LAMMPS ids of the rattlers, ascending.
    pub rattler_ids: Vec<usize>,
}

/// Evaluates one configuration without minimizing (the analog of LAMMPS `run 0`), with
/// harmonic contacts.
pub fn evaluate_state(state: State) -> EvalReport {
    evaluate_state_with(state, Harmonic::default())
}

/// [`evaluate_state`] with the pair potential `potential`.
pub fn evaluate_state_with<P: PairPotential>(state: State, potential: P) -> EvalReport {
    let phi = state.packing_fraction();
    let sys = System::new(state, potential, NeighborParams::default());
    let st = sys.stress();
    let c = contact_stats(sys.state.len(), &sys.contacts());
    EvalReport {
        summary: EvalSummary {
            n: sys.state.len(),
            phi,
            tilt: sys.state.cell.tilt,
            energy: sys.eval.energy,
            pressure: st.pressure,
            pxx: st.pxx,
            pyy: st.pyy,
            pxy: st.pxy,
            shear_stress: st.shear_stress,
            contacts: c.contacts,
            z: c.z,
            z_nr: c.z_nr,
            rattlers: c.rattlers,
            force_norm: sys.eval.force_norm(),
            response: sys
                .elastic_response(&mut crate::hessian::FactorCache::new(), true)
                .0,
        },
        forces: sys.eval.forces.clone(),
        rattler_ids: (0..c.rattler.len())
            .filter(|&i| c.rattler[i])
            .map(|i| i + 1)
            .collect(),
    }
}
