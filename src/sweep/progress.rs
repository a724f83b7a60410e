//! Progress of a sweep, read from the job directories' files and reported through a callback
//! ([`SweepObserver`]) that the CLI draws: one line per running job (step, strain and its
//! rate) and a total with an ETA. `sweep run` feeds it as its jobs go, `sweep status` from the
//! files of a sweep running elsewhere; [`PlainLines`] is the form for logs and pipes.

use super::workspace::{self, Counts, Job};
use crate::run::layout;
use std::collections::HashMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;
use std::time::Instant;

/// Where one running job stands.
#[derive(Clone, Debug, PartialEq)]
pub struct JobProgress {
    /// The job id.
    pub id: String,
    /// Steps done (AQS strain steps, MD timesteps): the step of the last row of observables.csv.
    pub step: u64,
    /// Steps the run spec asks for.
    pub steps_total: Option<u64>,
    /// Cumulative strain gamma at `step`.
    pub strain: f64,
    /// Steps per second of wall time since this job was first seen (None at its first sample).
    pub step_rate: Option<f64>,
    /// Strain per second of wall time, d gamma / dt, since this job was first seen.
    pub strain_rate: Option<f64>,
}

/// Where a sweep stands.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepProgress {
    /// Seconds since the tracker began.
    pub elapsed: f64,
    /// Jobs by state.
    pub counts: Counts,
    /// Steps done over the tracked jobs.
    pub steps_done: u64,
    /// Steps asked for over the tracked jobs.
    pub steps_total: u64,
    /// Seconds left at the rate of steps since the tracker began (None: no rate yet).
    pub eta: Option<f64>,
    /// The running jobs.
    pub jobs: Vec<JobProgress>,
}

/// Receives a sweep's progress. `update` comes about once a second; the observer decides what
/// to show.
pub trait SweepObserver {
    /// A line the user should see (the sweep's start, a failed job).
    fn message(&mut self, msg: &str) {
        eprintln!("{msg}");
    }
    /// The sweep's state now.
    fn update(&mut self, _p: &SweepProgress) {}
    /// The sweep ended: `p` is its last state.
    fn end(&mut self, _p: &SweepProgress) {}
}

/// Shows nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl SweepObserver for Quiet {
    fn message(&mut self, _msg: &str) {}
}

/// Plain lines on stderr: the total and one line per running job whenever the job counts
/// change, and at least every `every` seconds; the last state at the end.
#[derive(Debug)]
pub struct PlainLines {
    every: f64,
    last: Option<(Counts, Instant)>,
}

impl PlainLines {
    /// Lines at every change of the counts and at least every `every` seconds.
    pub fn every(every: f64) -> PlainLines {
        PlainLines { every, last: None }
    }
}

impl Default for PlainLines {
    fn default() -> Self {
        PlainLines::every(30.0)
    }
}

impl SweepObserver for PlainLines {
    fn update(&mut self, p: &SweepProgress) {
        let due = match self.last {
            None => true,
            Some((c, t)) => c != p.counts || t.elapsed().as_secs_f64() >= self.every,
        };
        if due {
            eprint!("{}", lines(p));
            self.last = Some((p.counts, Instant::now()));
        }
    }

    fn end(&mut self, p: &SweepProgress) {
        eprint!("{}", lines(p));
    }
}

/// A duration for people: `42 s`, `3 min 20 s`, `2 h 05 min`.
pub fn duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s < 60 {
        format!("{s} s")
    } else if s < 3600 {
        format!("{} min {:02} s", s / 60, s % 60)
    } else {
        format!("{} h {:02} min", s / 3600, (s % 3600) / 60)
    }
}

/// The total line: `[12 s] 3 of 8 done, 2 running, 0 failed, 3 pending; steps 450/1600; ETA 40 s`.
pub fn total_line(p: &SweepProgress) -> String {
    let c = &p.counts;
    let eta = match p.eta {
        _ if p.steps_done >= p.steps_total => "0 s".to_string(),
        Some(e) => duration(e),
        None => "?".into(),
    };
    format!(
        "[{:.0} s] {} of {} done, {} running, {} failed, {} pending; steps {}/{}; ETA {eta}",
        p.elapsed,
        c.done,
        c.done + c.running + c.failed + c.pending,
        c.running,
        c.failed,
        c.pending,
        p.steps_done,
        p.steps_total
    )
}

