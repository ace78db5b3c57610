//! Every generated LCM type by name and fingerprint, with a JSON view of a decoded message and a fully
//! populated sample: what `parsurg log dump` and `parsurg lcm samples` need to handle any type.

use super::message::{DecodeError, LcmMessage};
use serde_json::Value;

/// What the registry needs of a generated type beyond the codec (implemented by the generator).
pub trait LcmValue: Sized {
    /// Every field by its LCM name; arrays as JSON arrays, nested structs as objects.
    fn to_json(&self) -> Value;
    /// A value with a non-default value in every field; variable arrays hold
    /// [`sample::length`]`(depth)` elements, so recursive types end.
    fn sample_at(depth: u32) -> Self;
}

/// One message type: its name, its fingerprint and type-erased codec functions.
#[derive(Debug, Clone, Copy)]
pub struct TypeInfo {
    /// The fully qualified LCM name, e.g. `"parsurg.arm_state_t"`.
    pub type_name: &'static str,
    /// lcm-gen's fingerprint, the first 8 bytes of every message of this type.
    pub fingerprint: u64,
    /// Decodes a whole message (fingerprint included) into `{"field": value, ..}`.
    pub decode_json: fn(&[u8]) -> Result<Value, DecodeError>,
    /// Decodes a whole message and encodes it again (the bytes are identical for valid input).
    pub reencode: fn(&[u8]) -> Result<Vec<u8>, DecodeError>,
    /// The encoded fully populated sample message.
    pub sample: fn() -> Vec<u8>,
}

fn decode_json<T: LcmMessage + LcmValue>(bytes: &[u8]) -> Result<Value, DecodeError> {
    Ok(T::decode(bytes)?.to_json())
}

fn reencode<T: LcmMessage>(bytes: &[u8]) -> Result<Vec<u8>, DecodeError> {
    Ok(T::decode(bytes)?.encode())
}

fn sample_bytes<T: LcmMessage + LcmValue>() -> Vec<u8> {
    T::sample_at(0).encode()
}

impl TypeInfo {
    /// The entry of `T` (used by the generated `REGISTRY` tables).
    pub const fn of<T: LcmMessage + LcmValue>(fingerprint: u64) -> TypeInfo {
        TypeInfo {
            type_name: T::TYPE_NAME,
            fingerprint,
            decode_json: decode_json::<T>,
            reencode: reencode::<T>,
            sample: sample_bytes::<T>,
        }
    }
}

/// Every parsurg type (from `lcm_types/`), sorted by type name; fingerprints are unique.
pub fn all() -> &'static [TypeInfo] {
    super::msg::REGISTRY
}

/// The parsurg type whose messages start with `fingerprint`, if any.
pub fn by_fingerprint(fingerprint: u64) -> Option<&'static TypeInfo> {
    all().iter().find(|t| t.fingerprint == fingerprint)
}

/// The parsurg type called `type_name` (e.g. `"parsurg.arm_state_t"`), if any.
pub fn by_name(type_name: &str) -> Option<&'static TypeInfo> {
    all().iter().find(|t| t.type_name == type_name)
}

/// The fingerprint at the start of an encoded message, if it is long enough to hold one.
pub fn fingerprint_of(bytes: &[u8]) -> Option<u64> {
    Some(u64::from_be_bytes(bytes.get(..8)?.try_into().ok()?))
}

/// Sample values, by a seed that grows with the member and element index (used by generated code).
#[doc(hidden)]
pub mod sample {
    /// Variable arrays hold 2 elements down to depth 2 and none below, so recursive samples end.
    pub fn length(depth: u32) -> usize {
        if depth < 3 {
            2
        } else {
            0
        }
    }
    pub fn int8(seed: usize) -> i8 {
        -((seed % 100) as i8) - 7
    }
    pub fn int16(seed: usize) -> i16 {
        -1234 - (seed % 20_000) as i16
    }
    pub fn int32(seed: usize) -> i32 {
        100_000 + 17 * (seed % 1_000_000) as i32
    }
    pub fn int64(seed: usize) -> i64 {
        -(1_i64 << 40) - seed as i64
    }
    pub fn float(seed: usize) -> f32 {
        0.5 + 0.25 * (seed % 4096) as f32
    }
    pub fn double(seed: usize) -> f64 {
        -1.0 / (seed as f64 + 3.0)
    }
    /// Even seeds (every scalar member's) are true.
    pub fn boolean(seed: usize) -> bool {
        seed % 2 == 0
    }
    pub fn byte(seed: usize) -> u8 {
        (seed.wrapping_mul(37).wrapping_add(200) % 256) as u8
    }
    pub fn string(field: &str, seed: usize) -> String {
        format!("{field} sample {seed}")
    }
}
