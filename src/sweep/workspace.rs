//! The workspace on disk: creating it from a spec, listing its jobs and their states.

use super::spec::{Point, SweepSpec};
use super::statepoint::{canonical_json, is_job_id, job_id};
use super::{job, Protocol};
use crate::error::{Error, Result};
use crate::io::write_atomic;
use std::path::{Path, PathBuf};

/// Files and folders of a workspace and its job directories.
pub use crate::run::layout as files;

/// row's workflow template; `@JAMFLOW@` becomes the quoted path of the jamflow binary.
const WORKFLOW_TEMPLATE: &str = include_str!("row_workflow.toml");

/// What `sweep init` did.
#[derive(Clone, Debug, Default)]
pub struct InitReport {
    /// Job ids created now.
    pub created: Vec<String>,
    /// Job ids that existed already (left untouched).
    pub existing: Vec<String>,
    /// Whether workflow.toml was written now (an existing one is kept).
    pub wrote_workflow: bool,
}

/// One job of a workspace.
#[derive(Clone, Debug)]
pub struct Job {
    /// signac job id (the directory's name).
    pub id: String,
    /// The job directory.
    pub dir: PathBuf,
    /// Its grid coordinates.
    pub point: Point,
}

/// Where a job stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum JobState {
    /// Not started, or stopped (killed) before it finished: `jamflow run` starts or resumes it.
    Pending,
    /// A process holds the job's lock.
    Running,
    /// `done.json` exists.
    Done,
    /// `error.txt` exists (and no `done.json`).
    Failed,
}

impl JobState {
    /// Lower-case name, as printed by `sweep status`.
    pub fn name(self) -> &'static str {
        match self {
            JobState::Pending => "pending",
            JobState::Running => "running",
            JobState::Done => "done",
            JobState::Failed => "failed",
        }
    }
}

/// A job and its state.
#[derive(Clone, Debug)]
pub struct JobStatus {
    /// The job.
    pub job: Job,
    /// Its state.
    pub state: JobState,
    /// Steps written to observables.csv so far (after step 0).
    pub steps_done: u64,
    /// Steps the run spec asks for, where the spec tells.
    pub steps_total: Option<u64>,
    /// First line of error.txt for a failed job.
    pub error: Option<String>,
}

/// Expands `spec` into job directories under `ws`. Existing jobs are left untouched (their
/// run.toml must equal what the spec resolves to, else the spec is rejected: one state point
/// is one run); new ones are created whole (a temporary directory, then a rename).
pub fn init(spec: &SweepSpec, ws: &Path, jamflow: &Path) -> Result<InitReport> {
    // resolve every job before writing anything
    let mut jobs = Vec::new();
    for p in spec.points() {
        let sp = p.statepoint();
        jobs.push((job_id(&sp)?, canonical_json(&sp)?, spec.run_toml(&p)?));
    }
    let root = ws.join(files::WORKSPACE);
    std::fs::create_dir_all(&root).map_err(|e| Error::io(&root, e))?;
    let signac = ws.join(".signac");
    if !signac.join("config").exists() {
        std::fs::create_dir_all(&signac).map_err(|e| Error::io(&signac, e))?;
        // what signac 2 writes at `signac init`
        write_atomic(&signac.join("config"), b"schema_version = 2\n")?;
    }
    let mut report = InitReport::default();
    for (id, sp_text, run_toml) in &jobs {
        let dir = root.join(id);
        if dir.exists() {
            check_existing(&dir, run_toml)?;
            report.existing.push(id.clone());
            continue;
        }
        let tmp = ws.join(format!(".init-{}-{id}", std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
        }
        std::fs::create_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
        write_atomic(&tmp.join(files::STATEPOINT), sp_text.as_bytes())?;
        write_atomic(&tmp.join(crate::run::layout::SPEC), run_toml.as_bytes())?;
        std::fs::rename(&tmp, &dir).map_err(|e| Error::io(&dir, e))?;
        report.created.push(id.clone());
    }
    let wf = ws.join(files::WORKFLOW);
    if !wf.exists() {
        write_atomic(&wf, workflow_toml(jamflow).as_bytes())?;
        report.wrote_workflow = true;
    }
    Ok(report)
}

/// row's `workflow.toml` for a workspace whose jobs run with the binary `jamflow`.
pub fn workflow_toml(jamflow: &Path) -> String {
    WORKFLOW_TEMPLATE.replace("@JAMFLOW@", &shell_quote(&jamflow.to_string_lossy()))
}

/// `s` in single quotes for a POSIX shell.
pub fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn check_existing(dir: &Path, run_toml: &str) -> Result<()> {
    let path = dir.join(crate::run::layout::SPEC);
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let parse = |t: &str| -> Result<toml::Table> {
        let mut t: toml::Table = toml::from_str(t).map_err(|e| Error::Spec {
            path: path.clone(),
            msg: e.to_string().trim_end().to_string(),
        })?;
        t.remove("jamflow_version"); // informational
        Ok(t)
    };
    let (old, new) = (parse(&text)?, parse(run_toml)?);
    if let Some(key) = first_difference("", &old, &new) {
        return Err(Error::invalid(
            &key,
            path.display(),
            "this job exists with another value: one state point is one run; use another \
             workspace (or remove the job directory)",
        ));
    }
    Ok(())
}

/// The dotted key of the first difference between two tables, if any.
fn first_difference(prefix: &str, a: &toml::Table, b: &toml::Table) -> Option<String> {
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    for k in keys {
        let name = format!("{prefix}{k}");
        match (a.get(k), b.get(k)) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                if let Some(d) = first_difference(&format!("{name}."), x, y) {
                    return Some(d);
                }
            }
            (x, y) if x != y => return Some(name),
            _ => {}
        }
    }
    None
}

