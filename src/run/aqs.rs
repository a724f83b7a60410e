//! An AQS run directory: the [`Aqs`] stepper driven by [`super::driver`], with its tables
//! (observables, events, snapshots, dumps) and the in-run chi4 sums.

use super::columns::{SnapshotRow, EVENTS, INSTABILITIES, OBSERVABLES, SNAPSHOT_INDEX};
use super::driver::{self, Protocol, TableFile, Tables};
use super::layout;
use super::progress::Observer;
use super::spec::AqsSpec;
use crate::error::{Error, Result};
use crate::io::lammps::{dump_frame, dump_frame_with_columns, read_data, write_data};
use crate::io::npy::write_npy_xy;
use crate::minimize::Minimizer;
use crate::neighbor::Neighbors;
use crate::observables::chi4::{Chi4Accumulator, Chi4Source};
use crate::observables::d2min::{d2min, nonaffine_displacements, Lattice};
use crate::potential::PairPotential;
use crate::protocol::aqs::{Aqs, Event, Sample};
use crate::protocol::prepare::random_state;
use crate::state::State;
use crate::system::System;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What a finished run reports.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Steps done in total.
    pub steps: u64,
    /// Steps done by this invocation (fewer than `steps` after a resume).
    pub steps_now: u64,
    /// Steps whose minimization did not reach ftol, in total.
    pub unconverged: u64,
    /// Wall time of this invocation (its preparation included), in s.
    pub seconds: f64,
    /// Wall time of the run over every invocation, in s, from `wall_time.json` (NaN after
    /// resuming a run of an older jamflow, which wrote none).
    pub seconds_total: f64,
    /// Force evaluations of this invocation.
    pub force_evals: u64,
}

/// Runs the AQS run of `spec` in the fresh directory `dir` (`force`: replace an existing run
/// directory).
pub fn run(
    spec: &AqsSpec,
    dir: &Path,
    force: bool,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let since = std::time::Instant::now();
    let state = start_state(spec)?;
    let replaced = super::replace_run_dir(dir, force)?;
    let lock = super::RunLock::take(dir)?;
    start_in(spec, state, dir, &lock, replaced, observer, since)
}

/// Starts the AQS run of `spec` in the existing directory `dir` without removing anything
/// else in it (a sweep's job directory, which also holds its state point): the run's own
/// files are (re)created. The caller holds the directory's `lock`. Use [`run`] for a fresh
/// directory.
pub fn run_in_place(
    spec: &AqsSpec,
    dir: &Path,
    lock: &super::RunLock,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let since = std::time::Instant::now();
    let state = start_state(spec)?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    start_in(
        spec,
        state,
        dir,
        lock,
        super::Replaced::none(),
        observer,
        since,
    )
}

/// Continues the run in `dir` from its checkpoint, bit-identically, under its lock.
pub fn resume(dir: &Path, observer: &mut dyn Observer) -> Result<Summary> {
    let lock = super::RunLock::take(dir)?;
    resume_locked(dir, &lock, observer)
}

/// [`resume`] by a caller that holds the directory's `lock` (a sweep job).
pub fn resume_locked(
    dir: &Path,
    lock: &super::RunLock,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let spec = AqsSpec::read(&dir.join(layout::SPEC))?;
    crate::with_potential!(spec.potential, |p| driver::resume(
        dir,
        lock,
        observer,
        |spec: AqsSpec, saved| Ok(AqsRun::restore(spec, saved, p))
    ))
}

/// The validated spec's starting configuration (not yet minimized).
fn start_state(spec: &AqsSpec) -> Result<State> {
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
    Ok(state)
}

fn start_in(
    spec: &AqsSpec,
    state: State,
    dir: &Path,
    lock: &super::RunLock,
    replaced: super::Replaced,
    observer: &mut dyn Observer,
    since: std::time::Instant,
) -> Result<Summary> {
    crate::with_potential!(spec.potential, |p| {
        let sys = System::new(state, p, spec.neighbor);
        start_system(spec, sys, dir, lock, replaced, observer, since)
    })
}

