//! Reading an event log: an iterator of events in file order, checking every length before it
//! allocates, skipping what is not an event up to the next sync word, and reporting a torn last event.
//!
//! An event is taken when its sync word, header and lengths are sound (channel 1 to
//! [`MAX_CHANNEL_LEN`] bytes, data at most [`MAX_DATA_LEN`]) and its bytes are all there, as liblcm
//! takes it; in addition, an event followed by junk must not hold another sync word (a stray sync word
//! would otherwise swallow the event after it). Anything else is skipped up to the next sync word
//! (liblcm's and lcm.jar's resynchronisation); each skipped stretch is one [`EventLogError::Skipped`]
//! item naming its offset and length, and reading goes on after it.

use std::fs::File;
use std::io::{BufRead, BufReader, ErrorKind, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::{EventLogError, LogEvent, HEADER_LEN, MAX_CHANNEL_LEN, MAX_DATA_LEN, SYNC_WORD};

const SYNC: [u8; 4] = SYNC_WORD.to_be_bytes();

/// Reads an event log in order. Items are events, or reports of bytes that are not events
/// ([`EventLogError::Skipped`], after which reading goes on), or a final [`EventLogError::Torn`] or
/// [`EventLogError::Read`] (after which the iterator ends).
pub struct EventLogReader {
    file: BufReader<File>,
    path: PathBuf,
    /// Offset of the next byte to look at (the file is positioned there between steps).
    pos: u64,
    /// The stretch being skipped: where it started and why its first bytes are not an event.
    skipping: Option<(u64, String)>,
    /// The item found right after a skipped stretch, given out after the stretch's report.
    pending: Option<Result<LogEvent, EventLogError>>,
    events_read: u64,
    done: bool,
}

/// What lies at the reader's position.
enum Found {
    Event(LogEvent),
    /// No event starts here: why.
    Bad(String),
    /// The file ends here.
    End,
    /// A last event cut short: bytes present, bytes needed (`None`: its header is cut).
    Torn(u64, Option<u64>),
}

impl EventLogReader {
    pub fn open(path: impl AsRef<Path>) -> Result<Self, EventLogError> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|error| EventLogError::Open {
            path: path.to_owned(),
            mode: "reading",
            error,
        })?;
        Ok(Self {
            file: BufReader::with_capacity(1 << 16, file),
            path: path.to_owned(),
            pos: 0,
            skipping: None,
            pending: None,
            events_read: 0,
            done: false,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// How many events were given out so far.
    pub fn events_read(&self) -> u64 {
        self.events_read
    }

    /// Reads into `buf` until it is full or the file ends; how many bytes came.
    fn read_up_to(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let mut n = 0;
        while n < buf.len() {
            match self.file.read(&mut buf[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(n)
    }

    /// Looks for an event at `self.pos`; the file is left just past it when one is found.
    fn look(&mut self) -> std::io::Result<Found> {
        let start = self.pos;
        let mut head = [0u8; HEADER_LEN as usize];
        let n = self.read_up_to(&mut head)?;
        if n == 0 {
            return Ok(Found::End);
        }
        if n < 4 || head[..4] != SYNC {
            // The file ending 1–3 bytes into a sync word is the start of a cut event.
            return Ok(if n < 4 && head[..n] == SYNC[..n] {
                Found::Torn(n as u64, None)
            } else {
                Found::Bad("no sync word".to_owned())
            });
        }
        if n < head.len() {
            return Ok(Found::Torn(n as u64, None));
        }
        let field = |at: usize| i32::from_be_bytes(head[at..at + 4].try_into().expect("4 bytes"));
        let (eventnum, utime) = (
            i64::from_be_bytes(head[4..12].try_into().expect("8 bytes")),
            i64::from_be_bytes(head[12..20].try_into().expect("8 bytes")),
        );
        let (channel_len, data_len) = (field(20), field(24));
        if !(1..=MAX_CHANNEL_LEN as i64).contains(&i64::from(channel_len)) {
            return Ok(Found::Bad(format!(
                "channel length {channel_len} is outside 1..={MAX_CHANNEL_LEN}"
            )));
        }
        if !(0..=MAX_DATA_LEN as i64).contains(&i64::from(data_len)) {
            return Ok(Found::Bad(format!(
                "data length {data_len} is outside 0..={MAX_DATA_LEN}"
            )));
        }
        let (channel_len, data_len) = (channel_len as usize, data_len as u64);
        let mut channel = vec![0u8; channel_len];
        let got_channel = self.read_up_to(&mut channel)?;
        // Only what the file holds is allocated, however long the header says the data is.
        let mut data = Vec::with_capacity((data_len as usize).min(1 << 20));
        if got_channel == channel_len {
            (&mut self.file).take(data_len).read_to_end(&mut data)?;
        }
        if got_channel < channel_len || (data.len() as u64) < data_len {
            // Cut short by the end of the file: a torn last event, unless another sync word follows
            // in what is there (then these lengths were not an event's).
            let rest = [&head[4..], &channel[..got_channel], &data].concat();
            if rest.windows(4).any(|w| w == SYNC) {
                return Ok(Found::Bad(format!(
                    "its lengths ({channel_len} + {data_len} bytes) run past a later sync word and the end of the file"
                )));
            }
            let have = HEADER_LEN + (got_channel + data.len()) as u64;
            return Ok(Found::Torn(
                have,
                Some(HEADER_LEN + channel_len as u64 + data_len),
            ));
        }
        // liblcm takes any event whose lengths are sane. One exception here: when junk follows, an event
        // whose bytes hold another sync word is refused — a stray sync word in junk would otherwise
        // swallow the good event after it.
        let mut next = [0u8; 4];
        let k = self.read_up_to(&mut next)?;
        if k == 4 && next != SYNC {
            let body = [&head[4..], &channel, &data].concat();
            if body.windows(4).any(|w| w == SYNC) {
                return Ok(Found::Bad(format!(
                    "its lengths ({channel_len} + {data_len} bytes) run over a later sync word into bytes that are not an event"
                )));
            }
        }
        self.file.seek_relative(-(k as i64))?;
        self.pos = start + HEADER_LEN + channel_len as u64 + data_len;
        Ok(Found::Event(LogEvent {
            eventnum,
            utime,
            channel: String::from_utf8_lossy(&channel).into_owned(),
            data,
        }))
    }

    /// Moves to the next sync word after `from` (or to the end of the file).
    fn resync(&mut self, from: u64) -> std::io::Result<()> {
        // `at` is the offset of the buffer's first byte; `carry` the (up to 3) bytes before it, for a
        // sync word spanning two buffers.
        let mut at = from + 1;
        self.file.seek(SeekFrom::Start(at))?;
        let mut carry: Vec<u8> = Vec::new();
        loop {
            let buf = self.file.fill_buf()?;
            if buf.is_empty() {
                self.pos = at;
                return Ok(());
            }
            let len = buf.len();
            let joined = [carry.as_slice(), buf].concat();
            let base = at - carry.len() as u64;
            if let Some(i) = joined.windows(4).position(|w| w == SYNC) {
                self.pos = base + i as u64;
                self.file.seek(SeekFrom::Start(self.pos))?;
                return Ok(());
            }
            self.file.consume(len);
            at += len as u64;
            carry = joined[joined.len().saturating_sub(3)..].to_vec();
        }
    }

    /// The report of the stretch being skipped, ending at `end` (`None`: the end of the file).
    fn skipped(&mut self, end: u64, resumed_at: Option<u64>) -> Option<EventLogError> {
        let (offset, reason) = self.skipping.take()?;
        Some(EventLogError::Skipped {
            path: self.path.clone(),
            offset,
            len: end - offset,
            reason,
            resumed_at,
        })
    }

    fn step(&mut self) -> Option<Result<LogEvent, EventLogError>> {
        loop {
            if let Some(item) = self.pending.take() {
                self.events_read += u64::from(item.is_ok());
                return Some(item);
            }
            if self.done {
                return None;
            }
            let start = self.pos;
            let found = self.look().and_then(|found| {
                if let Found::Bad(_) = &found {
                    self.resync(start)?;
                }
                Ok(found)
            });
            let item = match found {
                Err(error) => {
                    self.done = true;
                    Err(EventLogError::Read {
                        path: self.path.clone(),
                        offset: start,
                        error,
                    })
                }
                Ok(Found::Event(event)) => Ok(event),
                Ok(Found::Bad(reason)) => {
                    let reason = format!("at offset {start}: {reason}");
                    self.skipping.get_or_insert((start, reason));
                    continue;
                }
                Ok(Found::End) => {
                    self.done = true;
                    return self.skipped(start, None).map(Err);
                }
                Ok(Found::Torn(have, need)) => {
                    self.done = true;
                    Err(EventLogError::Torn {
                        path: self.path.clone(),
                        offset: start,
                        have,
                        need,
                    })
                }
            };
            // A stretch skipped before this item is reported first.
            match self.skipped(start, Some(start)) {
                Some(report) => {
                    self.pending = Some(item);
                    return Some(Err(report));
                }
                None => self.pending = Some(item),
            }
        }
    }
}

impl Iterator for EventLogReader {
    type Item = Result<LogEvent, EventLogError>;

    fn next(&mut self) -> Option<Self::Item> {
        self.step()
    }
}
