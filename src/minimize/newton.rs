//! The Newton minimizer, the default of AQS: nonlinear conjugate gradients preconditioned
//! with a sparse Cholesky factor of the shifted Hessian ([`crate::hessian::shifted`]), with
//! CG's derivative-only secant line search (trial step 1, the Newton step).
//!
//! * **The factor.** A minimization starts with the factor held by the cache, in AQS the one
//!   of the previous minimum ([`crate::system::System::elastic_response`]). Applied to the
//!   force after the affine shift, its first step is the linear-response predictor
//!   dgamma H^-1 Xi to first order, at no factorization. The factor is refreshed at the
//!   current point only when |F| falls by less than `refactor_ratio` in one iteration or
//!   after `refactor_every` iterations: a factorization costs some 50 to 100 force
//!   evaluations at N = 900 and a solve about 5, so evaluations are traded for
//!   factorizations only when convergence slows.
//! * **The rattlers.** The factor holds each rattler as a block of its own; a solve
//!   eliminates them at the current configuration ([`solve_with_rattlers`]), so that a
//!   rattler's push does not load the network (whose net load would land on the pinned
//!   disc) and a contactless rattler follows its cage. On the benchmark's N = 900 start this
//!   cut the factorizations of 200 steps from 1114 to 687.
//! * **Fallback only at real instabilities.** A failed Cholesky is not taken as an
//!   instability: the factorization is retried on H + sigma I, sigma =
//!   [`INSTABILITY_SHIFT`] times the contact stiffness. That succeeds where the lowest
//!   eigenvalue is above -sigma (a floppy cluster, rounding), and the shifted factor serves.
//!   Negative curvature met at a point inside a step (contacts opening under the predictor
//!   step) is ridden out with the larger [`TRANSIENT_SHIFT`], at most [`TRANSIENT_BUDGET`]
//!   times per minimization: on an elastic step the iterate returns to a definite region
//!   and the unshifted factor takes over. Only past that (an eigenvalue below -sigma
//!   again: a plastic instability, or a point on the way through one) does the fallback
//!   minimizer (CG or FIRE) run, until |F| has fallen by [`FALLBACK_REDUCTION`], and then
//!   Newton tries again: the fallback gets close, Newton finishes.
//! * **Unjammed starts.** From an unjammed minimum (pressure at most
//!   [`crate::observables::events::UNJAMMED_PRESSURE`]: AQS says so per step,
//!   [`super::Minimizer::unjammed_start`]) the overlaps of the sheared state go to zero, not
//!   to a stressed minimum: a zero-residual least-squares problem. The compressed contacts'
//!   transverse terms make the Hessian of the floppy network indefinite, so every step fell
//!   back to CG, which converges linearly (near phi_c about 460 iterations per decade of E).
//!   Refreshed factors are then of the Gauss-Newton matrix
//!   ([`crate::hessian::assemble_gauss_newton`] + [`GAUSS_NEWTON_SHIFT`]), which is
//!   definite, refreshed when E falls by less than [`GAUSS_NEWTON_REFACTOR`] in one
//!   iteration (|F| wanders as contacts open and close), and a fresh factor stalls only when
//!   E does not fall at all. On N = 900, phi = 0.838 it took 10x fewer evaluations and half
//!   the time per step (factorizations dominate). Starts from jammed minima are unchanged.
//! * **Determinism.** Nothing is kept between minimizations except the factor in the cache,
//!   which in AQS is a function of the previous minimum, and the unjammed-start flag, which
//!   AQS sets before each step from the previous minimum's pressure: a resumed run repeats
//!   the same arithmetic whatever the checkpoint interval.

use super::cg::line_search;
use super::{MinimizeParams, MinimizerKind, Outcome, StopReason};
use crate::contacts::rattlers;
use crate::hessian::{
    assemble_gauss_newton, assemble_shifted, solve_with_rattlers, FactorCache, Factorization,
    Ordering, RattlerScratch,
};
use crate::pair::PairView;
use crate::potential::PairPotential;
use crate::system::System;
use crate::vec2::{field_dot, Vec2};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// The shift sigma of the instability test, in units of the contact stiffness: a Cholesky
/// that fails on H but succeeds on H + sigma I sees no eigenvalue below -sigma.
pub const INSTABILITY_SHIFT: f64 = 1e-6;
/// The larger shift, in units of the contact stiffness, that rides out negative curvature
/// met at a point inside a step (at most [`TRANSIENT_BUDGET`] times per minimization).
pub const TRANSIENT_SHIFT: f64 = 1e-3;
/// How many factorizations per minimization may use [`TRANSIENT_SHIFT`].
pub const TRANSIENT_BUDGET: u32 = 2;
/// A fallback phase runs until |F| has fallen by this factor (or to ftol).
pub const FALLBACK_REDUCTION: f64 = 1e-2;
/// Consecutive iterations on fresh factors that cut |F| by less than 2x (from an unjammed
/// start: that do not lower E at all) before the fallback
/// takes over: refactorizing again would not help. It is how the minimizer leaves |F|'s
/// rounding floor (positions of size L carry ulp(L), so |F| cannot fall below about
/// k ulp(L) sqrt(N): 2.3e-12 at N = 10^4, phi = 0.86), where it otherwise refactorized at
/// every iteration up to the iteration cap; there the fallback's line search stops the
/// minimization.
pub const STALL_LIMIT: u32 = 4;

