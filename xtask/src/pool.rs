//! The one job pool of the xtasks: a few worker threads take jobs in order of submission
//! (paper's AQS and MD runs, T4's LAMMPS and jamflow seeds). Jobs are whole runs of seconds
//! to hours, so a mutex-guarded queue costs nothing; a failed job does not stop the others.

use anyhow::{bail, Result};
use std::collections::VecDeque;
use std::sync::Mutex;

/// Runs `f` on every job with `workers` threads (at least one), jobs started in order of
/// submission. Waits for all; if any failed, the error lists every failure (`{e:#}` each)
/// as "K `what`(s) failed".
pub fn run<T: Send>(
    jobs: impl IntoIterator<Item = T>,
    workers: usize,
    what: &str,
    f: impl Fn(T) -> Result<()> + Sync,
) -> Result<()> {
    let queue = Mutex::new(jobs.into_iter().collect::<VecDeque<_>>());
    let errors = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            s.spawn(|| loop {
                // the guard drops at the end of this statement, before the job runs
                let Some(job) = queue.lock().unwrap().pop_front() else {
                    break;
                };
                if let Err(e) = f(job) {
                    errors.lock().unwrap().push(format!("{e:#}"));
                }
            });
        }
    });
    let e = errors.into_inner().unwrap();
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
}
