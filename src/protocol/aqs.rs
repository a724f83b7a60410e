//! Athermal quasistatic shear: affine step, minimize, sample; a plain loop that writes a run
//! directory, checkpoints, and resumes to the same bits.

use crate::analysis::chi4::{dgamma_avg_of_run, Chi4Accumulator, Chi4Source};
use crate::analysis::d2min::{d2min, nonaffine_displacements, Lattice};
use crate::contacts::contact_stats;
use crate::error::{Error, Result};
use crate::force::Stress;
use crate::hessian::{FactorCache, Response};
use crate::io::checkpoint;
use crate::io::lammps::{dump_frame, dump_frame_with_columns, read_data, write_data};
use crate::io::rundir::{create_run_dir, remove_stale_temps, write_npy_xy, AppendFile};
use crate::io::spec::AqsSpec;
use crate::io::{fmt_f64, write_atomic, Progress};
use crate::minimize::{MinimizeParams, Minimizer, MinimizerKind, Outcome};
use crate::neighbor::Neighbors;
use crate::potential::{Harmonic, PairPotential};
use crate::protocol::prepare::random_state;
use crate::state::State;
use crate::system::System;
use crate::vec2::Vec2;
use serde::{Deserialize, Serialize};
use std::path::Path;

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

/// Header of `observables.csv`.
pub const OBSERVABLES_HEADER: &str = "step,strain,energy,pressure,shear_stress,pxx,pyy,contacts,z,z_nr,rattlers,iterations,force_evals,residual_force,converged,born_modulus,shear_modulus,lowest_eigenvalue";

impl Sample {
    /// The CSV row (full round-trip precision).
    pub fn csv_row(&self) -> String {
        let f = fmt_f64;
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.step,
            f(self.strain),
            f(self.energy),
            f(self.pressure),
            f(self.shear_stress),
            f(self.pxx),
            f(self.pyy),
            self.contacts,
            f(self.z),
            f(self.z_nr),
            self.rattlers,
            self.iterations,
            self.force_evals,
            f(self.residual_force),
            self.converged as u8,
            f(self.response.born_modulus),
            f(self.response.shear_modulus),
            f(self.response.lowest_eigenvalue),
        )
    }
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
    /// Discs whose non-affine displacement over the step exceeds `moved_threshold`.
    pub moved: usize,
}

/// Header of `events.csv`.
pub const EVENTS_HEADER: &str = "step,strain,stress_drop,energy_drop,moved";

