//! Graceful stops. SIGTERM (Slurm at its time limit or `--signal`, `timeout`, `kill`) or
//! SIGINT (Ctrl-C) asks a run to stop at its next step boundary: the driver writes a
//! checkpoint there and returns [`crate::Error::Stopped`] (exit 75), instead of the process
//! dying between checkpoints and losing the steps since the last one. A second SIGINT
//! kills at once (exit 130), for a step that takes too long; further SIGTERMs only repeat
//! the request (a sweep forwards SIGTERM to its jobs, which may have had one already).
//!
//! The handlers are process-wide, so the CLI installs them ([`install`]); a library user
//! that does not gets the default actions, and runs that never stop early.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// The signal that asked for the stop (0: none yet).
static SIGNAL: OnceLock<Arc<AtomicUsize>> = OnceLock::new();

/// Installs the handlers of SIGTERM and SIGINT (once; later calls do nothing).
pub fn install() -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    if SIGNAL.get().is_some() {
        return Ok(());
    }
    let signal = Arc::new(AtomicUsize::new(0));
    // the second Ctrl-C: the shutdown is registered first, so it sees the first one's flag
    let interrupted = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register_conditional_shutdown(SIGINT, 130, Arc::clone(&interrupted))?;
    signal_hook::flag::register(SIGINT, interrupted)?;
    for s in [SIGINT, SIGTERM] {
        let first = Arc::clone(&signal);
        // the first signal names the stop (a Ctrl-C'd sweep's jobs get its SIGTERM as well)
        // SAFETY: the action is one atomic compare-exchange: async-signal-safe, no allocation,
        // no lock
        unsafe {
            signal_hook::low_level::register(s, move || {
                let _ = first.compare_exchange(0, s as usize, Ordering::SeqCst, Ordering::SeqCst);
            })?;
        }
    }
    let _ = SIGNAL.set(signal);
    Ok(())
}

/// The name of the signal that asked for a stop ("SIGTERM", "SIGINT"), if one has.
pub fn requested() -> Option<&'static str> {
    match SIGNAL.get()?.load(Ordering::SeqCst) as i32 {
        0 => None,
        signal_hook::consts::SIGINT => Some("SIGINT"),
        _ => Some("SIGTERM"),
    }
}

/// Whether a child run died of the signals of a stop (SIGTERM, SIGINT), as one started just
/// before the stop can, before its own handlers were installed: it lies at its last
/// checkpoint, resumable.
pub fn killed_by_stop(status: &std::process::ExitStatus) -> bool {
    use std::os::unix::process::ExitStatusExt;
    matches!(status.signal(), Some(libc::SIGTERM | libc::SIGINT))
}

/// Passes a stop on to a child run (a sweep's job, an xtask's run): SIGTERM, so that it stops
/// at its next step boundary, checkpointed. A child that got the signal already (Ctrl-C
/// reaches the whole process group) takes it as a repeat.
pub fn forward(child: &std::process::Child) {
    // SAFETY: kill(2) on the pid of a child not yet reaped (so not reused); no memory is
    // involved, and a failure (the child just exited) is harmless.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
}
