//! The LCM transport: a safe, thread-safe handle over liblcm's `lcm_t` for `memq://`, `udpm://`, `tcpq://`
//! and `file://` URLs, moving raw bytes. Typed messages sit one layer up (`typed.rs`).

use std::collections::BTreeMap;
use std::ffi::{c_char, c_void, CStr, CString};
use std::os::fd::RawFd;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr::NonNull;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError, TryLockError};
use std::time::Duration;

use super::lcm_ffi as ffi;
use super::transport_error::{check_url_options, diagnose_create_failure, TransportError};

/// LCM's own default URL (what liblcm, `lcm-logger` and `lcm-spy` use when given none).
pub const LCM_DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// `$LCM_DEFAULT_URL` if set (liblcm reads the same variable), else [`LCM_DEFAULT_URL`].
pub fn default_url() -> String {
    std::env::var("LCM_DEFAULT_URL").unwrap_or_else(|_| LCM_DEFAULT_URL.to_owned())
}

/// One message as liblcm delivered it; borrowed for the duration of the handler call.
#[derive(Debug, Clone, Copy)]
pub struct Received<'a> {
    /// The channel it was published on.
    pub channel: &'a str,
    /// The encoded message (fingerprint first).
    pub data: &'a [u8],
    /// When liblcm received it, µs since the Unix epoch (wall clock: for diagnostics only, never sim time).
    pub recv_utime: i64,
}

/// Names one subscription on one [`Lcm`], for [`Lcm::unsubscribe`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SubscriptionId(u64);

