//! Athermal quasistatic shear as a stepper: affine step, minimize, sample, detect an event.
//! It touches no files; [`crate::run::aqs`] drives it in a run directory.

use crate::cell::nonaffine_displacement;
use crate::contacts::contact_stats;
use crate::error::{Error, Result};
use crate::force::Stress;
use crate::hessian::{FactorCache, Response};
use crate::minimize::{MinimizeParams, Minimizer, MinimizerKind, Outcome};
use crate::potential::PairPotential;
use crate::system::System;
use crate::vec2::Vec2;
use serde::{Deserialize, Serialize};

/// The strain protocol and the event rules.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AqsParams {
    /// Number of strain steps.
    pub steps: u64,
    /// Strain step Delta gamma (the paper: 5e-5).
    pub dgamma: f64,
    /// A step is a plastic event when the shear stress falls by more than this, in k, *and*
    /// the energy falls. On an elastic branch dE/dgamma = A sigma, so at sigma > 0 every
    /// elastic step raises E, however soft the branch: the softening step just before an
    /// instability lowers sigma slightly but raises E, and is not an event. The default 1e-9
    /// sits far above the stress noise of a minimum at ftol = 1e-12 (~1e-15) and far below
    /// the smallest drops a step of 5e-5 resolves (~g dgamma ~ 1e-6).
    pub stress_drop_tol: f64,
    /// A disc has "moved" in an event when its non-affine displacement over the step exceeds
    /// this, in d.
    pub moved_threshold: f64,
    /// Report G_Born and the Hessian shear modulus G per step. It costs one solve: the
    /// factorization at each minimum is made anyway for the Newton minimizer, which starts
    /// the next step from it (with `cg` or `fire` it is one factorization per step).
    pub modulus: bool,
    /// Report the lowest non-trivial Hessian eigenvalue per step, by inverse iteration on the
    /// same factor started from H^+ Xi (15 to 90 solves, about 20% of a Newton step at
    /// N = 900, so off by default). Needs `modulus`.
    pub eigenvalue: bool,
    /// Start each minimization from the linear-response prediction x + (dgamma y, 0) +
    /// H^+ Xi dgamma instead of the affine image alone. The Newton minimizer does this by
    /// itself (its first step applies the minimum's factor to the affine forces, the same
    /// prediction to first order), so this is for `cg` and `fire`. On an elastic branch the start is then
    /// O(dgamma^2) from the minimum rather than O(dgamma), which the minimizer sees as fewer
    /// iterations. Uses the factorization of the modulus, so it needs `modulus`. It moves the
    /// start, not the minimum: on elastic branches both land in the same minimum (T3); at a
    /// plastic event the trajectories may part. Off by default: at N = 900 it saves ~25% of
    /// the force evaluations (contacts that open and close within a step limit it), about
    /// what the per-step factorization costs.
    pub predictor: bool,
}

impl Default for AqsParams {
    fn default() -> Self {
        AqsParams {
            steps: 2000,
            dgamma: 5e-5,
            stress_drop_tol: 1e-9,
            moved_threshold: 0.01,
            modulus: true,
            eigenvalue: false,
            predictor: false,
        }
    }
}

impl AqsParams {
    /// Checks ranges; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let f = |k: &str| format!("{prefix}{k}");
        if !(self.dgamma.is_finite() && self.dgamma > 0.0) {
            return Err(Error::invalid(
                &f("dgamma"),
                self.dgamma,
                "the strain step must be positive and finite",
            ));
        }
        if self.dgamma > 0.01 {
            return Err(Error::invalid(
                &f("dgamma"),
                self.dgamma,
                "strain steps above 1e-2 are not quasistatic (and outgrow the neighbor skin)",
            ));
        }
        if !(self.stress_drop_tol.is_finite() && self.stress_drop_tol >= 0.0) {
            return Err(Error::invalid(
                &f("stress_drop_tol"),
                self.stress_drop_tol,
                "must be >= 0",
            ));
        }
        if !(self.moved_threshold.is_finite() && self.moved_threshold > 0.0) {
            return Err(Error::invalid(
                &f("moved_threshold"),
                self.moved_threshold,
                "must be positive",
            ));
        }
        if self.predictor && !self.modulus {
            return Err(Error::invalid(
                &f("predictor"),
                self.predictor,
                "the predictor uses the factorization of the modulus: set modulus = true",
            ));
        }
        if self.eigenvalue && !self.modulus {
            return Err(Error::invalid(
                &f("eigenvalue"),
                self.eigenvalue,
                "the eigenvalue uses the factorization of the modulus: set modulus = true",
            ));
        }
        Ok(())
    }
}

