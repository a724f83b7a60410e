//! The one job pool of the xtasks: a few worker threads take jobs in order of submission
//! (paper's AQS and MD runs, T4's LAMMPS and jamflow seeds). Jobs are whole runs of seconds
//! to hours, so a mutex-guarded queue costs nothing; a failed job does not stop the others.
//!
//! A stop comes from a SIGTERM or SIGINT of the xtask (once [`install`]ed), or from a child
//! run that stopped at its checkpoint (exit 75, [`Stopped`]). The pool then starts no new
//! job, passes the stop on to the running children ([`command`]), waits for them, and
//! returns [`Stopped`]: the xtask exits 75, and the same command resumes every run.

use anyhow::{anyhow, bail, Context, Result};
use jamflow::run::interrupt;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::io::Read;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The error of a run that stopped at its checkpoint (a stop, not a failure).
#[derive(Debug)]
pub struct Stopped;

impl std::fmt::Display for Stopped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("stopped at a checkpoint; the same command resumes")
    }
}

impl std::error::Error for Stopped {}

/// Whether `e` is (or wraps) [`Stopped`].
pub fn is_stopped(e: &anyhow::Error) -> bool {
    e.downcast_ref::<Stopped>().is_some()
}

/// Installs the handlers of SIGTERM and SIGINT (jamflow's: a second Ctrl-C kills at once),
/// so that a stop reaches the children and the runs end checkpointed. Only for tasks whose
/// children checkpoint: elsewhere the default actions are the right ones.
pub fn install() -> Result<()> {
    interrupt::install().context("installing the SIGTERM and SIGINT handlers")
}

thread_local! {
    /// The stop of the pool this thread works for: a job's stopped child stops its pool.
    static POOL_STOP: RefCell<Option<Arc<AtomicBool>>> = const { RefCell::new(None) };
}

/// Whether a stop was asked: by a signal, or (on a pool's worker) by a stopped job.
pub fn stopping() -> bool {
    interrupt::requested().is_some()
        || POOL_STOP.with(|s| {
            s.borrow()
                .as_ref()
                .is_some_and(|s| s.load(Ordering::SeqCst))
        })
}

