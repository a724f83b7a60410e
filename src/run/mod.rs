//! The run layer: from a spec to a run directory.
//!
//! - [`spec`]: `run.toml` ([`spec::AqsSpec`], [`spec::MdSpec`], [`spec::RunSpec`]);
//! - [`layout`]: every file name of a run directory;
//! - [`columns`] and [`table`]: one column list per table, and the one table reader;
//! - [`driver`]: start / checkpoint / resume of any [`driver::Protocol`];
//! - [`interrupt`]: SIGTERM and SIGINT stop a run at a step boundary, checkpointed;
//! - [`aqs`], [`md`]: the two protocols in a run directory;
//! - [`chi4`]: the chi4 files of a run;
//! - [`lammps`]: the LAMMPS export/import bridge;
//! - [`progress`]: progress reports through a callback.
//!
//! Protocols ([`crate::protocol`]) are steppers that never touch files; this layer owns them.

pub mod aqs;
pub mod chi4;
pub mod columns;
pub mod driver;
pub mod interrupt;
pub mod lammps;
pub mod layout;
pub mod md;
pub mod progress;
pub mod spec;
pub mod table;

use crate::error::{Error, Result};
use std::fs::{File, OpenOptions, TryLockError};
use std::path::{Path, PathBuf};

/// Free bytes for an unprivileged user on the file system that holds `path` (or its nearest
/// existing ancestor), from statvfs; None where it cannot tell.
#[cfg(unix)]
pub fn free_bytes(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let mut p = std::path::absolute(path).ok()?;
    while !p.exists() {
        p = p.parent()?.to_path_buf();
    }
    let c = std::ffi::CString::new(p.as_os_str().as_bytes()).ok()?;
    let mut s = std::mem::MaybeUninit::<libc::statvfs>::zeroed();
    // SAFETY: `c` is a NUL-terminated path, and `s` a statvfs that the call fills on success
    // (checked before it is read).
    let s = unsafe {
        if libc::statvfs(c.as_ptr(), s.as_mut_ptr()) != 0 {
            return None;
        }
        s.assume_init()
    };
    #[allow(clippy::unnecessary_cast)] // the field types differ between platforms
    Some(s.f_bavail as u64 * s.f_frsize as u64)
}

/// None: no portable way to tell the free space here.
#[cfg(not(unix))]
pub fn free_bytes(_path: &Path) -> Option<u64> {
    None
}

/// The warning for a run whose estimated output, `bytes`, exceeds the free space where its
/// directory `dir` will be. A warning, not a refusal: the estimate errs high, and space may
/// be freed while the run goes on.
pub fn disk_warning(dir: &Path, bytes: f64) -> Option<String> {
    let free = free_bytes(dir)? as f64;
    let gb = |b: f64| format!("{:.3} GB", b / 1e9);
    (bytes > free).then(|| {
        format!(
            "this run may write about {} into {}, more than the {} free there; lower the steps or the output intervals, or free space",
            gb(bytes),
            dir.display(),
            gb(free)
        )
    })
}

/// Removes temporary files that a killed atomic write left in the run directory `dir` and its
/// snapshots.
pub fn remove_stale_temps(dir: &Path) -> Result<()> {
    crate::io::remove_stale_temps(dir)?;
    crate::io::remove_stale_temps(&dir.join(layout::SNAPSHOTS))
}

/// A run directory that `--force` moved aside: restored if the new run fails before its
/// first checkpoint, removed once that checkpoint is written ([`Replaced::commit`]), so a
/// failure never leaves the user with neither run.
#[derive(Debug, Default)]
pub struct Replaced {
    /// (the old run, moved aside; the path it came from)
    moved: Option<(PathBuf, PathBuf)>,
}

impl Replaced {
    /// Nothing was replaced.
    pub fn none() -> Replaced {
        Replaced::default()
    }

    /// The new run has started: removes the old one.
    pub fn commit(&mut self) -> Result<()> {
        if let Some((aside, _)) = self.moved.take() {
            std::fs::remove_dir_all(&aside).map_err(|e| Error::io(&aside, e))?;
        }
        Ok(())
    }
}

impl Drop for Replaced {
    fn drop(&mut self) {
        // not committed: the new run failed before its first checkpoint; put the old one back
        if let Some((aside, path)) = self.moved.take() {
            let _ = std::fs::remove_dir_all(&path);
            let _ = std::fs::rename(&aside, &path);
        }
    }
}

/// Creates a fresh run directory. An existing one is an error unless `force` and it is a
/// jamflow run directory ([`check_replaceable`]), which is then removed once the new one
/// exists.
pub fn create_run_dir(path: &Path, force: bool) -> Result<()> {
    replace_run_dir(path, force)?.commit()
}

