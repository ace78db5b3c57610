//! The trial's event-log recorder: every message on the bus, in arrival order, stamped with sim time.

use std::path::Path;
use std::sync::Arc;

use super::channels::TRIAL;
use super::error::TrialError;
use super::lockstep::LocalComponents;
use crate::bus::{EventLogWriter, Inbox, Lcm, Queueing, Raw};

/// The sim's own log of the bus: every message, stamped with the sim time it was heard at.
pub struct TrialLog {
    inbox: Inbox<Raw>,
    writer: EventLogWriter,
}

impl TrialLog {
    pub fn create(lcm: &Arc<Lcm>, path: &Path) -> Result<Self, TrialError> {
        let inbox = Inbox::subscribe(Arc::clone(lcm), &[".*"], Queueing::Unbounded)?;
        Ok(Self {
            inbox,
            writer: EventLogWriter::create(path)?,
        })
    }

    /// Writes what arrived; returns whether it held the trial's end (`sim/trial`).
    pub fn drain(&mut self, utime: i64) -> Result<bool, TrialError> {
        let mut trial_end = false;
        for d in self.inbox.drain() {
            trial_end |= d.channel == TRIAL;
            self.writer.write(utime, &d.channel, &d.message.0)?;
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
    fn poll(&mut self, utime: i64, _: &mut dyn FnMut(&str, Vec<u8>)) -> Result<bool, TrialError> {
        if let Some(log) = self.0.as_mut() {
            log.drain(utime)?;
        }
        Ok(false)
    }
}
