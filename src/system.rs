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

    /// An upper bound on the pressure p, in k, of every configuration of this box with energy
    /// at most `energy` (k d^2): p = sum_c f_c r_c / (2A) <= r_max F(E, 3N) / (2A), with
    /// r_max = 2 max R the longest contact and F the potential's Holder bound
    /// ([`PairPotential::force_sum_bound`]) over at most 3N contacts. Discs whose overlaps are
    /// small against their radii have a planar contact graph, on the torus of the periodic
    /// box too, so at most 3N contacts (Euler); the overlaps are below (E/k)^(1/2) (harmonic),
    /// so the count holds wherever the bound is small enough to use.
    pub fn pressure_bound(&self, energy: f64) -> f64 {
        self.pressure_bound_constants().of(&self.potential, energy)
    }

    /// The box's constants of [`System::pressure_bound`], for a caller that asks it every
    /// iteration of a minimization, in which radii and box stay fixed.
    pub(crate) fn pressure_bound_constants(&self) -> PressureBound {
        PressureBound {
            r_max: 2.0 * self.state.radius.iter().copied().fold(0.0, f64::max),
            contacts: 3.0 * self.state.len() as f64,
            two_area: 2.0 * self.state.cell.area(),
        }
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

/// The constants of [`System::pressure_bound`] for one box: r_max = 2 max R (d), the
/// contact count 3N, and 2A (d^2).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PressureBound {
    r_max: f64,
    contacts: f64,
    two_area: f64,
}

impl PressureBound {
    /// The bound r_max F(E, 3N) / (2A) at energy `energy` (k d^2), in k.
    pub(crate) fn of<P: PairPotential>(&self, potential: &P, energy: f64) -> f64 {
        self.r_max * potential.force_sum_bound(energy, self.contacts) / self.two_area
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

    /// A triangular lattice of equal discs compressed by a uniform overlap h: every disc has
    /// 6 contacts (3N in all, the bound's count), all of length 2R - h, so the bound
    /// p <= 2R sum f / (2A) is attained up to its factor r_max / r = 2R / (2R - h).
    #[test]
    fn the_pressure_bound_is_tight_on_a_compressed_triangular_lattice() {
        use crate::cell::Cell;
        use crate::state::{Species, State};
        use crate::vec2::Vec2;
        let (nx, ny, h) = (8usize, 8usize, 1e-4);
        let a = 2.0 * Species::Small.radius() - h;
        let cell = Cell::new(nx as f64 * a, ny as f64 * a * 0.75f64.sqrt(), 0.0).unwrap();
        let pos = (0..ny)
            .flat_map(|j| {
                (0..nx).map(move |i| {
                    let shift = if j % 2 == 1 { 0.5 * a } else { 0.0 };
                    Vec2::new(i as f64 * a + shift, j as f64 * a * 0.75f64.sqrt())
                })
            })
            .collect::<Vec<_>>();
        let n = pos.len();
        let st = State::new(cell, pos, vec![Species::Small; n]).unwrap();
        let sys = System::new(st, Harmonic::default(), NeighborParams::default());
        assert_eq!(sys.eval.contacts, 3 * n);
        let p = sys.stress().pressure;
        let bound = sys.pressure_bound(sys.eval.energy);
        let ratio = p / bound;
        let want = a / (2.0 * Species::Small.radius());
        assert!((ratio - want).abs() < 1e-10, "{ratio} vs {want}");
    }

    /// The bound holds at minima of the paper's mixture, from just above phi_c to 0.9, and is
    /// not loose: p / bound is 0.61 at phi = 0.845 (contacts shorter than 1.4 d, fewer than
    /// 3N); the unjammed stop gives that factor away.
    #[test]
    fn the_pressure_bound_holds_at_minima() {
        for (phi, seed) in [(0.845, 1), (0.86, 2), (0.9, 3)] {
            let st = random_state(200, phi, seed).unwrap();
            let mut sys = System::new(st, Harmonic::default(), NeighborParams::default());
            Minimizer::new(MinimizeParams::default()).minimize(&mut sys);
            let (p, b) = (sys.stress().pressure, sys.pressure_bound(sys.eval.energy));
            assert!(p > 0.0 && p <= b, "phi {phi}: p {p:e} bound {b:e}");
            assert!(p > 0.3 * b, "phi {phi}: a loose bound, p / bound {}", p / b);
        }
    }
}