/// The jobs of a workspace, sorted by protocol, N, phi, seed and strain rate. Every state
/// point is checked against its directory's name, as signac does.
pub fn jobs(ws: &Path) -> Result<Vec<Job>> {
    let root = ws.join(files::WORKSPACE);
    let entries = std::fs::read_dir(&root).map_err(|e| Error::io(&root, e))?;
    let mut out = Vec::new();
    for e in entries {
        let e = e.map_err(|err| Error::io(&root, err))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if !is_job_id(&name) || !e.path().is_dir() {
            continue;
        }
        let sp_path = e.path().join(files::STATEPOINT);
        let text = std::fs::read_to_string(&sp_path).map_err(|err| Error::io(&sp_path, err))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|err| Error::Parse {
            path: sp_path.clone(),
            line: err.line(),
            msg: err.to_string(),
        })?;
        if job_id(&v)? != name {
            return Err(Error::Parse {
                path: sp_path,
                line: 1,
                msg: format!(
                    "the state point's id is {}, not the directory's",
                    job_id(&v)?
                ),
            });
        }
        out.push(Job {
            id: name,
            dir: e.path(),
            point: Point::from_statepoint(&sp_path, &v)?,
        });
    }
    out.sort_by(|a, b| {
        let k = |j: &Job| {
            (
                j.point.protocol,
                j.point.n,
                j.point.phi.to_bits(),
                j.point.seed,
                j.point.strain_rate.map(f64::to_bits),
            )
        };
        k(a).cmp(&k(b)).then(a.id.cmp(&b.id))
    });
    Ok(out)
}

/// The state of one job, from its files and its lock.
pub fn status(job: &Job) -> JobStatus {
    let d = &job.dir;
    let state = if d.join(files::DONE).exists() {
        JobState::Done
    } else if job::is_running(d) {
        JobState::Running
    } else if d.join(files::ERROR).exists() {
        JobState::Failed
    } else {
        JobState::Pending
    };
    let error = (state == JobState::Failed)
        .then(|| std::fs::read_to_string(d.join(files::ERROR)).ok())
        .flatten()
        .map(|t| t.lines().next().unwrap_or("").to_string());
    JobStatus {
        job: job.clone(),
        state,
        steps_done: match job.point.protocol {
            Protocol::Aqs => steps_done(d),
            Protocol::Md => md_steps_done(d),
        },
        steps_total: steps_total(d, job.point.protocol),
        error,
    }
}

