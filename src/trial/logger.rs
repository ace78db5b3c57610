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
    /// tick until the sim publishes the next; 0 before the sim's first message. Once `run_id` is
    /// known, `sim/clock` ticks of other runs do not move the stamp.
    SimTime {
        in_force_utime: i64,
        run_id: Option<i64>,
    },
    /// liblcm's receive time (wall clock, µs), as `lcm-logger`: for a bus that is not a trial's.
    Received,
}

impl Stamping {
    pub fn sim_time() -> Self {
        Stamping::SimTime {
            in_force_utime: 0,
            run_id: None,
        }
    }

    /// From now on, let only `sim/clock` ticks of `run` move the stamp.
    pub fn follow_run(&mut self, run: i64) {
        if let Stamping::SimTime { run_id, .. } = self {
            *run_id = Some(run);
        }
    }

    /// The event time of a message heard on `channel` (at wall-clock `recv_utime`), or `None` to
    /// leave it out of the log (liblcm's self test).
    pub fn stamp(&mut self, channel: &str, data: &[u8], recv_utime: i64) -> Option<i64> {
        if channel == LCM_SELF_TEST {
            return None;
        }
        match self {
            Stamping::Received => Some(recv_utime),
            Stamping::SimTime {
                in_force_utime,
                run_id,
            } => {
                if let Some(utime) = tick_utime(channel, data, *run_id) {
                    *in_force_utime = utime;
                }
                Some(*in_force_utime)
            }
        }
    }
}

/// The sim time of the tick a message of the sim opens, if it is one (a clock tick only of `run_id`,
/// when known).
fn tick_utime(channel: &str, data: &[u8], run_id: Option<i64>) -> Option<i64> {
    use super::channels::ArmMessage as A;
    if channel == COLLISION {
        return None;
    }
    Some(match Message::decode_from(channel, data).ok()? {
        Message::Clock(m) if run_id.is_none_or(|id| id == m.run_id) => m.utime,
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

    /// Stamps only with `sim/clock` ticks of `run_id` from now on.
    pub fn follow_run(&mut self, run_id: i64) {
        self.stamping.follow_run(run_id);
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
