//! The fast path: conjugate gradients preconditioned with a sparse Cholesky factorization of
//! the contact-network Hessian, kept between strain steps and refreshed when it goes stale.
//!
//! With M = H exactly and a quadratic energy, the first line search along M^-1 F is the
//! Newton step (trial step 1, accepted at once): one force evaluation. Near jamming an AQS
//! step of 5e-5 also opens and closes contacts, a low-rank change of H, which preconditioned
//! CG absorbs in a few more iterations where plain CG needs thousands. The factorization of
//! an earlier minimum serves as M for later steps until convergence slows.
//!
//! When M cannot be refreshed (the Hessian at the current point is not positive definite,
//! as at a plastic instability) or the iteration cap is hit, the state is restored to where
//! the minimization began and the plain minimizer (CG or FIRE) runs from there, exactly as
//! without the fast path.

use super::cg::line_search;
use super::{MinimizeParams, Outcome, StopReason};
use crate::contacts::rattlers;
use crate::hessian::{assemble_on_neighbors, FactorCache};
use crate::potential::PairPotential;
use crate::state::State;
use crate::system::System;
use crate::vec2::{field_dot, Vec2};
use serde::{Deserialize, Serialize};

/// Fast-path settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NewtonParams {
    /// Use the Hessian-preconditioned fast path before the plain minimizer.
    pub enabled: bool,
    /// Preconditioned iterations before giving up on the fast path.
    pub max_iterations: u64,
    /// Refresh the factorization every this many iterations within one minimization.
    pub refresh_every: u64,
    /// Line-search acceptance |phi'(a)| <= eta |phi'(0)|: looser than plain CG's 0.1, since
    /// with a Hessian preconditioner the trial step 1 is nearly exact.
    pub line_eta: f64,
}

impl Default for NewtonParams {
    fn default() -> Self {
        NewtonParams {
            // off until it wins at every N: at N = 900 it halves the median step time, at
            // N = 2500 it mostly falls back (README, Performance)
            enabled: false,
            max_iterations: 40,
            refresh_every: 8,
            line_eta: 0.5,
        }
    }
}

/// What the fast path keeps between minimizations.
#[derive(Debug)]
pub(super) struct NewtonScratch {
    solver: FactorCache,
    /// Non-rattlers of the factorized Hessian.
    active: Vec<bool>,
    /// The factorization exists and may be reused.
    valid: bool,
    /// The state when the minimization began, to fall back from.
    start: Option<State>,
    h: Vec<Vec2>,
    z: Vec<Vec2>,
    g_old: Vec<Vec2>,
    /// Factorizations done so far.
    pub factorizations: u64,
}

impl Default for NewtonScratch {
    fn default() -> Self {
        NewtonScratch {
            // supernodal: about 2x faster than simplicial at N = 900 (same bits on one CPU)
            solver: FactorCache::with_factorization(crate::hessian::Factorization::Supernodal),
            active: Vec::new(),
            valid: false,
            start: None,
            h: Vec::new(),
            z: Vec::new(),
            g_old: Vec::new(),
            factorizations: 0,
        }
    }
}

impl NewtonScratch {
    /// Drops the kept factorization (the next call refactorizes from its own state). AQS
    /// calls this at every checkpoint so that a resumed run repeats the same arithmetic.
    pub(super) fn forget(&mut self) {
        self.valid = false;
    }

    /// Assembles and factorizes the Hessian of the current configuration.
    fn refresh<P: PairPotential>(&mut self, sys: &System<P>) -> bool {
        let st = &sys.state;
        self.active = rattlers(st.len(), &sys.contacts())
            .iter()
            .map(|r| !r)
            .collect();
        let h = assemble_on_neighbors(
            &st.pos,
            &st.radius,
            &st.cell,
            &sys.neighbors,
            &sys.potential,
            &self.active,
        );
        self.factorizations += 1;
        self.valid = h.dim() > 0 && self.solver.factorize(&h).is_ok();
        self.valid
    }

