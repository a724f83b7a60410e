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
//!   [`super::Minimizer::start`]) the overlaps of the sheared state go to zero, not
//!   to a stressed minimum: a zero-residual least-squares problem. The compressed contacts'
//!   transverse terms make the Hessian of the floppy network indefinite, so every step fell
//!   back to CG, which converges linearly (near phi_c about 460 iterations per decade of E,
//!   and 10^5 evaluations on steps where the network nearly jams). The minimization then
//!   runs Levenberg-Marquardt: its factors are of the Gauss-Newton matrix
//!   ([`crate::hessian::assemble_gauss_newton`]) + mu k_c I, always definite, from the
//!   first iteration (the cached factor is the Hessian's). The damping mu follows the line
//!   search: a step cut below [`LM_SHORT_STEP`] (the matrix missed contacts that close
//!   along it) raises mu by [`LM_DAMPING_FACTOR`], one longer than [`LM_LONG_STEP`] lowers
//!   it, and each change refactorizes. When a lightly damped full step no longer halves E,
//!   the network has jammed into a stressed minimum, where Gauss-Newton converges only
//!   linearly: the Hessian takes over, if it is definite, with the criteria of jammed
//!   starts; where it is not, or stalls, Levenberg-Marquardt resumes, never CG (except at
//!   the rounding floor, where the stall rule of [`STALL_LIMIT`] still hands over). From a
//!   fragile jammed minimum (pressure at most [`FRAGILE_PRESSURE`]) the Hessian path runs
//!   as usual, but where it would fall back to CG, Levenberg-Marquardt takes over; above
//!   that pressure jammed starts are unchanged.
//! * **Certified unjammed.** With [`MinimizeParams::unjammed_stop`] (AQS's default) every
//!   path stops, as converged, once the energy bounds the pressure of all lower points below
//!   that pressure ([`crate::system::System::pressure_bound`]): an unjammed step then ends
//!   near E ~ 1e-12 k d^2 instead of at |F| = ftol (E ~ 1e-26 k d^2).
//! * **Determinism.** Nothing is kept between minimizations except the factor in the cache,
//!   which in AQS is a function of the previous minimum, and the start pressure, which
//!   AQS sets before each step from the previous minimum's pressure: a resumed run repeats
//!   the same arithmetic whatever the checkpoint interval.

use super::cg::line_search;
use super::{Goal, MinimizeParams, MinimizerKind, Outcome, Start, StopReason};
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
/// Consecutive iterations on fresh factors that cut |F| by less than 2x (under
/// Levenberg-Marquardt: that do not lower E at all) before the fallback takes over:
/// refactorizing again would not help. It is how the minimizer leaves |F|'s rounding floor
/// (positions of size L carry ulp(L), so |F| cannot fall below about k ulp(L) sqrt(N):
/// 2.3e-12 at N = 10^4, phi = 0.86), where it otherwise refactorized at every iteration up
/// to the iteration cap; there the fallback's line search stops the minimization.
pub const STALL_LIMIT: u32 = 4;

/// The damping mu of the first Levenberg-Marquardt factor from an unjammed start, in units
/// of the contact stiffness. Held fixed (session 10), 1e-7 beat 1e-6 to 1e-2; adaptive, the
/// start matters little (1e-5 and 1e-3 cost 4% and 12% more on the measurement of
/// [`LM_DAMPING_FACTOR`]).
pub const GAUSS_NEWTON_SHIFT: f64 = 1e-7;
/// From an unjammed start the factor is also refreshed when the energy falls by less than
/// this factor in one iteration: the contacts that open and close as the overlaps vanish
/// change the matrix (a factor kept for 20 iterations took 10x longer).
pub const GAUSS_NEWTON_REFACTOR: f64 = 0.2;
/// The Levenberg-Marquardt damping is multiplied or divided by this factor. Measured on one
/// step from each of 19 minima of N = 900, phi = 0.84 (every 50th of a run near phi_c):
/// 4.8 s in all, against 18.6 s with mu held at [`GAUSS_NEWTON_SHIFT`] and 20.0 s for plain
/// CG; a factor 4 took 5.1 s, and 10 up with 3 down 15 s (one step ran into the fallback).
pub const LM_DAMPING_FACTOR: f64 = 10.0;
/// A line-search step shorter than this raises the damping (on the measurement of
/// [`LM_DAMPING_FACTOR`], 0.05 took 13.5 s).
pub const LM_SHORT_STEP: f64 = 0.1;
/// A line-search step longer than this lowers the damping (0.9 took 16.8 s).
pub const LM_LONG_STEP: f64 = 0.5;
/// A start at most this pressure (in k/d, the minimum's before the shear) counts as near
/// unjamming: where the Hessian fails, Levenberg-Marquardt takes over instead of CG. Such
/// fragile jammed minima have Hessians that turn indefinite on the way, and CG took 10^4 to
/// 10^5 evaluations a step there (N = 900, phi = 0.84, p ~ 1e-5); far above phi_c, where
/// plastic events need the fallback, CG serves (p of the paper's phi >= 0.846 stays
/// above 5e-4 at N = 400 to 900).
pub const FRAGILE_PRESSURE: f64 = 1e-4;
/// The range of the damping, in units of the contact stiffness.
pub const LM_DAMPING_RANGE: (f64, f64) = (1e-10, 1e-1);
/// The Hessian takes over from Levenberg-Marquardt when a full step (longer than
/// [`LM_LONG_STEP`]) on a fresh factor with damping at most this fails to halve E.
pub const LM_HESSIAN_DAMPING: f64 = 1e-6;

