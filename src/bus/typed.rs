//! Typed publish/subscribe over the transport, the one message layer of parsurg's components:
//! [`LcmMessage`] values in, bytes on the bus, values out. A component's [`Inbox`] queues what arrives
//! on its channels, decoded, in arrival order (across all its channels) until its step takes them. A
//! message that does not decode is counted and dropped, and delivery goes on (never a panic).

use std::collections::VecDeque;
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use super::message::{DecodeError, EncodeError, LcmMessage};
use super::transport::{checked_channel, Lcm, SubscriptionId};
use super::transport_error::TransportError;

/// Messages that do not decode warned about one by one, per subscription; past these only every
/// power of two (each is counted).
const WARN_FIRST: u64 = 10;

/// Why a typed publish failed.
#[derive(Debug, thiserror::Error)]
pub enum PublishError {
    #[error("cannot encode {type_name} for `{channel}`: {error}")]
    Encode {
        type_name: &'static str,
        channel: String,
        error: EncodeError,
    },
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// Publishes one message type on one channel.
pub struct Publisher<T> {
    bus: Arc<Lcm>,
    channel: String,
    _type: PhantomData<fn(&T)>,
}

impl<T: LcmMessage> Publisher<T> {
    /// Checks the channel name now, so that a bad one fails at wiring time, not at the first publish.
    pub fn new(bus: Arc<Lcm>, channel: &str) -> Result<Self, TransportError> {
        checked_channel(channel)?;
        Ok(Self {
            bus,
            channel: channel.to_owned(),
            _type: PhantomData,
        })
    }

    pub fn channel(&self) -> &str {
        &self.channel
    }

    pub fn publish(&self, message: &T) -> Result<(), PublishError> {
        let bytes = message.try_encode().map_err(|error| PublishError::Encode {
            type_name: T::TYPE_NAME,
            channel: self.channel.clone(),
            error,
        })?;
        Ok(self.bus.publish(&self.channel, &bytes)?)
    }
}

/// What an [`Inbox`] can hold: decoded from a message's channel and bytes. Every [`LcmMessage`] is one
/// (whatever the channel); a component's enum of its inputs decodes by channel (the channel table).
pub trait Incoming: Sized + Send + 'static {
    /// The type name said in a warning about a message that did not decode.
    const NAME: &'static str;
    fn decode_from(channel: &str, data: &[u8]) -> Result<Self, DecodeError>;
}

impl<T: LcmMessage + Send + 'static> Incoming for T {
    const NAME: &'static str = T::TYPE_NAME;
    fn decode_from(_channel: &str, data: &[u8]) -> Result<Self, DecodeError> {
        T::decode(data)
    }
}

/// A message as it came, undecoded (for loggers).
#[derive(Debug, Clone, PartialEq)]
pub struct Raw(pub Vec<u8>);

impl Incoming for Raw {
    const NAME: &'static str = "raw bytes";
    fn decode_from(_channel: &str, data: &[u8]) -> Result<Self, DecodeError> {
        Ok(Raw(data.to_vec()))
    }
}

/// A decoded message and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Delivered<T> {
    pub channel: String,
    /// liblcm's receive time (wall clock, µs): for diagnostics; sim time is in the message's `utime`.
    pub recv_utime: i64,
    pub message: T,
}

/// Counters of one typed subscription, shared with its handler.
#[derive(Debug, Default)]
pub struct DeliveryCounts {
    decoded: AtomicU64,
    dropped: AtomicU64,
    last_error: Mutex<Option<(String, DecodeError)>>,
}

impl DeliveryCounts {
    /// Messages decoded and handed on.
    pub fn decoded(&self) -> u64 {
        self.decoded.load(Ordering::Relaxed)
    }

    /// Messages that did not decode (wrong type, truncated, oversized, bad lengths) and were dropped.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// The channel and error of the latest dropped message.
    pub fn last_error(&self) -> Option<(String, DecodeError)> {
        self.last_error
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }
}

