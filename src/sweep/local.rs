//! Running a sweep on this machine: the pending jobs, K at a time, each as its own process
//! `jamflow run DIR` (so a failing or killed job touches no other, and a killed sweep
//! resumes each job from its own checkpoint).

use super::progress::{PlainLines, Quiet, SweepObserver, Tracker};
use super::workspace::{self, files, Counts, Job, JobState, JobStatus};
use crate::error::{Error, Result};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How to run a sweep locally.
#[derive(Clone, Copy, Debug)]
pub struct LocalParams {
    /// Jobs at a time.
    pub jobs: usize,
    /// Also run the jobs that failed before (default: leave them).
    pub retry_failed: bool,
    /// No progress output.
    pub quiet: bool,
}

impl Default for LocalParams {
    fn default() -> Self {
        LocalParams {
            jobs: 1,
            retry_failed: false,
            quiet: false,
        }
    }
}

/// What a local sweep did.
#[derive(Clone, Debug, Default)]
pub struct SweepReport {
    /// Jobs that finished in this sweep.
    pub finished: usize,
    /// Jobs that failed in this sweep (ids).
    pub failed: Vec<String>,
    /// Jobs already done before.
    pub already_done: usize,
    /// Jobs that had failed before and were left alone.
    pub skipped_failed: usize,
    /// Jobs stopped at a checkpoint by a signal (pending; a later sweep resumes them).
    pub stopped: usize,
    /// Jobs another process was running (held by its lock); this sweep waited for them.
    pub running_elsewhere: usize,
    /// Of those, the jobs the other process finished.
    pub finished_elsewhere: usize,
    /// The counts at the end.
    pub counts: Counts,
}

/// The jobs a sweep would run now: pending ones, and failed ones with `retry_failed`.
pub fn runnable(statuses: &[JobStatus], retry_failed: bool) -> Vec<Job> {
    statuses
        .iter()
        .filter(|s| s.state == JobState::Pending || (retry_failed && s.state == JobState::Failed))
        .map(|s| s.job.clone())
        .collect()
}

struct Running {
    job: Job,
    child: Child,
}

/// Runs the runnable jobs of workspace `ws`, `params.jobs` at a time, each as the child
/// process `jamflow run DIR` of the binary `jamflow` (stdout and stderr appended to
/// DIR/job.log). Progress goes to stderr as plain lines ([`PlainLines`]; nothing with
/// `params.quiet`): jobs done, running and failed, an ETA from the steps done so far, and
/// each running job's step, strain and rate.
///
/// A job whose lock another process holds (a job of an earlier sweep still running, a
/// `jamflow run` by hand) gets no process of this sweep: the sweep names it and its holder,
/// waits until the lock is released, then counts it if it finished there or runs it if it
/// stopped before its end. While waited for, such a job takes one of the `jobs` slots.
pub fn run(ws: &Path, jamflow: &Path, params: LocalParams) -> Result<SweepReport> {
    if params.quiet {
        run_with(ws, jamflow, params, &mut Quiet)
    } else {
        run_with(ws, jamflow, params, &mut PlainLines::default())
    }
}

