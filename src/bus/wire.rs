//! Big-endian primitives of the LCM wire format, used by the generated encoders and decoders.
//! Lengths are checked against the bytes left before anything is allocated, so bad input cannot panic.

use super::message::{DecodeError, EncodeError};

/// The body coding of a generated struct, shared by top-level messages and nested members.
#[doc(hidden)]
pub trait LcmStruct: Sized {
    /// The fewest body bytes any value of this type encodes to (bounds allocations while decoding).
    const MIN_SIZE: usize;
    /// Appends the body (no fingerprint).
    fn encode_body(&self, buf: &mut Vec<u8>) -> Result<(), EncodeError>;
    /// Reads the body (no fingerprint).
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError>;
}

/// Checks the fingerprint, decodes the body and rejects trailing bytes.
#[doc(hidden)]
pub fn decode_message<T: LcmStruct>(
    type_name: &'static str,
    fingerprint: u64,
    bytes: &[u8],
) -> Result<T, DecodeError> {
    let mut r = Reader::new(type_name, bytes);
    let found = r.u64("<fingerprint>")?;
    if found != fingerprint {
        return Err(DecodeError::WrongFingerprint {
            type_name,
            expected: fingerprint,
            found,
        });
    }
    let msg = T::decode_body(&mut r)?;
    match r.remaining() {
        0 => Ok(msg),
        trailing => Err(DecodeError::Oversized {
            type_name,
            trailing,
        }),
    }
}

/// Writes the fingerprint and the body.
#[doc(hidden)]
pub fn encode_message<T: LcmStruct>(fingerprint: u64, msg: &T) -> Result<Vec<u8>, EncodeError> {
    let mut buf = Vec::with_capacity(8 + T::MIN_SIZE);
    buf.extend_from_slice(&fingerprint.to_be_bytes());
    msg.encode_body(&mut buf)?;
    Ok(buf)
}

/// The most elements accepted in one array of a struct type that encodes to no bytes (an empty
/// struct): such lengths cannot be checked against the message size.
const MAX_EMPTY_ELEMENTS: u128 = 1 << 16;

/// A cursor over a received message that names the field at fault in its errors.
pub struct Reader<'a> {
    type_name: &'static str,
    bytes: &'a [u8],
    pos: usize,
}

macro_rules! read_be {
    ($($name:ident: $ty:ty),* $(,)?) => {$(
        #[doc = concat!("Reads one big-endian `", stringify!($ty), "`.")]
        pub fn $name(&mut self, field: &str) -> Result<$ty, DecodeError> {
            let raw = self.take(field, std::mem::size_of::<$ty>())?;
            Ok(<$ty>::from_be_bytes(raw.try_into().expect("take returned the requested size")))
        }
    )*};
}

impl<'a> Reader<'a> {
    pub fn new(type_name: &'static str, bytes: &'a [u8]) -> Self {
        Reader {
            type_name,
            bytes,
            pos: 0,
        }
    }