/// A live typed subscription: its id (for [`Lcm::unsubscribe`]) and its counters.
#[derive(Debug, Clone)]
pub struct TypedSubscription {
    pub id: SubscriptionId,
    pub counts: Arc<DeliveryCounts>,
}

/// Calls `handler` with each decoded `T` on channels matching `pattern`; bad messages are counted,
/// logged at `warn` (the first ten, then every power of two), and dropped.
pub fn subscribe<T, F>(
    bus: &Lcm,
    pattern: &str,
    handler: F,
) -> Result<TypedSubscription, TransportError>
where
    T: Incoming,
    F: FnMut(Delivered<T>) + Send + 'static,
{
    subscribe_counted(bus, pattern, Arc::default(), handler)
}

/// As [`subscribe`], counting into `counts` (shared by the subscriptions of one inbox).
fn subscribe_counted<T, F>(
    bus: &Lcm,
    pattern: &str,
    counts: Arc<DeliveryCounts>,
    mut handler: F,
) -> Result<TypedSubscription, TransportError>
where
    T: Incoming,
    F: FnMut(Delivered<T>) + Send + 'static,
{
    let shared = Arc::clone(&counts);
    let id = bus.subscribe(pattern, move |raw| match T::decode_from(raw.channel, raw.data) {
        Ok(message) => {
            shared.decoded.fetch_add(1, Ordering::Relaxed);
            handler(Delivered { channel: raw.channel.to_owned(), recv_utime: raw.recv_utime, message });
        }
        Err(error) => {
            let dropped = shared.dropped.fetch_add(1, Ordering::Relaxed) + 1;
            // The first few, then every power of two: a flood of junk must not flood the log.
            if dropped <= WARN_FIRST || dropped.is_power_of_two() {
                tracing::warn!(channel = raw.channel, type_name = T::NAME, %error, dropped, "dropped a message that does not decode");
            }
            *shared.last_error.lock().unwrap_or_else(PoisonError::into_inner) = Some((raw.channel.to_owned(), error));
        }
    })?;
    Ok(TypedSubscription { id, counts })
}

/// Queues decoded messages for a component to take at its next step (the component never runs
/// inside a liblcm callback), in arrival order across all its channels. Unsubscribes when dropped.
pub struct Inbox<T> {
    bus: Arc<Lcm>,
    subscriptions: Vec<SubscriptionId>,
    counts: Arc<DeliveryCounts>,
    queue: Arc<Mutex<VecDeque<Delivered<T>>>>,
}

/// How much liblcm queues for an inbox between two `handle` calls.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Queueing {
    /// liblcm's default limit (30 messages a subscription).
    Bounded,
    /// No limit: for a component in a process of its own, which must not lose a message that
    /// arrives while it is busy.
    Unbounded,
}

impl<T: Incoming> Inbox<T> {
    pub fn new(bus: Arc<Lcm>, pattern: &str) -> Result<Self, TransportError> {
        Self::subscribe(bus, &[pattern], Queueing::Bounded)
    }

    /// One subscription per pattern (POSIX extended regexes over whole channel names), one queue.
    pub fn subscribe<S: AsRef<str>>(
        bus: Arc<Lcm>,
        patterns: &[S],
        queueing: Queueing,
    ) -> Result<Self, TransportError> {
        let queue: Arc<Mutex<VecDeque<Delivered<T>>>> = Arc::default();
        let counts = Arc::new(DeliveryCounts::default());
        let mut inbox = Self {
            bus,
            subscriptions: Vec::new(),
            counts,
            queue,
        };
        for pattern in patterns {
            let sink = Arc::clone(&inbox.queue);
            let sub = subscribe_counted(
                &inbox.bus,
                pattern.as_ref(),
                Arc::clone(&inbox.counts),
                move |d| {
                    sink.lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .push_back(d);
                },
            )?;
            inbox.subscriptions.push(sub.id);
            if queueing == Queueing::Unbounded {
                inbox.bus.set_queue_capacity(sub.id, 0)?;
            }
        }
        Ok(inbox)
    }

