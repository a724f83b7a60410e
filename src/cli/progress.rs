//! The CLI's progress display: an indicatif bar (steps/s, ETA) on a terminal, plain log lines
//! about every tenth of the run otherwise, nothing but warnings with `--quiet`; for sweeps, a
//! total bar with its ETA and one bar per running job, or plain lines.

use jamflow::run::progress::{LogLines, Observer, Quiet};
use jamflow::sweep::progress::{self as sweep_progress, SweepObserver, SweepProgress};

/// The observer for a run: a bar on a terminal, log lines in a pipe, silence when `quiet`.
pub fn observer(quiet: bool) -> Box<dyn Observer> {
    use std::io::IsTerminal;
    if quiet {
        Box::new(Quiet)
    } else if std::io::stderr().is_terminal() {
        Box::new(Bar::default())
    } else {
        Box::new(LogLines::default())
    }
}

/// A progress bar on stderr.
#[derive(Default)]
struct Bar {
    bar: Option<indicatif::ProgressBar>,
}

impl Observer for Bar {
    fn begin(&mut self, total: u64, done: u64) {
        let b = indicatif::ProgressBar::new(total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} steps  {per_sec}  ETA {eta}  {msg}",
            )
            .expect("valid template"),
        );
        b.set_position(done);
        self.bar = Some(b);
    }

    fn step(&mut self, done: u64, status: &dyn Fn() -> String) {
        if let Some(b) = &self.bar {
            b.set_position(done);
            if done.is_multiple_of(16) {
                b.set_message(status());
            }
        }
    }

    fn warn(&mut self, msg: &str) {
        match &self.bar {
            Some(b) => b.println(format!("warning: {msg}")),
            None => eprintln!("warning: {msg}"),
        }
    }

    fn end(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

/// The observer for `sweep run` and `sweep status --watch`: bars on a terminal (a total with
/// its ETA, one per running job), plain lines in a pipe, silence when `quiet`.
pub fn sweep_observer(quiet: bool) -> Box<dyn SweepObserver> {
    use std::io::IsTerminal;
    if quiet {
        Box::new(sweep_progress::Quiet)
    } else if std::io::stderr().is_terminal() {
        Box::new(SweepBars::default())
    } else {
        Box::new(sweep_progress::PlainLines::default())
    }
}

/// A sweep on a terminal: the total bar first, then one bar per running job.
#[derive(Default)]
struct SweepBars {
    multi: indicatif::MultiProgress,
    total: Option<indicatif::ProgressBar>,
    jobs: Vec<(String, indicatif::ProgressBar)>,
}

impl SweepBars {
    fn style(template: &str) -> indicatif::ProgressStyle {
        indicatif::ProgressStyle::with_template(template).expect("valid template")
    }

    fn clear(&mut self) {
        for (_, b) in self.jobs.drain(..) {
            b.finish_and_clear();
        }
        if let Some(b) = self.total.take() {
            b.finish_and_clear();
        }
    }
}

impl SweepObserver for SweepBars {
    fn message(&mut self, msg: &str) {
        if self.multi.println(msg).is_err() {
            eprintln!("{msg}");
        }
    }

    fn update(&mut self, p: &SweepProgress) {
        let total = self.total.get_or_insert_with(|| {
            let b = self.multi.add(indicatif::ProgressBar::new(p.steps_total));
            b.set_style(Self::style("{bar:30} {pos}/{len} steps  {msg}"));
            b
        });
        total.set_length(p.steps_total);
        total.set_position(p.steps_done);
        let c = &p.counts;
        total.set_message(format!(
            "{} done, {} running, {} failed, {} pending  ETA {}",
            c.done,
            c.running,
            c.failed,
            c.pending,
            p.eta.map_or("?".into(), jamflow::sweep::progress::duration)
        ));
        self.jobs.retain(|(id, b)| {
            let keep = p.jobs.iter().any(|j| &j.id == id);
            if !keep {
                b.finish_and_clear();
            }
            keep
        });
        for j in &p.jobs {
            let b = match self.jobs.iter().find(|(id, _)| id == &j.id) {
                Some((_, b)) => b.clone(),
                None => {
                    let b = self.multi.add(indicatif::ProgressBar::new(0));
                    b.set_style(Self::style("  {prefix} {bar:30} {pos}/{len}  {msg}"));
                    b.set_prefix(j.id.chars().take(8).collect::<String>());
                    self.jobs.push((j.id.clone(), b.clone()));
                    b
                }
            };
            b.set_length(j.steps_total.unwrap_or(j.step));
            b.set_position(j.step);
            b.set_message(sweep_progress::strain_text(j));
        }
    }

    fn end(&mut self, p: &SweepProgress) {
        self.clear();
        eprintln!("{}", sweep_progress::total_line(p));
    }
}
