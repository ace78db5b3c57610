//! `parsurg log dump`: a log as one JSON line per event, decoded with parsurg's types (an unknown
//! fingerprint said as such), optionally only some channels; stereo frames' pixels summarised.
//! Also the pieces `log export` shares: the channel filter and the decoded, summarised fields.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context as _;
use parsurg::bus::{msg, registry, EventLogError, EventLogReader, LcmMessage, LogEvent};
use serde_json::Value;

use super::output::{Out, Written};

/// A channel filter: a regular expression that must match the whole channel name.
pub struct Channels(Option<regex::Regex>);

impl Channels {
    pub fn new(pattern: Option<&str>) -> anyhow::Result<Self> {
        let Some(pattern) = pattern else {
            return Ok(Self(None));
        };
        let whole = format!("^(?:{pattern})$");
        let re = regex::Regex::new(&whole)
            .with_context(|| format!("--channels `{pattern}` is not a valid regular expression"))?;
        Ok(Self(Some(re)))
    }

    pub fn wants(&self, channel: &str) -> bool {
        self.0.as_ref().is_none_or(|re| re.is_match(channel))
    }
}

/// A log's events in order, each reader report (skipped bytes, a torn last event) written to
/// stderr as it comes; the count of reports is kept for the exit status.
pub struct Events {
    reader: EventLogReader,
    pub reports: u64,
    pub fatal: Option<EventLogError>,
}

impl Events {
    pub fn open(file: &Path) -> anyhow::Result<Self> {
        Ok(Self {
            reader: EventLogReader::open(file)?,
            reports: 0,
            fatal: None,
        })
    }
}

impl Iterator for Events {
    type Item = LogEvent;

    fn next(&mut self) -> Option<LogEvent> {
        loop {
            match self.reader.next()? {
                Ok(event) => return Some(event),
                Err(e @ EventLogError::Skipped { .. }) => {
                    eprintln!("parsurg log: {e}");
                    self.reports += 1;
                }
                Err(e) => {
                    // A torn tail or a read error: nothing more can be read.
                    self.reports += 1;
                    self.fatal = Some(e);
                    return None;
                }
            }
        }
    }
}

/// `{"bytes":N,"crc32":"0x…"}`: an image's pixels, summarised (CRC-32 as zlib's `crc32`).
fn pixels_summary(data: &[u8]) -> Value {
    serde_json::json!({
        "bytes": data.len(),
        "crc32": format!("{:#010x}", crc32fast::hash(data)),
    })
}

/// The fields of a stereo frame with both images' `data` summarised.
fn stereo_summary(bytes: &[u8]) -> Result<Value, parsurg::bus::DecodeError> {
    let mut frame = msg::StereoFrame::decode(bytes)?;
    let left = std::mem::take(&mut frame.left.data);
    let right = std::mem::take(&mut frame.right.data);
    let mut fields = registry::LcmValue::to_json(&frame);
    fields["left"]["data"] = pixels_summary(&left);
    fields["right"]["data"] = pixels_summary(&right);
    Ok(fields)
}

/// Why an event's fields are not shown.
#[derive(Debug, thiserror::Error)]
pub enum Undecoded {
    #[error("{len} bytes: too short to hold an LCM fingerprint")]
    TooShort { len: usize },
    #[error("unknown fingerprint {fingerprint:#018x}: no parsurg type has it")]
    UnknownFingerprint { fingerprint: u64 },
    #[error(transparent)]
    Decode(#[from] parsurg::bus::DecodeError),
}

/// An event decoded: its type name and fields, or why it is not decoded (with the type if known).
pub struct Decoded {
    pub type_name: Option<&'static str>,
    pub fields: Result<Value, Undecoded>,
    /// Set for an unknown fingerprint.
    pub fingerprint: Option<u64>,
}

/// Decodes one event; stereo frames' pixels are summarised unless `frames`.
pub fn decode(event: &LogEvent, frames: bool) -> Decoded {
    let Some(fingerprint) = registry::fingerprint_of(&event.data) else {
        return Decoded {
            type_name: None,
            fields: Err(Undecoded::TooShort {
                len: event.data.len(),
            }),
            fingerprint: None,
        };
    };
    let Some(info) = registry::by_fingerprint(fingerprint) else {
        return Decoded {
            type_name: None,
            fields: Err(Undecoded::UnknownFingerprint { fingerprint }),
            fingerprint: Some(fingerprint),
        };
    };
    let fields = if !frames && info.type_name == msg::StereoFrame::TYPE_NAME {
        stereo_summary(&event.data)
    } else {
        (info.decode_json)(&event.data)
    };
    Decoded {
        type_name: Some(info.type_name),
        fields: fields.map_err(Undecoded::from),
        fingerprint: None,
    }
}

pub fn dump(file: &Path, channels: Option<&str>, frames: bool) -> anyhow::Result<ExitCode> {
    let channels = Channels::new(channels)?;
    let mut events = Events::open(file)?;
    let mut out = Out::stdout();
    let (mut total, mut undecoded) = (0_u64, 0_u64);
    for event in events.by_ref() {
        if !channels.wants(&event.channel) {
            continue;
        }
        let (line, decoded) = event_line(&event, frames);
        total += 1;
        undecoded += u64::from(!decoded);
        if out.line(&line)? == Written::Closed {
            return Ok(ExitCode::SUCCESS);
        }
    }
    if out.finish()? == Written::Closed {
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(e) = events.fatal.take() {
        eprintln!("parsurg log dump: error: {e}");
    }
    if undecoded > 0 {
        eprintln!(
            "parsurg log dump: {undecoded} of {total} events in {} not decoded",
            file.display()
        );
    }
    if events.reports > 0 || undecoded > 0 {
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

/// One event as a JSON line, and whether it decoded.
pub fn event_line(event: &LogEvent, frames: bool) -> (String, bool) {
    let mut pairs = vec![
        ("utime", Value::from(event.utime)),
        ("channel", Value::from(event.channel.as_str())),
    ];
    let decoded = decode(event, frames);
    pairs.push(("type", decoded.type_name.map_or(Value::Null, Value::from)));
    if let Some(fingerprint) = decoded.fingerprint {
        pairs.push(("fingerprint", format!("{fingerprint:#018x}").into()));
    }
    match decoded.fields {
        Ok(fields) => {
            pairs.push(("fields", fields));
            (object(&pairs), true)
        }
        Err(e) => {
            pairs.push(("error", e.to_string().into()));
            (object(&pairs), false)
        }
    }
}

/// A JSON object with its keys in the given order (the documented line shape starts with utime).
fn object(pairs: &[(&str, Value)]) -> String {
    let body: Vec<String> = pairs
        .iter()
        .map(|(k, v)| format!("{}:{v}", Value::from(*k)))
        .collect();
    format!("{{{}}}", body.join(","))
}