/// Creates a fresh run directory, as [`create_run_dir`], but keeps a replaced run aside
/// until [`Replaced::commit`] (after the new run's first checkpoint).
pub fn replace_run_dir(path: &Path, force: bool) -> Result<Replaced> {
    let mut replaced = Replaced::none();
    if path.exists() {
        if !path.is_dir() {
            return Err(Error::invalid(
                "out",
                path.display(),
                "exists and is not a directory",
            ));
        }
        if !force {
            return Err(Error::RunDirExists(path.to_path_buf()));
        }
        check_replaceable(path)?;
        let Some(_lock) = RunLock::try_take(path)? else {
            return Err(held(path));
        };
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        let aside = path.with_file_name(format!(".{name}.replaced.{}", std::process::id()));
        std::fs::rename(path, &aside).map_err(|e| Error::io(path, e))?;
        replaced.moved = Some((aside, path.to_path_buf()));
    }
    std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))?;
    Ok(replaced)
}

/// Refuses (exit 2) to let `--force` replace `path` unless it is a jamflow run directory: a
/// `run.toml` with a `jamflow_version`, and nothing but the files jamflow writes there
/// ([`layout::is_jamflow_file`]); never `.`, `..`, `/`, the home directory or one of the
/// current directory's ancestors.
pub fn check_replaceable(path: &Path) -> Result<()> {
    let refuse = |why: &str| {
        Error::invalid(
            "out",
            path.display(),
            &format!(
                "--force replaces only a jamflow run directory, and {why}; nothing was removed"
            ),
        )
    };
    let canon = path.canonicalize().map_err(|e| Error::io(path, e))?;
    let cwd = std::env::current_dir()
        .ok()
        .and_then(|c| c.canonicalize().ok());
    let home = std::env::var_os("HOME").and_then(|h| Path::new(&h).canonicalize().ok());
    if canon.parent().is_none()
        || cwd.is_some_and(|c| c.starts_with(&canon))
        || home.is_some_and(|h| h == canon)
        || path.file_name().is_none()
    {
        return Err(refuse(
            "this is the root, the home directory, or the current directory or one above it",
        ));
    }
    let spec = std::fs::read_to_string(path.join(layout::SPEC)).unwrap_or_default();
    if !spec.lines().any(|l| l.starts_with("jamflow_version")) {
        return Err(refuse(&format!(
            "it has no {} with a jamflow_version",
            layout::SPEC
        )));
    }
    let stray = |dir: &Path, ok: &dyn Fn(&str, bool) -> bool| -> Result<Option<String>> {
        for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
            let e = e.map_err(|e| Error::io(dir, e))?;
            let name = e.file_name().to_string_lossy().into_owned();
            let is_dir = e
                .file_type()
                .map_err(|err| Error::io(e.path(), err))?
                .is_dir();
            if !ok(&name, is_dir) {
                return Ok(Some(e.path().display().to_string()));
            }
        }
        Ok(None)
    };
    let top = |name: &str, is_dir: bool| {
        layout::is_jamflow_file(name) && (is_dir == (name == layout::SNAPSHOTS))
    };
    if let Some(f) = stray(path, &top)? {
        return Err(refuse(&format!(
            "it holds {f}, which jamflow did not write"
        )));
    }
    let snaps = path.join(layout::SNAPSHOTS);
    if snaps.is_dir() {
        let inner = |name: &str, is_dir: bool| !is_dir && layout::is_snapshot_file(name);
        if let Some(f) = stray(&snaps, &inner)? {
            return Err(refuse(&format!(
                "it holds {f}, which jamflow did not write"
            )));
        }
    }
    Ok(())
}

/// An exclusive advisory lock (flock) on `DIR/job.lock`: one process per run directory. It
/// is released when dropped or when the process dies, however it dies, so a killed run never
/// leaves a stale lock behind.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

fn open_lock(dir: &Path) -> Result<File> {
    let p = dir.join(layout::LOCK);
    OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&p)
        .map_err(|e| Error::io(&p, e))
}

impl RunLock {
    /// Takes the lock of the run directory `dir`, or returns None when another process
    /// holds it.
    pub fn try_take(dir: &Path) -> Result<Option<RunLock>> {
        if !dir.is_dir() {
            return Err(Error::io(
                dir,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such run directory"),
            ));
        }
        let f = open_lock(dir)?;
        match f.try_lock() {
            Ok(()) => Ok(Some(RunLock { _file: f })),
            Err(TryLockError::WouldBlock) => Ok(None),
            Err(TryLockError::Error(e)) => Err(Error::io(dir.join(layout::LOCK), e)),
        }
    }

    /// Takes the lock of `dir`; another process holding it is an input error (exit 2) that
    /// names that process.
    pub fn take(dir: &Path) -> Result<RunLock> {
        RunLock::try_take(dir)?.ok_or_else(|| held(dir))
    }
}

/// True when some process holds the lock of `dir`.
pub fn is_locked(dir: &Path) -> bool {
    if !dir.join(layout::LOCK).exists() {
        return false;
    }
    match open_lock(dir) {
        Ok(f) => matches!(f.try_lock(), Err(TryLockError::WouldBlock)),
        Err(_) => false,
    }
}

