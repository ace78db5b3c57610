//! The LCM bus: message types generated from `lcm_types/*.lcm` and their lcm-gen-identical encoding.
//! The codec contract is [`LcmMessage`]; generated types and their registry build on it.

pub mod message;
pub mod wire;

pub use message::{DecodeError, EncodeError, LcmMessage};
