//! LCM event logs (the format of `lcm-logger`, `lcm-logplayer`, Java's `lcm.logging.Log` and Python's
//! `lcm.EventLog`), written and read in Rust.
//!
//! The format (liblcm's `eventlog.c`), every number big-endian, one event after the other:
//!
//! | bytes | field                                  |
//! |-------|----------------------------------------|
//! | 4     | sync word `0xEDA1DA01`                 |
//! | 8     | event number (`i64`, 0-based)          |
//! | 8     | timestamp, µs (`i64`)                  |
//! | 4     | channel length (`i32`)                 |
//! | 4     | data length (`i32`)                    |
//! | n     | channel name (no terminator)           |
//! | m     | data (the encoded message)             |
//!
//! The writer refuses what the reader would refuse: channels of 1 to [`MAX_CHANNEL_LEN`] bytes (LCM's
//! own limit) and at most [`MAX_DATA_LEN`] data bytes (the largest message liblcm sends). The reader
//! is in [`reader`]: every length is checked before anything is allocated, and bytes that are not an
//! event are skipped up to the next sync word (as liblcm and lcm.jar resynchronise), each skipped
//! stretch reported with its byte offset.

mod reader;
#[cfg(test)]
mod reader_tests;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

pub use reader::EventLogReader;

use super::lcm_ffi::{LCM_MAX_CHANNEL_NAME_LENGTH, LCM_MAX_MESSAGE_SIZE};
use super::transport::checked_channel;

/// The word that starts every event.
pub const SYNC_WORD: u32 = 0xEDA1_DA01;
/// Bytes of an event before its channel name: sync word, event number, timestamp, the two lengths.
pub const HEADER_LEN: u64 = 4 + 8 + 8 + 4 + 4;
/// The longest channel name of an event (`LCM_MAX_CHANNEL_NAME_LENGTH` of `lcm/lcm.h`).
pub const MAX_CHANNEL_LEN: usize = LCM_MAX_CHANNEL_NAME_LENGTH;
/// The most data bytes of an event (`LCM_MAX_MESSAGE_SIZE`, 256 MiB: no LCM transport carries more).
pub const MAX_DATA_LEN: usize = LCM_MAX_MESSAGE_SIZE;

/// One event of a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogEvent {
    /// Its number as stored in the log (0-based and consecutive in logs liblcm or parsurg wrote).
    pub eventnum: i64,
    /// Timestamp in µs (for `lcm-logger`: the receive time; for parsurg: the sim time of the message).
    pub utime: i64,
    pub channel: String,
    /// The encoded message.
    pub data: Vec<u8>,
}

/// Errors of event-log files; each names the file. [`EventLogError::Skipped`] and
/// [`EventLogError::Torn`] are reports of the reader, which goes on after a skipped stretch.
#[derive(Debug, thiserror::Error)]
pub enum EventLogError {
    #[error("cannot open event log `{path}` for {mode}: {error}")]
    Open {
        path: PathBuf,
        mode: &'static str,
        error: std::io::Error,
    },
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
    #[error("cannot read event log `{path}` at offset {offset}: {error}")]
    Read {
        path: PathBuf,
        offset: u64,
        error: std::io::Error,
    },
    #[error("event log `{path}`: {len} bytes at offset {offset} are not an event ({reason}); {}", resumed(*.resumed_at))]
    Skipped {
        path: PathBuf,
        /// Where the stretch starts.
        offset: u64,
        len: u64,
        /// Why its first bytes are not an event.
        reason: String,
        /// The offset of the next good event, `None` if the stretch runs to the end of the file.
        resumed_at: Option<u64>,
    },
    #[error("event log `{path}` ends in a torn event: the event at offset {offset} needs {} bytes, the file ends {have} bytes into it", need_text(*.need))]
    Torn {
        path: PathBuf,
        offset: u64,
        /// Bytes of the event present.
        have: u64,
        /// Bytes a whole event needs; `None` when the header itself is cut (at least [`HEADER_LEN`]).
        need: Option<u64>,
    },
}

fn resumed(at: Option<u64>) -> String {
    match at {
        Some(at) => format!("reading resumes at offset {at}"),
        None => "no event follows".to_owned(),
    }
}

fn need_text(need: Option<u64>) -> String {
    match need {
        Some(n) => n.to_string(),
        None => format!("at least {HEADER_LEN}"),
    }
}

