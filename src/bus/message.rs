//! The contract every generated LCM type implements: lcm-gen's fingerprint, encoding and decoding.
//! Errors name the type and field at fault, so a bad message on the bus says exactly what was wrong.

use thiserror::Error;

/// A message type with lcm-gen 1.3.1's wire format: an 8-byte big-endian fingerprint, then the body.
///
/// The bytes are exactly those of lcm-gen's C, C++, Java and Python code for the same `.lcm` file.
pub trait LcmMessage: Sized {
    /// The fully qualified LCM name, e.g. `"parsurg.arm_state_t"`.
    const TYPE_NAME: &'static str;

    /// The 8-byte hash lcm-gen puts first on the wire (its `getHash()` / `_get_packed_fingerprint()`).
    fn fingerprint() -> u64;

    /// Fingerprint + body, or an error if the message cannot be encoded faithfully (a variable-length
    /// array whose length field disagrees with its element count, a string that is not plain ASCII).
    fn try_encode(&self) -> Result<Vec<u8>, EncodeError>;

    /// Fingerprint + body, exactly as lcm-gen's C/C++/Python.
    ///
    /// # Panics
    /// If [`try_encode`](Self::try_encode) fails: the message was built inconsistently by the program
    /// (a length field disagreeing with its array), never because of outside input.
    fn encode(&self) -> Vec<u8> {
        self.try_encode()
            .unwrap_or_else(|e| panic!("cannot encode {}: {e}", Self::TYPE_NAME))
    }

    /// Decodes one whole message (fingerprint + body); trailing bytes are an error.
    fn decode(bytes: &[u8]) -> Result<Self, DecodeError>;
}

/// Why a byte string is not a valid message of the expected type. Never a panic.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum DecodeError {
    /// The message ends before the field is complete.
    #[error("truncated {type_name} message: field `{field}` needs {needed} bytes but only {available} remain")]
    Truncated {
        type_name: &'static str,
        field: String,
        needed: usize,
        available: usize,
    },
    /// The first 8 bytes are another type's fingerprint.
    #[error("wrong fingerprint for {type_name}: expected {expected:#018x}, found {found:#018x}")]
    WrongFingerprint {
        type_name: &'static str,
        expected: u64,
        found: u64,
    },
    /// A length (array length field or string length) that is negative, zero for a string, or more
    /// than the rest of the message could hold.
    #[error("bad length {length} for field `{field}` of {type_name}: {reason}")]
    BadLength {
        type_name: &'static str,
        field: String,
        length: i64,
        reason: &'static str,
    },
    /// A string without its terminating NUL byte.
    #[error("unterminated string in field `{field}` of {type_name}")]
    UnterminatedString {
        type_name: &'static str,
        field: String,
    },
    /// A string holding a byte that is not printable-or-control ASCII (0x01..=0x7f).
    #[error(
        "non-ASCII byte {byte:#04x} at offset {offset} in string field `{field}` of {type_name}"
    )]
    NonAsciiString {
        type_name: &'static str,
        field: String,
        offset: usize,
        byte: u8,
    },
    /// More bytes than one message of this type holds.
    #[error("oversized {type_name} message: {trailing} bytes after the end of the message")]
    Oversized {
        type_name: &'static str,
        trailing: usize,
    },
    /// A message on a channel no message type is wired to (see the trial's channel table).
    #[error("no message type is wired to channel `{channel}`")]
    UnwiredChannel { channel: String },
}

impl DecodeError {
    /// The same error, its field named as a member of the struct field `outer` (`pose.position`).
    pub fn in_field(self, outer: &str) -> Self {
        let nest = |field: String| format!("{outer}.{field}");
        match self {
            DecodeError::Truncated {
                type_name,
                field,
                needed,
                available,
            } => DecodeError::Truncated {
                type_name,
                field: nest(field),
                needed,
                available,
            },
            DecodeError::BadLength {
                type_name,
                field,
                length,
                reason,
            } => DecodeError::BadLength {
                type_name,
                field: nest(field),
                length,
                reason,
            },
            DecodeError::UnterminatedString { type_name, field } => {
                DecodeError::UnterminatedString {
                    type_name,
                    field: nest(field),
                }
            }
            DecodeError::NonAsciiString {
                type_name,
                field,
                offset,
                byte,
            } => DecodeError::NonAsciiString {
                type_name,
                field: nest(field),
                offset,
                byte,
            },
            other => other,
        }
    }
}

/// Why a message built by the program cannot be encoded as lcm-gen would.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum EncodeError {
    /// A variable-length array whose element count differs from the value of its length field.
    #[error("field `{field}` has {actual} elements but its length field `{length_field}` says {expected}")]
    LengthMismatch {
        field: String,
        length_field: &'static str,
        expected: i64,
        actual: usize,
    },
    /// A string with a NUL or a non-ASCII byte (LCM strings here are NUL-terminated ASCII).
    #[error("string field `{field}` holds byte {byte:#04x} at offset {offset}; only ASCII 0x01..=0x7f is allowed")]
    BadString {
        field: String,
        offset: usize,
        byte: u8,
    },
    /// A string or array too long for lcm-gen's 32-bit length prefix.
    #[error("field `{field}` is too long for a 32-bit length ({len} bytes)")]
    TooLong { field: String, len: usize },
}

impl EncodeError {
    /// The same error, its field named as a member of the struct field `outer`.
    pub fn in_field(self, outer: &str) -> Self {
        match self {
            EncodeError::LengthMismatch {
                field,
                length_field,
                expected,
                actual,
            } => EncodeError::LengthMismatch {
                field: format!("{outer}.{field}"),
                length_field,
                expected,
                actual,
            },
            EncodeError::BadString {
                field,
                offset,
                byte,
            } => EncodeError::BadString {
                field: format!("{outer}.{field}"),
                offset,
                byte,
            },
            EncodeError::TooLong { field, len } => EncodeError::TooLong {
                field: format!("{outer}.{field}"),
                len,
            },
        }
    }
}
