//! Files: LAMMPS data and dump files, run specs, checkpoints, tables and snapshots.

pub mod checkpoint;
pub mod lammps;
pub mod rundir;
pub mod spec;

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, fsync, then
/// rename, so that a reader (or a killed run) never sees half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temp_path(path);
    let mut f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    f.write_all(bytes).map_err(|e| Error::io(&tmp, e))?;
    f.sync_all().map_err(|e| Error::io(&tmp, e))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// Formats a float with the shortest text that reads back to the same bits: plain for
/// 1e-4 <= |x| < 1e15 (and 0), scientific otherwise.
pub fn fmt_f64(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || (1e-4..1e15).contains(&a) || !a.is_finite() {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".{}.tmp", std::process::id()));
    path.with_file_name(name)
}

/// Progress of a long run: an indicatif bar (steps/s, ETA) on a terminal, else a log line
/// on stderr every tenth of the run.
#[derive(Debug)]
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    next_log: u64,
    start: std::time::Instant,
}

impl Progress {
    /// A progress report over `total` steps, starting at `done`; `quiet` silences it.
    pub fn new(total: u64, done: u64, quiet: bool) -> Progress {
        use std::io::IsTerminal;
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} steps  {per_sec}  ETA {eta}  {msg}",
                )
                .expect("valid template"),
            );
            b.set_position(done);
            b
        });
        Progress {
            bar,
            total,
            next_log: if quiet {
                u64::MAX
            } else {
                done + total.div_ceil(10).max(1)
            },
            start: std::time::Instant::now(),
        }
    }

    /// Reports that `done` steps are complete, with a short status message.
    pub fn set(&mut self, done: u64, msg: impl FnOnce() -> String) {
        if let Some(b) = &self.bar {
            b.set_position(done);
            if done.is_multiple_of(16) {
                b.set_message(msg());
            }
        } else if done >= self.next_log {
            eprintln!(
                "step {done}/{} ({:.0} s) {}",
                self.total,
                self.start.elapsed().as_secs_f64(),
                msg()
            );
            self.next_log = done + self.total.div_ceil(10).max(1);
        }
    }

    /// Prints a warning line without breaking the bar.
    pub fn warn(&self, msg: &str) {
        match &self.bar {
            Some(b) => b.println(format!("warning: {msg}")),
            None => eprintln!("warning: {msg}"),
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
