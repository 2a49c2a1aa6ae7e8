//! Plain CDR (XCDR1, as ROS 2 writes it) over serde through `cdr-encoding`, the RustDDS
//! project's codec: a 4-byte encapsulation header (`00 00` big-endian, `00 01` little-endian,
//! two option bytes), then the fields in order, each aligned to its size relative to the end
//! of the header.
//!
//! Untrusted length prefixes: `cdr-encoding` reads from a slice, checks every string length
//! against the bytes left before touching them (and borrows them, no copy), and hands
//! sequences to serde without a size hint, so a `Vec` grows only by elements really decoded —
//! a claimed 4 G elements fails with "truncated" after the bytes run out, allocating no more
//! than the message holds. (The older `cdr` crate allocates the claimed length of a string
//! before it checks it; that is why it is not used.) `decode` adds the checks the codec leaves
//! to its caller: the header, and no more than padding after the message.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use byteorder::{BigEndian, LittleEndian};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// Byte order of an encapsulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Endian {
    Big,
    Little,
}

/// Why a CDR message did not decode (or encode).
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CdrError {
    #[error("{0} bytes, shorter than the 4-byte CDR encapsulation header")]
    NoHeader(usize),
    #[error("encapsulation {0:#06x} is not plain CDR (00 00 big-endian or 00 01 little-endian)")]
    Encapsulation(u16),
    #[error("truncated: a field or a length prefix runs past the end of the message")]
    Truncated,
    #[error("{0} bytes left after the message (a layout other than the schema's?)")]
    Trailing(usize),
    #[error("invalid field: {0}")]
    Invalid(String),
}

impl From<cdr_encoding::Error> for CdrError {
    fn from(e: cdr_encoding::Error) -> Self {
        match e {
            cdr_encoding::Error::Eof => CdrError::Truncated,
            other => CdrError::Invalid(other.to_string()),
        }
    }
}

/// Bytes after the message that are taken for alignment padding (rmw pads to 4).
const MAX_PADDING: usize = 3;

/// The byte order the encapsulation header declares, and the payload after it.
pub fn encapsulation(data: &[u8]) -> Result<(Endian, &[u8]), CdrError> {
    let (Some(&[a, b, _, _]), Some(body)) = (data.first_chunk::<4>(), data.get(4..)) else {
        return Err(CdrError::NoHeader(data.len()));
    };
    match (a, b) {
        (0, 0) => Ok((Endian::Big, body)),
        (0, 1) => Ok((Endian::Little, body)),
        _ => Err(CdrError::Encapsulation(u16::from_be_bytes([a, b]))),
    }
}

/// One message of type `T` from a CDR payload with its encapsulation header.
pub fn decode<T: DeserializeOwned>(data: &[u8]) -> Result<T, CdrError> {
    let (endian, body) = encapsulation(data)?;
    let (value, used) = match endian {
        Endian::Big => cdr_encoding::from_bytes::<T, BigEndian>(body)?,
        Endian::Little => cdr_encoding::from_bytes::<T, LittleEndian>(body)?,
    };
    let left = body.len().saturating_sub(used);
    if left > MAX_PADDING {
        return Err(CdrError::Trailing(left));
    }
    Ok(value)
}

/// `value` as a CDR payload with its encapsulation header.
pub fn encode<T: Serialize>(value: &T, endian: Endian) -> Result<Vec<u8>, CdrError> {
    let (header, body) = match endian {
        Endian::Big => ([0u8, 0, 0, 0], cdr_encoding::to_vec::<T, BigEndian>(value)?),
        Endian::Little => (
            [0u8, 1, 0, 0],
            cdr_encoding::to_vec::<T, LittleEndian>(value)?,
        ),
    };
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&header);
    out.extend_from_slice(&body);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2::msg::{Header, Time};

    #[test]
    fn header_layout_is_the_cdr_one_in_both_byte_orders() {
        let h = Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "map".into(),
        };
        // sec, nanosec, string length 4 (with its NUL), "map\0".
        let le = encode(&h, Endian::Little).unwrap();
        assert_eq!(
            le,
            [0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 4, 0, 0, 0, b'm', b'a', b'p', 0]
        );
        let be = encode(&h, Endian::Big).unwrap();
        assert_eq!(
            be,
            [0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 4, b'm', b'a', b'p', 0]
        );
        assert_eq!(decode::<Header>(&le).unwrap(), h);
        assert_eq!(decode::<Header>(&be).unwrap(), h);
    }

    #[test]
    fn hostile_lengths_and_headers_are_errors() {
        // A string claiming 4 GiB in a 20-byte message.
        let mut m = encode(&Header::default(), Endian::Little).unwrap();
        m[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert_eq!(decode::<Header>(&m), Err(CdrError::Truncated));
        // A sequence claiming 4 G elements.
        let v: Vec<u32> = vec![1, 2];
        let mut m = encode(&v, Endian::Little).unwrap();
        m[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        assert_eq!(decode::<Vec<u32>>(&m), Err(CdrError::Truncated));
        assert_eq!(decode::<Header>(&[0, 1]), Err(CdrError::NoHeader(2)));
        assert_eq!(
            decode::<Header>(&[0, 7, 0, 0, 0, 0, 0, 0]),
            Err(CdrError::Encapsulation(7))
        );
        let mut m = encode(&v, Endian::Big).unwrap();
        m.extend_from_slice(&[0; 8]);
        assert_eq!(decode::<Vec<u32>>(&m), Err(CdrError::Trailing(8)));
    }
}
