//! The one run-directory driver: start, checkpoint and resume, for every protocol.
//!
//! A protocol (AQS, MD) is a stepper that implements [`Protocol`]: it says which tables it
//! appends to, writes its rows into them, and gives what a checkpoint must hold. The driver
//! owns the files: it opens the tables, records their lengths in each checkpoint, and on
//! resume cuts what was written after the last one, so a killed run resumes to the same bits.
//!
//! A resume trusts nothing it reads: the checkpoint's bytes are checksummed
//! ([`crate::io::checkpoint`]), its schema and the tables' headers must be this jamflow's,
//! the spec must be the one the run started with (only `steps` may change), and each table's
//! checkpointed prefix must match the CRC-32 the checkpoint recorded. Every refusal happens
//! before any file is touched. The caller holds the run directory's [`RunLock`].

use super::progress::Observer;
use super::{Replaced, RunLock};
use crate::error::{Error, Result};
use crate::io::append::{self, AppendFile, Mark};
use crate::io::checkpoint;
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// An append-only table of a run: its path inside the run directory and its header line.
#[derive(Clone, Debug)]
pub struct TableFile {
    /// Path relative to the run directory (a [`super::layout`] name).
    pub path: &'static str,
    /// Header line, if the file has one.
    pub header: Option<String>,
}

/// The open tables of a run, in the order of [`Protocol::tables`].
#[derive(Debug)]
pub struct Tables {
    files: Vec<AppendFile>,
}

impl Tables {
    /// Table `k` of [`Protocol::tables`].
    pub fn get(&mut self, k: usize) -> &mut AppendFile {
        &mut self.files[k]
    }

    fn create(dir: &Path, list: &[TableFile]) -> Result<Tables> {
        let files = list
            .iter()
            .map(|t| AppendFile::create(&dir.join(t.path), t.header.as_deref()))
            .collect::<Result<_>>()?;
        Ok(Tables { files })
    }

    fn reopen(dir: &Path, list: &[TableFile], marks: &[Mark]) -> Result<Tables> {
        if marks.len() != list.len() {
            return Err(Error::Checkpoint {
                path: dir.join(super::layout::CHECKPOINT),
                msg: format!(
                    "records {} tables, the spec has {}: was the spec edited?",
                    marks.len(),
                    list.len()
                ),
            });
        }
        // every table is checked before any is cut
        for (t, &m) in list.iter().zip(marks) {
            append::verify(&dir.join(t.path), m)?;
        }
        let files = list
            .iter()
            .zip(marks)
            .map(|(t, &m)| AppendFile::reopen(&dir.join(t.path), m))
            .collect::<Result<_>>()?;
        Ok(Tables { files })
    }

    fn sync(&mut self) -> Result<Vec<Mark>> {
        self.files.iter_mut().map(AppendFile::sync).collect()
    }
}

/// The schema of what `checkpoint.bin` holds (`Checkpoint` and the protocols' saved
/// states). Bump it when either changes, or when the steps after a checkpoint would be
/// computed differently (3: the unjammed stop of `aqs.stop_unjammed`, on by default); a
/// checkpoint of another schema is refused with the jamflow version that wrote it.
pub const SCHEMA: u32 = 3;

/// The leading fields of every [`Checkpoint`], read first to check the schema.
#[derive(Deserialize)]
struct Head {
    schema: u32,
    jamflow_version: String,
}

/// What `checkpoint.bin` holds: versions, the frozen spec's hash, each table's header and
/// mark (length and prefix CRC-32), and the protocol's state.
#[derive(Serialize, Deserialize)]
struct Checkpoint<S> {
    schema: u32,
    jamflow_version: String,
    /// CRC-32 of [`Protocol::frozen`] of the spec the run started with.
    spec_hash: u32,
    /// The tables' header lines (their column schema), in [`Protocol::tables`] order.
    headers: Vec<Option<String>>,
    marks: Vec<Mark>,
    state: S,
}

/// A protocol the driver can run in a run directory.
pub trait Protocol: Sized {
    /// The run's spec (`run.toml`).
    type Spec;
    /// What a checkpoint holds besides the tables' lengths.
    type Saved: Serialize + DeserializeOwned;
    /// What a finished run reports.
    type Summary;
    /// The `jamflow` subcommand that runs it (`aqs`, `md`): `jamflow COMMAND --resume DIR`
    /// continues a run.
    const COMMAND: &'static str;

