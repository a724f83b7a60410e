//! One job: `jamflow run DIR` starts the run of DIR/run.toml in DIR, or resumes it from its
//! checkpoint, under an exclusive lock; `done.json` is written last, `error.txt` on failure.

use super::workspace::files;
use super::Protocol;
use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::run::aqs;
use crate::run::progress::Observer;
use crate::run::spec::AqsSpec;
use serde::Serialize;
use std::path::Path;

/// The contents of `done.json`.
#[derive(Clone, Debug, Serialize)]
pub struct DoneRecord {
    /// The protocol.
    pub protocol: Protocol,
    /// Steps done in total.
    pub steps: u64,
    /// Steps whose minimization did not reach ftol (AQS).
    pub unconverged: u64,
    /// Wall time of the invocation that finished the job, in s.
    pub seconds: f64,
    /// Wall time of the run over every invocation, in s ([`crate::run::layout::WALL_TIME`]:
    /// the time a kill lost after a checkpoint is not in it; null after resuming a run of an
    /// older jamflow, which wrote no such file).
    pub seconds_total: f64,
    /// Whether that invocation resumed from a checkpoint.
    pub resumed: bool,
    /// jamflow version.
    pub jamflow_version: String,
}

/// What [`run_job`] did.
#[derive(Clone, Debug)]
pub enum JobOutcome {
    /// The job ran to its end now (`done.json` written).
    Finished(DoneRecord),
    /// `done.json` existed already; nothing was run.
    AlreadyDone,
}

/// The job's lock: the run layer's lock of its run directory.
pub use crate::run::RunLock as JobLock;

/// Takes the job's lock, or returns None when another process holds it.
pub fn try_lock(dir: &Path) -> Result<Option<JobLock>> {
    JobLock::try_take(dir)
}

/// True when some process holds the job's lock.
pub fn is_running(dir: &Path) -> bool {
    crate::run::is_locked(dir)
}

/// Runs the job in `dir` to its end: starts it from run.toml, or resumes it from its
/// checkpoint. A finished job (done.json) is left alone. On failure the error goes to
/// `error.txt` as well as to the caller; a job stopped by a signal stays pending.
pub fn run_job(dir: &Path, observer: &mut dyn Observer) -> Result<JobOutcome> {
    let lock = JobLock::take(dir)?;
    if dir.join(files::DONE).exists() {
        return Ok(JobOutcome::AlreadyDone);
    }
    let err_path = dir.join(files::ERROR);
    if err_path.exists() {
        std::fs::remove_file(&err_path).map_err(|e| Error::io(&err_path, e))?;
    }
    match run_locked(dir, &lock, observer) {
        Ok(rec) => {
            let text = serde_json::to_string_pretty(&rec).expect("a record serializes");
            write_atomic(&dir.join(files::DONE), format!("{text}\n").as_bytes())?;
            Ok(JobOutcome::Finished(rec))
        }
        // a job stopped at a checkpoint (a signal) stays pending
        Err(e @ Error::Stopped { .. }) => Err(e),
        Err(e) => {
            let _ = write_atomic(&err_path, format!("{e}\n").as_bytes());
            Err(e)
        }
    }
}

fn run_locked(dir: &Path, lock: &JobLock, observer: &mut dyn Observer) -> Result<DoneRecord> {
    let spec_path = dir.join(crate::run::layout::SPEC);
    let text = crate::io::read_text(&spec_path)?;
    let protocol = Protocol::of_run_toml(&spec_path, &text)?;
    let t0 = std::time::Instant::now();
    let resumed = dir.join(crate::run::layout::CHECKPOINT).exists();
    let (steps, unconverged, seconds_total) = match protocol {
        Protocol::Aqs => {
            let s = if resumed {
                aqs::resume_locked(dir, lock, observer)?
            } else {
                let spec = AqsSpec::parse(&spec_path, &text)?;
                spec.check(Some(&spec_path))?;
                clear_run_files(dir)?;
                aqs::run_in_place(&spec, dir, lock, observer)?
            };
            (s.steps, s.unconverged, s.seconds_total)
        }
        Protocol::Md => {
            let s = super::md::run_job(dir, lock, observer)?;
            (s.steps, 0, s.seconds_total)
        }
    };
    Ok(DoneRecord {
        protocol,
        steps,
        unconverged,
        seconds: t0.elapsed().as_secs_f64(),
        seconds_total,
        resumed,
        jamflow_version: env!("CARGO_PKG_VERSION").to_string(),
    })
}

/// Removes what a run killed before its first checkpoint left, so a fresh start is clean.
fn clear_run_files(dir: &Path) -> Result<()> {
    use crate::run::layout::*;
    for f in [
        OBSERVABLES,
        EVENTS,
        INSTABILITIES,
        DUMP,
        EVENT_DUMP,
        INITIAL,
        FINAL,
    ] {
        let p = dir.join(f);
        if p.exists() {
            std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
        }
    }
    let snaps = dir.join(SNAPSHOTS);
    if snaps.exists() {
        std::fs::remove_dir_all(&snaps).map_err(|e| Error::io(&snaps, e))?;
    }
    crate::run::remove_stale_temps(dir)
}
