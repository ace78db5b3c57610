//! The trial's event-log recorders and their one policy, whichever deployment writes the log (the
//! in-process run, `parsurg sim --log`, `parsurg log record --ack-as` beside `--processes`): every
//! message on the bus in arrival order, stamped with the sim time of the tick in force, without
//! liblcm's self-test traffic.

use std::path::Path;
use std::sync::Arc;

use super::channels::{Message, COLLISION, LCM_SELF_TEST, TRIAL};
use super::error::TrialError;
use super::lockstep::LocalComponents;
use crate::bus::{EventLogWriter, Inbox, Incoming, Lcm, Queueing, Raw};

/// How a logger stamps the events it writes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Stamping {
    /// Sim time: the `utime` of the tick in force. The sim opens tick t with the messages it
    /// publishes for it (each carries the tick's `utime`; `sim/collision` carries its episode's start
    /// instead and does not count), and every message after them, whoever sent it, belongs to that
    /// tick until the sim publishes the next; 0 before the sim's first message.
    SimTime { in_force_utime: i64 },
    /// liblcm's receive time (wall clock, µs), as `lcm-logger`: for a bus that is not a trial's.
    Received,
}

impl Stamping {
    pub fn sim_time() -> Self {
        Stamping::SimTime { in_force_utime: 0 }
    }

    /// The event time of a message heard on `channel` (at wall-clock `recv_utime`), or `None` to
    /// leave it out of the log (liblcm's self test).
    pub fn stamp(&mut self, channel: &str, data: &[u8], recv_utime: i64) -> Option<i64> {
        if channel == LCM_SELF_TEST {
            return None;
        }
        match self {
            Stamping::Received => Some(recv_utime),
            Stamping::SimTime { in_force_utime } => {
                if let Some(utime) = tick_utime(channel, data) {
                    *in_force_utime = utime;
                }
                Some(*in_force_utime)
            }
        }
    }
}

/// The sim time of the tick a message of the sim opens, if it is one.
fn tick_utime(channel: &str, data: &[u8]) -> Option<i64> {
    use super::channels::ArmMessage as A;
    if channel == COLLISION {
        return None;
    }
    Some(match Message::decode_from(channel, data).ok()? {
        Message::Clock(m) => m.utime,
        Message::Stereo(m) => m.utime,
        Message::GroundTruth(m) => m.utime,
        Message::Trial(m) => m.utime,
        Message::Arm { message, .. } => match message {
            A::MeasuredJs(m) | A::JawMeasuredJs(m) => m.utime,
            A::MeasuredCp(m) | A::SetpointCp(m) => m.utime,
            A::OperatingState(m) => m.utime,
            _ => return None,
        },
        _ => return None,
    })
}

/// A process's own log of the bus, stamped with sim time.
pub struct TrialLog {
    inbox: Inbox<Raw>,
    writer: EventLogWriter,
    stamping: Stamping,
}

impl TrialLog {
    pub fn create(lcm: &Arc<Lcm>, path: &Path) -> Result<Self, TrialError> {
        let inbox = Inbox::subscribe(Arc::clone(lcm), &[".*"], Queueing::Unbounded)?;
        Ok(Self {
            inbox,
            writer: EventLogWriter::create(path)?,
            stamping: Stamping::sim_time(),
        })
    }

    /// Writes what arrived; returns whether it held the trial's end (`sim/trial`).
    pub fn drain(&mut self) -> Result<bool, TrialError> {
        let mut trial_end = false;
        for d in self.inbox.drain() {
            trial_end |= d.channel == TRIAL;
            let data = &d.message.0;
            if let Some(utime) = self.stamping.stamp(&d.channel, data, d.recv_utime) {
                self.writer.write(utime, &d.channel, data)?;
            }
        }
        Ok(trial_end)
    }

    /// Flushes and closes the log.
    pub fn close(self) -> Result<(), TrialError> {
        Ok(self.writer.close()?)
    }
}

/// This process's own log as the only local component (the sim process).
pub struct LogOnly<'a>(pub Option<&'a mut TrialLog>);

impl LocalComponents for LogOnly<'_> {
    fn poll(&mut self, _: i64, _: &mut dyn FnMut(&str, Vec<u8>)) -> Result<bool, TrialError> {
        if let Some(log) = self.0.as_mut() {
            log.drain()?;
        }
        Ok(false)
    }
}
