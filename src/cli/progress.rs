//! Progress of a trial paced to the wall clock (`--realtime`): its sim time on stderr once a second,
//! on one line rewritten in place on a terminal, a line each otherwise.

use std::io::{IsTerminal as _, Write as _};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use parsurg::trial::lockstep::REALTIME_UTIME;

/// Shows progress until dropped.
pub struct Progress {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Progress {
    /// Starts showing the sim time of the trial this process paces.
    pub fn start(who: &'static str) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let terminal = std::io::stderr().is_terminal();
            let mut shown = false;
            while !stopped.load(Ordering::Relaxed) {
                let utime = REALTIME_UTIME.load(Ordering::Relaxed);
                if utime >= 0 {
                    let line = format!(
                        "{who}: sim time {:.1} s (paced to the wall clock)",
                        utime as f64 * 1e-6
                    );
                    let mut err = std::io::stderr().lock();
                    let _ = if terminal {
                        write!(err, "\r{line}")
                    } else {
                        writeln!(err, "{line}")
                    };
                    let _ = err.flush();
                    shown = true;
                }
                // Wake often to stop promptly; show once a second.
                for _ in 0..10 {
                    if stopped.load(Ordering::Relaxed) {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
            if terminal && shown {
                eprintln!();
            }
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}
