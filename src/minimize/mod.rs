//! Energy minimization: the Newton minimizer (Hessian-preconditioned CG, the AQS default),
//! FIRE 2.0 and Polak-Ribiere conjugate gradient, all stopping on the LAMMPS rule
//! |F|_2 <= ftol (the two-norm of the global 2N force vector).

mod cg;
mod fire;
mod newton;

pub use cg::CgScratch;
pub use fire::FireParams;
pub use newton::{NewtonParams, NewtonStats};

use crate::hessian::FactorCache;
use crate::potential::PairPotential;
use crate::system::{PressureBound, System};
use serde::{Deserialize, Serialize};

/// Which minimizer to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum MinimizerKind {
    /// Nonlinear conjugate gradient (Polak-Ribiere+, secant line search on F . h).
    Cg,
    /// FIRE 2.0 as LAMMPS `min_style fire` (semi-implicit Euler, half step back).
    Fire,
    /// CG preconditioned with a sparse Cholesky factor of the Hessian, falling back to
    /// `newton.fallback` at instabilities (the default).
    Newton,
}

/// Minimizer settings; the defaults are LAMMPS's where LAMMPS has one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "RawMinimizeParams")]
pub struct MinimizeParams {
    /// Which algorithm.
    pub minimizer: MinimizerKind,
    /// Stop when the two-norm of the global force vector is <= ftol, in k d.
    pub ftol: f64,
    /// Iteration cap (LAMMPS `maxiter`). Hitting it is reported, never silent.
    pub max_iterations: u64,
    /// Force-evaluation cap (LAMMPS `maxeval`).
    pub max_evaluations: u64,
    /// Largest displacement of any disc coordinate in one line-search move or FIRE step, in d
    /// (LAMMPS `min_modify dmax`).
    pub dmax: f64,
    /// FIRE settings.
    pub fire: FireParams,
    /// Newton-minimizer settings.
    pub newton: NewtonParams,
    /// Also stop, as converged, once the energy certifies an unjammed minimum: once
    /// [`System::pressure_bound`] of the current energy is at most this pressure (k), as is
    /// then the pressure of every point further down. AQS sets it from `aqs.stop_unjammed`
    /// (not a key of `[minimize]`).
    #[serde(skip)]
    pub unjammed_stop: Option<f64>,
}

/// [`MinimizeParams`] as read, before the old `newton.enabled` is translated.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawMinimizeParams {
    minimizer: MinimizerKind,
    ftol: f64,
    max_iterations: u64,
    max_evaluations: u64,
    dmax: f64,
    fire: FireParams,
    newton: NewtonParams,
}

impl Default for RawMinimizeParams {
    fn default() -> Self {
        let d = MinimizeParams::default();
        RawMinimizeParams {
            minimizer: d.minimizer,
            ftol: d.ftol,
            max_iterations: d.max_iterations,
            max_evaluations: d.max_evaluations,
            dmax: d.dmax,
            fire: d.fire,
            newton: d.newton,
        }
    }
}

impl From<RawMinimizeParams> for MinimizeParams {
    /// Old specs: `newton.enabled = true` was "the fast path, then `minimizer`", which is
    /// `minimizer = "newton"` with that fallback; `newton.refresh_every` is
    /// `refactor_every`; `enabled = false` keeps the old `minimizer` (so an old run
    /// directory with `minimizer = "cg"` resumes with plain CG).
    fn from(r: RawMinimizeParams) -> Self {
        let mut newton = r.newton;
        let mut minimizer = r.minimizer;
        if newton.enabled {
            if minimizer != MinimizerKind::Newton {
                newton.fallback = minimizer;
            }
            minimizer = MinimizerKind::Newton;
        }
        if let Some(k) = newton.refresh_every {
            newton.refactor_every = k;
        }
        newton.enabled = false;
        newton.max_iterations = None;
        newton.refresh_every = None;
        MinimizeParams {
            minimizer,
            ftol: r.ftol,
            max_iterations: r.max_iterations,
            max_evaluations: r.max_evaluations,
            dmax: r.dmax,
            fire: r.fire,
            newton,
            unjammed_stop: None,
        }
    }
}

