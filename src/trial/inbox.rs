//! A component's mailbox on the bus: every message on the channels it listens to, queued in arrival
//! order until the component's step takes them. Moves bytes only; decoding is the adapter's.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};

use crate::bus::{Lcm, TransportError};

/// One message as queued: channel and encoded bytes.
type Queued = (String, Vec<u8>);

/// Messages (channel, bytes) waiting for one component.
#[derive(Debug, Clone, Default)]
pub struct Inbox {
    queue: Arc<Mutex<VecDeque<Queued>>>,
}

impl Inbox {
    /// Subscribes to every pattern (POSIX extended regexes over whole channel names).
    pub fn subscribe(lcm: &Lcm, patterns: &[&str]) -> Result<Self, TransportError> {
        Self::subscribe_with(lcm, patterns, None)
    }

    /// As [`Inbox::subscribe`], with no limit on the messages liblcm queues for it: for a component
    /// in a process of its own, which must not lose a message that arrives while it is busy.
    pub fn subscribe_unbounded(lcm: &Lcm, patterns: &[&str]) -> Result<Self, TransportError> {
        Self::subscribe_with(lcm, patterns, Some(0))
    }

    fn subscribe_with(
        lcm: &Lcm,
        patterns: &[&str],
        capacity: Option<u32>,
    ) -> Result<Self, TransportError> {
        let inbox = Self::default();
        for pattern in patterns {
            let queue = Arc::clone(&inbox.queue);
            let id = lcm.subscribe(pattern, move |m| {
                queue
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .push_back((m.channel.to_owned(), m.data.to_vec()));
            })?;
            if let Some(n) = capacity {
                lcm.set_queue_capacity(id, n)?;
            }
        }
        Ok(inbox)
    }

    /// Everything that arrived since the last call, in arrival order.
    pub fn drain(&self) -> Vec<(String, Vec<u8>)> {
        self.queue
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .drain(..)
            .collect()
    }
}
