//! The MD branch of the sweep machinery: the one place to wire `protocol::md` (issue 6).
//!
//! Until it is wired, MD grids are rejected at `sweep init` and MD run specs at
//! `jamflow run`, both with [`not_wired`]. To wire it: make [`run_toml`] return the MD
//! run spec of the point (the grid's n, phi, seed and strain rate, the base's `[md]`,
//! `[minimize]`, `[neighbor]` and `[output]` tables), and [`run_job`] start it in `dir`, or
//! resume it when `dir` holds a checkpoint.

use super::spec::{Base, Point};
use crate::error::{Error, Result};
use std::path::Path;

/// The error of the unwired MD branch.
pub fn not_wired() -> Error {
    Error::invalid(
        "protocol",
        "md",
        "md protocol not yet wired into the sweep machinery (protocol::md, issue 6)",
    )
}

/// The text of an MD job's `run.toml`.
pub fn run_toml(_base: &Base, _point: &Point) -> Result<String> {
    Err(not_wired())
}

/// Starts the MD run of `dir/run.toml` in `dir`, or resumes it from its checkpoint;
/// returns the number of steps done.
pub fn run_job(_dir: &Path, _quiet: bool) -> Result<u64> {
    Err(not_wired())
}