/// The observables of one minimized state: one row of `observables.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Strain step (0: the starting minimum).
    pub step: u64,
    /// Cumulative strain since the run began.
    pub strain: f64,
    /// Potential energy E, in k d^2.
    pub energy: f64,
    /// Pressure p = (P_xx + P_yy)/2, in k.
    pub pressure: f64,
    /// Shear stress sigma = -P_xy, in k.
    pub shear_stress: f64,
    /// P_xx, in k.
    pub pxx: f64,
    /// P_yy, in k.
    pub pyy: f64,
    /// Contacts.
    pub contacts: usize,
    /// z = 2 contacts / N.
    pub z: f64,
    /// z without rattlers.
    pub z_nr: f64,
    /// Rattlers.
    pub rattlers: usize,
    /// Minimizer iterations.
    pub iterations: u64,
    /// Force evaluations of the minimization.
    pub force_evals: u64,
    /// Final |F|_2, in k d.
    pub residual_force: f64,
    /// Whether the minimizer reached ftol.
    pub converged: bool,
    /// G_Born, G and the lowest eigenvalue (NaN when off, or where H is not positive definite).
    pub response: Response,
}

/// Observables of the current (minimized) state of `sys`; `response` from
/// [`System::elastic_response`] or [`Response::UNDEFINED`].
pub fn sample<P: PairPotential>(
    sys: &System<P>,
    step: u64,
    out: &Outcome,
    response: Response,
) -> Sample {
    let Stress {
        pxx,
        pyy,
        pressure,
        shear_stress,
        ..
    } = sys.stress();
    let c = contact_stats(sys.state.len(), &sys.contacts());
    Sample {
        step,
        strain: sys.state.strain,
        energy: sys.eval.energy,
        pressure,
        shear_stress,
        pxx,
        pyy,
        contacts: c.contacts,
        z: c.z,
        z_nr: c.z_nr,
        rattlers: c.rattlers,
        iterations: out.iterations,
        force_evals: out.force_evals,
        residual_force: out.residual,
        converged: out.converged(),
        response,
    }
}

/// A plastic event: one row of `events.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// The step whose minimization dropped the stress.
    pub step: u64,
    /// Cumulative strain after the drop.
    pub strain: f64,
    /// sigma before - sigma after (> 0), in k.
    pub stress_drop: f64,
    /// E before - E after, in k d^2 (positive for a dissipative event).
    pub energy_drop: f64,
    /// Discs whose non-affine displacement over the step exceeds `moved_threshold` (None
    /// when unknown: a run imported from LAMMPS, which writes no per-step positions).
    pub moved: Option<usize>,
}

/// An AQS run in memory: the system, its minimizer and the previous sample.
#[derive(Debug)]
pub struct Aqs<P: PairPotential> {
    /// The system at the latest minimum.
    pub sys: System<P>,
    /// The minimizer (its memory is part of the run's state).
    pub minimizer: Minimizer,
    /// Protocol parameters.
    pub params: AqsParams,
    /// The latest sample.
    pub last: Sample,
    /// Unwrapped positions at the previous minimum (the start of the latest step).
    pub before: Vec<Vec2>,
    /// The factor of the shifted Hessian at `last`'s minimum: it gives the modulus, the
    /// eigenvalue and the next step's predictor, and the Newton minimizer starts from it. A
    /// function of the state at `last`, so recomputed exactly on a resume.
    cache: FactorCache,
    /// Non-affine velocity H^+ Xi at `last` (empty: no prediction).
    velocity: Vec<Vec2>,
}

impl<P: PairPotential> Aqs<P> {
    /// Minimizes the starting configuration (step 0) and returns the run.
    pub fn start(mut sys: System<P>, mut minimizer: Minimizer, params: AqsParams) -> Aqs<P> {
        let out = minimizer.minimize(&mut sys);
        let mut cache = factor_cache(&minimizer.params);
        let (response, velocity) = respond(&sys, &mut cache, &params, &minimizer.params);
        let last = sample(&sys, 0, &out, response);
        Aqs {
            sys,
            minimizer,
            params,
            last,
            before: Vec::new(),
            cache,
            velocity,
        }
    }

