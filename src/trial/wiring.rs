//! The builder every deployment wires its components with: one LCM handle, and for each component the
//! inbox the channel table gives it (`channels::inputs`), so the in-process run, `parsurg sim --peers`,
//! the peer commands and the logger all subscribe the same way.

use std::path::Path;
use std::sync::Arc;

use super::channels::{self, Component, Message, PEER_END};
use super::error::TrialError;
use super::logger::TrialLog;
use crate::bus::{msg, Inbox, Lcm, Queueing};

/// One process's side of the trial's bus.
pub struct Wiring {
    pub lcm: Arc<Lcm>,
    queueing: Queueing,
}

impl Wiring {
    /// Components of one process on `url`. `queueing`: [`Queueing::Unbounded`] for a component in a
    /// process of its own (it must not lose a burst that arrives while it is busy).
    pub fn new(url: &str, queueing: Queueing) -> Result<Self, TrialError> {
        Ok(Self {
            lcm: Arc::new(Lcm::new(url)?),
            queueing,
        })
    }

    /// The inbox of `component`: every channel the table says it listens to, decoded.
    pub fn inbox(&self, component: Component) -> Result<Inbox<Message>, TrialError> {
        Ok(Inbox::subscribe(
            Arc::clone(&self.lcm),
            &channels::inputs(component),
            self.queueing,
        )?)
    }

    /// What ends a peer process: the sim's trial summary.
    pub fn peer_end(&self) -> Result<Inbox<msg::TrialSummary>, TrialError> {
        Ok(Inbox::subscribe(
            Arc::clone(&self.lcm),
            &[PEER_END],
            Queueing::Unbounded,
        )?)
    }

    /// This process's event log of the whole bus, if asked for.
    pub fn log(&self, path: Option<&Path>) -> Result<Option<TrialLog>, TrialError> {
        path.map(|p| TrialLog::create(&self.lcm, p)).transpose()
    }
}
