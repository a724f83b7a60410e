//! Polak-Ribiere+ nonlinear conjugate gradient with a derivative-only line search.
//!
//! The line search finds a root of the directional derivative phi'(a) = -F(x + a h) . h by
//! secant steps inside a bracket. It never compares energies: at |F| ~ 1e-12 energy
//! differences (~|F|^2 / k) lie far below the rounding of E itself, while F . h stays exact
//! to relative ~1e-16. The harmonic landscape is piecewise quadratic, so one secant step is
//! exact until a contact opens or closes.

use super::{Goal, MinimizeParams, Outcome, StopReason};
use crate::potential::PairPotential;
use crate::system::System;
use crate::vec2::{field_dot, Vec2};

/// Line search accepts a step once |phi'(a)| <= ETA |phi'(0)| (strong Wolfe curvature).
pub(super) const ETA: f64 = 0.1;
/// Evaluations allowed in one line search.
const MAX_LINE_EVALS: usize = 40;

/// CG's working memory, kept between calls (its last step length seeds the next search).
#[derive(Clone, Debug, Default)]
pub struct CgScratch {
    h: Vec<Vec2>,
    g_old: Vec<Vec2>,
    pub(super) alpha: f64,
}

pub(super) fn minimize<P: PairPotential>(
    sys: &mut System<P>,
    params: &MinimizeParams,
    s: &mut CgScratch,
    start_evals: u64,
) -> Outcome {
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
    s.h.clear();
    s.h.extend_from_slice(&sys.eval.forces);
    s.g_old.resize(n, Vec2::ZERO);
    let max_abs = |v: &[Vec2]| v.iter().map(|x| x.max_abs()).fold(0.0, f64::max);
    if !(s.alpha > 0.0) {
        s.alpha = (params.dmax / max_abs(&s.h)).min(1.0);
    }
    let mut fh = f2; // F . h
    let mut since_restart = 0usize;
    for iter in 1..=params.max_iterations {
        let hmax = max_abs(&s.h);
        let amax = params.dmax / hmax; // no coordinate moves more than dmax per trial
        s.g_old.copy_from_slice(&sys.eval.forces);
        let ok = line_search(sys, &s.h, fh, s.alpha.min(amax), amax, &mut s.alpha, ETA);
        let f_new2 = field_dot(&sys.eval.forces, &sys.eval.forces);
        let f_new_old = field_dot(&sys.eval.forces, &s.g_old);
        if let Some(stop) = goal.reached(sys, f_new2) {
            return done(iter, stop, f_new2);
        }
        if sys.force_evals - start_evals >= params.max_evaluations {
            return done(iter, StopReason::MaxEvaluations, f_new2);
        }
        since_restart += 1;
        let beta = ((f_new2 - f_new_old) / f2).max(0.0);
        let restart = !ok || since_restart >= 2 * n || beta == 0.0;
        if restart {
            if !ok && since_restart == 1 {
                // failed along the steepest-descent direction: nowhere left to go
                return done(iter, StopReason::LineSearch, f_new2);
            }
            since_restart = 0;
        }
        let b = if restart { 0.0 } else { beta };
        for (h, f) in s.h.iter_mut().zip(&sys.eval.forces) {
            *h = *f + *h * b;
        }
        let fh_old = fh;
        fh = field_dot(&sys.eval.forces, &s.h);
        if fh <= 0.0 {
            s.h.copy_from_slice(&sys.eval.forces);
            fh = f_new2;
            since_restart = 0;
        }
        // Nocedal-Wright initial step: keep the first-order change alpha * F . h
        s.alpha *= fh_old / fh;
        f2 = f_new2;
    }
    done(params.max_iterations, StopReason::MaxIterations, f2)
}

/// Moves `sys` along `h` to an approximate root of phi'(a) = -F(a) . h, starting with a trial
/// `a0` and never beyond `amax`. Leaves `sys.eval` at the accepted point and the step length
/// in `alpha`. Returns false if no acceptable point was found (the last point is kept).
pub(super) fn line_search<P: PairPotential>(
    sys: &mut System<P>,
    h: &[Vec2],
    fh0: f64,
    a0: f64,
    amax: f64,
    alpha: &mut f64,
    eta: f64,
) -> bool {
    let s0 = -fh0; // phi'(0) < 0
    let (mut lo, mut slo) = (0.0, s0);
    let mut hi: Option<(f64, f64)> = None;
    let (mut at, mut trial) = (0.0, a0);
    for _ in 0..MAX_LINE_EVALS {
        sys.displace(h, trial - at);
        at = trial;
        sys.compute();
        let s = -field_dot(&sys.eval.forces, h);
        if s.abs() <= eta * s0.abs() {
            *alpha = at;
            return true;
        }
        if s < 0.0 {
            // still descending: extrapolate by secant through (lo, at), or double
            let prev = (lo, slo);
            lo = at;
            slo = s;
            if let Some((ah, sh)) = hi {
                trial = secant_inside(lo, slo, ah, sh);
            } else {
                if at >= amax {
                    *alpha = at;
                    return true; // descending all the way to the cap: accept the cap
                }
                let t = if s > prev.1 {
                    at - s * (at - prev.0) / (s - prev.1)
                } else {
                    2.0 * at
                };
                trial = t.clamp(1.1 * at, 10.0 * at).min(amax);
            }
        } else {
            hi = Some((at, s));
            trial = secant_inside(lo, slo, at, s);
        }
        if (trial - at).abs() <= 1e-16 * at.abs().max(1e-300) {
            break;
        }
    }
    *alpha = at;
    false
}

/// The secant root between a point with negative slope (lo) and one with positive slope (hi),
/// or the midpoint if the secant falls outside the bracket.
fn secant_inside(lo: f64, slo: f64, hi: f64, shi: f64) -> f64 {
    let t = lo - slo * (hi - lo) / (shi - slo);
    let (a, b) = if lo < hi { (lo, hi) } else { (hi, lo) };
    if t > a && t < b {
        t
    } else {
        0.5 * (lo + hi)
    }
}
