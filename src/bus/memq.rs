//! `memq://` served in Rust: one process's FIFO of published messages, handed to the matching
//! handlers by [`Lcm::handle_timeout`](super::Lcm::handle_timeout) on its caller's thread.
//!
//! liblcm 1.3.1's memq provider (`lcm_memq.c`) does the same work through a notify pipe — a
//! `write` per publish, a `select` and a `read` per handled message, and a `select` for every empty
//! poll — which a lockstep trial, all of its components in one thread, paid some 20 times per
//! control period. The semantics are liblcm's: a message nobody subscribes to when it is published
//! is dropped; one that is kept goes, when handled, to every subscription then matching its channel,
//! in subscription order; a channel pattern is a POSIX extended regular expression matched against
//! the whole name (`regcomp("^PATTERN$", REG_EXTENDED | REG_NOSUB)`, as `lcm_subscribe` compiles it).
//! A subscription's queue capacity never drops a memq message in liblcm either (it counts a message
//! in and dispatches it in one step), so it is not kept here.

use std::collections::VecDeque;
use std::ffi::{c_char, c_int, CStr, CString};
use std::sync::{Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// One published message waiting to be handled.
#[derive(Debug)]
pub(crate) struct Queued {
    pub channel: String,
    pub data: Vec<u8>,
    /// Wall clock at publish, µs since the Unix epoch (liblcm's memq stamps the same moment).
    pub recv_utime: i64,
}

/// The process-local queue of one `memq://` handle.
#[derive(Debug, Default)]
pub(crate) struct MemQueue {
    queue: Mutex<VecDeque<Queued>>,
    arrived: Condvar,
}

impl MemQueue {
    /// Appends a message (the caller checked that someone subscribes to its channel).
    pub fn push(&self, channel: &str, data: &[u8]) {
        let recv_utime = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| i64::try_from(d.as_micros()).unwrap_or(i64::MAX));
        let message = Queued {
            channel: channel.to_owned(),
            data: data.to_vec(),
            recv_utime,
        };
        self.queue
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push_back(message);
        self.arrived.notify_one();
    }

    /// The oldest message, waiting up to `timeout` for one to be published (by another thread).
    pub fn pop(&self, timeout: Duration) -> Option<Queued> {
        let mut queue = self.queue.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(m) = queue.pop_front() {
            return Some(m);
        }
        if timeout.is_zero() {
            return None;
        }
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.checked_duration_since(Instant::now())?;
            let (q, _) = self
                .arrived
                .wait_timeout(queue, left)
                .unwrap_or_else(PoisonError::into_inner);
            queue = q;
            if let Some(m) = queue.pop_front() {
                return Some(m);
            }
        }
    }
}

// glibc's POSIX regex functions (the `libc` crate declares `regex_t` but not these on Linux).
extern "C" {
    fn regcomp(preg: *mut libc::regex_t, pattern: *const c_char, cflags: c_int) -> c_int;
    fn regexec(
        preg: *const libc::regex_t,
        string: *const c_char,
        nmatch: libc::size_t,
        pmatch: *mut libc::regmatch_t,
        eflags: c_int,
    ) -> c_int;
    fn regfree(preg: *mut libc::regex_t);
}
const REG_EXTENDED: c_int = 1;
const REG_NOSUB: c_int = 1 << 3;

/// A subscription's channel pattern, compiled as `lcm_subscribe` compiles it.
pub(crate) struct ChannelPattern {
    // Boxed: glibc is given its address once and it is never moved.
    preg: Box<libc::regex_t>,
}

impl ChannelPattern {
    /// `None` if the POSIX extended regex does not compile (or holds a NUL byte).
    pub fn new(pattern: &str) -> Option<Self> {
        let anchored = CString::new(format!("^{pattern}$")).ok()?;
        // SAFETY: regex_t is plain data that regcomp fills in; all-zero is a valid starting value.
        let mut preg: Box<libc::regex_t> = Box::new(unsafe { std::mem::zeroed() });
        // SAFETY: `preg` points at writable storage, `anchored` is NUL-terminated.
        let rc = unsafe { regcomp(&mut *preg, anchored.as_ptr(), REG_EXTENDED | REG_NOSUB) };
        (rc == 0).then_some(Self { preg })
    }

    /// Whether the whole `channel` matches.
    pub fn matches(&self, channel: &CStr) -> bool {
        // SAFETY: `preg` was compiled by regcomp; REG_NOSUB: no match array is written.
        unsafe { regexec(&*self.preg, channel.as_ptr(), 0, std::ptr::null_mut(), 0) == 0 }
    }
}

impl Drop for ChannelPattern {
    fn drop(&mut self) {
        // SAFETY: compiled by regcomp in `new` and not freed before.
        unsafe { regfree(&mut *self.preg) };
    }
}

// SAFETY: a compiled regex_t is only read by regexec (POSIX: thread-safe on distinct calls) and
// freed once, in drop.
unsafe impl Send for ChannelPattern {}
// SAFETY: as above.
unsafe impl Sync for ChannelPattern {}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(s: &str) -> CString {
        CString::new(s).unwrap()
    }

    #[test]
    fn patterns_match_the_whole_channel_as_posix_extended_regexes() {
        let p = ChannelPattern::new("PSM[12]/measured_js").unwrap();
        assert!(p.matches(&c("PSM1/measured_js")));
        assert!(p.matches(&c("PSM2/measured_js")));
        assert!(!p.matches(&c("PSM1/measured_js_extra")));
        assert!(!p.matches(&c("xPSM1/measured_js")));
        let all = ChannelPattern::new(".*").unwrap();
        assert!(all.matches(&c("sim/clock")));
        // ERE alternation and groups, as liblcm's regcomp reads them.
        let alt = ChannelPattern::new("(ECM|sim)/.*").unwrap();
        assert!(alt.matches(&c("ECM/stereo")) && alt.matches(&c("sim/ack")));
        assert!(!alt.matches(&c("PSM1/ECM/x")));
        assert!(ChannelPattern::new("PSM1/(").is_none());
    }

    #[test]
    fn the_queue_is_first_in_first_out_and_waits_for_another_thread() {
        let q = std::sync::Arc::new(MemQueue::default());
        assert!(q.pop(Duration::ZERO).is_none());
        q.push("a", b"1");
        q.push("b", b"2");
        assert_eq!(q.pop(Duration::ZERO).unwrap().channel, "a");
        assert_eq!(q.pop(Duration::ZERO).unwrap().data, b"2");
        let q2 = std::sync::Arc::clone(&q);
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            q2.push("late", b"");
        });
        assert_eq!(q.pop(Duration::from_secs(10)).unwrap().channel, "late");
        t.join().unwrap();
        assert!(q.pop(Duration::from_millis(5)).is_none());
    }
}