/// The shift of the Gauss-Newton matrix from an unjammed start, in units of the contact
/// stiffness: it bounds the step along the network's softest modes. Measured on N = 900,
/// phi = 0.838 (100 steps from an unjammed minimum): 1e-7 and 1e-6 take 145 and 199 ms a
/// step, 1e-5 to 1e-2 far longer (steps too short), against 242 ms for the Hessian path.
pub const GAUSS_NEWTON_SHIFT: f64 = 1e-7;
/// From an unjammed start the factor is refreshed when the energy falls by less than this
/// factor in one iteration: the contacts that open and close as the overlaps vanish change
/// the matrix, and a factor kept for 20 iterations took 10x longer. 0.2 (5x) took 118 ms a
/// step on the measurement of [`GAUSS_NEWTON_SHIFT`], 0.5 and 0.05 142 and 126 ms.
pub const GAUSS_NEWTON_REFACTOR: f64 = 0.2;

/// Newton-minimizer settings (`[minimize.newton]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NewtonParams {
    /// Refactorize when |F| falls by less than this factor in one iteration (0.1: 10x; from
    /// an unjammed start: when E falls by less than 5x).
    pub refactor_ratio: f64,
    /// Refactorize after this many iterations on one factor.
    pub refactor_every: u64,
    /// Line-search acceptance |phi'(a)| <= eta |phi'(0)|: looser than plain CG's 0.1, since
    /// with a Hessian preconditioner the trial step 1 is nearly exact.
    pub line_eta: f64,
    /// The minimizer of the fallback phases at instabilities: `cg` or `fire`.
    pub fallback: MinimizerKind,
    /// Fill-reducing ordering of the factorization.
    pub ordering: Ordering,
    /// faer's factorization variant.
    pub factorization: Factorization,
    /// Old spelling (before `minimizer = "newton"`): true means `minimizer = "newton"`
    /// with the old `minimizer` as the fallback. Read, never written.
    #[serde(skip_serializing)]
    pub enabled: bool,
    /// Old key, read and ignored: the old path's iteration cap before it gave up (the
    /// minimizer now falls back at instabilities only).
    #[serde(skip_serializing)]
    pub max_iterations: Option<u64>,
    /// Old key: read as `refactor_every`.
    #[serde(skip_serializing)]
    pub refresh_every: Option<u64>,
}

impl Default for NewtonParams {
    fn default() -> Self {
        NewtonParams {
            refactor_ratio: 0.1,
            refactor_every: 20,
            line_eta: 0.5,
            fallback: MinimizerKind::Cg,
            ordering: Ordering::Amd,
            // supernodal: about 2x faster than simplicial at N = 900 (same bits on one CPU)
            factorization: Factorization::Supernodal,
            enabled: false,
            max_iterations: None,
            refresh_every: None,
        }
    }
}

impl NewtonParams {
    /// Checks ranges; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str) -> crate::Result<()> {
        use crate::error::Error;
        let f = |k: &str| format!("{prefix}{k}");
        if !(self.refactor_ratio > 0.0 && self.refactor_ratio < 1.0) {
            return Err(Error::invalid(
                &f("refactor_ratio"),
                self.refactor_ratio,
                "must be in (0, 1)",
            ));
        }
        if self.refactor_every == 0 {
            return Err(Error::invalid(
                &f("refactor_every"),
                0,
                "must be at least 1",
            ));
        }
        if !(self.line_eta > 0.0 && self.line_eta < 1.0) {
            return Err(Error::invalid(
                &f("line_eta"),
                self.line_eta,
                "must be in (0, 1)",
            ));
        }
        if self.fallback == MinimizerKind::Newton {
            return Err(Error::invalid(
                &f("fallback"),
                "newton",
                "the fallback is `cg` or `fire`",
            ));
        }
        Ok(())
    }
}