    /// z = M^-1 F: the Cholesky solve on the network, F / k_contact on rattlers.
    fn precondition(&mut self, forces: &[Vec2], k_contact: f64) {
        self.z = self.solver.solve(forces);
        for (i, z) in self.z.iter_mut().enumerate() {
            if !self.active[i] {
                *z = forces[i] * (1.0 / k_contact);
            }
        }
    }
}

/// Tries to reach |F|_2 <= ftol by Hessian-preconditioned CG. Returns the outcome if it
/// converged; otherwise restores the starting state and returns None.
pub(super) fn minimize<P: PairPotential>(
    sys: &mut System<P>,
    params: &MinimizeParams,
    s: &mut NewtonScratch,
    start_evals: u64,
) -> Option<Outcome> {
    let p = &params.newton;
    let ftol2 = params.ftol * params.ftol;
    let f2 = field_dot(&sys.eval.forces, &sys.eval.forces);
    let done = |iterations, f2: f64| Outcome {
        iterations,
        force_evals: 0,
        residual: f2.sqrt(),
        stop: StopReason::ForceTolerance,
    };
    if f2 <= ftol2 {
        return Some(done(0, f2));
    }
    match &mut s.start {
        Some(st) => st.clone_from(&sys.state),
        None => s.start = Some(sys.state.clone()),
    }
    let kc = sys.potential.contact_stiffness();
    let active_now: Vec<bool> = rattlers(sys.state.len(), &sys.contacts())
        .iter()
        .map(|r| !r)
        .collect();
    if (!s.valid || active_now != s.active) && !s.refresh(sys) {
        return give_up(sys, s);
    }
    s.precondition(&sys.eval.forces, kc);
    s.h.clone_from(&s.z);
    let mut zf = field_dot(&s.z, &sys.eval.forces);
    let mut fh = zf;
    let mut alpha = 1.0;
    let mut failed = false;
    for iter in 1..=p.max_iterations {
        let hmax = s.h.iter().map(|x| x.max_abs()).fold(0.0, f64::max);
        let amax = params.dmax / hmax;
        s.g_old.clone_from(&sys.eval.forces);
        // with a good preconditioner the natural trial step is 1 (Newton)
        let ok = line_search(sys, &s.h, fh, amax.min(1.0), amax, &mut alpha, p.line_eta);
        let f2_new = field_dot(&sys.eval.forces, &sys.eval.forces);
        if f2_new <= ftol2 {
            return Some(done(iter, f2_new));
        }
        if !f2_new.is_finite() || sys.force_evals - start_evals >= params.max_evaluations {
            return give_up(sys, s);
        }
        if !ok && failed {
            return give_up(sys, s);
        }
        failed = !ok;
        let refresh = iter % p.refresh_every == 0;
        if refresh && !s.refresh(sys) {
            return give_up(sys, s);
        }
        s.precondition(&sys.eval.forces, kc);
        let zf_new = field_dot(&s.z, &sys.eval.forces);
        let zg = field_dot(&s.z, &s.g_old);
        let beta = if ok && !refresh {
            ((zf_new - zg) / zf).max(0.0)
        } else {
            0.0
        };
        for (h, z) in s.h.iter_mut().zip(&s.z) {
            *h = *z + *h * beta;
        }
        fh = field_dot(&sys.eval.forces, &s.h);
        if fh <= 0.0 {
            s.h.clone_from(&s.z);
            fh = zf_new;
        }
        zf = zf_new;
    }
    give_up(sys, s)
}

fn give_up<P: PairPotential>(sys: &mut System<P>, s: &mut NewtonScratch) -> Option<Outcome> {
    s.valid = false;
    if let Some(st) = &s.start {
        if sys.state != *st {
            sys.state.clone_from(st);
            sys.compute();
        }
    }
    None
}