/// The error of a run directory whose lock another process holds.
fn held(dir: &Path) -> Error {
    held_error(dir, lock_holder(&dir.join(layout::LOCK)))
}

/// [`held`] with the lock's `holder`, where the platform tells it.
fn held_error(dir: &Path, holder: Option<u32>) -> Error {
    Error::invalid(
        "DIR",
        dir.display(),
        &format!(
            "{} is running this run directory (it holds job.lock, {}); wait for it or stop it",
            holder_name(holder),
            dir.join(layout::LOCK).display()
        ),
    )
}

fn holder_name(holder: Option<u32>) -> String {
    holder.map_or_else(|| "another process".into(), |pid| format!("process {pid}"))
}

/// Who holds the lock of the run directory `dir`: "process PID" where the platform tells
/// (Linux's /proc/locks), else "another process".
pub fn lock_holder_name(dir: &Path) -> String {
    holder_name(lock_holder(&dir.join(layout::LOCK)))
}

/// The pid holding the flock on `path`, from /proc/locks (Linux), matched by inode.
#[cfg(target_os = "linux")]
fn lock_holder(path: &Path) -> Option<u32> {
    use std::os::unix::fs::MetadataExt;
    let ino = std::fs::metadata(path).ok()?.ino();
    let locks = std::fs::read_to_string("/proc/locks").ok()?;
    locks.lines().find_map(|l| {
        // "1: FLOCK  ADVISORY  WRITE 12345 08:01:1234567 0 EOF"
        let t: Vec<&str> = l.split_whitespace().collect();
        let dev_ino = t.get(5)?;
        let i: u64 = dev_ino.rsplit(':').next()?.parse().ok()?;
        (t.get(1) == Some(&"FLOCK") && i == ino).then(|| t.get(4)?.parse().ok())?
    })
}

/// Elsewhere no portable interface names a flock's holder: the messages name the lock file.
#[cfg(not(target_os = "linux"))]
fn lock_holder(_path: &Path) -> Option<u32> {
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_uncommitted_replacement_restores_the_old_run() {
        let d = tempfile::tempdir().unwrap();
        let run = d.path().join("run");
        std::fs::create_dir(&run).unwrap();
        std::fs::write(run.join(layout::SPEC), "jamflow_version = \"0\"\n").unwrap();
        std::fs::write(run.join(layout::OBSERVABLES), "old").unwrap();
        let r = replace_run_dir(&run, true).unwrap();
        assert!(
            !run.join(layout::OBSERVABLES).exists(),
            "the new directory is empty"
        );
        std::fs::write(run.join(layout::OBSERVABLES), "new, half-written").unwrap();
        drop(r); // the new run failed before its first checkpoint
        assert_eq!(
            std::fs::read_to_string(run.join(layout::OBSERVABLES)).unwrap(),
            "old"
        );
        let mut r = replace_run_dir(&run, true).unwrap();
        r.commit().unwrap();
        drop(r);
        assert!(!run.join(layout::OBSERVABLES).exists());
        assert_eq!(
            std::fs::read_dir(d.path()).unwrap().count(),
            1,
            "nothing left aside"
        );
    }

    #[test]
    fn free_space_is_known_here_and_warns_only_beyond_it() {
        let d = tempfile::tempdir().unwrap();
        let free = free_bytes(&d.path().join("not/yet")).expect("statvfs answers on unix");
        assert!(free > 0);
        assert!(disk_warning(d.path(), 1.0).is_none());
        let w = disk_warning(d.path(), 2.0 * free as f64 + 1e12).unwrap();
        assert!(w.contains("GB") && w.contains("free"), "{w}");
    }

    #[test]
    fn a_held_lock_is_named_by_its_file_where_no_pid_is_known() {
        let dir = Path::new("runs/a");
        let m = held_error(dir, None).to_string();
        assert!(
            m.contains("another process") && m.contains("runs/a/job.lock"),
            "{m}"
        );
        let m = held_error(dir, Some(42)).to_string();
        assert!(
            m.contains("process 42") && m.contains("runs/a/job.lock"),
            "{m}"
        );
        assert!(held_error(dir, None).is_input_error());
    }

    #[test]
    fn force_refuses_what_jamflow_did_not_write() {
        let d = tempfile::tempdir().unwrap();
        let run = d.path().join("run");
        std::fs::create_dir_all(run.join(layout::SNAPSHOTS)).unwrap();
        assert!(check_replaceable(&run).is_err(), "no run.toml");
        std::fs::write(run.join(layout::SPEC), "jamflow_version = \"0\"\n").unwrap();
        check_replaceable(&run).unwrap();
        std::fs::write(run.join(layout::SNAPSHOTS).join("mine.txt"), "").unwrap();
        assert!(
            check_replaceable(&run).is_err(),
            "a stray file in snapshots/"
        );
    }
}