    /// Bytes not yet read.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.pos
    }

    fn take(&mut self, field: &str, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(DecodeError::Truncated {
                type_name: self.type_name,
                field: field.to_owned(),
                needed: n,
                available: self.remaining(),
            });
        }
        let out = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(out)
    }

    read_be!(i8: i8, i16: i16, i32: i32, i64: i64, u64: u64, f32: f32, f64: f64);

    /// Reads an LCM `byte` (unsigned).
    pub fn byte(&mut self, field: &str) -> Result<u8, DecodeError> {
        Ok(self.take(field, 1)?[0])
    }

    /// Reads an LCM `boolean` (one byte; any non-zero value is true, as in lcm-gen's Java and Python).
    pub fn boolean(&mut self, field: &str) -> Result<bool, DecodeError> {
        Ok(self.take(field, 1)?[0] != 0)
    }

    /// Reads `n` raw bytes (a `byte` array).
    pub fn bytes(&mut self, field: &str, n: usize) -> Result<Vec<u8>, DecodeError> {
        Ok(self.take(field, n)?.to_vec())
    }

    /// Reads an LCM string: an int32 length counting the NUL, the ASCII bytes, the NUL.
    pub fn string(&mut self, field: &str) -> Result<String, DecodeError> {
        let len = self.i32(field)?;
        if len < 1 {
            return Err(self.bad_length(
                field,
                len.into(),
                "a string length counts its NUL, so it is at least 1",
            ));
        }
        let len = len as usize;
        if len > self.remaining() {
            return Err(self.bad_length(field, len as i64, "longer than the rest of the message"));
        }
        let raw = self.take(field, len)?;
        let (text, nul) = raw.split_at(len - 1);
        if nul != [0] {
            return Err(DecodeError::UnterminatedString {
                type_name: self.type_name,
                field: field.to_owned(),
            });
        }
        if let Some(offset) = text.iter().position(|&b| b == 0 || !b.is_ascii()) {
            return Err(DecodeError::NonAsciiString {
                type_name: self.type_name,
                field: field.to_owned(),
                offset,
                byte: text[offset],
            });
        }
        Ok(String::from_utf8(text.to_vec()).expect("checked ASCII above"))
    }

    /// Checks the dimensions of an array about to be read: none negative, and the element count times
    /// the smallest element size fits in the rest of the message. Returns the dimensions as `usize`.
    pub fn dims<const N: usize>(
        &self,
        field: &str,
        dims: [i64; N],
        min_elem_size: usize,
    ) -> Result<[usize; N], DecodeError> {
        // Elements, and rows of a multi-dimensional array, that encode to no bytes (an empty struct,
        // or rows whose inner length is 0) cannot be checked against the message size; allow a bounded
        // number of them so that a forged length cannot make the decoder allocate without limit.
        let rows_limit = self.remaining() as u128 + MAX_EMPTY_ELEMENTS;
        let mut count: u128 = 1;
        for &d in &dims {
            if d < 0 {
                return Err(self.bad_length(field, d, "negative array length"));
            }
            count = count.saturating_mul(d as u128);
            if count > rows_limit {
                return Err(self.bad_length(
                    field,
                    d,
                    "more elements than the rest of the message holds",
                ));
            }
        }
        if min_elem_size == 0 && count > MAX_EMPTY_ELEMENTS {
            let longest = dims.iter().copied().max().unwrap_or(0);
            return Err(self.bad_length(
                field,
                longest,
                "too many elements of a type that encodes to no bytes",
            ));
        }
        if count.saturating_mul(min_elem_size as u128) > self.remaining() as u128 {
            let longest = dims.iter().copied().max().unwrap_or(0);
            return Err(self.bad_length(
                field,
                longest,
                "more elements than the rest of the message holds",
            ));
        }
        Ok(dims.map(|d| d as usize))
    }

    fn bad_length(&self, field: &str, length: i64, reason: &'static str) -> DecodeError {
        DecodeError::BadLength {
            type_name: self.type_name,
            field: field.to_owned(),
            length,
            reason,
        }
    }
}

/// Appends an LCM string (int32 length counting the NUL, bytes, NUL); only ASCII 0x01..=0x7f is allowed.
pub fn put_string(buf: &mut Vec<u8>, field: &str, s: &str) -> Result<(), EncodeError> {
    if let Some(offset) = s.bytes().position(|b| b == 0 || !b.is_ascii()) {
        return Err(EncodeError::BadString {
            field: field.to_owned(),
            offset,
            byte: s.as_bytes()[offset],
        });
    }
    let len = i32::try_from(s.len() + 1).map_err(|_| EncodeError::TooLong {
        field: field.to_owned(),
        len: s.len(),
    })?;
    buf.extend_from_slice(&len.to_be_bytes());
    buf.extend_from_slice(s.as_bytes());
    buf.push(0);
    Ok(())
}

/// Checks that a variable-length array has as many elements as its length field says.
pub fn check_len(
    field: &str,
    length_field: &'static str,
    expected: i64,
    actual: usize,
) -> Result<(), EncodeError> {
    if expected < 0 || expected as u64 != actual as u64 {
        return Err(EncodeError::LengthMismatch {
            field: field.to_owned(),
            length_field,
            expected,
            actual,
        });
    }
    Ok(())
}

/// Reads a fixed-size array element by element.
pub fn try_array<T, const N: usize>(
    r: &mut Reader<'_>,
    mut read: impl FnMut(&mut Reader<'_>) -> Result<T, DecodeError>,
) -> Result<[T; N], DecodeError> {
    // On the stack: no allocation per decoded pose or vector.
    let mut items: [Option<T>; N] = std::array::from_fn(|_| None);
    for slot in &mut items {
        *slot = Some(read(r)?);
    }
    Ok(items.map(|item| item.expect("every one of the N elements was read")))
}

/// Reads `len` elements (a length already checked by [`Reader::dims`]).
pub fn try_vec<T>(
    r: &mut Reader<'_>,
    len: usize,
    mut read: impl FnMut(&mut Reader<'_>) -> Result<T, DecodeError>,
) -> Result<Vec<T>, DecodeError> {
    let mut items = Vec::with_capacity(len);
    for _ in 0..len {
        items.push(read(r)?);
    }
    Ok(items)
}
