//! The LCM bus: message types generated from `lcm_types/*.lcm` and their lcm-gen-identical encoding.
//! The codec contract is [`LcmMessage`]; the generated types are in [`msg`], listed by [`registry`].

// The generator runs in build.rs (included there by path); here it is compiled only for its tests.
#[cfg(test)]
#[allow(dead_code, unused_imports)]
mod codegen;
pub mod message;
pub mod msg;
pub mod registry;
pub mod wire;

pub use message::{DecodeError, EncodeError, LcmMessage};
pub use registry::{LcmValue, TypeInfo};

pub mod eventlog;
mod lcm_ffi;
pub mod lcm_tools;
pub mod transport;
pub mod transport_error;
pub mod typed;

pub use eventlog::{EventLogError, EventLogReader, EventLogWriter, LogEvent};
pub use transport::{default_url, Lcm, Received, SubscriptionId, LCM_DEFAULT_URL};
pub use transport_error::TransportError;
pub use typed::{
    Delivered, DeliveryCounts, Inbox, Incoming, PublishError, Publisher, Queueing, Raw,
    TypedSubscription,
};
