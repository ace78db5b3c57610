//! A criterion measurement of CPU time (`clock_gettime`) instead of wall time, for benches whose
//! figures should not move with the load of a shared machine: of the whole process (every thread)
//! or of the calling thread only.

use std::time::Duration;

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::Throughput;

/// CPU time on one of the kernel's CPU-time clocks.
pub struct CpuTime(libc::clockid_t);

// Each bench that includes this file uses one of the two clocks.
#[allow(dead_code)]
impl CpuTime {
    /// Every thread of the process (OpenCV may use several).
    pub const PROCESS: Self = Self(libc::CLOCK_PROCESS_CPUTIME_ID);
    /// The calling thread only.
    pub const THREAD: Self = Self(libc::CLOCK_THREAD_CPUTIME_ID);

    fn now(&self) -> Duration {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `t` is a valid timespec to write; the clock id is one of the constants above.
        let status = unsafe { libc::clock_gettime(self.0, &mut t) };
        assert_eq!(status, 0, "clock_gettime({})", self.0);
        Duration::new(t.tv_sec as u64, t.tv_nsec as u32)
    }
}

impl Measurement for CpuTime {
    type Intermediate = Duration;
    type Value = Duration;
    fn start(&self) -> Duration {
        self.now()
    }
    fn end(&self, start: Duration) -> Duration {
        self.now() - start
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, value: &Duration) -> f64 {
        value.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &Nanoseconds
    }
}

/// Values in nanoseconds, shown in the unit that suits them.
struct Nanoseconds;

impl ValueFormatter for Nanoseconds {
    fn scale_values(&self, typical_ns: f64, values: &mut [f64]) -> &'static str {
        let (factor, unit) = match typical_ns {
            t if t < 1e3 => (1.0, "ns"),
            t if t < 1e6 => (1e-3, "µs"),
            t if t < 1e9 => (1e-6, "ms"),
            _ => (1e-9, "s"),
        };
        values.iter_mut().for_each(|v| *v *= factor);
        unit
    }
    fn scale_throughputs(&self, _: f64, _: &Throughput, _: &mut [f64]) -> &'static str {
        "ns"
    }
    fn scale_for_machines(&self, _: &mut [f64]) -> &'static str {
        "ns"
    }
}
