//! Athermal quasistatic shear as a stepper: affine step, minimize, sample, detect an event.
//! It touches no files; [`crate::run::aqs`] drives it in a run directory.

use crate::cell::nonaffine_displacement;
use crate::contacts::contact_stats;
use crate::error::{Error, Result};
use crate::force::Stress;
use crate::hessian::{FactorCache, Response};
use crate::minimize::{MinimizeParams, Minimizer, MinimizerKind, Outcome, Start};
use crate::neighbor::SortSchedule;
use crate::observables::events::{EventRule, Instability, UNJAMMED_PRESSURE};
use crate::potential::PairPotential;
use crate::protocol::instability::locate;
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
    /// eps_D of the event rule, in k d^2: a step is a plastic event when it dissipates
    /// D = A (sigma_{k-1} + sigma_k) dgamma / 2 - Delta E > eps_D
    /// ([`crate::observables::events`]). Unset (the default): the calibrated
    /// max(1e-7 (dgamma / 5e-5)^3, 1e-14 N), at the top of the trapezoid error of elastic
    /// steps ([`crate::observables::events::default_threshold`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dissipation_threshold: Option<f64>,
    /// The old event rule's stress tolerance (sigma fell by more *and* E fell), replaced by
    /// `dissipation_threshold`. Read so that older run directories still analyze (their
    /// events are recomputed by the dissipation rule); a new run or a resume that sets it
    /// is refused with what it now means. Never written.
    #[serde(rename = "stress_drop_tol", skip_serializing)]
    pub legacy_stress_drop_tol: Option<f64>,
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
    /// Locate each plastic event below the strain step: bisect its step on the branch it
    /// started from until the instability strain is known to 1e-3 dgamma
    /// ([`crate::protocol::instability`]), one row of `instabilities.csv` per event. The run's
    /// trajectory is the same bits either way; it costs about ten minimizations per event, half
    /// of them avalanches, so it is off by default.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub locate_events: bool,
    /// Stop a minimization as soon as its energy certifies an unjammed minimum: once the
    /// bound p <= r_max F(E, 3N) / (2A) of [`System::pressure_bound`] is at most
    /// [`UNJAMMED_PRESSURE`], the minimum below is unjammed whatever the minimizer does next
    /// (E only falls). Near phi_c the Gauss-Newton path otherwise spends most of an unjammed
    /// step taking E from ~1e-12 to ~1e-26 k d^2. The state is then not at |F| <= ftol but
    /// its overlaps are below sqrt(E/k) ~ 1e-6 d (against an affine step of dgamma L / 2 ~
    /// 1e-3 d), its p below 1e-7 k; jammed states are untouched (the same bits). False:
    /// every step to ftol.
    pub stop_unjammed: bool,
    /// When the discs are sorted for locality (not a spec key).
    #[serde(skip)]
    pub sort: SortSchedule,
}

