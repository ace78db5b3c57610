//! LCM event logs (the format of `lcm-logger`, `lcm-logplayer`, Java's `lcm.logging.Log` and Python's
//! `lcm.EventLog`) written and read through liblcm's own eventlog API.

use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};
use std::ptr::NonNull;

use super::lcm_ffi as ffi;
use super::transport::checked_channel;

/// One event of a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogEvent {
    /// Position in the log (0-based, as liblcm numbers them).
    pub eventnum: i64,
    /// Timestamp in µs (for `lcm-logger`: the receive time; for parsurg: the sim time of the message).
    pub utime: i64,
    pub channel: String,
    /// The encoded message.
    pub data: Vec<u8>,
}

/// Errors of event-log files; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum EventLogError {
    #[error("cannot open event log `{path}` for {mode}: {error}")]
    Open {
        path: PathBuf,
        mode: &'static str,
        error: std::io::Error,
    },
    #[error("event log path `{path}` contains a NUL byte")]
    BadPath { path: PathBuf },
    #[error("cannot write event {eventnum} (channel `{channel}`) to `{path}`: {error}")]
    Write {
        path: PathBuf,
        channel: String,
        eventnum: i64,
        error: std::io::Error,
    },
    #[error("event on channel `{channel}` cannot be logged: {reason}")]
    BadEvent { channel: String, reason: String },
    #[error("cannot flush event log `{path}`: {error}")]
    Flush {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("event log `{path}` is truncated or corrupt: {trailing_bytes} bytes at offset {offset} (after {events_read} good events) do not form an event")]
    Corrupt {
        path: PathBuf,
        offset: u64,
        trailing_bytes: u64,
        events_read: u64,
    },
}

fn c_path(path: &Path) -> Result<CString, EventLogError> {
    use std::os::unix::ffi::OsStrExt;
    CString::new(path.as_os_str().as_bytes()).map_err(|_| EventLogError::BadPath {
        path: path.to_owned(),
    })
}

fn open(path: &Path, mode: &'static str) -> Result<NonNull<ffi::LcmEventlogT>, EventLogError> {
    let c = c_path(path)?;
    let c_mode = if mode == "reading" { c"r" } else { c"w" };
    // SAFETY: valid NUL-terminated strings; mode is one liblcm accepts.
    let raw = unsafe { ffi::lcm_eventlog_create(c.as_ptr(), c_mode.as_ptr()) };
    let os_error = std::io::Error::last_os_error();
    NonNull::new(raw).ok_or_else(|| EventLogError::Open {
        path: path.to_owned(),
        mode,
        error: os_error,
    })
}

/// Writes an event log; flushed and closed on drop (use [`EventLogWriter::close`] to see errors).
pub struct EventLogWriter {
    raw: Option<NonNull<ffi::LcmEventlogT>>,
    path: PathBuf,
    written: i64,
}

// SAFETY: the eventlog (a `FILE*` and a counter) has no thread affinity; `&mut self` serializes use.
unsafe impl Send for EventLogWriter {}