/// Runs `c` (a jamflow run or tool; its stdout discarded) to its end. A stop while it runs
/// is passed on to it (SIGTERM); a child that stops at its checkpoint (exit 75, or killed by
/// the stop's signal) returns [`Stopped`], which stops the pool whose job returns it; any
/// other failure returns its stderr.
pub fn command(c: &mut Command, what: &str) -> Result<()> {
    let mut child = c
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| what.to_string())?;
    // read as it comes, so a chatty child never blocks on a full pipe
    let mut pipe = child.stderr.take().expect("stderr is piped");
    let stderr = std::thread::spawn(move || {
        let mut b = Vec::new();
        let _ = pipe.read_to_end(&mut b);
        b
    });
    let mut forwarded = false;
    let status = loop {
        if let Some(s) = child.try_wait().with_context(|| what.to_string())? {
            break s;
        }
        if !forwarded && stopping() {
            interrupt::forward(&child);
            forwarded = true;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stderr = stderr.join().unwrap_or_default();
    if status.success() {
        return Ok(());
    }
    if status.code() == Some(i32::from(jamflow::error::EXIT_STOPPED))
        || (forwarded && interrupt::killed_by_stop(&status))
    {
        return Err(anyhow!(Stopped)).context(what.to_string());
    }
    bail!("{what} failed:\n{}", String::from_utf8_lossy(&stderr));
}

/// Runs `f` on every job with `workers` threads (at least one), jobs started in order of
/// submission. Waits for all; if any failed, the error lists every failure (`{e:#}` each)
/// as "K `what`(s) failed". After a stop ([`stopping`]) no job starts, and once the running
/// ones are done it returns [`Stopped`] (after printing any failures).
pub fn run<T: Send>(
    jobs: impl IntoIterator<Item = T>,
    workers: usize,
    what: &str,
    f: impl Fn(T) -> Result<()> + Sync,
) -> Result<()> {
    let queue = Mutex::new(jobs.into_iter().collect::<VecDeque<_>>());
    let errors = Mutex::new(Vec::new());
    let stop = Arc::new(AtomicBool::new(false));
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            s.spawn(|| {
                POOL_STOP.with(|s| *s.borrow_mut() = Some(Arc::clone(&stop)));
                loop {
                    if stopping() {
                        break;
                    }
                    // the guard drops at the end of this statement, before the job runs
                    let Some(job) = queue.lock().unwrap().pop_front() else {
                        break;
                    };
                    match f(job) {
                        Err(e) if is_stopped(&e) => stop.store(true, Ordering::SeqCst),
                        Err(e) => errors.lock().unwrap().push(format!("{e:#}")),
                        Ok(()) => {}
                    }
                }
            });
        }
    });
    let e = errors.into_inner().unwrap();
    if stop.load(Ordering::SeqCst) || interrupt::requested().is_some() {
        let left = queue.into_inner().unwrap().len();
        for m in &e {
            eprintln!("{what} failed: {m}");
        }
        return Err(anyhow!(Stopped)).context(format!(
            "{what}s: a stop, {} failed, {left} not started",
            e.len()
        ));
    }
    if !e.is_empty() {
        bail!("{} {what}(s) failed:\n{}", e.len(), e.join("\n"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::sync::Mutex;

    #[test]
    fn runs_every_job_once_and_reports_every_failure() {
        let done = Mutex::new(Vec::new());
        let r = super::run(0..10, 3, "job", |k: i32| {
            done.lock().unwrap().push(k);
            if k % 4 == 1 {
                anyhow::bail!("job {k} broke")
            }
            Ok(())
        });
        let mut d = done.into_inner().unwrap();
        d.sort();
        assert_eq!(d, (0..10).collect::<Vec<_>>());
        let msg = format!("{:#}", r.unwrap_err());
        assert!(msg.starts_with("3 job(s) failed:\n"), "{msg}");
        for k in [1, 5, 9] {
            assert!(msg.contains(&format!("job {k} broke")), "{msg}");
        }
    }

    #[test]
    fn one_worker_keeps_the_order_and_zero_means_one() {
        let done = Mutex::new(Vec::new());
        super::run(["a", "b", "c"], 0, "job", |s| {
            done.lock().unwrap().push(s);
            Ok(())
        })
        .unwrap();
        assert_eq!(done.into_inner().unwrap(), ["a", "b", "c"]);
    }

    #[test]
    fn a_stopped_child_stops_its_pool_and_the_siblings_children() {
        // job 0 stops at once (exit 75); job 1, running beside it, is sent the stop: its
        // child's trap turns the SIGTERM into exit 75 as jamflow does; jobs 2.. never start
        let started = Mutex::new(Vec::new());
        let r = super::run(0..6, 2, "run", |k: i32| {
            started.lock().unwrap().push(k);
            let script = match k {
                0 => "sleep 0.3; exit 75",
                _ => "trap 'kill $!; exit 75' TERM; sleep 30 & wait",
            };
            super::command(
                std::process::Command::new("sh").args(["-c", script]),
                &format!("run {k}"),
            )
        });
        let e = r.unwrap_err();
        assert!(super::is_stopped(&e), "{e:#}");
        let mut s = started.into_inner().unwrap();
        s.sort();
        assert_eq!(s, [0, 1]);
        assert!(format!("{e:#}").contains("4 not started"), "{e:#}");
    }

    #[test]
    fn a_failing_child_gives_its_stderr_and_is_not_a_stop() {
        let e = super::command(
            std::process::Command::new("sh").args(["-c", "echo broke >&2; exit 3"]),
            "run x",
        )
        .unwrap_err();
        assert!(!super::is_stopped(&e));
        assert_eq!(format!("{e:#}"), "run x failed:\nbroke\n");
    }
}