    /// Reads the spec of the run in `dir`.
    fn read_spec(dir: &Path) -> Result<Self::Spec>;
    /// The spec as text with the keys a resume may change (`steps`, the version) blanked:
    /// what a resume must find unchanged.
    fn frozen(spec: &Self::Spec) -> String;
    /// The tables the run appends to, in a fixed order.
    fn tables(spec: &Self::Spec) -> Vec<TableFile>;
    /// Steps done.
    fn done(&self) -> u64;
    /// Steps of the whole run.
    fn total(&self) -> u64;
    /// Writes the start: the resolved spec, the initial configuration and the step-0 rows.
    fn begin(&mut self, dir: &Path, tables: &mut Tables) -> Result<()>;
    /// One step, with its rows; returns true when a checkpoint is due after it.
    fn advance(
        &mut self,
        dir: &Path,
        tables: &mut Tables,
        observer: &mut dyn Observer,
    ) -> Result<bool>;
    /// The state a checkpoint holds.
    fn save(&self) -> Self::Saved;
    /// Called after each checkpoint is written (results derived from it).
    fn checkpointed(&mut self, _dir: &Path) -> Result<()> {
        Ok(())
    }
    /// Writes the end of the run (the final configuration).
    fn finish(&mut self, dir: &Path, observer: &mut dyn Observer) -> Result<()>;
    /// A short status line for progress displays.
    fn status(&self) -> String;
    /// The report of a run that did `steps_now` steps in `seconds` in this invocation, and
    /// took `seconds_total` over every invocation (NaN when unknown).
    fn summary(&self, steps_now: u64, seconds: f64, seconds_total: f64) -> Self::Summary;
}

/// What [`super::layout::WALL_TIME`] holds: the run's wall time up to its last two
/// checkpoints (step, s), over every invocation. It is written before each checkpoint, so
/// whichever of the two a kill leaves in place is in it. The time a kill loses after a
/// checkpoint is not in it; the time spent redoing those steps is.
#[derive(Serialize, Deserialize)]
struct WallTime {
    checkpoints: Vec<(u64, f64)>,
}

/// The wall clock of a run: this invocation's start, the run's time before it (s; NaN when
/// unknown), and the last checkpoint's (step, total).
struct Clock {
    since: Instant,
    before: f64,
    last: Option<(u64, f64)>,
}

impl Clock {
    /// The clock of a fresh run started (prepared) at `since`.
    fn fresh(since: Instant) -> Clock {
        Clock {
            since,
            before: 0.0,
            last: None,
        }
    }

    /// Wall time of this invocation, in s.
    fn invocation(&self) -> f64 {
        self.since.elapsed().as_secs_f64()
    }

    /// Wall time of the run over every invocation, in s.
    fn total(&self) -> f64 {
        self.before + self.invocation()
    }

    /// The clock of an invocation started at `since` that resumes the run checkpointed at
    /// `step` in `dir`: the time before it is what the wall-time file says of that step,
    /// else unknown (an older jamflow wrote no such file).
    fn resumed(since: Instant, dir: &Path, step: u64) -> Clock {
        let before = std::fs::read(dir.join(super::layout::WALL_TIME))
            .ok()
            .and_then(|b| serde_json::from_slice::<WallTime>(&b).ok())
            .and_then(|t| t.checkpoints.into_iter().find(|c| c.0 == step))
            .map_or(f64::NAN, |c| c.1);
        Clock {
            since,
            before,
            last: Some((step, before)),
        }
    }

    /// Writes the wall-time file for a checkpoint at `step`, about to be written.
    fn record(&mut self, dir: &Path, step: u64) -> Result<()> {
        let now = (step, self.total());
        let t = WallTime {
            checkpoints: self.last.into_iter().chain([now]).collect(),
        };
        let text = serde_json::to_string(&t).expect("a wall time serializes");
        crate::io::write_atomic(&dir.join(super::layout::WALL_TIME), text.as_bytes())?;
        self.last = Some(now);
        Ok(())
    }
}