impl Default for AqsParams {
    fn default() -> Self {
        AqsParams {
            steps: 2000,
            dgamma: 5e-5,
            dissipation_threshold: None,
            legacy_stress_drop_tol: None,
            moved_threshold: 0.01,
            modulus: true,
            eigenvalue: false,
            predictor: false,
            locate_events: false,
            stop_unjammed: true,
            sort: SortSchedule::default(),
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
        if let Some(t) = self.legacy_stress_drop_tol {
            return Err(Error::invalid(
                &f("stress_drop_tol"),
                t,
                &format!("is gone: an event is now a step that dissipates energy, D = A (sigma_prev + sigma) dgamma / 2 - dE > {prefix}dissipation_threshold (k d^2; unset: the calibrated max(1e-7 (dgamma / 5e-5)^3, 1e-14 N)); delete the key, or set {prefix}dissipation_threshold"),
            ));
        }
        if let Some(t) = self.dissipation_threshold {
            if !(t.is_finite() && t >= 0.0) {
                return Err(Error::invalid(
                    &f("dissipation_threshold"),
                    t,
                    "must be an energy >= 0 (k d^2)",
                ));
            }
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

/// A plastic event (a step that dissipated more than eps_D): one row of `events.csv`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// The step that dissipated.
    pub step: u64,
    /// Cumulative strain after the event.
    pub strain: f64,
    /// sigma before - sigma after, in k (> 0 for a stress drop).
    pub stress_drop: f64,
    /// E before - E after, in k d^2 (negative when the step's work exceeded what the event
    /// released).
    pub energy_drop: f64,
    /// D = A (sigma_before + sigma_after) dgamma / 2 - (E_after - E_before) > eps_D, in k d^2.
    pub dissipation: f64,
    /// The stress did not fall: a stress-raising event, which ends a branch but is no drop.
    pub raises_stress: bool,
    /// Largest single-disc non-affine displacement of the step
    /// ([`crate::cell::nonaffine_displacement`]), in d (NaN when unknown: a run imported from
    /// LAMMPS, or events recomputed from an older run's observables).
    pub max_nonaffine: f64,
    /// Discs whose non-affine displacement over the step exceeds `moved_threshold` (None
    /// when unknown, as for `max_nonaffine`).
    pub moved: Option<usize>,
}

impl Event {
    /// The event of step `s` after `prev` as `rule` classifies it (None: elastic), with
    /// unknown displacements.
    pub fn of(prev: &Sample, s: &Sample, rule: &EventRule) -> Option<Event> {
        let c = rule.classify(
            s.strain - prev.strain,
            prev.shear_stress,
            prev.energy,
            s.shear_stress,
            s.energy,
        );
        c.event.then_some(Event {
            step: s.step,
            strain: s.strain,
            stress_drop: prev.shear_stress - s.shear_stress,
            energy_drop: prev.energy - s.energy,
            dissipation: c.dissipation,
            raises_stress: c.rising,
            max_nonaffine: f64::NAN,
            moved: None,
        })
    }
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
    /// The event rule (eps_D from `params` and the box).
    pub rule: EventRule,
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
    /// The latest step's event located below the strain step (`locate_events`; None on
    /// elastic steps).
    pub located: Option<Instability>,
}

impl<P: PairPotential> Aqs<P> {
    /// Minimizes the starting configuration (step 0) and returns the run.
    pub fn start(mut sys: System<P>, minimizer: Minimizer, params: AqsParams) -> Aqs<P> {
        let mut minimizer = with_stop(minimizer, &params);
        let out = minimizer.minimize(&mut sys);
        if params.sort.due(0, sys.state.len()) {
            sys.sort_discs();
        }
        let mut cache = factor_cache(&minimizer.params);
        let (response, velocity) = respond(&sys, &mut cache, &params, &minimizer.params);
        let last = sample(&sys, 0, &out, response);
        Aqs {
            rule: rule_of(&sys, &params),
            sys,
            minimizer,
            params,
            last,
            before: Vec::new(),
            cache,
            velocity,
            located: None,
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
        let minimizer = with_stop(minimizer, &params);
        let mut cache = factor_cache(&minimizer.params);
        sys.compute();
        let (_, velocity) = respond(&sys, &mut cache, &params, &minimizer.params);
        Aqs {
            rule: rule_of(&sys, &params),
            sys,
            minimizer,
            params,
            last,
            before: Vec::new(),
            cache,
            velocity,
            located: None,
        }
    }

    /// One strain step: affine shear by dgamma, minimize, sample, detect an event.
    pub fn advance(&mut self) -> (Sample, Option<Event>) {
        let dg = self.params.dgamma;
        let start = self.params.locate_events.then(|| self.sys.clone());
        self.before = self.sys.state.unwrapped();
        self.sys.state.shear_affine(dg);
        if self.params.predictor && self.velocity.len() == self.sys.state.len() {
            self.sys.displace(&self.velocity, dg);
        }
        self.minimizer.start = Start::of_pressure(self.last.pressure, UNJAMMED_PRESSURE);
        let out = self.minimizer.minimize_with(&mut self.sys, &mut self.cache);
        // the safe point of the locality sort: at a minimum, before its factorization
        if self
            .params
            .sort
            .due(self.last.step + 1, self.sys.state.len())
        {
            let order = self.sys.sort_discs();
            self.before = order.iter().map(|&k| self.before[k as usize]).collect();
        }
        let (response, velocity) = respond(
            &self.sys,
            &mut self.cache,
            &self.params,
            &self.minimizer.params,
        );
        self.velocity = velocity;
        let s = sample(&self.sys, self.last.step + 1, &out, response);
        let event = Event::of(&self.last, &s, &self.rule).map(|e| {
            let now = self.sys.state.unwrapped();
            let t2 = self.params.moved_threshold * self.params.moved_threshold;
            let u2: Vec<f64> = now
                .iter()
                .zip(&self.before)
                .map(|(&a, &b)| nonaffine_displacement(b, a, dg).norm2())
                .collect();
            Event {
                max_nonaffine: u2.iter().copied().fold(0.0, f64::max).sqrt(),
                moved: Some(u2.iter().filter(|&&v| v > t2).count()),
                ..e
            }
        });
        self.located = match (&event, start) {
            (Some(e), Some(start)) => Some(locate(
                &start,
                e.step,
                dg,
                self.minimizer.params,
                &self.rule,
            )),
            _ => None,
        };
        self.last = s;
        (s, event)
    }
}

/// The minimizer with the unjammed stop of `params` ([`AqsParams::stop_unjammed`]).
fn with_stop(mut minimizer: Minimizer, params: &AqsParams) -> Minimizer {
    minimizer.params.unjammed_stop = params.stop_unjammed.then_some(UNJAMMED_PRESSURE);
    minimizer
}

/// The event rule of a run: its box area, N and strain step.
fn rule_of<P: PairPotential>(sys: &System<P>, params: &AqsParams) -> EventRule {
    EventRule::new(
        sys.state.cell.area(),
        sys.state.len(),
        params.dgamma,
        params.dissipation_threshold,
    )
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
            // every step to ftol, as when T4's committed starting states were made
            stop_unjammed: false,
            ..Default::default()
        },
    );
    for _ in 0..steps {
        aqs.advance();
    }
    aqs.sys
}
