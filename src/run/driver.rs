//! The one run-directory driver: start, checkpoint and resume, for every protocol.
//!
//! A protocol (AQS, MD) is a stepper that implements [`Protocol`]: it says which tables it
//! appends to, writes its rows into them, and gives what a checkpoint must hold. The driver
//! owns the files: it opens the tables, records their lengths in each checkpoint, and on
//! resume cuts what was written after the last one, so a killed run resumes to the same bits.

use super::progress::Observer;
use crate::error::{Error, Result};
use crate::io::append::AppendFile;
use crate::io::checkpoint;
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::path::Path;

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

    fn reopen(dir: &Path, list: &[TableFile], lengths: &[u64]) -> Result<Tables> {
        if lengths.len() != list.len() {
            return Err(Error::Checkpoint {
                path: dir.join(super::layout::CHECKPOINT),
                msg: format!(
                    "records {} tables, the spec has {}: was the spec edited?",
                    lengths.len(),
                    list.len()
                ),
            });
        }
        let files = list
            .iter()
            .zip(lengths)
            .map(|(t, &len)| AppendFile::reopen(&dir.join(t.path), len))
            .collect::<Result<_>>()?;
        Ok(Tables { files })
    }

    fn sync(&mut self) -> Result<Vec<u64>> {
        self.files.iter_mut().map(AppendFile::sync).collect()
    }
}

/// What `checkpoint.bin` holds: the tables' lengths, and the protocol's state.
#[derive(Serialize, Deserialize)]
struct Checkpoint<S> {
    lengths: Vec<u64>,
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
    /// The report of a run that did `steps_now` steps in `seconds` in this invocation.
    fn summary(&self, steps_now: u64, seconds: f64) -> Self::Summary;
}

/// Starts `run` in the existing directory `dir`: writes its start, the first checkpoint, and
/// drives it to its end.
pub fn start<P: Protocol>(
    mut run: P,
    spec: &P::Spec,
    dir: &Path,
    observer: &mut dyn Observer,
) -> Result<P::Summary> {
    std::fs::create_dir_all(dir.join(super::layout::SNAPSHOTS)).map_err(|e| Error::io(dir, e))?;
    let mut tables = Tables::create(dir, &P::tables(spec))?;
    run.begin(dir, &mut tables)?;
    save_checkpoint(&mut run, dir, &mut tables)?;
    drive(run, dir, tables, observer)
}

/// Continues the run in `dir` (whose spec is `spec`) from its checkpoint, the protocol made
/// by `restore` from the checkpointed state. The rows written after the checkpoint are cut
/// first, so the result is bit-identical to an uninterrupted run.
pub fn resume<P: Protocol>(
    dir: &Path,
    spec: P::Spec,
    observer: &mut dyn Observer,
    restore: impl FnOnce(P::Spec, P::Saved) -> Result<P>,
) -> Result<P::Summary> {
    let path = dir.join(super::layout::CHECKPOINT);
    if !path.exists() {
        return Err(Error::Checkpoint {
            path,
            msg: "missing: the run was stopped before its first checkpoint; start it again with --force".into(),
        });
    }
    let ck: Checkpoint<P::Saved> = checkpoint::load(&path)?;
    super::remove_stale_temps(dir)?;
    let tables = Tables::reopen(dir, &P::tables(&spec), &ck.lengths)?;
    let run = restore(spec, ck.state)?;
    drive(run, dir, tables, observer)
}

fn drive<P: Protocol>(
    mut run: P,
    dir: &Path,
    mut tables: Tables,
    observer: &mut dyn Observer,
) -> Result<P::Summary> {
    let t0 = std::time::Instant::now();
    let step0 = run.done();
    let total = run.total();
    observer.begin(total, step0);
    while run.done() < total {
        let due = run.advance(dir, &mut tables, observer)?;
        if due || run.done() == total {
            save_checkpoint(&mut run, dir, &mut tables)?;
        }
        observer.step(run.done(), &|| run.status());
    }
    observer.end();
    run.finish(dir, observer)?;
    Ok(run.summary(run.done() - step0, t0.elapsed().as_secs_f64()))
}

fn save_checkpoint<P: Protocol>(run: &mut P, dir: &Path, tables: &mut Tables) -> Result<()> {
    let ck = Checkpoint {
        lengths: tables.sync()?,
        state: run.save(),
    };
    checkpoint::save(&dir.join(super::layout::CHECKPOINT), &ck)?;
    run.checkpointed(dir)
}
