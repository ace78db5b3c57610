//! Ctrl-C and termination (SIGINT, SIGTERM, SIGHUP) for the trial processes: a flag the lockstep loop
//! and the peer loops check, so each ends its trial cleanly and closes its log instead of dying
//! mid-write; and which signal it was, so the trial's failure names it.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

struct Flags {
    requested: Arc<AtomicBool>,
    /// The number of the last signal that arrived (0: none).
    signal: Arc<AtomicUsize>,
}

/// A signal handler that could not be installed.
#[derive(Debug, Clone, thiserror::Error)]
#[error("installing the handler of signal {signal}: {source}")]
pub struct SignalError {
    pub signal: i32,
    #[source]
    pub source: Arc<std::io::Error>,
}

static FLAGS: OnceLock<Result<Flags, SignalError>> = OnceLock::new();

fn register() -> Result<Flags, SignalError> {
    let flags = Flags {
        requested: Arc::default(),
        signal: Arc::default(),
    };
    for sig in [SIGINT, SIGTERM, SIGHUP] {
        signal_hook::flag::register_usize(sig, Arc::clone(&flags.signal), sig as usize)
            .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&flags.requested)))
            .map_err(|e| SignalError {
                signal: sig,
                source: Arc::new(e),
            })?;
    }
    Ok(flags)
}

/// Installs the handlers (once per process; later calls do nothing).
pub fn install() -> Result<(), SignalError> {
    FLAGS
        .get_or_init(register)
        .as_ref()
        .map(|_| ())
        .map_err(Clone::clone)
}

/// Whether a stop signal has arrived since the handlers were installed.
pub fn requested() -> bool {
    matches!(FLAGS.get(), Some(Ok(f)) if f.requested.load(Ordering::SeqCst))
}

/// The signal that asked to stop, by name (`SIGINT` for Ctrl-C, `SIGTERM` for `kill`), if any.
pub fn signal_name() -> Option<&'static str> {
    let Some(Ok(flags)) = FLAGS.get() else {
        return None;
    };
    match flags.signal.load(Ordering::SeqCst) as i32 {
        0 => None,
        SIGTERM => Some("SIGTERM"),
        SIGHUP => Some("SIGHUP"),
        _ => Some("SIGINT"),
    }
}