type Handler = Box<dyn FnMut(&Received<'_>) + Send>;

/// What liblcm's `void*` user data points at: the handler and where to report its panic.
struct Slot {
    pattern: String,
    handler: Mutex<Handler>,
    /// Set once the handler has panicked: it is never called again (its state may be broken).
    disabled: AtomicBool,
    panics: Arc<Mutex<Vec<TransportError>>>,
}

struct Subscription {
    raw: NonNull<ffi::LcmSubscriptionT>,
    slot: Box<Slot>,
}

#[derive(Default)]
struct Subscriptions {
    next_id: u64,
    live: BTreeMap<SubscriptionId, Subscription>,
    /// Unsubscribed while a dispatch may have been running: freed once no `handle` is in progress.
    /// Boxed because liblcm may still hold the slot's address: it must not move.
    #[allow(clippy::vec_box)]
    retired: Vec<Box<Slot>>,
}

/// An open LCM bus. All methods take `&self`: liblcm synchronizes internally, so one handle can be
/// shared (`Arc<Lcm>`) by every component of a process — a `memq://` queue belongs to one handle.
pub struct Lcm {
    raw: NonNull<ffi::LcmT>,
    url: String,
    subs: Mutex<Subscriptions>,
    /// Held while inside `lcm_handle_timeout`: handlers run only then, so slots can be freed when it is free.
    handling: Mutex<()>,
    panics: Arc<Mutex<Vec<TransportError>>>,
}

// SAFETY: "All LCM functions are internally synchronized and thread-safe" (lcm.h). The Rust-side state is
// behind mutexes, and handlers are `Send`.
unsafe impl Send for Lcm {}
// SAFETY: as above; handler slots are only freed while `handling` is held or in `drop` (exclusive access).
unsafe impl Sync for Lcm {}

impl Lcm {
    /// Opens the bus at `url` (`memq://`, `udpm://239.255.76.67:7667?ttl=0`, `tcpq://host:port`,
    /// `file:///path?mode=w`). On failure the error says why and how to fix it.
    pub fn new(url: &str) -> Result<Self, TransportError> {
        let c_url = CString::new(url).map_err(|_| TransportError::Create {
            url: url.to_owned(),
            reason: "the URL contains a NUL byte".into(),
            fix: "pass a plain URL such as memq:// or udpm://239.255.76.67:7667?ttl=0".into(),
        })?;
        check_url_options(url).map_err(|(reason, fix)| TransportError::Create {
            url: url.to_owned(),
            reason,
            fix,
        })?;
        // SAFETY: a valid NUL-terminated string; liblcm copies what it needs.
        let raw = unsafe { ffi::lcm_create(c_url.as_ptr()) };
        let raw = NonNull::new(raw).ok_or_else(|| {
            let (reason, fix) = diagnose_create_failure(url);
            TransportError::Create {
                url: url.to_owned(),
                reason,
                fix,
            }
        })?;
        // liblcm's tcpq provider "succeeds" without a hub and retries later; its fd is then -1, which
        // `lcm_handle_timeout` would pass to FD_SET (an abort). Refuse it here, with the diagnosis.
        // SAFETY: `raw` was just created.
        if url.starts_with("tcpq://") && unsafe { ffi::lcm_get_fileno(raw.as_ptr()) } < 0 {
            // SAFETY: created above, not shared.
            unsafe { ffi::lcm_destroy(raw.as_ptr()) };
            let (reason, fix) = diagnose_create_failure(url);
            return Err(TransportError::Create {
                url: url.to_owned(),
                reason,
                fix,
            });
        }
        tracing::debug!(url, "LCM bus open");
        Ok(Self {
            raw,
            url: url.to_owned(),
            subs: Mutex::default(),
            handling: Mutex::new(()),
            panics: Arc::default(),
        })
    }

    /// The URL this bus was opened with.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Publishes `data` (an encoded message) on `channel`.
    pub fn publish(&self, channel: &str, data: &[u8]) -> Result<(), TransportError> {
        let c_channel = checked_channel(channel)?;
        if data.len() > ffi::LCM_MAX_MESSAGE_SIZE {
            return Err(TransportError::TooLarge {
                channel: channel.to_owned(),
                len: data.len(),
                max: ffi::LCM_MAX_MESSAGE_SIZE,
            });
        }
        // SAFETY: `raw` is live for `self`'s lifetime; the buffer is valid for `data.len()` bytes and
        // liblcm copies it before returning. The length fits in `c_uint` (checked above).
        let rc = unsafe {
            ffi::lcm_publish(
                self.raw.as_ptr(),
                c_channel.as_ptr(),
                data.as_ptr().cast(),
                data.len() as u32,
            )
        };
        if rc != 0 {
            return Err(TransportError::Publish {
                url: self.url.clone(),
                channel: channel.to_owned(),
                len: data.len(),
            });
        }
        Ok(())
    }

    /// Calls `handler` for every message whose channel matches `pattern` (a POSIX extended regex
    /// matched against the whole channel name, e.g. `PSM1/.*` or `.*`). Handlers run inside
    /// [`Lcm::handle_timeout`], on its thread, one at a time.
    pub fn subscribe<F>(&self, pattern: &str, handler: F) -> Result<SubscriptionId, TransportError>
    where
        F: FnMut(&Received<'_>) + Send + 'static,
    {
        let c_pattern = CString::new(pattern).map_err(|_| TransportError::BadPattern {
            pattern: pattern.to_owned(),
            reason: "it contains a NUL byte",
        })?;
        let slot = Box::new(Slot {
            pattern: pattern.to_owned(),
            handler: Mutex::new(Box::new(handler)),
            disabled: AtomicBool::new(false),
            panics: Arc::clone(&self.panics),
        });
        let user_data = std::ptr::from_ref::<Slot>(&slot)
            .cast_mut()
            .cast::<c_void>();
        let mut subs = self.subs.lock().unwrap_or_else(PoisonError::into_inner);
        // SAFETY: `user_data` points into a Box whose address is stable and which lives until
        // liblcm can no longer call `dispatch` with it (see `unsubscribe` and `drop`).
        let raw = unsafe {
            ffi::lcm_subscribe(self.raw.as_ptr(), c_pattern.as_ptr(), dispatch, user_data)
        };
        let raw = NonNull::new(raw).ok_or_else(|| TransportError::BadPattern {
            pattern: pattern.to_owned(),
            // liblcm returns no subscription both for a pattern regcomp refuses and for a
            // provider that cannot set up its receive side (udpm's socket); it says which on stderr.
            reason: "liblcm refused the subscription: not a POSIX extended regular expression, or \
                     the transport could not open its receive socket (liblcm's own message above says which)",
        })?;
        let id = SubscriptionId(subs.next_id);
        subs.next_id += 1;
        subs.live.insert(id, Subscription { raw, slot });
        Ok(id)
    }

    /// Stops a subscription; its handler is not called again and is dropped as soon as no
    /// [`Lcm::handle_timeout`] is running (immediately, unless called from inside a handler).
    pub fn unsubscribe(&self, id: SubscriptionId) -> Result<(), TransportError> {
        let mut subs = self.subs.lock().unwrap_or_else(PoisonError::into_inner);
        let sub = subs
            .live
            .remove(&id)
            .ok_or(TransportError::UnknownSubscription { id: id.0 })?;
        // SAFETY: `sub.raw` came from `lcm_subscribe` on this handle and was not unsubscribed yet.
        unsafe { ffi::lcm_unsubscribe(self.raw.as_ptr(), sub.raw.as_ptr()) };
        sub.slot.disabled.store(true, Ordering::Release);
        match self.handling.try_lock() {
            // No dispatch in progress, and liblcm will not pick this subscription again.
            Ok(_idle) => drop(sub.slot),
            Err(TryLockError::Poisoned(_)) | Err(TryLockError::WouldBlock) => {
                subs.retired.push(sub.slot)
            }
        }
        Ok(())
    }

    /// How many received messages liblcm keeps waiting for one subscription before it drops new ones
    /// (liblcm's default: 30; 0: no limit). A burst larger than that, heard while the process is busy
    /// (a component writing a stereo frame), would otherwise lose messages.
    pub fn set_queue_capacity(
        &self,
        id: SubscriptionId,
        num_messages: u32,
    ) -> Result<(), TransportError> {
        let subs = self.subs.lock().unwrap_or_else(PoisonError::into_inner);
        let sub = subs
            .live
            .get(&id)
            .ok_or(TransportError::UnknownSubscription { id: id.0 })?;
        let n = i32::try_from(num_messages).unwrap_or(i32::MAX);
        // SAFETY: `sub.raw` is a live subscription of this handle.
        unsafe { ffi::lcm_subscription_set_queue_capacity(sub.raw.as_ptr(), n) };
        Ok(())
    }

    /// Patterns of the live subscriptions, in subscription order.
    pub fn subscriptions(&self) -> Vec<String> {
        let subs = self.subs.lock().unwrap_or_else(PoisonError::into_inner);
        subs.live.values().map(|s| s.slot.pattern.clone()).collect()
    }

    /// Waits up to `timeout` for one message and dispatches it to every matching handler.
    /// Returns `Ok(true)` if a message was handled, `Ok(false)` on timeout. A handler that panicked is
    /// reported here as [`TransportError::HandlerPanicked`] (and is disabled); the bus stays usable.
    pub fn handle_timeout(&self, timeout: Duration) -> Result<bool, TransportError> {
        let guard = match self.handling.try_lock() {
            Ok(g) => g,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => self.handle_blocked()?,
        };
        if self.fileno().is_none() {
            // A tcpq:// handle whose hub went away: liblcm would FD_SET(-1) and abort.
            return Err(TransportError::Disconnected {
                url: self.url.clone(),
            });
        }
        let millis = i32::try_from(timeout.as_millis()).unwrap_or(i32::MAX);
        // SAFETY: `raw` is live; callbacks only touch slots that stay alive while `handling` is held.
        let rc = unsafe { ffi::lcm_handle_timeout(self.raw.as_ptr(), millis) };
        // A signal (e.g. Ctrl-C) interrupting liblcm's select() is not a bus failure.
        let interrupted =
            rc < 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::EINTR);
        self.subs
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .retired
            .clear();
        drop(guard);
        if let Some(panic) = self
            .panics
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .pop()
        {
            return Err(panic);
        }
        match rc {
            _ if interrupted => Ok(false),
            0 => Ok(false),
            n if n > 0 => Ok(true),
            code => Err(TransportError::Handle {
                url: self.url.clone(),
                code,
            }),
        }
    }

    /// Handles every message already waiting (non-blocking); returns how many were handled.
    pub fn handle_pending(&self) -> Result<usize, TransportError> {
        let mut n = 0;
        while self.handle_timeout(Duration::ZERO)? {
            n += 1;
        }
        Ok(n)
    }

    /// `handling` is held: either by a handler on this thread (re-entry) or by another thread.
    fn handle_blocked(&self) -> Result<std::sync::MutexGuard<'_, ()>, TransportError> {
        if IN_HANDLER.with(|h| h.get()) {
            return Err(TransportError::ReentrantHandle {
                url: self.url.clone(),
            });
        }
        Ok(self.handling.lock().unwrap_or_else(PoisonError::into_inner))
    }

    /// The file descriptor that becomes readable when a message is waiting (for `poll`/`select`
    /// loops), or `None` if this provider has none.
    pub fn fileno(&self) -> Option<RawFd> {
        // SAFETY: `raw` is live.
        let fd = unsafe { ffi::lcm_get_fileno(self.raw.as_ptr()) };
        (fd >= 0).then_some(fd)
    }
}