/// Newton-minimizer settings (`[minimize.newton]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NewtonParams {
    /// Refactorize when |F| falls by less than this factor in one iteration (0.1: 10x; under
    /// Levenberg-Marquardt: when E falls by less than 5x).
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
/// test of the module docs; with `damping` mu, the Gauss-Newton matrix + mu k_c I instead
/// (no test: it is definite). Returns false at a real instability (cache left unfactorized).
fn refactor<P: PairPotential>(
    sys: &System<P>,
    cache: &mut FactorCache,
    stats: &mut NewtonStats,
    budget: &mut u32,
    damping: Option<f64>,
) -> bool {
    let t = Instant::now();
    let st = &sys.state;
    if let Some(mu) = damping {
        // positive semi-definite + the shift: always factorizes
        let mut h = assemble_gauss_newton(
            &st.pos,
            &st.radius,
            &st.cell,
            &sys.neighbors,
            &sys.potential,
        );
        h.shift_diagonal(mu * sys.potential.contact_stiffness());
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
/// `start`: the minimum the sheared start came from: from an unjammed one the minimization
/// runs Levenberg-Marquardt until the network jams, from a fragile one Levenberg-Marquardt
/// replaces the CG fallback (module docs).
#[allow(clippy::too_many_arguments)]
pub(super) fn minimize<P: PairPotential>(
    sys: &mut System<P>,
    params: &MinimizeParams,
    s: &mut NewtonScratch,
    cg: &mut super::CgScratch,
    fire: &mut super::fire::FireScratch,
    cache: &mut FactorCache,
    start_evals: u64,
    start: Start,
) -> Outcome {
    let unjammed = start == Start::Unjammed;
    let fragile = start != Start::Jammed;
    let p = &params.newton;
    let goal = Goal::of(params, sys);
    let n = sys.state.len();
    let mut f2 = field_dot(&sys.eval.forces, &sys.eval.forces);
    let done = |iterations, stop, f2: f64| Outcome {
        iterations,
        force_evals: 0,
        residual: f2.sqrt(),
        stop,
    };
    if let Some(stop) = goal.reached(sys, f2) {
        return done(0, stop, f2);
    }
    let mut iterations = 0u64;
    let mut fell_back = false;
    let mut budget = TRANSIENT_BUDGET;
    let ratio2 = p.refactor_ratio * p.refactor_ratio;
    // Levenberg-Marquardt's damping while its matrix is in use (module docs)
    let mut lm = unjammed.then_some(GAUSS_NEWTON_SHIFT);
    let mut mu = GAUSS_NEWTON_SHIFT;
    let mut usable = if unjammed {
        refactor(sys, cache, &mut s.stats, &mut budget, lm)
    } else {
        (cache.is_factorized() && cache.discs() == n)
            || refactor(sys, cache, &mut s.stats, &mut budget, None)
    };
    // near unjamming a failed Hessian hands over to Levenberg-Marquardt, not to CG
    let mut back_to_lm = !usable && fragile;
    loop {
        if back_to_lm {
            back_to_lm = false;
            lm = Some(mu);
            usable = refactor(sys, cache, &mut s.stats, &mut budget, lm);
        }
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
            if let Some(stop) = goal.reached(sys, f2) {
                return done(iterations, stop, f2);
            }
            if !out.converged() {
                // a cap (or a stuck line search) of the fallback is the minimization's
                return done(iterations, out.stop, f2);
            }
            if out.iterations == 0 {
                // converged without a step: the same point again, nothing would change
                return done(iterations, StopReason::LineSearch, f2);
            }
            usable = refactor(sys, cache, &mut s.stats, &mut budget, lm);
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
            if let Some(stop) = goal.reached(sys, f2_new) {
                return done(iterations, stop, f2_new);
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
            let mut retune = false;
            if let Some(m) = lm {
                let (lo, hi) = LM_DAMPING_RANGE;
                mu = if alpha < LM_SHORT_STEP {
                    (m * LM_DAMPING_FACTOR).min(hi)
                } else if alpha > LM_LONG_STEP {
                    (m / LM_DAMPING_FACTOR).max(lo)
                } else {
                    m
                };
                retune = mu != m;
                lm = Some(mu);
                if fresh && m <= LM_HESSIAN_DAMPING && alpha > LM_LONG_STEP && e_new > 0.5 * e_prev
                {
                    // jammed into a stressed minimum: the Hessian, if it is definite
                    lm = None;
                    budget = 0;
                    retune = true;
                }
            }
            // Levenberg-Marquardt: |F| wanders as contacts open and close; E is the merit
            let slow = retune
                || if lm.is_some() {
                    e_new > GAUSS_NEWTON_REFACTOR * e_prev
                } else {
                    f2_new > ratio2 * f2
                };
            if fresh {
                let stuck = if lm.is_some() {
                    e_new >= e_prev
                } else {
                    f2_new > 0.25 * f2
                };
                stalled = if stuck { stalled + 1 } else { 0 };
                if stalled >= STALL_LIMIT {
                    usable = false;
                    back_to_lm = fragile && lm.is_none();
                    break;
                }
            }
            fresh = false;
            f2 = f2_new;
            e_prev = e_new;
            let mut restart = !ok;
            if slow || !ok || since_factor >= p.refactor_every {
                if !ok && since_factor == 1 && failed_fresh && lm.is_none() {
                    // a fresh factor's direction fails twice: not Newton's landscape
                    usable = false;
                    back_to_lm = fragile;
                    break;
                }
                if !refactor(sys, cache, &mut s.stats, &mut budget, lm) {
                    usable = false;
                    back_to_lm = fragile;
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