impl Default for MinimizeParams {
    fn default() -> Self {
        MinimizeParams {
            minimizer: MinimizerKind::Newton,
            ftol: 1e-12,
            max_iterations: 1_000_000,
            max_evaluations: 10_000_000,
            dmax: 0.1,
            fire: FireParams::default(),
            newton: NewtonParams::default(),
            unjammed_stop: None,
        }
    }
}

impl MinimizeParams {
    /// Checks ranges; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str) -> crate::Result<()> {
        use crate::error::Error;
        let f = |k: &str| format!("{prefix}{k}");
        if !(self.ftol.is_finite() && self.ftol > 0.0) {
            return Err(Error::invalid(&f("ftol"), self.ftol, "must be positive"));
        }
        if self.max_iterations == 0 {
            return Err(Error::invalid(
                &f("max_iterations"),
                0,
                "must be at least 1",
            ));
        }
        if self.max_evaluations == 0 {
            return Err(Error::invalid(
                &f("max_evaluations"),
                0,
                "must be at least 1",
            ));
        }
        if !(self.dmax.is_finite() && self.dmax > 0.0) {
            return Err(Error::invalid(&f("dmax"), self.dmax, "must be positive"));
        }
        self.fire.validate(&f("fire."))?;
        self.newton.validate(&f("newton."))
    }

    /// The minimizer of a quench from a random state: far from any minimum a Hessian
    /// preconditioner has nothing to offer, so Newton's fallback quenches (the same bits as
    /// before Newton became the default).
    pub fn for_quench(mut self) -> MinimizeParams {
        if self.minimizer == MinimizerKind::Newton {
            self.minimizer = self.newton.fallback;
        }
        self
    }
}

/// Why a minimization stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    /// |F|_2 <= ftol: converged.
    ForceTolerance,
    /// The iteration cap was hit.
    MaxIterations,
    /// The force-evaluation cap was hit.
    MaxEvaluations,
    /// CG's line search could not move along the steepest-descent direction.
    LineSearch,
    /// FIRE saw P = F . v <= 0 more than `max_vdotf_negative` times in a row.
    StuckUphill,
    /// The energy certifies an unjammed minimum ([`MinimizeParams::unjammed_stop`]):
    /// converged.
    Unjammed,
}

/// What a minimization did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// Iterations (CG directions or FIRE steps).
    pub iterations: u64,
    /// Force evaluations, the initial one included.
    pub force_evals: u64,
    /// Final two-norm of the force, in k d.
    pub residual: f64,
    /// Why it stopped.
    pub stop: StopReason,
}

impl Outcome {
    /// True if it stopped on the force tolerance or at a certified unjammed state.
    pub fn converged(&self) -> bool {
        matches!(self.stop, StopReason::ForceTolerance | StopReason::Unjammed)
    }
}

/// When a minimization has converged: |F|^2 <= ftol^2, or an energy low enough to certify an
/// unjammed minimum ([`MinimizeParams::unjammed_stop`]). One rule for every minimizer.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Goal {
    ftol2: f64,
    unjammed_stop: Option<(f64, PressureBound)>,
}

impl Goal {
    /// The goal of a minimization of `sys` with `params`.
    pub(crate) fn of<P: PairPotential>(params: &MinimizeParams, sys: &System<P>) -> Goal {
        Goal {
            ftol2: params.ftol * params.ftol,
            unjammed_stop: params
                .unjammed_stop
                .map(|p| (p, sys.pressure_bound_constants())),
        }
    }

    /// Why the minimization stops at the latest evaluation of `sys`, whose |F|^2 is `f2`, if
    /// it does.
    pub(crate) fn reached<P: PairPotential>(&self, sys: &System<P>, f2: f64) -> Option<StopReason> {
        if f2 <= self.ftol2 {
            Some(StopReason::ForceTolerance)
        } else if self
            .unjammed_stop
            .is_some_and(|(p, bound)| bound.of(&sys.potential, sys.eval.energy) <= p)
        {
            Some(StopReason::Unjammed)
        } else {
            None
        }
    }
}