impl Drop for Lcm {
    fn drop(&mut self) {
        // SAFETY: `&mut self`: no other call on this handle is in progress; liblcm frees its
        // subscriptions, then the slots they pointed at are dropped.
        unsafe { ffi::lcm_destroy(self.raw.as_ptr()) };
        let subs = self.subs.get_mut().unwrap_or_else(PoisonError::into_inner);
        subs.live.clear();
        subs.retired.clear();
    }
}

impl std::fmt::Debug for Lcm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lcm")
            .field("url", &self.url)
            .finish_non_exhaustive()
    }
}

thread_local! {
    /// True while this thread runs a handler (to refuse re-entrant `handle_timeout`, which would deadlock).
    static IN_HANDLER: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Checks a channel name against liblcm's rules and makes the C string.
pub(crate) fn checked_channel(channel: &str) -> Result<CString, TransportError> {
    let bad = |reason| TransportError::BadChannel {
        channel: channel.to_owned(),
        reason,
    };
    if channel.is_empty() {
        return Err(bad("it is empty"));
    }
    if channel.len() > ffi::LCM_MAX_CHANNEL_NAME_LENGTH {
        return Err(bad("it is longer than LCM's 63 bytes"));
    }
    CString::new(channel).map_err(|_| bad("it contains a NUL byte"))
}

/// The C callback: liblcm passes back the `Slot` pointer given to `lcm_subscribe`.
unsafe extern "C" fn dispatch(
    rbuf: *const ffi::LcmRecvBufT,
    channel: *const c_char,
    user_data: *mut c_void,
) {
    // Nothing may unwind into C: everything below runs inside catch_unwind.
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: `user_data` is the `Slot` registered in `subscribe`; it outlives every dispatch
        // because it is only freed while `handling` is not held by a running `lcm_handle_timeout`.
        let slot = unsafe { &*user_data.cast::<Slot>() };
        if slot.disabled.load(Ordering::Acquire) {
            return;
        }
        // SAFETY: liblcm passes a valid NUL-terminated channel and a receive buffer valid for this call.
        let (channel, rbuf) = unsafe { (CStr::from_ptr(channel), &*rbuf) };
        let channel = channel.to_string_lossy();
        let data: &[u8] = if rbuf.data.is_null() || rbuf.data_size == 0 {
            &[]
        } else {
            // SAFETY: liblcm guarantees `data_size` readable bytes at `data` during the callback.
            unsafe { std::slice::from_raw_parts(rbuf.data.cast::<u8>(), rbuf.data_size as usize) }
        };
        let msg = Received {
            channel: &channel,
            data,
            recv_utime: rbuf.recv_utime,
        };
        // The guard is taken outside the inner catch_unwind so a panic does not poison it.
        let mut handler = slot.handler.lock().unwrap_or_else(PoisonError::into_inner);
        IN_HANDLER.with(|h| h.set(true));
        let outcome = catch_unwind(AssertUnwindSafe(|| handler(&msg)));
        IN_HANDLER.with(|h| h.set(false));
        if let Err(payload) = outcome {
            slot.disabled.store(true, Ordering::Release);
            let message = panic_message(payload.as_ref());
            tracing::error!(channel = %channel, pattern = %slot.pattern, %message, "LCM handler panicked; disabled");
            slot.panics
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .push(TransportError::HandlerPanicked {
                    pattern: slot.pattern.clone(),
                    channel: channel.to_string(),
                    message,
                });
        }
    }));
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(non-string panic payload)".to_owned()
    }
}