/// The header of one event, as written to the file.
fn header(eventnum: i64, utime: i64, channel_len: i32, data_len: i32) -> [u8; HEADER_LEN as usize] {
    let mut h = [0u8; HEADER_LEN as usize];
    h[0..4].copy_from_slice(&SYNC_WORD.to_be_bytes());
    h[4..12].copy_from_slice(&eventnum.to_be_bytes());
    h[12..20].copy_from_slice(&utime.to_be_bytes());
    h[20..24].copy_from_slice(&channel_len.to_be_bytes());
    h[24..28].copy_from_slice(&data_len.to_be_bytes());
    h
}

/// Writes an event log; events are numbered 0, 1, … as liblcm numbers them. Buffered: flushed on
/// [`EventLogWriter::flush`] and [`EventLogWriter::close`] (which report a failed write, e.g. a full
/// disk); a drop flushes without reporting.
pub struct EventLogWriter {
    file: BufWriter<File>,
    path: PathBuf,
    written: i64,
}

impl EventLogWriter {
    /// Creates (or truncates) `path`.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, EventLogError> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|error| EventLogError::Open {
            path: path.to_owned(),
            mode: "writing",
            error,
        })?;
        Ok(Self {
            file: BufWriter::with_capacity(1 << 16, file),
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
        checked_channel(channel).map_err(|e| bad(e.to_string()))?;
        if data.len() > MAX_DATA_LEN {
            return Err(bad(format!(
                "{} bytes of data are more than an event holds ({MAX_DATA_LEN})",
                data.len()
            )));
        }
        // Both lengths are bounded above (63 and 2^28), so they fit an i32.
        let head = header(self.written, utime, channel.len() as i32, data.len() as i32);
        let written = self
            .file
            .write_all(&head)
            .and_then(|()| self.file.write_all(channel.as_bytes()))
            .and_then(|()| self.file.write_all(data));
        written.map_err(|error| EventLogError::Write {
            path: self.path.clone(),
            channel: channel.to_owned(),
            eventnum: self.written,
            error,
        })?;
        self.written += 1;
        Ok(())
    }

    /// Pushes buffered events to the file.
    pub fn flush(&mut self) -> Result<(), EventLogError> {
        self.file.flush().map_err(|error| EventLogError::Flush {
            path: self.path.clone(),
            error,
        })
    }

    /// Flushes and closes the log, reporting a failed flush.
    pub fn close(mut self) -> Result<(), EventLogError> {
        self.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_is_the_documented_big_endian_layout() {
        let h = header(1, -2, 3, 0x0102_0304);
        assert_eq!(
            h,
            [
                0xED, 0xA1, 0xDA, 0x01, 0, 0, 0, 0, 0, 0, 0, 1, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF,
                0xFF, 0xFE, 0, 0, 0, 3, 1, 2, 3, 4
            ]
        );
    }

    #[test]
    fn events_are_numbered_from_zero_and_written_back_to_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.lcmlog");
        let mut w = EventLogWriter::create(&path).unwrap();
        w.write(10, "ab", &[9]).unwrap();
        w.write(20, "c", &[]).unwrap();
        w.close().unwrap();
        let mut want = header(0, 10, 2, 1).to_vec();
        want.extend_from_slice(b"ab\x09");
        want.extend_from_slice(&header(1, 20, 1, 0));
        want.extend_from_slice(b"c");
        assert_eq!(std::fs::read(&path).unwrap(), want);
    }

    #[test]
    fn bad_channels_and_paths_are_errors() {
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
        assert!(w.write(0, &"x".repeat(63), &[]).is_ok());
        let err = EventLogWriter::create("/nonexistent/dir/c.lcmlog")
            .err()
            .unwrap();
        assert!(
            err.to_string().contains("/nonexistent/dir/c.lcmlog"),
            "{err}"
        );
    }

    #[test]
    fn a_full_disk_is_an_error_naming_the_log() {
        let mut w = EventLogWriter::create("/dev/full").unwrap();
        let wrote = w.write(0, "x", &[0; 1 << 17]);
        let err = match wrote {
            Err(e) => e,
            Ok(()) => w.close().unwrap_err(),
        };
        assert!(err.to_string().contains("/dev/full"), "{err}");
    }
}
