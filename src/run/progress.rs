//! Progress of a run, reported through a callback so that the engine draws nothing itself:
//! the CLI draws a bar on a terminal, a sweep prints plain lines, tests stay silent.

/// Receives a run's progress. Every method has a default, so an observer implements only what
/// it shows.
pub trait Observer {
    /// The run is at step `done` of `total` and about to continue.
    fn begin(&mut self, _total: u64, _done: u64) {}
    /// Step `done` is complete; `status` formats a short status (call it only when shown).
    fn step(&mut self, _done: u64, _status: &dyn Fn() -> String) {}
    /// A warning the user should see (a step that did not converge).
    fn warn(&mut self, msg: &str) {
        eprintln!("warning: {msg}");
    }
    /// The run ended (successfully or not).
    fn end(&mut self) {}
}

/// Shows nothing but warnings.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl Observer for Quiet {}

/// Plain lines on stderr, about every tenth of the run: for logs and batch jobs.
#[derive(Debug)]
pub struct LogLines {
    total: u64,
    next: u64,
    start: std::time::Instant,
}

impl Default for LogLines {
    fn default() -> Self {
        LogLines {
            total: 0,
            next: u64::MAX,
            start: std::time::Instant::now(),
        }
    }
}

impl LogLines {
    fn interval(&self) -> u64 {
        self.total.div_ceil(10).max(1)
    }
}

impl Observer for LogLines {
    fn begin(&mut self, total: u64, done: u64) {
        self.total = total;
        self.next = done + self.interval();
        self.start = std::time::Instant::now();
    }

    fn step(&mut self, done: u64, status: &dyn Fn() -> String) {
        if done >= self.next {
            eprintln!(
                "step {done}/{} ({:.0} s) {}",
                self.total,
                self.start.elapsed().as_secs_f64(),
                status()
            );
            self.next = done + self.interval();
        }
    }
}