/// Reusable working memory of the minimizers, so that repeated minimizations allocate nothing.
#[derive(Debug, Default)]
pub struct Minimizer {
    /// The settings.
    pub params: MinimizeParams,
    cg: CgScratch,
    fire: fire::FireScratch,
    newton: newton::NewtonScratch,
    /// The factor cache of standalone [`Minimizer::minimize`] calls (AQS passes its own).
    cache: FactorCache,
    /// The kind of minimum the next minimization starts from (sheared): near unjamming the
    /// Newton minimizer picks its path by it (its module docs). AQS sets it per step from
    /// the previous minimum's pressure.
    pub start: Start,
}

/// The minimum a minimization starts from, sheared, by its pressure p (k/d).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Start {
    /// Jammed with p above 1e-4 k (the Newton minimizer's `FRAGILE_PRESSURE`), or unknown.
    #[default]
    Jammed,
    /// Jammed with p at most 1e-4 k: the Newton minimizer's fallback
    /// is Levenberg-Marquardt, not CG.
    Fragile,
    /// Unjammed: the Newton minimizer runs Levenberg-Marquardt from the start.
    Unjammed,
}

impl Start {
    /// The start from a minimum of pressure `p`, unjammed at most `unjammed_pressure` (the
    /// caller's rule: [`crate::observables::events::UNJAMMED_PRESSURE`] in AQS).
    pub fn of_pressure(p: f64, unjammed_pressure: f64) -> Start {
        if p <= unjammed_pressure {
            Start::Unjammed
        } else if p <= newton::FRAGILE_PRESSURE {
            Start::Fragile
        } else {
            Start::Jammed
        }
    }
}

impl Minimizer {
    /// A minimizer with these settings.
    pub fn new(params: MinimizeParams) -> Minimizer {
        Minimizer {
            params,
            ..Default::default()
        }
    }

    /// CG's remembered line-search step (it seeds the next minimization; part of a checkpoint).
    pub fn line_step(&self) -> f64 {
        self.cg.alpha
    }

    /// What the Newton minimizer did so far.
    pub fn newton_stats(&self) -> NewtonStats {
        self.newton.stats
    }

    /// Restores the remembered line-search step from a checkpoint.
    pub fn set_line_step(&mut self, alpha: f64) {
        self.cg.alpha = alpha;
    }

    /// Minimizes the energy of `sys` from its current positions. Evaluates the forces first
    /// (the positions may have changed), so even an already converged state costs one
    /// evaluation. On return `sys.eval` describes the final positions. The Newton minimizer
    /// starts from a fresh factorization (no factor is carried over between calls).
    pub fn minimize<P: PairPotential>(&mut self, sys: &mut System<P>) -> Outcome {
        let mut cache = std::mem::take(&mut self.cache);
        cache.invalidate();
        let out = self.minimize_with(sys, &mut cache);
        self.cache = cache;
        out
    }