/// Starts `run`, prepared from `since` on, in the existing directory `dir`, whose lock the
/// caller holds: writes its start and the first checkpoint, then removes the run it
/// `replaced`, and drives it to its end.
pub fn start<P: Protocol>(
    mut run: P,
    spec: &P::Spec,
    dir: &Path,
    _lock: &RunLock,
    mut replaced: Replaced,
    observer: &mut dyn Observer,
    since: Instant,
) -> Result<P::Summary> {
    let mut clock = Clock::fresh(since);
    std::fs::create_dir_all(dir.join(super::layout::SNAPSHOTS)).map_err(|e| Error::io(dir, e))?;
    let list = P::tables(spec);
    let mut tables = Tables::create(dir, &list)?;
    let ids = Ids::of::<P>(spec, &list);
    run.begin(dir, &mut tables)?;
    save_checkpoint(&mut run, dir, &mut tables, &ids, &mut clock)?;
    replaced.commit()?;
    drive(run, dir, tables, &ids, observer, clock)
}

/// What every checkpoint of a run repeats: the frozen spec's hash and the tables' headers.
struct Ids {
    spec_hash: u32,
    headers: Vec<Option<String>>,
}

impl Ids {
    fn of<P: Protocol>(spec: &P::Spec, list: &[TableFile]) -> Ids {
        Ids {
            spec_hash: crc32fast::hash(P::frozen(spec).as_bytes()),
            headers: list.iter().map(|t| t.header.clone()).collect(),
        }
    }
}

/// Continues the run in `dir` (whose lock the caller holds) from its checkpoint, the protocol
/// made by `restore` from the checkpointed state, once the
/// checkpoint, the spec and the tables are verified. The rows written after the checkpoint
/// are cut first, so the result is bit-identical to an uninterrupted run.
pub fn resume<P: Protocol>(
    dir: &Path,
    _lock: &RunLock,
    observer: &mut dyn Observer,
    restore: impl FnOnce(P::Spec, P::Saved) -> Result<P>,
) -> Result<P::Summary> {
    let spec = P::read_spec(dir)?;
    let path = dir.join(super::layout::CHECKPOINT);
    if !path.exists() {
        return Err(Error::Checkpoint {
            path,
            msg: "missing: the run was stopped before its first checkpoint; start it again with --force".into(),
        });
    }
    let bad = |msg: String| Error::Checkpoint {
        path: path.clone(),
        msg,
    };
    let since = Instant::now();
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
    let body = checkpoint::verify(&path, &bytes)?;
    match checkpoint::peek::<Head>(body) {
        Some(h) if h.schema == SCHEMA => {}
        Some(h) => {
            return Err(bad(format!(
                "written by jamflow {} (checkpoint schema {}); this jamflow {} resumes schema {SCHEMA} only: finish the run with the jamflow that started it",
                h.jamflow_version,
                h.schema,
                env!("CARGO_PKG_VERSION")
            )))
        }
        None => return Err(bad("corrupt: no schema header".into())),
    }
    let ck: Checkpoint<P::Saved> = checkpoint::decode(&path, body)?;
    let list = P::tables(&spec);
    let ids = Ids::of::<P>(&spec, &list);
    if ids.spec_hash != ck.spec_hash {
        return Err(Error::Spec {
            path: dir.join(super::layout::SPEC),
            msg: "changed since the run started (the checkpoint holds the hash of the spec it started with): only `steps` may change before a resume; undo the edit, or start a new run".into(),
        });
    }
    if ids.headers != ck.headers {
        let differs = list
            .iter()
            .zip(&ck.headers)
            .find(|(t, h)| &t.header != *h)
            .map_or("a table", |(t, _)| t.path);
        return Err(bad(format!(
            "{differs} was written by jamflow {} with other columns than this jamflow {} writes; finish the run with the jamflow that started it",
            ck.jamflow_version,
            env!("CARGO_PKG_VERSION")
        )));
    }
    let tables = Tables::reopen(dir, &list, &ck.marks)?;
    super::remove_stale_temps(dir)?;
    let run = restore(spec, ck.state)?;
    if run.total() < run.done() {
        return Err(Error::invalid(
            "steps",
            run.total(),
            &format!(
                "the run has done {} steps already; `steps` may only be extended",
                run.done()
            ),
        ));
    }
    let clock = Clock::resumed(since, dir, run.done());
    drive(run, dir, tables, &ids, observer, clock)
}

