//! FIRE 2.0 (Guenole et al., Comput. Mater. Sci. 175, 109584 (2020)) as LAMMPS
//! `min_style fire` runs it: semi-implicit Euler, velocity mixing after the velocity update,
//! a half step back and velocity reset when P = F . v <= 0, the timestep limited so that no
//! coordinate moves more than `dmax`, and LAMMPS's default parameters.

use super::{Goal, MinimizeParams, Outcome, StopReason};
use crate::error::Error;
use crate::potential::PairPotential;
use crate::system::System;
use crate::vec2::{field_dot, Vec2};
use serde::{Deserialize, Serialize};

/// FIRE settings, with LAMMPS's names and defaults (`min_modify` keywords).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FireParams {
    /// Initial timestep, in the MD time unit (LAMMPS `timestep`, lj default 0.005).
    pub dt: f64,
    /// Disc mass, in the mass unit (1).
    pub mass: f64,
    /// Steps after P <= 0 before dt may grow (`delaystep`).
    pub delaystep: u64,
    /// dt growth factor (`dtgrow`).
    pub dtgrow: f64,
    /// dt shrink factor (`dtshrink`).
    pub dtshrink: f64,
    /// Initial mixing parameter (`alpha0`).
    pub alpha0: f64,
    /// Mixing decay factor (`alphashrink`).
    pub alphashrink: f64,
    /// Largest dt as a multiple of `dt` (`tmax`).
    pub tmax: f64,
    /// Smallest dt as a multiple of `dt` (`tmin`).
    pub tmin: f64,
    /// Move half a step back when P <= 0 (`halfstepback`).
    pub halfstepback: bool,
    /// Stop after this many consecutive P <= 0 (`vdfmax`).
    pub max_vdotf_negative: u64,
}

impl Default for FireParams {
    fn default() -> Self {
        FireParams {
            dt: 0.005,
            mass: 1.0,
            delaystep: 20,
            dtgrow: 1.1,
            dtshrink: 0.5,
            alpha0: 0.25,
            alphashrink: 0.99,
            tmax: 10.0,
            tmin: 0.02,
            halfstepback: true,
            max_vdotf_negative: 2000,
        }
    }
}

impl FireParams {
    /// Checks ranges; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str) -> crate::Result<()> {
        let f = |k: &str| format!("{prefix}{k}");
        for (k, v) in [
            ("dt", self.dt),
            ("mass", self.mass),
            ("alpha0", self.alpha0),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(&f(k), v, "must be positive"));
            }
        }
        if !(self.dtgrow >= 1.0) {
            return Err(Error::invalid(&f("dtgrow"), self.dtgrow, "must be >= 1"));
        }
        if !(self.dtshrink > 0.0 && self.dtshrink <= 1.0) {
            return Err(Error::invalid(
                &f("dtshrink"),
                self.dtshrink,
                "must lie in (0, 1]",
            ));
        }
        if !(self.alphashrink > 0.0 && self.alphashrink <= 1.0) {
            return Err(Error::invalid(
                &f("alphashrink"),
                self.alphashrink,
                "must lie in (0, 1]",
            ));
        }
        if !(self.tmax >= self.tmin && self.tmin > 0.0) {
            return Err(Error::invalid(
                &f("tmax"),
                self.tmax,
                "need tmax >= tmin > 0",
            ));
        }
        Ok(())
    }
}

/// FIRE's velocities, kept between calls to avoid allocation.
#[derive(Clone, Debug, Default)]
pub(super) struct FireScratch {
    v: Vec<Vec2>,
}

pub(super) fn minimize<P: PairPotential>(
    sys: &mut System<P>,
    params: &MinimizeParams,
    scratch: &mut FireScratch,
    start_evals: u64,
) -> Outcome {
    let p = &params.fire;
    let goal = Goal::of(params, sys);
    let n = sys.state.len();
    let v = &mut scratch.v;
    v.clear();
    v.resize(n, Vec2::ZERO);
    let (mut dt, dtmax, dtmin) = (p.dt, p.tmax * p.dt, p.tmin * p.dt);
    let mut alpha = p.alpha0;
    let (mut last_negative, mut vdotf_negative) = (0u64, 0u64);
    // LAMMPS re-evaluates the forces on its first step; ours are fresh from `minimize`
    let mut fresh_v = true;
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
    for step in 1..=params.max_iterations {
        let vdotf = field_dot(v, &sys.eval.forces);
        let (mut scale1, mut scale2) = (1.0, 0.0);
        let mixing = vdotf > 0.0;
        if mixing {
            vdotf_negative = 0;
            let vdotv = field_dot(v, v);
            scale1 = 1.0 - alpha;
            scale2 = if f2 <= 1e-20 {
                0.0
            } else {
                alpha * (vdotv / f2).sqrt()
            };
            if step - last_negative > p.delaystep {
                dt = (dt * p.dtgrow).min(dtmax);
                alpha *= p.alphashrink;
            }
        } else {
            last_negative = step;
            // LAMMPS's initialdelay: no dt/alpha reset within delaystep of the start
            if step >= p.delaystep {
                alpha = p.alpha0;
                if dt * p.dtshrink >= dtmin {
                    dt *= p.dtshrink;
                }
            }
            vdotf_negative += 1;
            if p.max_vdotf_negative > 0 && vdotf_negative > p.max_vdotf_negative {
                return done(step - 1, StopReason::StuckUphill, f2);
            }
            if p.halfstepback && !fresh_v {
                sys.displace(v, -0.5 * dt);
                sys.compute();
            }
            v.iter_mut().for_each(|x| *x = Vec2::ZERO);
            fresh_v = true;
        }
        // limit dt so that no coordinate moves further than dmax; on a fresh start LAMMPS
        // uses the velocity one Euler step would give, v = dt F / m
        let vmax = if fresh_v {
            sys.eval
                .forces
                .iter()
                .map(|f| f.max_abs())
                .fold(0.0, f64::max)
                * dt
                / p.mass
        } else {
            v.iter().map(|x| x.max_abs()).fold(0.0, f64::max)
        };
        let dtv = if dt * vmax > params.dmax {
            params.dmax / vmax
        } else {
            dt
        };
        fresh_v = false;
        let dtfm = dtv / p.mass;
        for (vi, fi) in v.iter_mut().zip(&sys.eval.forces) {
            *vi += *fi * dtfm;
            if mixing {
                *vi = *vi * scale1 + *fi * scale2;
            }
        }
        sys.displace(v, dtv);
        sys.compute();
        f2 = field_dot(&sys.eval.forces, &sys.eval.forces);
        if let Some(stop) = goal.reached(sys, f2) {
            return done(step, stop, f2);
        }
        if sys.force_evals - start_evals >= params.max_evaluations {
            return done(step, StopReason::MaxEvaluations, f2);
        }
    }
    done(params.max_iterations, StopReason::MaxIterations, f2)
}