fn start_system<P: PairPotential>(
    spec: &AqsSpec,
    sys: System<P>,
    dir: &Path,
    lock: &super::RunLock,
    replaced: super::Replaced,
    observer: &mut dyn Observer,
    since: std::time::Instant,
) -> Result<Summary> {
    let aqs = Aqs::start(sys, Minimizer::new(spec.minimize), spec.aqs);
    let chi4 = spec
        .chi4
        .enabled
        .then(|| Chi4Accumulator::new(aqs.sys.state.len(), &spec.chi4, spec.aqs.dgamma))
        .transpose()?;
    let run = AqsRun {
        spec: spec.clone(),
        unconverged: u64::from(!aqs.last.converged),
        evals0: aqs.sys.force_evals,
        aqs,
        chi4,
    };
    driver::start(run, spec, dir, lock, replaced, observer, since)
}

/// The tables, in [`Protocol::tables`] order.
const TABLE_OBSERVABLES: usize = 0;
const TABLE_EVENTS: usize = 1;
const TABLE_INDEX: usize = 2;
const TABLE_DUMP: usize = 3;
/// The optional tables follow, in this order, when the spec asks for them.
const TABLE_EVENT_DUMP: usize = 4;

/// The index of `instabilities.csv` (after the event dump when there is one).
fn table_instabilities(spec: &AqsSpec) -> usize {
    TABLE_EVENT_DUMP + usize::from(spec.event_dump.enabled)
}

/// An AQS run in a run directory.
struct AqsRun<P: PairPotential> {
    spec: AqsSpec,
    aqs: Aqs<P>,
    unconverged: u64,
    /// Force evaluations when this invocation began.
    evals0: u64,
    /// The in-run chi4 sums and ring buffer.
    chi4: Option<Chi4Accumulator>,
}

/// What an AQS checkpoint holds.
#[derive(Serialize, Deserialize)]
struct AqsSaved {
    state: State,
    neighbors: Neighbors,
    line_step: f64,
    last: Sample,
    unconverged: u64,
    chi4: Option<Chi4Accumulator>,
}

impl<P: PairPotential> Protocol for AqsRun<P> {
    type Spec = AqsSpec;
    type Saved = AqsSaved;
    type Summary = Summary;
    const COMMAND: &'static str = "aqs";

    fn read_spec(dir: &Path) -> Result<AqsSpec> {
        let spec = AqsSpec::read(&dir.join(layout::SPEC))?;
        spec.validate()?;
        Ok(spec)
    }

    fn frozen(spec: &AqsSpec) -> String {
        let mut s = spec.clone();
        s.aqs.steps = 0;
        s.jamflow_version.clear();
        s.to_toml()
    }

    fn tables(spec: &AqsSpec) -> Vec<TableFile> {
        let mut t = vec![
            TableFile {
                path: layout::OBSERVABLES,
                header: Some(OBSERVABLES.header()),
            },
            TableFile {
                path: layout::EVENTS,
                header: Some(EVENTS.header()),
            },
            TableFile {
                path: layout::SNAPSHOT_INDEX,
                header: Some(SNAPSHOT_INDEX.header()),
            },
            TableFile {
                path: layout::DUMP,
                header: None,
            },
        ];
        if spec.event_dump.enabled {
            t.push(TableFile {
                path: layout::EVENT_DUMP,
                header: None,
            });
        }
        if spec.aqs.locate_events {
            t.push(TableFile {
                path: layout::INSTABILITIES,
                header: Some(INSTABILITIES.header()),
            });
        }
        t
    }

    fn done(&self) -> u64 {
        self.aqs.last.step
    }

    fn total(&self) -> u64 {
        self.spec.aqs.steps
    }

    fn begin(&mut self, dir: &Path, tables: &mut Tables) -> Result<()> {
        crate::io::write_atomic(&dir.join(layout::SPEC), self.spec.to_toml().as_bytes())?;
        write_data(&dir.join(layout::INITIAL), &self.aqs.sys.state)?;
        self.write_rows(dir, tables, None)
    }