    /// As [`Minimizer::minimize`], the Newton minimizer starting from the factor in `cache`
    /// (if it holds one for this N) and leaving its last factor there. The other minimizers
    /// do not touch it.
    pub fn minimize_with<P: PairPotential>(
        &mut self,
        sys: &mut System<P>,
        cache: &mut FactorCache,
    ) -> Outcome {
        let start = sys.force_evals;
        sys.compute();
        let p = &self.params;
        let mut out = match p.minimizer {
            MinimizerKind::Cg => cg::minimize(sys, p, &mut self.cg, start),
            MinimizerKind::Fire => fire::minimize(sys, p, &mut self.fire, start),
            MinimizerKind::Newton => newton::minimize(
                sys,
                p,
                &mut self.newton,
                &mut self.cg,
                &mut self.fire,
                cache,
                start,
                self.start,
            ),
        };
        out.force_evals = sys.force_evals - start;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbor::NeighborParams;
    use crate::potential::Harmonic;
    use crate::protocol::prepare::random_state;

    fn quench(kind: MinimizerKind, n: usize, phi: f64, seed: u64) -> (Outcome, System<Harmonic>) {
        let st = random_state(n, phi, seed).unwrap();
        let mut sys = System::new(st, Harmonic::default(), NeighborParams::default());
        let mut params = MinimizeParams {
            minimizer: kind,
            ..Default::default()
        };
        params.fire.dt = 0.05;
        let out = Minimizer::new(params).minimize(&mut sys);
        (out, sys)
    }

    #[test]
    fn both_minimizers_reach_ftol_from_random_states() {
        for kind in [MinimizerKind::Cg, MinimizerKind::Fire] {
            for (n, phi) in [(64, 0.9), (200, 0.86)] {
                let (out, sys) = quench(kind, n, phi, 7);
                assert!(out.converged(), "{kind:?} N={n}: {out:?}");
                assert!(out.residual <= 1e-12);
                assert!((sys.eval.force_norm() - out.residual).abs() < 1e-18);
                assert!(sys.eval.energy > 0.0);
            }
        }
    }

    #[test]
    fn cg_and_fire_find_the_same_minimum_from_a_perturbed_minimum() {
        let (_, base) = quench(MinimizerKind::Cg, 100, 0.9, 3);
        let mut a = base.clone();
        for (k, p) in a.state.pos.iter_mut().enumerate() {
            p.x += 1e-4 * ((k * 7919) % 13) as f64 / 13.0;
            p.y -= 1e-4 * ((k * 104729) % 17) as f64 / 17.0;
        }
        let mut b = a.clone();
        let mut pc = MinimizeParams {
            minimizer: MinimizerKind::Cg,
            ..Default::default()
        };
        Minimizer::new(pc).minimize(&mut a);
        pc.minimizer = MinimizerKind::Fire;
        pc.fire.dt = 0.05;
        Minimizer::new(pc).minimize(&mut b);
        let rel = (a.eval.energy - b.eval.energy).abs() / a.eval.energy;
        // both stop at |F| <= 1e-12; E - E_min ~ |F|^2 / (2 lambda_min): far below 1e-10 relative
        assert!(rel < 1e-10, "{rel}");
    }
}

#[cfg(test)]
mod fast_path_tests {
    use super::*;
    use crate::neighbor::NeighborParams;
    use crate::observables::events::UNJAMMED_PRESSURE;
    use crate::potential::Harmonic;
    use crate::protocol::aqs::{Aqs, AqsParams};
    use crate::protocol::prepare::prepare;

    /// From an unjammed minimum sheared by one step, the Gauss-Newton path reaches the same
    /// tolerance at an unjammed minimum again, in a fraction of the evaluations of the
    /// Hessian path (which falls back to CG: the Hessian of a floppy network with
    /// compressed contacts is indefinite). Below phi_c at N = 400 every minimum is unjammed.
    #[test]
    fn an_unjammed_start_minimizes_along_the_gauss_newton_matrix() {
        let (st, _) = prepare(400, 0.83, 2, MinimizeParams::default()).unwrap();
        let mut base = System::new(st, Harmonic::default(), NeighborParams::default());
        base.compute();
        assert!(
            base.stress().pressure <= UNJAMMED_PRESSURE,
            "an unjammed start"
        );
        base.state.shear_affine(5e-5);
        let run = |unjammed: bool| {
            let mut sys = base.clone();
            let mut m = Minimizer::new(MinimizeParams::default());
            m.start = if unjammed {
                Start::Unjammed
            } else {
                Start::Jammed
            };
            let out = m.minimize_with(&mut sys, &mut FactorCache::default());
            (out, sys.stress().pressure, m.newton_stats())
        };
        let (gn, p_gn, s_gn) = run(true);
        let (h, p_h, s_h) = run(false);
        assert!(gn.converged() && h.converged(), "{gn:?} {h:?}");
        assert!(p_gn <= UNJAMMED_PRESSURE && p_h <= UNJAMMED_PRESSURE);
        assert!(s_gn.gauss_newton > 0 && s_h.gauss_newton == 0);
        assert!(
            gn.force_evals * 5 < h.force_evals,
            "{} against {}",
            gn.force_evals,
            h.force_evals
        );
    }

