//! OMG CDR as ROS 2 puts it on the wire: XCDR1 ("plain CDR"), little
//! endian, behind a 4-byte encapsulation header.
//!
//! Layout rules (OMG DDS-XTypes 1.3 §7.4.1, as Fast-CDR and Cyclone DDS
//! apply them to ROS 2 messages):
//! - the payload starts with the header `00 01 00 00` (representation
//!   identifier `CDR_LE`, options 0);
//! - every primitive of size n ∈ {1, 2, 4, 8} is aligned to a multiple of
//!   n counted from the first byte *after* the header (so a float64 at
//!   payload offset 4 is preceded by 4 bytes of padding, not 0);
//! - a string is a uint32 length that counts the terminating NUL, the
//!   bytes, then the NUL;
//! - an unbounded sequence is a uint32 element count, then the elements;
//!   a fixed array is its elements alone;
//! - a struct is its fields in order, with no padding of its own.
//!
//! [`CdrReader`] never allocates more than the bytes it was handed: a
//! sequence count is checked against the bytes that remain (each element
//! needs at least one byte, a float64 eight) before anything is reserved.

use crate::error::{Error, Result};

/// Length of the encapsulation header that precedes every payload.
pub const ENCAPSULATION_HEADER_LEN: usize = 4;

/// The header of a little-endian XCDR1 payload: representation identifier
/// `CDR_LE` (0x0001, big-endian on the wire), options 0.
pub const CDR_LE_HEADER: [u8; ENCAPSULATION_HEADER_LEN] = [0x00, 0x01, 0x00, 0x00];

/// Representation identifier of big-endian XCDR1 (`CDR_BE`), which the
/// reader also accepts.
const CDR_BE_IDENTIFIER: [u8; 2] = [0x00, 0x00];

/// Trailing bytes a reader tolerates after the message: writers may pad the
/// payload to a multiple of 4 bytes.
pub const MAX_TRAILING_PADDING_BYTES: usize = 3;

/// Writes one CDR payload, header first.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buffer: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A writer holding only the encapsulation header.
    pub fn new() -> Self {
        Self::with_capacity(64)
    }

    /// A writer that reserves `capacity` bytes up front.
    pub fn with_capacity(capacity: usize) -> Self {
        let mut buffer = Vec::with_capacity(capacity.max(ENCAPSULATION_HEADER_LEN));
        buffer.extend_from_slice(&CDR_LE_HEADER);
        Self { buffer }
    }

    /// The payload written so far, header included.
    pub fn finish(self) -> Vec<u8> {
        self.buffer
    }

    fn align(&mut self, alignment: usize) {
        let offset = self.buffer.len() - ENCAPSULATION_HEADER_LEN;
        let padding = (alignment - offset % alignment) % alignment;
        self.buffer.resize(self.buffer.len() + padding, 0);
    }

    /// A boolean, one byte (0 or 1).
    pub fn bool(&mut self, value: bool) {
        self.buffer.push(u8::from(value));
    }

    /// An octet.
    pub fn u8(&mut self, value: u8) {
        self.buffer.push(value);
    }

    /// A uint32, 4-aligned.
    pub fn u32(&mut self, value: u32) {
        self.align(4);
        self.buffer.extend_from_slice(&value.to_le_bytes());
    }

    /// An int32, 4-aligned.
    pub fn i32(&mut self, value: i32) {
        self.align(4);
        self.buffer.extend_from_slice(&value.to_le_bytes());
    }

    /// A uint64, 8-aligned.
    pub fn u64(&mut self, value: u64) {
        self.align(8);
        self.buffer.extend_from_slice(&value.to_le_bytes());
    }

    /// A float64, 8-aligned.
    pub fn f64(&mut self, value: f64) {
        self.align(8);
        self.buffer.extend_from_slice(&value.to_le_bytes());
    }

    /// A fixed array of float64 (no count).
    pub fn f64_array(&mut self, values: &[f64]) {
        for &value in values {
            self.f64(value);
        }
    }

    /// An unbounded sequence's element count (CDR counts are uint32; no
    /// padtrack message comes near 2³² elements, a longer one would be
    /// clamped).
    pub fn sequence_len(&mut self, len: usize) {
        self.u32(u32::try_from(len).unwrap_or(u32::MAX));
    }

    /// A sequence<float64>.
    pub fn f64_sequence(&mut self, values: &[f64]) {
        self.sequence_len(values.len());
        self.f64_array(values);
    }

    /// A sequence<uint8> (bytes are copied as they are).
    pub fn u8_sequence(&mut self, values: &[u8]) {
        self.sequence_len(values.len());
        self.buffer.extend_from_slice(values);
    }

    /// A string: length with the NUL, bytes, NUL.
    pub fn string(&mut self, value: &str) {
        self.sequence_len(value.len() + 1);
        self.buffer.extend_from_slice(value.as_bytes());
        self.buffer.push(0);
    }
}