/// [`run`], with its progress reported to `observer` (about once a second) instead.
pub fn run_with(
    ws: &Path,
    jamflow: &Path,
    params: LocalParams,
    observer: &mut dyn SweepObserver,
) -> Result<SweepReport> {
    if params.jobs == 0 {
        return Err(Error::invalid("jobs", 0, "must be at least 1"));
    }
    let statuses: Vec<JobStatus> = workspace::jobs(ws)?.iter().map(workspace::status).collect();
    let before = Counts::of(&statuses);
    let mut queue: std::collections::VecDeque<Job> =
        runnable(&statuses, params.retry_failed).into();
    let mut report = SweepReport {
        already_done: before.done,
        skipped_failed: if params.retry_failed {
            0
        } else {
            before.failed
        },
        running_elsewhere: before.running,
        ..Default::default()
    };
    // with the jobs held elsewhere, which this sweep waits for (and may run)
    let elsewhere: Vec<Job> = statuses
        .iter()
        .filter(|s| s.state == JobState::Running)
        .map(|s| s.job.clone())
        .collect();
    let mut tracker = Tracker::new(queue.iter().chain(&elsewhere).cloned().collect());
    observer.message(&format!(
        "sweep {}: {} jobs to run, {} at a time ({} done already, {} failed left alone, {} running elsewhere)",
        ws.display(),
        queue.len() + elsewhere.len(),
        params.jobs,
        report.already_done,
        report.skipped_failed,
        report.running_elsewhere
    ));
    let mut held = Held::default();
    for job in elsewhere {
        held.wait_for(job, observer);
    }
    let mut running: Vec<Running> = Vec::new();
    let mut last_report: Option<Instant> = None;
    let mut changed = false;
    // a stop (SIGTERM, SIGINT: crate::run::interrupt): no new job, each running one stops at
    // its next step boundary, checkpointed
    let mut stopping: Option<&'static str> = None;
    let mut not_started = 0;
    while !queue.is_empty() || !running.is_empty() || !held.jobs.is_empty() {
        if stopping.is_none() {
            if let Some(signal) = crate::run::interrupt::requested() {
                stopping = Some(signal);
                observer.message(&format!(
                    "{signal}: stopping the {} running jobs at their next step, no new ones",
                    running.len()
                ));
                // jobs held by another process are its to stop
                not_started = queue.len();
                queue.clear();
                held.jobs.clear();
                for r in &running {
                    crate::run::interrupt::forward(&r.child);
                }
            }
        }
        held.release(&mut queue, &mut report, params, observer);
        // the jobs held elsewhere take their slots: the machine runs --jobs jobs at most
        // no job starts once a stop is asked for (the loop's top then handles it)
        while running.len() + held.jobs.len() < params.jobs
            && crate::run::interrupt::requested().is_none()
        {
            let Some(job) = queue.pop_front() else { break };
            if super::job::is_running(&job.dir) {
                // another process took it since the scan: never start a second one on it
                report.running_elsewhere += 1;
                held.wait_for(job, observer);
                continue;
            }
            let child = spawn(jamflow, &job)?;
            running.push(Running { job, child });
        }
        // reported after the refill, so `running` counts the jobs that replaced the finished
        if changed || last_report.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
            last_report = Some(Instant::now());
            changed = false;
            observer.update(&sample(&mut tracker, &report, &running, queue.len()));
        }
        std::thread::sleep(Duration::from_millis(50));
        let mut i = 0;
        while i < running.len() {
            let status = running[i]
                .child
                .try_wait()
                .map_err(|e| Error::io(&running[i].job.dir, e))?;
            let Some(status) = status else {
                i += 1;
                continue;
            };
            let r = running.swap_remove(i);
            changed = true;
            if status.success() {
                report.finished += 1;
            } else if status.code() == Some(crate::error::EXIT_STOPPED as i32)
                || (stopping.is_some() && crate::run::interrupt::killed_by_stop(&status))
            {
                // stopped at a checkpoint (or, in the stop, before its handlers were in
                // place: at its last checkpoint): pending, not failed
                report.stopped += 1;
            } else if stopping.is_some() && super::job::is_running(&r.job.dir) {
                // another process took it: its to run, this sweep is stopping
                report.running_elsewhere += 1;
            } else if super::job::is_running(&r.job.dir) {
                // another process took the job between the check and the child's lock: the
                // child refused it untouched; wait for the other process
                report.running_elsewhere += 1;
                held.wait_for(r.job, observer);
            } else {
                let err = r.job.dir.join(files::ERROR);
                if !err.exists() {
                    // a crash (panic, signal) leaves no error.txt of its own
                    let _ = crate::io::write_atomic(
                        &err,
                        format!("jamflow run exited with {status}; see job.log\n").as_bytes(),
                    );
                }
                observer.message(&format!(
                    "job {} failed: {}",
                    r.job.id,
                    std::fs::read_to_string(&err)
                        .unwrap_or_default()
                        .lines()
                        .next()
                        .unwrap_or("")
                ));
                report.failed.push(r.job.id);
            }
        }
    }
    observer.end(&sample(&mut tracker, &report, &running, 0));
    // a stop of the sweep, or of its jobs alone: pending jobs are left
    let signal = stopping.or((report.stopped > 0).then_some("a signal to its jobs"));
    if let Some(signal) = signal.filter(|_| report.stopped + not_started > 0) {
        return Err(Error::Stopped {
            dir: ws.to_path_buf(),
            signal,
            at: format!(
                "with {} jobs at their checkpoints and {not_started} not started ({} finished, {} failed)",
                report.stopped,
                report.finished,
                report.failed.len()
            ),
            resume: format!("jamflow sweep run {}", ws.display()),
        });
    }
    report.counts = Counts::of(
        &workspace::jobs(ws)?
            .iter()
            .map(workspace::status)
            .collect::<Vec<_>>(),
    );
    Ok(report)
}

