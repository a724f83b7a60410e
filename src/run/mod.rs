//! The run layer: from a spec to a run directory.
//!
//! - [`spec`]: `run.toml` ([`spec::AqsSpec`], [`spec::MdSpec`], [`spec::RunSpec`]);
//! - [`layout`]: every file name of a run directory;
//! - [`columns`] and [`table`]: one column list per table, and the one table reader;
//! - [`driver`]: start / checkpoint / resume of any [`driver::Protocol`];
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
pub mod lammps;
pub mod layout;
pub mod md;
pub mod progress;
pub mod spec;
pub mod table;

use crate::error::{Error, Result};
use std::path::Path;

/// Removes temporary files that a killed atomic write left in the run directory `dir` and its
/// snapshots.
pub fn remove_stale_temps(dir: &Path) -> Result<()> {
    crate::io::remove_stale_temps(dir)?;
    crate::io::remove_stale_temps(&dir.join(layout::SNAPSHOTS))
}

/// Creates a fresh run directory. An existing one is an error unless `force`, which removes it.
pub fn create_run_dir(path: &Path, force: bool) -> Result<()> {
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
        std::fs::remove_dir_all(path).map_err(|e| Error::io(path, e))?;
    }
    std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))
}