    fn advance(
        &mut self,
        dir: &Path,
        tables: &mut Tables,
        observer: &mut dyn Observer,
    ) -> Result<bool> {
        let (s, event) = self.aqs.advance();
        if !s.converged {
            self.unconverged += 1;
            observer.warn(&format!(
                "step {}: minimizer stopped at |F| = {:.3e} after {} iterations",
                s.step, s.residual_force, s.iterations
            ));
        }
        self.write_rows(dir, tables, event)?;
        let every = self.spec.output.checkpoint_every;
        Ok(every > 0 && s.step.is_multiple_of(every))
    }

    fn save(&self) -> AqsSaved {
        AqsSaved {
            state: self.aqs.sys.state.clone(),
            neighbors: self.aqs.sys.neighbors.clone(),
            line_step: self.aqs.minimizer.line_step(),
            last: self.aqs.last,
            unconverged: self.unconverged,
            chi4: self.chi4.clone(),
        }
    }

    /// Writes the in-run chi4 so far. What the run keeps between steps besides the checkpoint
    /// (the factor cache) is a function of the checkpointed state, so nothing is reset here.
    fn checkpointed(&mut self, dir: &Path) -> Result<()> {
        self.write_chi4(dir)
    }

    fn finish(&mut self, dir: &Path, observer: &mut dyn Observer) -> Result<()> {
        write_data(&dir.join(layout::FINAL), &self.aqs.sys.state)?;
        self.write_chi4(dir)?;
        if self.unconverged > 0 {
            observer.warn(&format!(
                "{} of {} steps did not reach ftol = {:e}",
                self.unconverged, self.spec.aqs.steps, self.spec.minimize.ftol
            ));
        }
        Ok(())
    }

    fn status(&self) -> String {
        let s = &self.aqs.last;
        format!("sigma {:.3e}  evals {}", s.shear_stress, s.force_evals)
    }

    fn summary(&self, steps_now: u64, seconds: f64, seconds_total: f64) -> Summary {
        Summary {
            steps: self.aqs.last.step,
            steps_now,
            unconverged: self.unconverged,
            seconds,
            seconds_total,
            force_evals: self.aqs.sys.force_evals - self.evals0,
        }
    }
}

impl<P: PairPotential> AqsRun<P> {
    /// The run a checkpoint saved, continued with the spec's potential `potential`.
    fn restore(spec: AqsSpec, s: AqsSaved, potential: P) -> Self {
        let sys = System::from_parts(s.state, s.neighbors, potential);
        let mut minimizer = Minimizer::new(spec.minimize);
        minimizer.set_line_step(s.line_step);
        let aqs = Aqs::resumed(sys, minimizer, spec.aqs, s.last);
        AqsRun {
            evals0: aqs.sys.force_evals,
            spec,
            aqs,
            unconverged: s.unconverged,
            chi4: s.chi4,
        }
    }

    /// The rows of the latest minimum: observables, the event, snapshots and dump frames.
    /// Writes the rows of the latest step, after checking that it is finite (step 0 too: a
    /// start whose energy overflows writes no row).
    fn write_rows(&mut self, dir: &Path, tables: &mut Tables, event: Option<Event>) -> Result<()> {
        let s = self.aqs.last;
        for (what, x) in [
            ("energy", s.energy),
            ("shear stress", s.shear_stress),
            ("pressure", s.pressure),
        ] {
            if !x.is_finite() {
                return Err(driver::diverged(dir, s.step, what, x));
            }
        }
        let obs = tables.get(TABLE_OBSERVABLES);
        obs.write_line(&OBSERVABLES.row(&s))?;
        obs.flush()?;
        if let Some(e) = event {
            let ev = tables.get(TABLE_EVENTS);
            ev.write_line(&EVENTS.row(&e))?;
            ev.flush()?;
            if self.spec.event_dump.enabled {
                let frame = self.event_frame(e.step)?;
                let f = tables.get(TABLE_EVENT_DUMP);
                f.write(&frame)?;
                f.flush()?;
            }
        }
        if let Some(i) = &self.aqs.located {
            let t = tables.get(table_instabilities(&self.spec));
            t.write_line(&INSTABILITIES.row(i))?;
            t.flush()?;
        }
        if let Some(acc) = &mut self.chi4 {
            let st = &self.aqs.sys.state;
            let y: Vec<f64> = st
                .in_id_order(&st.unwrapped())
                .iter()
                .map(|p| p.y)
                .collect();
            acc.push(s.step, s.strain, &y)?;
        }
        let every = |n: u64| n > 0 && s.step.is_multiple_of(n);
        if every(self.spec.output.snapshot_every) {
            let file = layout::snapshot_name(s.step);
            write_npy_xy(
                &dir.join(layout::SNAPSHOTS).join(&file),
                &self
                    .aqs
                    .sys
                    .state
                    .in_id_order(&self.aqs.sys.state.unwrapped()),
            )?;
            tables
                .get(TABLE_INDEX)
                .write_line(&SNAPSHOT_INDEX.row(&SnapshotRow {
                    step: s.step,
                    strain: s.strain,
                    file,
                }))?;
        }
        if every(self.spec.output.dump_every) {
            let mut frame = String::new();
            dump_frame(&mut frame, s.step, &self.aqs.sys.state);
            tables.get(TABLE_DUMP).write(&frame)?;
        }
        Ok(())
    }