/// A rate to 3 significant digits: `72.4`, `0.00362`, `3.62e-5`, `0`.
pub fn rate(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let e = x.abs().log10().floor() as i32;
    if (-3..4).contains(&e) {
        format!("{:.*}", (2 - e).max(0) as usize, x)
    } else {
        format!("{x:.2e}")
    }
}

/// A running job's strain and rates: `strain 0.006, 0.001 strain/s, 20 steps/s`.
pub fn strain_text(j: &JobProgress) -> String {
    let rate = match (j.strain_rate, j.step_rate) {
        (Some(g), Some(s)) => format!("{} strain/s, {} steps/s", rate(g), rate(s)),
        _ => "rate after the next sample".into(),
    };
    format!("strain {}, {rate}", crate::io::fmt_human(j.strain))
}

/// One running job: `job 3fa0...: step 120/2000, strain 0.006, 0.001 strain/s, 20 steps/s`.
pub fn job_line(j: &JobProgress) -> String {
    let steps = match j.steps_total {
        Some(t) => format!("{}/{t}", j.step),
        None => j.step.to_string(),
    };
    format!("job {}: step {steps}, {}", j.id, strain_text(j))
}

/// The total line and one indented line per running job, each ending in a newline.
pub fn lines(p: &SweepProgress) -> String {
    let mut s = total_line(p);
    s.push('\n');
    for j in &p.jobs {
        s.push_str("  ");
        s.push_str(&job_line(j));
        s.push('\n');
    }
    s
}

/// The step and strain of the last complete row of a run directory's observables.csv (AQS and
/// MD tables both have `step` first and a `strain` column); None before the first row. Reads
/// the header and the file's tail only.
pub fn last_row(dir: &Path) -> Option<(u64, f64)> {
    let path = dir.join(layout::OBSERVABLES);
    let mut f = std::fs::File::open(path).ok()?;
    let mut head = vec![0u8; 1024];
    let n = f.read(&mut head).ok()?;
    let head = String::from_utf8_lossy(&head[..n]);
    let header = head.lines().next()?;
    let col = header.split(',').position(|c| c.trim() == "strain")?;
    let len = f.metadata().ok()?.len();
    let from = len.saturating_sub(8192);
    f.seek(SeekFrom::Start(from)).ok()?;
    let mut tail = String::new();
    f.read_to_string(&mut tail).ok()?;
    // complete lines only: a running job may be writing the last one
    let done = &tail[..tail.rfind('\n')?];
    let line = done.lines().last()?;
    let mut fields = line.split(',');
    let step = fields.next()?.trim().parse().ok()?;
    let strain = line.split(',').nth(col)?.trim().parse().ok()?;
    Some((step, strain))
}

/// Follows a set of jobs over time: the rate of each running job and of the steps of all,
/// from samples of their files. Each sample reads the tail of the running jobs' tables and
/// the whole table only of a job that stopped since the last one.
#[derive(Debug)]
pub struct Tracker {
    t0: Instant,
    jobs: Vec<Job>,
    /// Per tracked job (same order): steps asked for and steps done at the last look.
    steps: Vec<(u64, u64)>,
    steps_start: u64,
    /// The jobs running at the last sample.
    was_running: Vec<String>,
    first: HashMap<String, (Instant, u64, f64)>,
}

impl Tracker {
    /// Starts following `jobs` (the ones whose steps make the total and the ETA).
    pub fn new(jobs: Vec<Job>) -> Tracker {
        let steps: Vec<(u64, u64)> = jobs.iter().map(steps_of).collect();
        Tracker {
            t0: Instant::now(),
            steps_start: steps.iter().map(|s| s.1).sum(),
            jobs,
            steps,
            was_running: Vec::new(),
            first: HashMap::new(),
        }
    }