/// Reads one CDR payload, bounded by the bytes it was handed.
#[derive(Debug)]
pub struct CdrReader<'a> {
    type_name: &'static str,
    payload: &'a [u8],
    offset: usize,
    big_endian: bool,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header of `bytes` (CDR_LE or CDR_BE) and
    /// reads the payload after it; `type_name` names the message in
    /// errors.
    pub fn new(type_name: &'static str, bytes: &'a [u8]) -> Result<Self> {
        let Some((header, payload)) = bytes.split_first_chunk::<ENCAPSULATION_HEADER_LEN>() else {
            return Err(Error::Cdr {
                type_name,
                offset: 0,
                problem: format!(
                    "{} bytes cannot hold the 4-byte encapsulation header",
                    bytes.len()
                ),
            });
        };
        let identifier = [header[0], header[1]];
        let big_endian = if identifier == [CDR_LE_HEADER[0], CDR_LE_HEADER[1]] {
            false
        } else if identifier == CDR_BE_IDENTIFIER {
            true
        } else {
            return Err(Error::Cdr {
                type_name,
                offset: 0,
                problem: format!(
                    "encapsulation {:02x}{:02x} is not plain CDR (0001 little-endian or 0000 big-endian)",
                    identifier[0], identifier[1]
                ),
            });
        };
        Ok(Self {
            type_name,
            payload,
            offset: 0,
            big_endian,
        })
    }

    /// An error at the current offset.
    pub fn error(&self, problem: impl Into<String>) -> Error {
        Error::Cdr {
            type_name: self.type_name,
            offset: self.offset,
            problem: problem.into(),
        }
    }

    fn remaining(&self) -> usize {
        self.payload.len() - self.offset
    }

    fn align(&mut self, alignment: usize) -> Result<()> {
        let padding = (alignment - self.offset % alignment) % alignment;
        self.take(padding).map(|_| ())
    }

    fn take(&mut self, len: usize) -> Result<&'a [u8]> {
        if len > self.remaining() {
            return Err(self.error(format!(
                "needs {len} more bytes, the payload has {} left",
                self.remaining()
            )));
        }
        let bytes = &self.payload[self.offset..self.offset + len];
        self.offset += len;
        Ok(bytes)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N]> {
        self.align(N)?;
        let bytes = self.take(N)?;
        let mut array = [0; N];
        array.copy_from_slice(bytes);
        if self.big_endian {
            array.reverse();
        }
        Ok(array)
    }

    /// A boolean; any byte but 0 or 1 is an error.
    pub fn bool(&mut self) -> Result<bool> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            other => {
                self.offset -= 1;
                Err(self.error(format!("boolean byte is {other}, not 0 or 1")))
            }
        }
    }

    /// An octet.
    pub fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }

    /// A uint32.
    pub fn u32(&mut self) -> Result<u32> {
        self.array::<4>().map(u32::from_le_bytes)
    }

    /// An int32.
    pub fn i32(&mut self) -> Result<i32> {
        self.array::<4>().map(i32::from_le_bytes)
    }

    /// A uint64.
    pub fn u64(&mut self) -> Result<u64> {
        self.array::<8>().map(u64::from_le_bytes)
    }

    /// A float64.
    pub fn f64(&mut self) -> Result<f64> {
        self.array::<8>().map(f64::from_le_bytes)
    }

    /// A fixed array of `N` float64.
    pub fn f64_array<const N: usize>(&mut self) -> Result<[f64; N]> {
        let mut values = [0.0; N];
        for value in &mut values {
            *value = self.f64()?;
        }
        Ok(values)
    }

    /// An element count, checked against the bytes left: each element
    /// takes at least `min_element_bytes`, so a count the payload cannot
    /// hold is refused before anything is allocated.
    pub fn sequence_len(&mut self, min_element_bytes: usize) -> Result<usize> {
        let count = self.u32()? as usize;
        let needed = count.saturating_mul(min_element_bytes.max(1));
        if needed > self.remaining() {
            return Err(self.error(format!(
                "a sequence of {count} elements needs at least {needed} bytes, the payload has {} left",
                self.remaining()
            )));
        }
        Ok(count)
    }

    /// A sequence<float64>.
    pub fn f64_sequence(&mut self) -> Result<Vec<f64>> {
        let count = self.sequence_len(8)?;
        (0..count).map(|_| self.f64()).collect()
    }

    /// A sequence<uint8>.
    pub fn u8_sequence(&mut self) -> Result<Vec<u8>> {
        let count = self.sequence_len(1)?;
        Ok(self.take(count)?.to_vec())
    }

    /// A string: UTF-8, NUL-terminated, no NUL inside.
    pub fn string(&mut self) -> Result<String> {
        let start = self.offset;
        let len = self.sequence_len(1)?;
        let bytes = self.take(len)?;
        let Some((&0, text)) = bytes.split_last() else {
            self.offset = start;
            return Err(self.error(format!(
                "string of length {len} does not end with a NUL byte"
            )));
        };
        if text.contains(&0) {
            self.offset = start;
            return Err(self.error("string contains a NUL byte before its end"));
        }
        String::from_utf8(text.to_vec()).map_err(|e| {
            self.offset = start;
            self.error(format!("string is not UTF-8: {e}"))
        })
    }

    /// Checks that the message used the whole payload, up to
    /// [`MAX_TRAILING_PADDING_BYTES`] of padding.
    pub fn finish(self) -> Result<()> {
        let left = self.remaining();
        if left > MAX_TRAILING_PADDING_BYTES {
            return Err(self.error(format!(
                "{left} bytes follow the end of the message (at most {MAX_TRAILING_PADDING_BYTES} of padding allowed)"
            )));
        }
        Ok(())
    }
}