    /// The factor cache (its [`FactorCache::profile`] splits the Hessian work).
    pub fn factor_cache(&self) -> &FactorCache {
        &self.cache
    }

    /// Continues from a checkpointed state at the minimum `last`.
    /// The velocity is recomputed from the state: a pure function of it, so the same bits.
    pub fn resumed(
        mut sys: System<P>,
        minimizer: Minimizer,
        params: AqsParams,
        last: Sample,
    ) -> Aqs<P> {
        let mut cache = factor_cache(&minimizer.params);
        sys.compute();
        let (_, velocity) = respond(&sys, &mut cache, &params, &minimizer.params);
        Aqs {
            sys,
            minimizer,
            params,
            last,
            before: Vec::new(),
            cache,
            velocity,
        }
    }

    /// One strain step: affine shear by dgamma, minimize, sample, detect an event.
    pub fn advance(&mut self) -> (Sample, Option<Event>) {
        let dg = self.params.dgamma;
        self.before = self.sys.state.unwrapped();
        self.sys.state.shear_affine(dg);
        if self.params.predictor && self.velocity.len() == self.sys.state.len() {
            self.sys.displace(&self.velocity, dg);
        }
        let out = self.minimizer.minimize_with(&mut self.sys, &mut self.cache);
        let (response, velocity) = respond(
            &self.sys,
            &mut self.cache,
            &self.params,
            &self.minimizer.params,
        );
        self.velocity = velocity;
        let s = sample(&self.sys, self.last.step + 1, &out, response);
        let drop = self.last.shear_stress - s.shear_stress;
        let energy_drop = self.last.energy - s.energy;
        let event = crate::observables::events::is_event(
            self.last.shear_stress,
            self.last.energy,
            s.shear_stress,
            s.energy,
            self.params.stress_drop_tol,
        )
        .then(|| {
            let now = self.sys.state.unwrapped();
            let t2 = self.params.moved_threshold * self.params.moved_threshold;
            let moved = now
                .iter()
                .zip(&self.before)
                .filter(|(&a, &b)| nonaffine_displacement(b, a, dg).norm2() > t2)
                .count();
            Event {
                step: s.step,
                strain: s.strain,
                stress_drop: drop,
                energy_drop,
                moved: Some(moved),
            }
        });
        self.last = s;
        (s, event)
    }
}

/// The factor cache of a run with these minimizer settings.
fn factor_cache(m: &MinimizeParams) -> FactorCache {
    FactorCache::with_ordering(m.newton.factorization, m.newton.ordering)
}

/// The elastic response of a minimum, as `params` asks for it, and the predictor velocity
/// (empty unless `predictor`). Factorizes at the minimum when the modulus is asked for or
/// the Newton minimizer will start from the factor; else leaves the cache empty.
fn respond<P: PairPotential>(
    sys: &System<P>,
    cache: &mut FactorCache,
    params: &AqsParams,
    minimize: &MinimizeParams,
) -> (Response, Vec<Vec2>) {
    if params.modulus || minimize.minimizer == MinimizerKind::Newton {
        let (r, v) = sys.elastic_response(cache, params.modulus && params.eigenvalue);
        (
            if params.modulus {
                r
            } else {
                Response::UNDEFINED
            },
            if params.predictor { v } else { Vec::new() },
        )
    } else {
        cache.invalidate();
        (Response::UNDEFINED, Vec::new())
    }
}

/// A quick steady state: minimizes `sys`, then shears it to `strain` in coarse steps of
/// 1e-3 with plain CG at ftol = 1e-10, past the AQS transient without paying for it in
/// fine steps (whose own short transient the caller discards). Used by the benchmarks and by
/// validation tier T4, whose committed starting states it made.
pub fn preshear<P: PairPotential>(sys: System<P>, strain: f64) -> System<P> {
    let coarse = MinimizeParams {
        minimizer: MinimizerKind::Cg,
        ftol: 1e-10,
        ..Default::default()
    };
    let steps = (strain / 1e-3).round() as u64;
    let mut aqs = Aqs::start(
        sys,
        Minimizer::new(coarse),
        AqsParams {
            steps,
            dgamma: 1e-3,
            modulus: false,
            predictor: false,
            ..Default::default()
        },
    );
    for _ in 0..steps {
        aqs.advance();
    }
    aqs.sys
}