    /// The unjammed stop is a certificate: every minimizer, from an unjammed minimum sheared
    /// by one step, stops (as converged) at a point whose energy bounds the pressure below
    /// UNJAMMED_PRESSURE, for fewer evaluations than to ftol; minimized on from there to
    /// ftol, the minimum is unjammed, with lower energy and a pressure within the bound.
    #[test]
    fn the_unjammed_stop_certifies_an_unjammed_minimum_for_every_minimizer() {
        let (st, _) = prepare(400, 0.83, 2, MinimizeParams::default()).unwrap();
        let mut base = System::new(st, Harmonic::default(), NeighborParams::default());
        base.compute();
        base.state.shear_affine(5e-5);
        for kind in [
            MinimizerKind::Newton,
            MinimizerKind::Cg,
            MinimizerKind::Fire,
        ] {
            let minimize = |sys: &mut System<Harmonic>, stop: Option<f64>| {
                let mut params = MinimizeParams {
                    minimizer: kind,
                    unjammed_stop: stop,
                    ..Default::default()
                };
                params.fire.dt = 0.05;
                let mut m = Minimizer::new(params);
                m.start = Start::Unjammed;
                m.minimize_with(sys, &mut FactorCache::default())
            };
            let mut sys = base.clone();
            let stopped = minimize(&mut sys, Some(UNJAMMED_PRESSURE));
            let e_stop = sys.eval.energy;
            assert_eq!(stopped.stop, StopReason::Unjammed, "{kind:?}");
            assert!(stopped.converged() && stopped.residual > 1e-12, "{kind:?}");
            assert!(sys.pressure_bound(e_stop) <= UNJAMMED_PRESSURE);
            assert!(sys.stress().pressure <= UNJAMMED_PRESSURE);
            let rest = minimize(&mut sys, None);
            assert!(
                rest.stop == StopReason::ForceTolerance,
                "{kind:?}: {rest:?}"
            );
            let p = sys.stress().pressure;
            assert!(
                sys.eval.energy <= e_stop && p <= UNJAMMED_PRESSURE,
                "{kind:?}: {p:e}"
            );
            let full = minimize(&mut base.clone(), None);
            assert!(
                stopped.force_evals < full.force_evals,
                "{kind:?}: {} against {} to ftol",
                stopped.force_evals,
                full.force_evals
            );
        }
    }

    /// The Newton minimizer and plain CG land in the same minimum on elastic branches:
    /// both stop at |F| <= 1e-12 in the same basin, so sigma differs by ~|F| |dsigma/dx|,
    /// far below 1e-10; the first plastic event falls at the same step.
    #[test]
    fn newton_and_plain_paths_agree_step_by_step_on_elastic_branches() {
        let (st, _) = prepare(256, 0.9, 4, MinimizeParams::default()).unwrap();
        let run = |fast: bool| {
            let sys = System::new(st.clone(), Harmonic::default(), NeighborParams::default());
            let p = MinimizeParams {
                minimizer: if fast {
                    MinimizerKind::Newton
                } else {
                    MinimizerKind::Cg
                },
                ..Default::default()
            };
            let mut aqs = Aqs::start(sys, Minimizer::new(p), AqsParams::default());
            (0..300).map(|_| aqs.advance()).collect::<Vec<_>>()
        };
        let (fast, plain) = (run(true), run(false));
        let first = |r: &[(
            crate::protocol::aqs::Sample,
            Option<crate::protocol::aqs::Event>,
        )]| { r.iter().position(|(_, e)| e.is_some()) };
        let (ef, ep) = (first(&fast), first(&plain));
        assert_eq!(ef, ep, "first event");
        let upto = ef.unwrap_or(fast.len());
        assert!(upto > 20, "an elastic branch to compare: {upto} steps");
        for k in 0..upto {
            let d = (fast[k].0.shear_stress - plain[k].0.shear_stress).abs();
            assert!(d < 1e-10, "step {k}: {d:e}");
            assert!(fast[k].0.converged && plain[k].0.converged);
        }
        let evals = |r: &[(
            crate::protocol::aqs::Sample,
            Option<crate::protocol::aqs::Event>,
        )]| {
            let mut v: Vec<u64> = r[..upto].iter().map(|(s, _)| s.force_evals).collect();
            v.sort();
            v[v.len() / 2]
        };
        assert!(
            evals(&fast) * 5 < evals(&plain),
            "fast {} vs plain {}",
            evals(&fast),
            evals(&plain)
        );
    }
}