    /// Everything received since the last call, oldest first.
    pub fn drain(&self) -> Vec<Delivered<T>> {
        self.queue
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .drain(..)
            .collect()
    }

    /// The latest message received, discarding older ones (for state channels).
    pub fn latest(&self) -> Option<Delivered<T>> {
        let mut queue = self.queue.lock().unwrap_or_else(PoisonError::into_inner);
        let latest = queue.pop_back();
        queue.clear();
        latest
    }

    pub fn counts(&self) -> &DeliveryCounts {
        &self.counts
    }
}

impl<T> Drop for Inbox<T> {
    fn drop(&mut self) {
        // Already gone only if someone unsubscribed our ids by hand; nothing to report then.
        for id in &self.subscriptions {
            let _ = self.bus.unsubscribe(*id);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A test-local message (8-byte fingerprint + one big-endian i64): the pub/sub logic under test
    /// does not depend on the generated types, which have their own golden tests.
    #[derive(Debug, Clone, PartialEq)]
    struct Tick(i64);

    impl LcmMessage for Tick {
        const TYPE_NAME: &'static str = "test.tick_t";
        fn fingerprint() -> u64 {
            0x0123_4567_89ab_cdef
        }
        fn try_encode(&self) -> Result<Vec<u8>, EncodeError> {
            Ok([Self::fingerprint().to_be_bytes(), self.0.to_be_bytes()].concat())
        }
        fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
            let truncated = |available| DecodeError::Truncated {
                type_name: Self::TYPE_NAME,
                field: "utime".into(),
                needed: 16,
                available,
            };
            let b: [u8; 16] = bytes.try_into().map_err(|_| truncated(bytes.len()))?;
            let found = u64::from_be_bytes(b[..8].try_into().unwrap());
            if found != Self::fingerprint() {
                return Err(DecodeError::WrongFingerprint {
                    type_name: Self::TYPE_NAME,
                    expected: Self::fingerprint(),
                    found,
                });
            }
            Ok(Tick(i64::from_be_bytes(b[8..].try_into().unwrap())))
        }
    }

    #[test]
    fn bad_messages_are_counted_dropped_and_delivery_goes_on() {
        let bus = Arc::new(Lcm::new("memq://").unwrap());
        let inbox = Inbox::<Tick>::new(Arc::clone(&bus), "sim/clock").unwrap();
        let publisher = Publisher::<Tick>::new(Arc::clone(&bus), "sim/clock").unwrap();
        publisher.publish(&Tick(10_000)).unwrap();
        bus.publish("sim/clock", &[1, 2, 3]).unwrap(); // truncated
        bus.publish("sim/clock", &[0; 16]).unwrap(); // wrong fingerprint
        publisher.publish(&Tick(20_000)).unwrap();
        assert_eq!(bus.handle_pending().unwrap(), 4);
        let got: Vec<_> = inbox.drain().into_iter().map(|d| d.message).collect();
        assert_eq!(got, [Tick(10_000), Tick(20_000)]);
        assert_eq!((inbox.counts().decoded(), inbox.counts().dropped()), (2, 2));
        let (channel, error) = inbox.counts().last_error().unwrap();
        assert_eq!(channel, "sim/clock");
        assert!(
            matches!(error, DecodeError::WrongFingerprint { found: 0, .. }),
            "{error}"
        );
        assert!(inbox.drain().is_empty());
    }

    #[test]
    fn dropping_an_inbox_unsubscribes() {
        let bus = Arc::new(Lcm::new("memq://").unwrap());
        let inbox = Inbox::<Tick>::new(Arc::clone(&bus), "PSM.*/measured_js").unwrap();
        assert_eq!(bus.subscriptions(), ["PSM.*/measured_js"]);
        drop(inbox);
        assert!(bus.subscriptions().is_empty());
        assert!(
            Publisher::<Tick>::new(bus, &"x".repeat(64)).is_err(),
            "channel checked at wiring time"
        );
    }
}
