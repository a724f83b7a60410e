//! The CLI's progress display: an indicatif bar (steps/s, ETA) on a terminal, plain log lines
//! about every tenth of the run otherwise, nothing but warnings with `--quiet`.

use jamflow::run::progress::{LogLines, Observer, Quiet};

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