impl EventLogWriter {
    /// Creates (or truncates) `path`.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, EventLogError> {
        let path = path.as_ref();
        let raw = open(path, "writing")?;
        Ok(Self {
            raw: Some(raw),
            path: path.to_owned(),
            written: 0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// How many events were written so far.
    pub fn events_written(&self) -> i64 {
        self.written
    }

    /// Appends one event.
    pub fn write(&mut self, utime: i64, channel: &str, data: &[u8]) -> Result<(), EventLogError> {
        let bad = |reason: String| EventLogError::BadEvent {
            channel: channel.to_owned(),
            reason,
        };
        let c_channel = checked_channel(channel).map_err(|e| bad(e.to_string()))?;
        let datalen = i32::try_from(data.len())
            .map_err(|_| bad(format!("{} bytes do not fit a log event", data.len())))?;
        let mut event = ffi::LcmEventlogEventT {
            eventnum: 0,
            timestamp: utime,
            channellen: channel.len() as i32,
            datalen,
            channel: c_channel.as_ptr().cast_mut(),
            data: data.as_ptr().cast_mut().cast(),
        };
        let raw = self.raw.expect("open until close");
        // SAFETY: `raw` is open; liblcm only reads `channel`/`data` (valid for the given lengths).
        let rc = unsafe { ffi::lcm_eventlog_write_event(raw.as_ptr(), &mut event) };
        if rc != 0 {
            return Err(EventLogError::Write {
                path: self.path.clone(),
                channel: channel.to_owned(),
                eventnum: self.written,
                error: std::io::Error::last_os_error(),
            });
        }
        self.written += 1;
        Ok(())
    }

    /// Pushes buffered events to the file.
    pub fn flush(&mut self) -> Result<(), EventLogError> {
        let raw = self.raw.expect("open until close");
        // SAFETY: `f` is the open FILE* of this eventlog.
        let rc = unsafe { libc::fflush((*raw.as_ptr()).f) };
        if rc != 0 {
            return Err(EventLogError::Flush {
                path: self.path.clone(),
                error: std::io::Error::last_os_error(),
            });
        }
        Ok(())
    }

    /// Flushes and closes the log, reporting a failed flush.
    pub fn close(mut self) -> Result<(), EventLogError> {
        let flushed = self.flush();
        self.destroy();
        flushed
    }

    fn destroy(&mut self) {
        if let Some(raw) = self.raw.take() {
            // SAFETY: created by `lcm_eventlog_create`, destroyed once.
            unsafe { ffi::lcm_eventlog_destroy(raw.as_ptr()) };
        }
    }
}

impl Drop for EventLogWriter {
    fn drop(&mut self) {
        self.destroy();
    }
}

/// Reads an event log in order; an iterator of events that ends with an error if the file's tail is
/// not a whole event (a truncated or corrupt log).
pub struct EventLogReader {
    raw: Option<NonNull<ffi::LcmEventlogT>>,
    path: PathBuf,
    file_len: u64,
    read: u64,
}

// SAFETY: as for the writer.
unsafe impl Send for EventLogReader {}

impl EventLogReader {
    pub fn open(path: impl AsRef<Path>) -> Result<Self, EventLogError> {
        let path = path.as_ref();
        let file_len = std::fs::metadata(path)
            .map_err(|error| EventLogError::Open {
                path: path.to_owned(),
                mode: "reading",
                error,
            })?
            .len();
        let raw = open(path, "reading")?;
        Ok(Self {
            raw: Some(raw),
            path: path.to_owned(),
            file_len,
            read: 0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn next_event(
        &mut self,
        raw: NonNull<ffi::LcmEventlogT>,
    ) -> Option<Result<LogEvent, EventLogError>> {
        // SAFETY: `f` is the open FILE* of this eventlog.
        let offset = unsafe { libc::ftello((*raw.as_ptr()).f) }.max(0) as u64;
        // SAFETY: `raw` is open; a non-NULL event is ours to read and free.
        let event = unsafe { ffi::lcm_eventlog_read_next_event(raw.as_ptr()) };
        let Some(event) = NonNull::new(event) else {
            return (offset < self.file_len).then(|| {
                Err(EventLogError::Corrupt {
                    path: self.path.clone(),
                    offset,
                    trailing_bytes: self.file_len - offset,
                    events_read: self.read,
                })
            });
        };
        // SAFETY: liblcm filled `channel` (NUL-terminated) and `datalen` bytes of `data`.
        let out = unsafe {
            let e = event.as_ref();
            let data = if e.data.is_null() || e.datalen <= 0 {
                Vec::new()
            } else {
                std::slice::from_raw_parts(e.data.cast::<u8>(), e.datalen as usize).to_vec()
            };
            let channel = CStr::from_ptr(e.channel).to_string_lossy().into_owned();
            let out = LogEvent {
                eventnum: e.eventnum,
                utime: e.timestamp,
                channel,
                data,
            };
            ffi::lcm_eventlog_free_event(event.as_ptr());
            out
        };
        self.read += 1;
        Some(Ok(out))
    }
}

impl Iterator for EventLogReader {
    type Item = Result<LogEvent, EventLogError>;

    fn next(&mut self) -> Option<Self::Item> {
        let raw = self.raw?;
        let next = self.next_event(raw);
        if !matches!(next, Some(Ok(_))) {
            self.close();
        }
        next
    }
}

impl EventLogReader {
    fn close(&mut self) {
        if let Some(raw) = self.raw.take() {
            // SAFETY: created by `lcm_eventlog_create`, destroyed once.
            unsafe { ffi::lcm_eventlog_destroy(raw.as_ptr()) };
        }
    }
}

impl Drop for EventLogReader {
    fn drop(&mut self) {
        self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_round_trip_through_liblcm() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.lcmlog");
        let mut w = EventLogWriter::create(&path).unwrap();
        w.write(10, "PSM1/measured_js", &[1, 2, 3]).unwrap();
        w.write(20, "sim/clock", &[]).unwrap();
        w.write(-5, "x", &vec![7u8; 100_000]).unwrap();
        w.close().unwrap();
        let events: Vec<_> = EventLogReader::open(&path)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(events.len(), 3);
        assert_eq!(
            (
                events[0].eventnum,
                events[0].utime,
                events[0].channel.as_str()
            ),
            (0, 10, "PSM1/measured_js")
        );
        assert_eq!(events[0].data, [1, 2, 3]);
        assert_eq!((events[1].eventnum, events[1].data.len()), (1, 0));
        assert_eq!((events[2].utime, events[2].data.len()), (-5, 100_000));
    }

    #[test]
    fn truncated_log_is_an_error_naming_the_offset() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.lcmlog");
        let mut w = EventLogWriter::create(&path).unwrap();
        w.write(1, "a", &[1; 40]).unwrap();
        w.write(2, "b", &[2; 40]).unwrap();
        w.close().unwrap();
        let full = std::fs::read(&path).unwrap();
        let first_len = 4 + 8 + 8 + 4 + 4 + 1 + 40;
        std::fs::write(&path, &full[..full.len() - 10]).unwrap();
        let mut r = EventLogReader::open(&path).unwrap();
        assert!(r.next().unwrap().is_ok());
        match r.next() {
            Some(Err(EventLogError::Corrupt {
                offset,
                events_read: 1,
                ..
            })) => assert_eq!(offset, first_len),
            other => panic!("expected Corrupt, got {other:?}"),
        }
        assert!(r.next().is_none());
    }

    #[test]
    fn missing_file_and_bad_channel_are_errors() {
        let err = EventLogReader::open("/nonexistent/x.lcmlog").err().unwrap();
        assert!(err.to_string().contains("/nonexistent/x.lcmlog"), "{err}");
        let dir = tempfile::tempdir().unwrap();
        let mut w = EventLogWriter::create(dir.path().join("c.lcmlog")).unwrap();
        assert!(matches!(
            w.write(0, "", &[]),
            Err(EventLogError::BadEvent { .. })
        ));
        assert!(matches!(
            w.write(0, &"x".repeat(64), &[]),
            Err(EventLogError::BadEvent { .. })
        ));
        assert!(EventLogWriter::create("/nonexistent/dir/c.lcmlog").is_err());
    }
}
