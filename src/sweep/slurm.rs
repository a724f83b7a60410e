//! A plain Slurm job array for a workspace, for users without row: one array task per job
//! that a local sweep would run now, each `jamflow run DIR` (start or resume).

use super::local::runnable;
use super::workspace::{self, shell_quote, JobStatus};
use crate::error::Result;
use std::fmt::Write as _;
use std::path::Path;

/// Options of the job array.
#[derive(Clone, Debug)]
pub struct SlurmParams {
    /// `--time` of each task (Slurm's formats, e.g. `04:00:00`).
    pub time: String,
    /// `--partition`, if any.
    pub partition: Option<String>,
    /// At most this many tasks at once (`--array=...%K`).
    pub max_running: Option<usize>,
    /// Also include the jobs that failed before.
    pub retry_failed: bool,
}

impl Default for SlurmParams {
    fn default() -> Self {
        SlurmParams {
            time: "04:00:00".into(),
            partition: None,
            max_running: None,
            retry_failed: false,
        }
    }
}

/// The job-array script for workspace `ws` and the number of array tasks (0: nothing to
/// run, no script). Paths are absolute, so the script runs from any directory; the binary
/// can be overridden with `JAMFLOW=... sbatch ...` (sbatch exports the environment).
pub fn script(ws: &Path, jamflow: &Path, params: &SlurmParams) -> Result<(String, usize)> {
    let ok = |v: &str, extra: &str| {
        !v.is_empty()
            && v.chars()
                .all(|c| c.is_ascii_alphanumeric() || extra.contains(c))
    };
    if !ok(&params.time, ":-") {
        return Err(crate::Error::invalid(
            "time",
            &params.time,
            "Slurm's time format, e.g. 04:00:00 or 1-00:00:00",
        ));
    }
    if let Some(p) = params.partition.as_deref().filter(|p| !ok(p, "_-,.")) {
        return Err(crate::Error::invalid(
            "partition",
            p,
            "not a partition name",
        ));
    }
    let statuses: Vec<JobStatus> = workspace::jobs(ws)?.iter().map(workspace::status).collect();
    let jobs = runnable(&statuses, params.retry_failed);
    if jobs.is_empty() {
        return Ok((String::new(), 0));
    }
    let abs = std::path::absolute(ws).unwrap_or_else(|_| ws.to_path_buf());
    let root = abs.join(workspace::files::WORKSPACE);
    let mut s = String::new();
    let _ = writeln!(s, "#!/bin/bash");
    let _ = writeln!(
        s,
        "# jamflow sweep slurm: {} array tasks, one per pending job of {}",
        jobs.len(),
        abs.display()
    );
    let _ = writeln!(s, "#SBATCH --job-name=jamflow-sweep");
    let throttle = params
        .max_running
        .map_or(String::new(), |k| format!("%{k}"));
    let _ = writeln!(s, "#SBATCH --array=0-{}{throttle}", jobs.len() - 1);
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(s, "#SBATCH --cpus-per-task=1");
    let _ = writeln!(s, "#SBATCH --time={}", params.time);
    // SIGTERM to the task (exec'd jamflow) two minutes before the limit: it stops at its
    // next step boundary, checkpointed, and a later submission resumes it there
    let _ = writeln!(s, "#SBATCH --signal=B:TERM@120");
    if let Some(p) = &params.partition {
        let _ = writeln!(s, "#SBATCH --partition={p}");
    }
    // Slurm does not expand variables in #SBATCH lines; %A_%a is the array job and task
    let _ = writeln!(
        s,
        "#SBATCH --output={}",
        abs.join("slurm-%A_%a.out").display()
    );
    let _ = writeln!(s, "set -euo pipefail");
    let _ = writeln!(
        s,
        "JAMFLOW=\"${{JAMFLOW:-{}}}\"",
        shell_quote(&jamflow.to_string_lossy())
    );
    let _ = writeln!(s, "WORKSPACE={}", shell_quote(&root.to_string_lossy()));
    let _ = writeln!(s, "JOBS=(");
    for j in &jobs {
        let _ = writeln!(s, "  {}", j.id);
    }
    let _ = writeln!(s, ")");
    let _ = writeln!(
        s,
        "exec \"$JAMFLOW\" run \"$WORKSPACE/${{JOBS[$SLURM_ARRAY_TASK_ID]}}\""
    );
    Ok((s, jobs.len()))
}
