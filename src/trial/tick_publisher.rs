//! How the sim's loop sends a tick's messages: at once (in one process, `memq://` delivers them at the
//! next handle), or, with its peers in other processes, on a thread of its own, so that the sim steps
//! on while the sends of the ticks before go out (over `udpm://` each send delivers to every process
//! on the group: about a third of the sim process's time). Either way in order: every message of a
//! tick before any of the next, and all of them before the trial's end is published.

use std::sync::mpsc::{sync_channel, SyncSender};
use std::sync::{Arc, Mutex, PoisonError};

use crate::bus::Lcm;

/// One tick's messages in publishing order: (channel, bytes).
pub type TickMessages = Arc<[(String, Vec<u8>)]>;

/// Ticks queued for the sending thread at most; the sim waits when it is this far ahead. Chosen: a
/// second of sim time (the longest a peer sleeps), a few hundred kB of small messages.
const QUEUED_TICKS: usize = 100;

/// Sends ticks, directly or through the sending thread.
pub enum TickPublisher<'a> {
    Direct {
        lcm: &'a Lcm,
        error: Option<String>,
    },
    Thread {
        to_thread: SyncSender<TickMessages>,
        error: Arc<Mutex<Option<String>>>,
    },
}

impl TickPublisher<'_> {
    /// Publishes `messages` (now, or after those queued before them).
    pub fn publish(&mut self, messages: &TickMessages) {
        match self {
            TickPublisher::Direct { lcm, error } => send(lcm, messages, |e| {
                error.get_or_insert(e);
            }),
            TickPublisher::Thread { to_thread, error } => {
                if to_thread.send(Arc::clone(messages)).is_err() {
                    lock(error).get_or_insert("the sending thread ended".into());
                }
            }
        }
    }

    /// The first publishing error so far, if any.
    pub fn take_error(&mut self) -> Option<String> {
        match self {
            TickPublisher::Direct { error, .. } => error.take(),
            TickPublisher::Thread { error, .. } => lock(error).take(),
        }
    }
}

fn lock(error: &Mutex<Option<String>>) -> std::sync::MutexGuard<'_, Option<String>> {
    error.lock().unwrap_or_else(PoisonError::into_inner)
}

fn send(lcm: &Lcm, messages: &TickMessages, mut failed: impl FnMut(String)) {
    for (channel, bytes) in messages.iter() {
        if let Err(e) = lcm.publish(channel, bytes) {
            failed(e.to_string());
        }
    }
}

/// Runs `body` with a publisher on `lcm` — on a sending thread of its own if `threaded` — and
/// returns its result once every tick it published has been sent, with the first publishing error
/// not yet taken.
pub fn with_publisher<R>(
    lcm: &Lcm,
    threaded: bool,
    body: impl FnOnce(&mut TickPublisher<'_>) -> R,
) -> (R, Option<String>) {
    if !threaded {
        let mut publisher = TickPublisher::Direct { lcm, error: None };
        let result = body(&mut publisher);
        return (result, publisher.take_error());
    }
    let error: Arc<Mutex<Option<String>>> = Arc::default();
    let result = std::thread::scope(|scope| {
        let (to_thread, ticks) = sync_channel::<TickMessages>(QUEUED_TICKS);
        let thread_error = Arc::clone(&error);
        scope.spawn(move || {
            for messages in ticks {
                send(lcm, &messages, |e| {
                    lock(&thread_error).get_or_insert(e);
                });
            }
        });
        let mut publisher = TickPublisher::Thread {
            to_thread,
            error: Arc::clone(&error),
        };
        body(&mut publisher)
        // The publisher drops here: the thread sends what is queued and ends; the scope joins it.
    });
    let left = lock(&error).take();
    (result, left)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::{Inbox, Queueing, Raw};

    #[test]
    fn the_sending_thread_keeps_the_order_and_sends_everything_before_returning() {
        let lcm = Arc::new(Lcm::new("memq://").unwrap());
        let heard: Inbox<Raw> =
            Inbox::subscribe(Arc::clone(&lcm), &["t/.*"], Queueing::Unbounded).unwrap();
        let ((), error) = with_publisher(&lcm, true, |publisher| {
            for tick in 0..300_u32 {
                let messages: TickMessages = (0..3)
                    .map(|k| (format!("t/{k}"), tick.to_be_bytes().to_vec()))
                    .collect();
                publisher.publish(&messages);
            }
        });
        assert_eq!(error, None);
        lcm.handle_pending().unwrap();
        let got: Vec<(String, Vec<u8>)> = heard
            .drain()
            .into_iter()
            .map(|d| (d.channel, d.message.0))
            .collect();
        let expected: Vec<(String, Vec<u8>)> = (0..300_u32)
            .flat_map(|tick| (0..3).map(move |k| (format!("t/{k}"), tick.to_be_bytes().to_vec())))
            .collect();
        assert_eq!(got, expected);
    }
}