/// What the Newton minimizer did, summed over its minimizations (for the benchmark).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NewtonStats {
    /// Factorizations attempted within minimizations (the one at each minimum is the
    /// caller's, e.g. AQS's modulus).
    pub factorizations: u64,
    /// Factorizations that needed the instability shift (and passed).
    pub shifted: u64,
    /// Minimizations that ran a fallback phase.
    pub fallbacks: u64,
    /// Force evaluations in fallback phases.
    pub fallback_evals: u64,
    /// Wall time of the fallback phases, in s.
    pub fallback_seconds: f64,
    /// Of the factorizations, those of the Gauss-Newton matrix (from unjammed starts).
    pub gauss_newton: u64,
}

/// Working memory of the Newton minimizer (nothing in it outlives a minimization but the
/// statistics).
#[derive(Debug, Default)]
pub(super) struct NewtonScratch {
    h: Vec<Vec2>,
    z: Vec<Vec2>,
    g_old: Vec<Vec2>,
    rattlers: RattlerScratch,
    pub(super) stats: NewtonStats,
}

/// Factorizes the shifted Hessian at the current point into `cache`, with the instability
/// test of the module docs; from an unjammed start, the shifted Gauss-Newton matrix instead
/// (no test: it is definite). Returns false at a real instability (cache left unfactorized).
fn refactor<P: PairPotential>(
    sys: &System<P>,
    cache: &mut FactorCache,
    stats: &mut NewtonStats,
    budget: &mut u32,
    unjammed: bool,
) -> bool {
    let t = Instant::now();
    let st = &sys.state;
    if unjammed {
        // positive semi-definite + the shift: always factorizes
        let mut h = assemble_gauss_newton(
            &st.pos,
            &st.radius,
            &st.cell,
            &sys.neighbors,
            &sys.potential,
        );
        h.shift_diagonal(GAUSS_NEWTON_SHIFT * sys.potential.contact_stiffness());
        cache.profile.assembly += t.elapsed().as_secs_f64();
        stats.factorizations += 1;
        stats.gauss_newton += 1;
        return cache.factorize(&h).is_ok();
    }
    let rattler = rattlers(st.len(), &sys.contacts());
    let mut h = assemble_shifted(
        &st.pos,
        &st.radius,
        &st.cell,
        &sys.neighbors,
        &sys.potential,
        &rattler,
        true,
    );
    cache.profile.assembly += t.elapsed().as_secs_f64();
    stats.factorizations += 1;
    if cache.factorize(&h).is_ok() {
        return true;
    }
    let kc = sys.potential.contact_stiffness();
    h.shift_diagonal(INSTABILITY_SHIFT * kc);
    stats.factorizations += 1;
    let mut ok = cache.factorize(&h).is_ok();
    if !ok && *budget > 0 {
        *budget -= 1;
        h.shift_diagonal((TRANSIENT_SHIFT - INSTABILITY_SHIFT) * kc);
        stats.factorizations += 1;
        ok = cache.factorize(&h).is_ok();
    }
    stats.shifted += u64::from(ok);
    ok
}

/// z = M^-1 F at the current point ([`solve_with_rattlers`]).
fn precondition<P: PairPotential>(
    sys: &System<P>,
    cache: &mut FactorCache,
    z: &mut Vec<Vec2>,
    w: &mut RattlerScratch,
) {
    let view = PairView::of(&sys.state, &sys.neighbors);
    solve_with_rattlers(cache, &view, &sys.potential, &sys.eval.forces, z, w);
}