    /// The in-run chi4 so far as `chi4.json` (+ tables), with dgamma_avg from the tables
    /// written so far.
    fn write_chi4(&self, dir: &Path) -> Result<()> {
        let Some(acc) = &self.chi4 else {
            return Ok(());
        };
        let l = self.aqs.sys.state.cell.area().sqrt();
        let dgamma_avg = super::chi4::dgamma_avg_of_run(dir, self.spec.chi4.transient)?;
        let r = acc.result(
            Chi4Source::InRun,
            vec![dir.to_path_buf()],
            Some(l),
            dgamma_avg,
        );
        super::chi4::write(&r, dir)
    }

    /// The dump frame of the event at `step`: the state after the event, with the non-affine
    /// displacement (ux, uy, u = |u|, in d) and D2min (in d^2) of every disc over the step.
    fn event_frame(&self, step: u64) -> Result<String> {
        let aqs = &self.aqs;
        let now = aqs.sys.state.unwrapped();
        let dg = aqs.params.dgamma;
        let u = nonaffine_displacements(&aqs.before, &now, dg);
        let lat1 = Lattice::of(&aqs.sys.state);
        let lat0 = Lattice {
            shear: lat1.shear - dg,
            ..lat1
        };
        let d2 = d2min(
            &aqs.before,
            &now,
            lat0,
            lat1,
            self.spec.event_dump.d2min_cutoff,
        )?;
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::potential::{PotentialKind, PotentialSpec};

    /// The guard behind the spec's cap on k: a start whose virial overflows (k = 1.6e307,
    /// which the spec refuses, set here past its validation) stops at step 0 with
    /// `Error::Diverged` and no checkpoint, and writes no row of infinities.
    #[test]
    fn a_start_whose_stress_overflows_diverges_at_step_0_and_writes_no_row() {
        let d = tempfile::tempdir().unwrap();
        let dir = d.path().join("a");
        std::fs::create_dir_all(&dir).unwrap();
        let mut spec = AqsSpec {
            potential: PotentialSpec::new(PotentialKind::Harmonic, 1.6e307),
            ..Default::default()
        };
        spec.system.n = 32;
        spec.system.phi = 0.9;
        spec.aqs.steps = 5;
        assert!(spec.validate().is_err(), "the spec refuses this k");
        let state = random_state(32, 0.9, 1).unwrap();
        let lock = super::super::RunLock::take(&dir).unwrap();
        let r = start_in(
            &spec,
            state,
            &dir,
            &lock,
            super::super::Replaced::none(),
            &mut crate::run::progress::Quiet,
            std::time::Instant::now(),
        );
        match r {
            Err(Error::Diverged {
                step: 0,
                checkpoint: None,
                ..
            }) => {}
            other => panic!("expected a divergence at step 0: {other:?}"),
        }
        let rows = std::fs::read_to_string(dir.join("observables.csv")).unwrap();
        assert_eq!(rows.lines().count(), 1, "only the header: {rows}");
        assert!(!dir.join("checkpoint.bin").exists());
    }
}
