//! The library's error type.

use std::path::PathBuf;

/// Everything that can go wrong in jamflow. Input errors ([`Error::is_input_error`]) are the
/// user's to fix and map to exit code 2 in the CLI.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A parameter is out of its physical or numerical range.
    #[error("invalid value for `{field}` ({value}): {reason}")]
    InvalidParameter {
        /// The parameter's name as the user writes it (TOML key or flag).
        field: String,
        /// The offending value, as text.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// A file could not be parsed; `line` is 1-based.
    #[error("{}:{line}: {msg}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong there.
        msg: String,
    },
    /// A TOML spec is malformed or has unknown keys.
    #[error("{}: {msg}", path.display())]
    Spec {
        /// The spec file.
        path: PathBuf,
        /// The TOML parser's message (it names the key, line and column).
        msg: String,
    },
    /// A run directory exists already.
    #[error("run directory {} exists; pass --force to overwrite it or --resume to continue it", .0.display())]
    RunDirExists(PathBuf),
    /// A checkpoint is missing, corrupt or from another run.
    #[error("checkpoint {}: {msg}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// A run's energy, stress or pressure became non-finite (a runtime failure, exit 1): it
    /// stopped before the next checkpoint, so its last checkpoint is kept.
    #[error("{}: the run diverged: {what} = {value} at step {step}; stopped, {}", dir.display(), kept(checkpoint))]
    Diverged {
        /// The run directory.
        dir: PathBuf,
        /// Its last checkpoint, kept; None where the start already diverged.
        checkpoint: Option<PathBuf>,
        /// The step at which it diverged.
        step: u64,
        /// What became non-finite ("energy", "pressure", ...).
        what: String,
        /// Its value.
        value: f64,
    },
    /// A run or a sweep stopped on SIGTERM or SIGINT ([`crate::run::interrupt`]) at a step
    /// boundary, its checkpoint written: not a failure (exit 75, EX_TEMPFAIL: the same
    /// command, or `resume`, continues it).
    #[error("{}: stopped by {signal} {at}, checkpoint written; `{resume}` continues it", dir.display())]
    Stopped {
        /// The run directory, or the sweep's workspace.
        dir: PathBuf,
        /// "SIGTERM" or "SIGINT".
        signal: &'static str,
        /// Where it stopped ("at step 120 of 5000").
        at: String,
        /// The command that continues it.
        resume: String,
    },
    /// An I/O error on a named file.
    #[error("{}: {err}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error (shown in the message, so not chained as a source).
        err: std::io::Error,
    },
}

/// The end of a [`Error::Diverged`] message: which checkpoint is kept.
fn kept(checkpoint: &Option<PathBuf>) -> String {
    match checkpoint {
        Some(c) => format!("its last checkpoint ({}) is kept", c.display()),
        None => "before any checkpoint: the starting state itself is not finite (check the \
                 potential's k and the initial state)"
            .to_string(),
    }
}

impl Error {
    /// An [`Error::InvalidParameter`] for `field` holding `value`.
    pub fn invalid(field: &str, value: impl std::fmt::Display, reason: &str) -> Error {
        Error::InvalidParameter {
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }

    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, err: std::io::Error) -> Error {
        Error::Io {
            path: path.into(),
            err,
        }
    }

    /// The CLI's exit code: 2 where the user's input is at fault, 75 for a graceful stop
    /// (sysexits' EX_TEMPFAIL: run it again), 1 for runtime failures.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Stopped { .. } => EXIT_STOPPED,
            e if e.is_input_error() => 2,
            _ => 1,
        }
    }

    /// True when the user's input is at fault (exit code 2), false for runtime failures.
    pub fn is_input_error(&self) -> bool {
        match self {
            Error::Io { err, .. } => err.kind() == std::io::ErrorKind::NotFound,
            Error::Diverged { .. } | Error::Stopped { .. } => false,
            Error::InvalidParameter { .. }
            | Error::Parse { .. }
            | Error::Spec { .. }
            | Error::RunDirExists(_)
            | Error::Checkpoint { .. } => true,
        }
    }
}

/// The exit code of [`Error::Stopped`]: sysexits' EX_TEMPFAIL (a temporary failure; run the
/// command again).
pub const EXIT_STOPPED: u8 = 75;

/// The library's result type.
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_diverged_run_is_a_runtime_failure_naming_its_checkpoint() {
        let e = Error::Diverged {
            dir: PathBuf::from("runs/a"),
            checkpoint: Some(PathBuf::from("runs/a/checkpoint.bin")),
            step: 7,
            what: "pressure".into(),
            value: f64::INFINITY,
        };
        assert!(!e.is_input_error(), "exit 1, not 2");
        assert_eq!(e.exit_code(), 1);
        let m = e.to_string();
        assert!(
            m.contains("pressure = inf at step 7") && m.contains("runs/a/checkpoint.bin"),
            "{m}"
        );
    }

    #[test]
    fn a_stopped_run_exits_75_naming_where_and_how_to_continue() {
        let e = Error::Stopped {
            dir: PathBuf::from("runs/a"),
            signal: "SIGTERM",
            at: "at step 120 of 5000".into(),
            resume: "jamflow aqs --resume runs/a".into(),
        };
        assert_eq!(e.exit_code(), 75);
        assert!(!e.is_input_error());
        let m = e.to_string();
        assert_eq!(
            m,
            "runs/a: stopped by SIGTERM at step 120 of 5000, checkpoint written; `jamflow aqs --resume runs/a` continues it"
        );
        let bad = Error::invalid("n", 3, "must be even");
        assert_eq!(bad.exit_code(), 2);
    }
}