impl Event {
    /// The CSV row.
    pub fn csv_row(&self) -> String {
        let f = fmt_f64;
        format!(
            "{},{},{},{},{}",
            self.step,
            f(self.strain),
            f(self.stress_drop),
            f(self.energy_drop),
            self.moved
        )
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
    /// The latest sample.
    pub last: Sample,
    before: Vec<Vec2>,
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
    fn resumed(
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
        let event = crate::analysis::branches::is_event(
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
                .filter(|(a, b)| {
                    let u = Vec2::new(a.x - b.x - dg * b.y, a.y - b.y);
                    u.norm2() > t2
                })
                .count();
            Event {
                step: s.step,
                strain: s.strain,
                stress_drop: drop,
                energy_drop,
                moved,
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

/// Everything a resumed run needs, written every `checkpoint_every` steps.
#[derive(Serialize, Deserialize)]
struct AqsCheckpoint {
    state: State,
    neighbors: Neighbors,
    line_step: f64,
    last: Sample,
    /// Lengths of observables.csv, events.csv, snapshots/index.csv and trajectory.lammpstrj.
    lengths: [u64; 4],
    unconverged: u64,
    /// Length of events.lammpstrj (0 when the event dump is off).
    event_dump_len: u64,
    /// The in-run chi4 sums and ring buffer.
    chi4: Option<Chi4Accumulator>,
}

/// Files of a run directory.
pub mod files {
    /// The resolved spec.
    pub const SPEC: &str = "run.toml";
    /// One row per step.
    pub const OBSERVABLES: &str = "observables.csv";
    /// One row per plastic event.
    pub const EVENTS: &str = "events.csv";
    /// Snapshot index (step, strain, file).
    pub const SNAPSHOT_INDEX: &str = "snapshots/index.csv";
    /// LAMMPS dump trajectory.
    pub const DUMP: &str = "trajectory.lammpstrj";
    /// One LAMMPS dump frame per plastic event, with non-affine displacements and D2min.
    pub const EVENT_DUMP: &str = "events.lammpstrj";
    /// The checkpoint.
    pub const CHECKPOINT: &str = "checkpoint.bin";
    /// The starting minimum.
    pub const INITIAL: &str = "initial.data";
    /// The final configuration.
    pub const FINAL: &str = "final.data";
}

/// What a finished run reports.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Steps done in total.
    pub steps: u64,
    /// Steps whose minimization did not reach ftol.
    pub unconverged: u64,
    /// Wall time of this invocation, in s.
    pub seconds: f64,
    /// Force evaluations of this invocation.
    pub force_evals: u64,
}

struct Outputs {
    observables: AppendFile,
    events: AppendFile,
    index: AppendFile,
    dump: AppendFile,
    event_dump: Option<AppendFile>,
    chi4: Option<Chi4Accumulator>,
}

impl Outputs {
    fn sync(&mut self) -> Result<[u64; 4]> {
        if let Some(e) = &mut self.event_dump {
            e.sync()?;
        }
        Ok([
            self.observables.sync()?,
            self.events.sync()?,
            self.index.sync()?,
            self.dump.sync()?,
        ])
    }
}

/// Runs (or, with `resume`, continues) the AQS run of `spec` in directory `dir`.
pub fn run(spec: &AqsSpec, dir: &Path, force: bool, quiet: bool) -> Result<Summary> {
    spec.validate()?;
    let state = match &spec.config {
        Some(p) => read_data(p)?,
        None => random_state(spec.system.n, spec.system.phi, spec.system.seed)?,
    };
    if spec.event_dump.enabled {
        // the tilt leaves the box width between L and L / sqrt(1.25)
        let half = 0.5 * state.cell.lx.min(state.cell.ly) / 1.25f64.sqrt();
        if spec.event_dump.d2min_cutoff >= half {
            return Err(Error::invalid(
                "event_dump.d2min_cutoff",
                spec.event_dump.d2min_cutoff,
                &format!("must stay below half the sheared box width ({half:.3} d) for one minimum image per pair; lower it or set event_dump.enabled = false"),
            ));
        }
    }
    create_run_dir(dir, force)?;
    start_in(spec, state, dir, quiet)
}

/// Starts the AQS run of `spec` in the existing directory `dir` without removing anything
/// else in it (a sweep's job directory, which also holds its state point): the run's own
/// files are (re)created. Use [`run`] for a fresh directory.
pub fn run_in_place(spec: &AqsSpec, dir: &Path, quiet: bool) -> Result<Summary> {
    spec.validate()?;
    let state = match &spec.config {
        Some(p) => read_data(p)?,
        None => random_state(spec.system.n, spec.system.phi, spec.system.seed)?,
    };
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    start_in(spec, state, dir, quiet)
}

fn start_in(spec: &AqsSpec, state: State, dir: &Path, quiet: bool) -> Result<Summary> {
    std::fs::create_dir_all(dir.join("snapshots")).map_err(|e| Error::io(dir, e))?;
    write_atomic(&dir.join(files::SPEC), spec.to_toml().as_bytes())?;
    let sys = System::new(state, Harmonic::default(), spec.neighbor);
    let mut aqs = Aqs::start(sys, Minimizer::new(spec.minimize), spec.aqs);
    write_data(&dir.join(files::INITIAL), &aqs.sys.state)?;
    let mut out = Outputs {
        observables: AppendFile::create(&dir.join(files::OBSERVABLES), Some(OBSERVABLES_HEADER))?,
        events: AppendFile::create(&dir.join(files::EVENTS), Some(EVENTS_HEADER))?,
        index: AppendFile::create(&dir.join(files::SNAPSHOT_INDEX), Some("step,strain,file"))?,
        dump: AppendFile::create(&dir.join(files::DUMP), None)?,
        event_dump: spec
            .event_dump
            .enabled
            .then(|| AppendFile::create(&dir.join(files::EVENT_DUMP), None))
            .transpose()?,
        chi4: spec
            .chi4
            .enabled
            .then(|| Chi4Accumulator::new(aqs.sys.state.len(), &spec.chi4, spec.aqs.dgamma))
            .transpose()?,
    };
    let unconverged = u64::from(!aqs.last.converged);
    write_outputs(spec, dir, &aqs, &mut out, None)?;
    checkpoint_now(spec, dir, &mut aqs, &mut out, unconverged)?;
    drive(spec, dir, aqs, out, unconverged, quiet)
}

/// Continues the run in `dir` from its checkpoint. The rows written after the checkpoint are
/// cut first, so the result is bit-identical to an uninterrupted run.
pub fn resume(dir: &Path, quiet: bool) -> Result<Summary> {
    let spec = AqsSpec::read(&dir.join(files::SPEC))?;
    spec.validate()?;
    let ck_path = dir.join(files::CHECKPOINT);
    if !ck_path.exists() {
        return Err(Error::Checkpoint {
            path: ck_path,
            msg: "missing: the run was stopped before its first checkpoint; start it again with --force".into(),
        });
    }
    let ck: AqsCheckpoint = checkpoint::load(&ck_path)?;
    remove_stale_temps(dir)?;
    let out = Outputs {
        observables: AppendFile::reopen(&dir.join(files::OBSERVABLES), ck.lengths[0])?,
        events: AppendFile::reopen(&dir.join(files::EVENTS), ck.lengths[1])?,
        index: AppendFile::reopen(&dir.join(files::SNAPSHOT_INDEX), ck.lengths[2])?,
        dump: AppendFile::reopen(&dir.join(files::DUMP), ck.lengths[3])?,
        event_dump: spec
            .event_dump
            .enabled
            .then(|| AppendFile::reopen(&dir.join(files::EVENT_DUMP), ck.event_dump_len))
            .transpose()?,
        chi4: ck.chi4,
    };
    let sys = System::from_parts(ck.state, ck.neighbors, Harmonic::default());
    let mut minimizer = Minimizer::new(spec.minimize);
    minimizer.set_line_step(ck.line_step);
    let aqs = Aqs::resumed(sys, minimizer, spec.aqs, ck.last);
    drive(&spec, dir, aqs, out, ck.unconverged, quiet)
}

fn drive<P: PairPotential>(
    spec: &AqsSpec,
    dir: &Path,
    mut aqs: Aqs<P>,
    mut out: Outputs,
    mut unconverged: u64,
    quiet: bool,
) -> Result<Summary> {
    let t0 = std::time::Instant::now();
    let evals0 = aqs.sys.force_evals;
    let total = spec.aqs.steps;
    let mut progress = Progress::new(total, aqs.last.step, quiet);
    let every = |n: u64, k: u64| n > 0 && k.is_multiple_of(n);
    while aqs.last.step < total {
        let (s, event) = aqs.advance();
        if !s.converged {
            unconverged += 1;
            progress.warn(&format!(
                "step {}: minimizer stopped at |F| = {:.3e} after {} iterations",
                s.step, s.residual_force, s.iterations
            ));
        }
        write_outputs(spec, dir, &aqs, &mut out, event)?;
        if every(spec.output.checkpoint_every, s.step) || s.step == total {
            checkpoint_now(spec, dir, &mut aqs, &mut out, unconverged)?;
        }
        progress.set(s.step, || {
            format!("sigma {:.3e}  evals {}", s.shear_stress, s.force_evals)
        });
    }
    progress.finish();
    write_data(&dir.join(files::FINAL), &aqs.sys.state)?;
    if let Some(acc) = &out.chi4 {
        write_chi4(spec, dir, &aqs, acc)?;
    }
    if unconverged > 0 {
        eprintln!(
            "warning: {unconverged} of {total} steps did not reach ftol = {:e}",
            spec.minimize.ftol
        );
    }
    Ok(Summary {
        steps: aqs.last.step,
        unconverged,
        seconds: t0.elapsed().as_secs_f64(),
        force_evals: aqs.sys.force_evals - evals0,
    })
}

fn write_outputs<P: PairPotential>(
    spec: &AqsSpec,
    dir: &Path,
    aqs: &Aqs<P>,
    out: &mut Outputs,
    event: Option<Event>,
) -> Result<()> {
    let s = &aqs.last;
    out.observables.write_line(&s.csv_row())?;
    out.observables.flush()?;
    if let Some(e) = event {
        out.events.write_line(&e.csv_row())?;
        out.events.flush()?;
        if let Some(f) = &mut out.event_dump {
            f.write(&event_frame(spec, aqs, e.step)?)?;
            f.flush()?;
        }
    }
    if let Some(acc) = &mut out.chi4 {
        let y: Vec<f64> = aqs.sys.state.unwrapped().iter().map(|p| p.y).collect();
        acc.push(s.step, s.strain, &y)?;
    }
    let every = |n: u64| n > 0 && s.step.is_multiple_of(n);
    if every(spec.output.snapshot_every) {
        let name = format!("pos_{:08}.npy", s.step);
        write_npy_xy(
            &dir.join("snapshots").join(&name),
            &aqs.sys.state.unwrapped(),
        )?;
        out.index
            .write_line(&format!("{},{},{}", s.step, fmt_f64(s.strain), name))?;
    }
    if every(spec.output.dump_every) {
        let mut frame = String::new();
        dump_frame(&mut frame, s.step, &aqs.sys.state);
        out.dump.write(&frame)?;
    }
    Ok(())
}

/// Writes the checkpoint. What the run keeps between steps besides it (the factor cache) is
/// a function of the checkpointed state, so nothing is reset here.
fn checkpoint_now<P: PairPotential>(
    spec: &AqsSpec,
    dir: &Path,
    aqs: &mut Aqs<P>,
    out: &mut Outputs,
    unconverged: u64,
) -> Result<()> {
    let lengths = out.sync()?;
    let ck = AqsCheckpoint {
        state: aqs.sys.state.clone(),
        neighbors: aqs.sys.neighbors.clone(),
        line_step: aqs.minimizer.line_step(),
        last: aqs.last,
        lengths,
        unconverged,
        event_dump_len: out.event_dump.as_mut().map_or(Ok(0), |f| f.flush())?,
        chi4: out.chi4.clone(),
    };
    checkpoint::save(&dir.join(files::CHECKPOINT), &ck)?;
    if let Some(acc) = &out.chi4 {
        write_chi4(spec, dir, aqs, acc)?;
    }
    Ok(())
}

/// The in-run chi4 so far as `chi4.json` (+ tables), with dgamma_avg from the tables
/// written so far.
fn write_chi4<P: PairPotential>(
    spec: &AqsSpec,
    dir: &Path,
    aqs: &Aqs<P>,
    acc: &Chi4Accumulator,
) -> Result<()> {
    let l = aqs.sys.state.cell.area().sqrt();
    let dgamma_avg = dgamma_avg_of_run(dir, spec.chi4.transient)?;
    acc.result(
        Chi4Source::InRun,
        vec![dir.to_path_buf()],
        Some(l),
        dgamma_avg,
    )
    .write(dir)
}

/// The dump frame of the event at `step`: the state after the event, with the non-affine
/// displacement (ux, uy, u = |u|, in d) and D2min (in d^2) of every disc over the step.
fn event_frame<P: PairPotential>(spec: &AqsSpec, aqs: &Aqs<P>, step: u64) -> Result<String> {
    let now = aqs.sys.state.unwrapped();
    let dg = aqs.params.dgamma;
    let u = nonaffine_displacements(&aqs.before, &now, dg);
    let lat1 = Lattice::of(&aqs.sys.state);
    let lat0 = Lattice {
        shear: lat1.shear - dg,
        ..lat1
    };
    let d2 = d2min(&aqs.before, &now, lat0, lat1, spec.event_dump.d2min_cutoff)?;
    let (ux, uy): (Vec<f64>, Vec<f64>) = u.iter().map(|v| (v.x, v.y)).unzip();
    let un: Vec<f64> = u.iter().map(|v| v.norm()).collect();
    let mut frame = String::new();
    dump_frame_with_columns(
        &mut frame,
        step,
        &aqs.sys.state,
        &[("ux", &ux), ("uy", &uy), ("u", &un), ("d2min", &d2)],
    );
    Ok(frame)
}