/// The jobs whose lock another process holds (an earlier sweep's job, a `jamflow run` by
/// hand): the sweep starts no process on them, and waits until their lock is released.
#[derive(Default)]
struct Held {
    jobs: Vec<Job>,
}

impl Held {
    fn wait_for(&mut self, job: Job, observer: &mut dyn SweepObserver) {
        observer.message(&format!(
            "job {}: {} holds {}; waiting for it (no second process is started on it)",
            job.id,
            crate::run::lock_holder_name(&job.dir),
            job.dir.join(files::LOCK).display()
        ));
        self.jobs.push(job);
    }

    /// Takes the jobs whose lock was released: a finished one is counted, a pending one
    /// (its process was killed) queued, a failed one queued with `retry_failed`, else left.
    fn release(
        &mut self,
        queue: &mut std::collections::VecDeque<Job>,
        report: &mut SweepReport,
        params: LocalParams,
        observer: &mut dyn SweepObserver,
    ) {
        let mut i = 0;
        while i < self.jobs.len() {
            let st = workspace::status(&self.jobs[i]);
            if st.state == JobState::Running {
                i += 1;
                continue;
            }
            let job = self.jobs.swap_remove(i);
            let what = match st.state {
                JobState::Done => {
                    report.finished_elsewhere += 1;
                    "finished there"
                }
                JobState::Failed if !params.retry_failed => {
                    report.skipped_failed += 1;
                    "failed there; left alone (--retry-failed runs it)"
                }
                _ => {
                    queue.push_back(job.clone());
                    "stopped before its end; running it here"
                }
            };
            observer.message(&format!("job {}: released, {what}", job.id));
        }
    }
}

/// The environment variable through which `sweep run` gives its jobs its pid, so that they
/// die with it ([`die_with_parent`]).
pub const PARENT_ENV: &str = "JAMFLOW_SWEEP_PID";

/// In a job that `sweep run` spawned (its pid in [`PARENT_ENV`]): a watchdog thread that
/// ends this process once the sweep is gone (the job reparented), so a SIGKILL of the sweep
/// alone leaves no orphan running past the sweep's `--jobs`. Like a SIGKILL of the job, this
/// leaves its run resumable from its last checkpoint, and the kernel drops its lock. (Pure
/// std, where PR_SET_PDEATHSIG would need libc.)
pub fn die_with_parent() {
    let Some(parent) = std::env::var(PARENT_ENV)
        .ok()
        .and_then(|v| v.parse::<u32>().ok())
    else {
        return;
    };
    std::thread::spawn(move || loop {
        if std::os::unix::process::parent_id() != parent {
            eprintln!("sweep run (pid {parent}) is gone: stopping this job");
            std::process::exit(1);
        }
        std::thread::sleep(Duration::from_millis(100));
    });
}

fn spawn(jamflow: &Path, job: &Job) -> Result<Child> {
    let log_path = job.dir.join(files::LOG);
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| Error::io(&log_path, e))?;
    let log2 = log.try_clone().map_err(|e| Error::io(&log_path, e))?;
    Command::new(jamflow)
        .arg("run")
        .arg(&job.dir)
        .env(PARENT_ENV, std::process::id().to_string())
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(log2)
        .spawn()
        .map_err(|e| Error::io(jamflow, e))
}

/// The progress now: the counts of this sweep's jobs and the running children.
fn sample(
    tracker: &mut Tracker,
    report: &SweepReport,
    running: &[Running],
    pending: usize,
) -> super::progress::SweepProgress {
    let counts = Counts {
        pending,
        running: running.len(),
        done: report.finished + report.finished_elsewhere,
        failed: report.failed.len(),
    };
    let jobs: Vec<&Job> = running.iter().map(|r| &r.job).collect();
    tracker.sample(counts, &jobs)
}