/// Minimizes by Newton-preconditioned CG (module docs), starting from the factor in `cache`
/// if it has one for this N, refreshing it as it goes; `sys.eval` is current on entry.
/// `unjammed`: the minimization starts from an unjammed minimum sheared (module docs), so
/// its refreshed factors are of the Gauss-Newton matrix.
#[allow(clippy::too_many_arguments)]
pub(super) fn minimize<P: PairPotential>(
    sys: &mut System<P>,
    params: &MinimizeParams,
    s: &mut NewtonScratch,
    cg: &mut super::CgScratch,
    fire: &mut super::fire::FireScratch,
    cache: &mut FactorCache,
    start_evals: u64,
    unjammed: bool,
) -> Outcome {
    let p = &params.newton;
    let ftol2 = params.ftol * params.ftol;
    let n = sys.state.len();
    let mut f2 = field_dot(&sys.eval.forces, &sys.eval.forces);
    let done = |iterations, stop, f2: f64| Outcome {
        iterations,
        force_evals: 0,
        residual: f2.sqrt(),
        stop,
    };
    if f2 <= ftol2 {
        return done(0, StopReason::ForceTolerance, f2);
    }
    let mut iterations = 0u64;
    let mut fell_back = false;
    let mut budget = TRANSIENT_BUDGET;
    let ratio2 = p.refactor_ratio * p.refactor_ratio;
    let mut usable = (cache.is_factorized() && cache.discs() == n)
        || refactor(sys, cache, &mut s.stats, &mut budget, unjammed);
    loop {
        if !usable {
            if !f2.is_finite() {
                // overflowed forces: no minimizer can reduce them by a factor
                return done(iterations, StopReason::LineSearch, f2);
            }
            // a real instability: the fallback gets close, then Newton again
            let t = Instant::now();
            let evals0 = sys.force_evals;
            let mut fp = *params;
            fp.ftol = (f2.sqrt() * FALLBACK_REDUCTION).max(params.ftol);
            fp.max_iterations = params.max_iterations.saturating_sub(iterations).max(1);
            fp.max_evaluations = params
                .max_evaluations
                .saturating_sub(sys.force_evals - start_evals)
                .max(1);
            let out = match p.fallback {
                MinimizerKind::Fire => super::fire::minimize(sys, &fp, fire, sys.force_evals),
                _ => super::cg::minimize(sys, &fp, cg, sys.force_evals),
            };
            s.stats.fallback_evals += sys.force_evals - evals0;
            s.stats.fallback_seconds += t.elapsed().as_secs_f64();
            if !fell_back {
                s.stats.fallbacks += 1;
                fell_back = true;
            }
            iterations += out.iterations;
            f2 = out.residual * out.residual;
            if f2 <= ftol2 {
                return done(iterations, StopReason::ForceTolerance, f2);
            }
            if !out.converged() {
                // a cap (or a stuck line search) of the fallback is the minimization's
                return done(iterations, out.stop, f2);
            }
            if out.iterations == 0 {
                // converged without a step: the same point again, nothing would change
                return done(iterations, StopReason::LineSearch, f2);
            }
            usable = refactor(sys, cache, &mut s.stats, &mut budget, unjammed);
            continue;
        }
        // Newton-preconditioned CG on the current factor
        precondition(sys, cache, &mut s.z, &mut s.rattlers);
        s.h.clone_from(&s.z);
        let mut zf = field_dot(&s.z, &sys.eval.forces);
        let mut fh = zf;
        let mut since_factor = 0u64;
        let mut failed_fresh = false;
        let (mut fresh, mut stalled) = (false, 0u32);
        let mut e_prev = sys.eval.energy;
        loop {
            iterations += 1;
            let hmax = s.h.iter().map(|x| x.max_abs()).fold(0.0, f64::max);
            let amax = params.dmax / hmax;
            s.g_old.clone_from(&sys.eval.forces);
            let mut alpha = 1.0;
            let ok = line_search(sys, &s.h, fh, amax.min(1.0), amax, &mut alpha, p.line_eta);
            let f2_new = field_dot(&sys.eval.forces, &sys.eval.forces);
            if f2_new <= ftol2 {
                return done(iterations, StopReason::ForceTolerance, f2_new);
            }
            if !f2_new.is_finite() {
                return done(iterations, StopReason::LineSearch, f2_new);
            }
            if sys.force_evals - start_evals >= params.max_evaluations {
                return done(iterations, StopReason::MaxEvaluations, f2_new);
            }
            if iterations >= params.max_iterations {
                return done(iterations, StopReason::MaxIterations, f2_new);
            }
            since_factor += 1;
            let e_new = sys.eval.energy;
            // unjammed: |F| wanders as contacts open and close; the energy is the merit
            let slow = if unjammed {
                e_new > GAUSS_NEWTON_REFACTOR * e_prev
            } else {
                f2_new > ratio2 * f2
            };
            if fresh {
                let stuck = if unjammed {
                    e_new >= e_prev
                } else {
                    f2_new > 0.25 * f2
                };
                stalled = if stuck { stalled + 1 } else { 0 };
                if stalled >= STALL_LIMIT {
                    usable = false;
                    break;
                }
            }
            fresh = false;
            f2 = f2_new;
            e_prev = e_new;
            let mut restart = !ok;
            if slow || !ok || since_factor >= p.refactor_every {
                if !ok && since_factor == 1 && failed_fresh && !unjammed {
                    // a fresh factor's direction fails twice: not Newton's landscape
                    usable = false;
                    break;
                }
                if !refactor(sys, cache, &mut s.stats, &mut budget, unjammed) {
                    usable = false;
                    break;
                }
                failed_fresh = !ok;
                since_factor = 0;
                restart = true;
                fresh = true;
            }
            precondition(sys, cache, &mut s.z, &mut s.rattlers);
            let zf_new = field_dot(&s.z, &sys.eval.forces);
            let beta = if restart {
                0.0
            } else {
                ((zf_new - field_dot(&s.z, &s.g_old)) / zf).max(0.0)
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
    }
}