/// Rows of observables.csv after the header and step 0.
pub fn steps_done(dir: &Path) -> u64 {
    std::fs::read(dir.join(crate::run::layout::OBSERVABLES))
        .map(|b| b.iter().filter(|&&c| c == b'\n').count().saturating_sub(2) as u64)
        .unwrap_or(0)
}

/// Timesteps of an MD run so far: the `step` of the last row of observables.csv (one row
/// per `sample_every` timesteps, so rows do not count steps).
pub fn md_steps_done(dir: &Path) -> u64 {
    std::fs::read_to_string(dir.join(crate::run::layout::OBSERVABLES))
        .ok()
        .and_then(|t| {
            // complete lines only: a killed run may leave half a row
            t[..t.rfind('\n')?]
                .lines()
                .skip(1)
                .last()
                .and_then(|l| l.split(',').next()?.parse().ok())
        })
        .unwrap_or(0)
}

fn steps_total(dir: &Path, protocol: Protocol) -> Option<u64> {
    let text = std::fs::read_to_string(dir.join(crate::run::layout::SPEC)).ok()?;
    let t: toml::Table = toml::from_str(&text).ok()?;
    match protocol {
        Protocol::Aqs => Some(
            t.get("aqs")
                .and_then(|a| a.get("steps"))
                .and_then(|s| s.as_integer())
                .map_or(crate::protocol::aqs::AqsParams::default().steps, |s| {
                    s.max(0) as u64
                }),
        ),
        Protocol::Md => Some(
            t.get("md")
                .and_then(|a| a.get("steps"))
                .and_then(|s| s.as_integer())
                .map_or(crate::protocol::md::MdParams::default().steps, |s| {
                    s.max(0) as u64
                }),
        ),
    }
}

/// Counts of jobs by state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Pending jobs.
    pub pending: usize,
    /// Running jobs.
    pub running: usize,
    /// Finished jobs.
    pub done: usize,
    /// Failed jobs.
    pub failed: usize,
}

impl Counts {
    /// Counts `statuses` by state.
    pub fn of(statuses: &[JobStatus]) -> Counts {
        let mut c = Counts::default();
        for s in statuses {
            match s.state {
                JobState::Pending => c.pending += 1,
                JobState::Running => c.running += 1,
                JobState::Done => c.done += 1,
                JobState::Failed => c.failed += 1,
            }
        }
        c
    }
}

impl std::fmt::Display for Counts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} jobs: {} done, {} running, {} failed, {} pending",
            self.pending + self.running + self.done + self.failed,
            self.done,
            self.running,
            self.failed,
            self.pending
        )
    }
}

/// The table `jamflow sweep status` prints: one line per job, then the counts.
pub fn status_table(statuses: &[JobStatus]) -> String {
    let mut s = format!(
        "{:<32}  {:<8}  {:>6}  {:>8}  {:>6}  {:>11}  {:<7}  {:>13}  {}\n",
        "id", "protocol", "n", "phi", "seed", "strain_rate", "state", "steps", "note"
    );
    for st in statuses {
        let p = &st.job.point;
        let steps = match st.steps_total {
            Some(t) => format!("{}/{t}", st.steps_done.min(t)),
            None => st.steps_done.to_string(),
        };
        s.push_str(&format!(
            "{:<32}  {:<8}  {:>6}  {:>8}  {:>6}  {:>11}  {:<7}  {:>13}  {}\n",
            st.job.id,
            p.protocol.name(),
            p.n,
            p.phi,
            p.seed,
            p.strain_rate.map_or("-".to_string(), |r| format!("{r:e}")),
            st.state.name(),
            steps,
            st.error.as_deref().unwrap_or("")
        ));
    }
    s.push_str(&Counts::of(statuses).to_string());
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_difference_names_the_key() {
        let a: toml::Table = toml::from_str("[aqs]\nsteps = 1\ndgamma = 1e-4\n").unwrap();
        let b: toml::Table = toml::from_str("[aqs]\nsteps = 2\ndgamma = 1e-4\n").unwrap();
        assert_eq!(first_difference("", &a, &b).as_deref(), Some("aqs.steps"));
        assert_eq!(first_difference("", &a, &a), None);
    }

    #[test]
    fn shell_quote_survives_quotes() {
        assert_eq!(shell_quote("a'b c"), r"'a'\''b c'");
    }
}
