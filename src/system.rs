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
        self.evaluate_forces();
        self.force_evals += 1;
    }

    /// Energy, forces and virial of the current list and positions into `eval` (uncounted).
    fn evaluate_forces(&mut self) {
        evaluate(
            &self.state.pos,
            &self.state.radius,
            &self.state.cell,
            &self.neighbors,
            &self.potential,
            &mut self.eval,
        );
    }

    /// Sorts the discs along the Hilbert curve for locality ([`crate::neighbor::hilbert_order`];
    /// each keeps its atom id), rebuilds the list and evaluates again (not counted in
    /// `force_evals`: it is the same configuration). Returns the order applied: disc
    /// `order[k]` became disc k. Only at a safe point: a per-disc vector held elsewhere must be
    /// permuted with it, and a Hessian factor (whose DOFs follow the disc order) computed anew.
    pub fn sort_discs(&mut self) -> Vec<u32> {
        let order = crate::neighbor::hilbert_order(&self.state);
        self.state.permute(&order);
        self.neighbors.build(&mut self.state);
        self.evaluate_forces();
        order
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
    ///
    /// One factorization, of the shifted Hessian of [`crate::hessian::shifted`], left in
    /// `cache` (invalid where it failed): the Newton minimizer starts the next strain step
    /// with it, so it serves three times. Also returns the non-affine velocity v = H^+ Xi
    /// (empty where H is not positive definite), the linear-response predictor of the next
    /// strain step. A pure function of the state: a resume recomputes the same bits.
    pub fn elastic_response(
        &self,
        cache: &mut crate::hessian::FactorCache,
        eigenvalue: bool,
    ) -> (crate::hessian::Response, Vec<Vec2>) {
        use crate::hessian::{affine_force, assemble_shifted, born_modulus, Response};
        let rattler = crate::contacts::rattlers(self.state.len(), &self.contacts());
        let active: Vec<bool> = rattler.iter().map(|&r| !r).collect();
        let s = &self.state;
        let t = std::time::Instant::now();
        let h = assemble_shifted(
            &s.pos,
            &s.radius,
            &s.cell,
            &self.neighbors,
            &self.potential,
            &rattler,
            false, // rattlers decoupled: G and the eigenvalue are the rattler-free network's
        );
        cache.profile.assembly += t.elapsed().as_secs_f64();
        if cache.factorize(&h).is_err() {
            return (Response::UNDEFINED, Vec::new());
        }
        let (pos, rad, cell, nb, pot) =
            (&s.pos, &s.radius, &s.cell, &self.neighbors, &self.potential);
        let xi = affine_force(pos, rad, cell, nb, pot, &active);
        let u = cache.solve(&xi);
        let born = born_modulus(pos, rad, cell, nb, pot, &active);
        let relaxation = crate::vec2::field_dot(&xi, &u) / cell.area();
        let lowest_eigenvalue = if eigenvalue {
            let t = std::time::Instant::now();
            let (lam, it) =
                crate::hessian::eigen::lowest_nontrivial_eigenvalue_from(cache, Some(&u));
            cache.profile.solves += t.elapsed().as_secs_f64();
            cache.profile.solve_count += it as u64;
            lam
        } else {
            f64::NAN
        };
        (
            Response {
                born_modulus: born,
                shear_modulus: born - relaxation,
                lowest_eigenvalue,
            },
            u,
        )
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hessian::{shear_modulus, FactorCache};
    use crate::minimize::{MinimizeParams, Minimizer};
    use crate::neighbor::NeighborParams;
    use crate::potential::Harmonic;
    use crate::protocol::prepare::random_state;

    /// The per-step G of `elastic_response` (from the shifted all-disc factor the Newton
    /// minimizer reuses) is the rattler-free network's G of `hessian::shear_modulus`: the
    /// rattler blocks are decoupled. Both are Xi^T H^+ Xi / A on the same network; the
    /// 1e-12 k diagonal shift of the shifted matrix moves it by 1e-12 |H^+ Xi|^2 / A, 8e-9
    /// relative in the N = 400 case, so the tolerance is 1e-7. Coupling the rattlers'
    /// contacts into the factor at the minimum moves G by 8e-6 relative in the N = 256 case
    /// (it fails this test), up to 1e-3 at N = 900.
    #[test]
    fn the_per_step_modulus_is_the_rattler_free_networks() {
        for (n, phi, seed) in [(256, 0.86, 3), (400, 0.9, 8)] {
            let st = random_state(n, phi, seed).unwrap();
            let mut sys = System::new(st, Harmonic::default(), NeighborParams::default());
            assert!(Minimizer::new(MinimizeParams::default())
                .minimize(&mut sys)
                .converged());
            let rattler = crate::contacts::rattlers(n, &sys.contacts());
            assert!(rattler.iter().any(|&r| r), "the case needs rattlers");
            let active: Vec<bool> = rattler.iter().map(|&r| !r).collect();
            let s = &sys.state;
            let g = shear_modulus(
                &s.pos,
                &s.radius,
                &s.cell,
                &sys.neighbors,
                &sys.potential,
                &active,
                &mut FactorCache::new(),
            )
            .unwrap()
            .g;
            let r = sys.elastic_response(&mut FactorCache::new(), false).0;
            let rel = (r.shear_modulus - g).abs() / g.abs();
            assert!(rel < 1e-7, "N={n}: G {} vs {g}: {rel:e}", r.shear_modulus);
        }
    }
}
