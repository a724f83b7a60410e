//! A configuration with its neighbor list, potential and last force evaluation: what the
//! minimizers and protocols step.

use crate::force::{evaluate, Evaluation, Stress};
use crate::neighbor::{NeighborParams, Neighbors};
use crate::potential::PairPotential;
use crate::state::State;
use crate::vec2::Vec2;

/// A state and everything needed to evaluate it. `eval` always describes `state.pos` after
/// [`System::compute`].
#[derive(Clone, Debug)]
pub struct System<P: PairPotential> {
    /// The configuration.
    pub state: State,
    /// Its neighbor list.
    pub neighbors: Neighbors,
    /// The pair potential.
    pub potential: P,
    /// The latest force evaluation.
    pub eval: Evaluation,
    /// Force evaluations so far (the LAMMPS "force evaluations" count).
    pub force_evals: u64,
}

impl<P: PairPotential> System<P> {
    /// Builds the neighbor list and evaluates the forces once.
    pub fn new(mut state: State, potential: P, params: NeighborParams) -> System<P> {
        let mut neighbors = Neighbors::new(params);
        neighbors.build(&mut state);
        let mut s = System {
            state,
            neighbors,
            potential,
            eval: Evaluation::default(),
            force_evals: 0,
        };
        s.compute();
        s
    }

    /// Reassembles a system from a checkpoint without rebuilding the list (which would wrap
    /// the positions and change bits); `eval` stays empty until [`System::compute`].
    pub fn from_parts(state: State, neighbors: Neighbors, potential: P) -> System<P> {
        System {
            state,
            neighbors,
            potential,
            eval: Evaluation::default(),
            force_evals: 0,
        }
    }

    /// Rebuilds the neighbor list if needed, then evaluates energy, forces and virial.
    pub fn compute(&mut self) {
        self.neighbors.update(&mut self.state);
        evaluate(
            &self.state.pos,
            &self.state.radius,
            &self.state.cell,
            &self.neighbors,
            &self.potential,
            &mut self.eval,
        );
        self.force_evals += 1;
    }

    /// Moves every disc by `step * dir[i]` (no evaluation).
    pub fn displace(&mut self, dir: &[Vec2], step: f64) {
        for (p, d) in self.state.pos.iter_mut().zip(dir) {
            *p += *d * step;
        }
    }

    /// Stress of the latest evaluation.
    pub fn stress(&self) -> Stress {
        self.eval.stress(self.state.cell.area())
    }

    /// The elastic response of the current minimum: G_Born, G = G_Born - Xi^T H^+ Xi / A
    /// (Maloney & Lemaitre 2006) and, with `eigenvalue`, the lowest non-trivial Hessian
    /// eigenvalue, over the non-rattlers. NaN where the pinned Hessian is not positive definite
    /// (a saddle, or a floppy cluster the rattler rule misses), so that a column never lies.
    /// `solver` keeps its symbolic analysis between calls. Also returns the non-affine
    /// velocity v = H^+ Xi (empty where H is not positive definite), the linear-response
    /// predictor of the next strain step.
    pub fn elastic_response(
        &self,
        solver: &mut crate::hessian::FactorCache,
        eigenvalue: bool,
    ) -> (crate::hessian::Response, Vec<Vec2>) {
        use crate::hessian::{lowest_nontrivial_eigenvalue, shear_response, Response};
        let rattler = crate::contacts::rattlers(self.state.len(), &self.contacts());
        let active: Vec<bool> = rattler.iter().map(|&r| !r).collect();
        let s = &self.state;
        match shear_response(
            &s.pos,
            &s.radius,
            &s.cell,
            &self.neighbors,
            &self.potential,
            &active,
            solver,
        ) {
            Ok((m, v)) => (
                Response {
                    born_modulus: m.born,
                    shear_modulus: m.g,
                    lowest_eigenvalue: if eigenvalue {
                        lowest_nontrivial_eigenvalue(solver)
                    } else {
                        f64::NAN
                    },
                },
                v,
            ),
            Err(_) => (Response::UNDEFINED, Vec::new()),
        }
    }

    /// The contacts of the current configuration, (i, j) with r_ij < r_c.
    pub fn contacts(&self) -> Vec<[u32; 2]> {
        crate::force::contact_pairs(
            &self.state.pos,
            &self.state.radius,
            &self.state.cell,
            &self.neighbors,
        )
    }
}
