//! Sweeps: a signac-style workspace of job directories, one per grid point, run locally K
//! at a time, or on a cluster with row or a plain Slurm job array.
//!
//! ```text
//! ws/
//!   workflow.toml                row's workflow (action `run`: `jamflow run workspace/{directory}`)
//!   .signac/config               so that `signac.get_project("ws")` opens it
//!   workspace/<job id>/          <job id> = signac's md5 of the state point
//!     signac_statepoint.json     {"n": 64, "phi": 0.86, "protocol": "aqs", "seed": 1}
//!     run.toml                   the fully resolved run spec
//!     ...                        the run directory's files (observables.csv, checkpoint.bin, ...)
//!     job.lock                   held (flock) while `jamflow run` works on the job
//!     job.log                    the job's stderr under `jamflow sweep run`
//!     done.json                  written last, when the run finished (row's product)
//!     error.txt                  the error of a failed run
//! ```

pub mod job;
pub mod local;
pub mod md;
pub mod progress;
pub mod slurm;
pub mod spec;
pub mod statepoint;
pub mod workspace;

use crate::error::Result;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The protocol of a job.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// Athermal quasistatic shear (`[aqs]` in run.toml).
    Aqs,
    /// Dissipative MD at a finite shear rate (`[md]` in run.toml).
    Md,
}

impl Protocol {
    /// The name used in state points and run specs.
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Aqs => "aqs",
            Protocol::Md => "md",
        }
    }

    /// The protocol of a run spec, told by its protocol table: `[md]` is MD, `[aqs]` (or
    /// neither: all defaults) is AQS; both is an error. `path` names the file in errors.
    pub fn of_run_toml(path: &Path, text: &str) -> Result<Protocol> {
        Ok(if crate::run::spec::is_md_spec(path, text)? {
            Protocol::Md
        } else {
            Protocol::Aqs
        })
    }
}

impl std::fmt::Display for Protocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
