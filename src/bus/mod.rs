//! The LCM bus: message types generated from `lcm_types/*.lcm` and their lcm-gen-identical encoding.
//! The codec contract is [`LcmMessage`]; generated types and their registry build on it.

pub mod message;
pub mod wire;

pub use message::{DecodeError, EncodeError, LcmMessage};

pub mod eventlog;
mod lcm_ffi;
pub mod transport;
pub mod transport_error;

pub use eventlog::{EventLogError, EventLogReader, EventLogWriter, LogEvent};
pub use transport::{Lcm, Received, SubscriptionId};
pub use transport_error::TransportError;