fn drive<P: Protocol>(
    mut run: P,
    dir: &Path,
    mut tables: Tables,
    ids: &Ids,
    observer: &mut dyn Observer,
    mut clock: Clock,
) -> Result<P::Summary> {
    let step0 = run.done();
    let total = run.total();
    observer.begin(total, step0);
    while run.done() < total {
        let due = run.advance(dir, &mut tables, observer)?;
        let stop = super::interrupt::requested().filter(|_| run.done() < total);
        if due || stop.is_some() || run.done() == total {
            save_checkpoint(&mut run, dir, &mut tables, ids, &mut clock)?;
        }
        observer.step(run.done(), &|| run.status());
        if let Some(signal) = stop {
            observer.end();
            return Err(Error::Stopped {
                dir: dir.to_path_buf(),
                signal,
                at: format!("at step {} of {total}", run.done()),
                resume: format!("jamflow {} --resume {}", P::COMMAND, dir.display()),
            });
        }
    }
    observer.end();
    run.finish(dir, observer)?;
    Ok(run.summary(run.done() - step0, clock.invocation(), clock.total()))
}

fn save_checkpoint<P: Protocol>(
    run: &mut P,
    dir: &Path,
    tables: &mut Tables,
    ids: &Ids,
    clock: &mut Clock,
) -> Result<()> {
    clock.record(dir, run.done())?;
    let ck = Checkpoint {
        schema: SCHEMA,
        jamflow_version: env!("CARGO_PKG_VERSION").to_string(),
        spec_hash: ids.spec_hash,
        headers: ids.headers.clone(),
        marks: tables.sync()?,
        state: run.save(),
    };
    checkpoint::save(&dir.join(super::layout::CHECKPOINT), &ck)?;
    run.checkpointed(dir)
}

/// The error (exit 1, a runtime failure) of a run whose `what` became the non-finite `x` at
/// `step`: it stops before the next checkpoint, so the last one is kept for inspection.
pub fn diverged(dir: &Path, step: u64, what: &str, x: f64) -> Error {
    let checkpoint = dir.join(super::layout::CHECKPOINT);
    Error::Diverged {
        dir: dir.to_path_buf(),
        checkpoint: checkpoint.exists().then_some(checkpoint),
        step,
        what: what.to_string(),
        value: x,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resume_takes_the_time_before_it_from_its_checkpoints_step() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join(crate::run::layout::WALL_TIME);
        let before = |step| Clock::resumed(Instant::now(), d.path(), step).before;
        assert!(before(10).is_nan(), "no file (an older jamflow): unknown");
        // a run checkpointed at 10 and 20: the file holds both, written before each
        // checkpoint, so a kill between the file and the checkpoint at 20 resumes from 10
        let mut c = Clock::fresh(Instant::now());
        c.record(d.path(), 10).unwrap();
        c.record(d.path(), 20).unwrap();
        let t10 = before(10);
        let t20 = before(20);
        assert!(t10 >= 0.0 && t20 >= t10, "{t10} {t20}");
        assert!(
            before(0).is_nan() && before(30).is_nan(),
            "another step: unknown"
        );
        // the resumed clock goes on from it, and keeps the step it resumed at in the file
        let mut r = Clock::resumed(Instant::now(), d.path(), 20);
        assert!(r.total() >= t20);
        r.record(d.path(), 30).unwrap();
        assert_eq!(before(20), t20);
        assert!(before(30) >= t20 && before(10).is_nan());
        for bad in [
            "",
            "{\"checkpoints\":[[30]]}",
            "{\"checkpoints\":[[30,null]]}",
            "garbage",
        ] {
            std::fs::write(&f, bad).unwrap();
            assert!(before(30).is_nan(), "{bad:?}");
        }
        // unknown stays unknown: the total is NaN, not this invocation's time alone
        let mut u = Clock::resumed(Instant::now(), d.path(), 30);
        assert!(u.total().is_nan() && u.invocation() >= 0.0);
        u.record(d.path(), 40).unwrap();
        assert!(before(40).is_nan());
    }
}