    /// The progress now: `counts` as the caller knows them, `running` the jobs to show.
    pub fn sample(&mut self, counts: Counts, running: &[&Job]) -> SweepProgress {
        let now = Instant::now();
        let mut shown = Vec::new();
        for j in running {
            let (step, strain) = last_row(&j.dir).unwrap_or((0, 0.0));
            let &mut (t, s0, g0) = self
                .first
                .entry(j.id.clone())
                .or_insert((now, step, strain));
            let dt = now.duration_since(t).as_secs_f64();
            let (step_rate, strain_rate) = if dt > 0.0 {
                (
                    Some(step.saturating_sub(s0) as f64 / dt),
                    Some((strain - g0) / dt),
                )
            } else {
                (None, None)
            };
            let k = self.jobs.iter().position(|x| x.id == j.id);
            let total = match k {
                Some(k) => {
                    self.steps[k].1 = step.min(self.steps[k].0);
                    Some(self.steps[k].0)
                }
                None => workspace::status(j).steps_total,
            };
            shown.push(JobProgress {
                id: j.id.clone(),
                step,
                steps_total: total,
                strain,
                step_rate,
                strain_rate,
            });
        }
        // a job that stopped since the last sample: its final count, once; every job when
        // none runs (the end of a sweep)
        if running.is_empty() {
            self.steps = self.jobs.iter().map(steps_of).collect();
        }
        for id in std::mem::take(&mut self.was_running) {
            if running.iter().all(|j| j.id != id) {
                if let Some(k) = self.jobs.iter().position(|x| x.id == id) {
                    self.steps[k] = steps_of(&self.jobs[k]);
                }
            }
        }
        self.was_running = running.iter().map(|j| j.id.clone()).collect();
        let done: u64 = self.steps.iter().map(|s| s.1).sum();
        let total: u64 = self.steps.iter().map(|s| s.0).sum();
        let elapsed = self.t0.elapsed().as_secs_f64();
        let rate = done.saturating_sub(self.steps_start) as f64 / elapsed.max(1e-9);
        let eta = (rate > 0.0).then(|| total.saturating_sub(done) as f64 / rate);
        SweepProgress {
            elapsed,
            counts,
            steps_done: done,
            steps_total: total,
            eta,
            jobs: shown,
        }
    }
}

/// Steps asked for and done (capped at the total) of a job, from its files.
fn steps_of(job: &Job) -> (u64, u64) {
    let s = workspace::status(job);
    let total = s.steps_total.unwrap_or(0);
    (total, s.steps_done.min(total))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn progress() -> SweepProgress {
        SweepProgress {
            elapsed: 12.2,
            counts: Counts {
                pending: 3,
                running: 1,
                done: 4,
                failed: 0,
            },
            steps_done: 450,
            steps_total: 1600,
            eta: Some(200.0),
            jobs: vec![JobProgress {
                id: "abc".into(),
                step: 120,
                steps_total: Some(2000),
                strain: 0.006,
                step_rate: Some(20.0),
                strain_rate: Some(1e-3),
            }],
        }
    }

    #[test]
    fn lines_show_the_total_with_eta_and_each_running_job() {
        assert_eq!(
            lines(&progress()),
            "[12 s] 4 of 8 done, 1 running, 0 failed, 3 pending; steps 450/1600; ETA 3 min 20 s\n  \
             job abc: step 120/2000, strain 0.006, 0.00100 strain/s, 20.0 steps/s\n"
        );
    }

    #[test]
    fn rates_keep_three_digits() {
        assert_eq!(rate(72.4268), "72.4");
        assert_eq!(rate(0.00362134), "0.00362");
        assert_eq!(rate(3.62134e-5), "3.62e-5");
        assert_eq!(rate(1234.5), "1234");
        assert_eq!(rate(0.0), "0");
    }

    #[test]
    fn durations_read_as_people_say_them() {
        assert_eq!(duration(42.4), "42 s");
        assert_eq!(duration(200.0), "3 min 20 s");
        assert_eq!(duration(7500.0), "2 h 05 min");
    }

    #[test]
    fn the_last_row_skips_a_half_written_line() {
        let d = std::env::temp_dir().join(format!("jamflow-progress-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let f = d.join(layout::OBSERVABLES);
        std::fs::write(&f, "step,time,strain\n0,0,0\n100,1,0.001\n200,2,0.0").unwrap();
        assert_eq!(last_row(&d), Some((100, 0.001)));
        std::fs::write(&f, "step,strain\n").unwrap();
        assert_eq!(last_row(&d), None);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
