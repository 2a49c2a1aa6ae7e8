//! Structural check of one MCAP record body before the `mcap` crate parses it.
//!
//! The crate's parser trusts the u32 length prefixes inside a record: a 6 kB file whose Header
//! claims a 1.9 GB string makes it reserve 1.9 GB before noticing the record is too short
//! (fuzz finding, RELIABILITY.md). Every length-prefixed field (strings, byte arrays, maps,
//! arrays) is checked here to fit inside the record that holds it, so the crate only ever sees
//! records whose claimed sizes are bounded by bytes actually read.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use mcap::records::op;

/// Walks a record body field by field; every read is bounded by the bytes left.
struct Fields<'a> {
    body: &'a [u8],
    at: usize,
    record: &'static str,
}

impl<'a> Fields<'a> {
    fn left(&self) -> usize {
        self.body.len().saturating_sub(self.at)
    }

    fn take(&mut self, n: usize, field: &str) -> Result<&'a [u8], String> {
        let Some(out) = self.body.get(self.at..self.at.saturating_add(n)) else {
            return Err(format!(
                "{} record: {field} needs {n} bytes, {} left in the record",
                self.record,
                self.left()
            ));
        };
        self.at += n;
        Ok(out)
    }

    fn fixed(&mut self, n: usize, field: &str) -> Result<(), String> {
        self.take(n, field).map(|_| ())
    }

    fn array<const N: usize>(&mut self, field: &str) -> Result<[u8; N], String> {
        let b = self.take(N, field)?;
        let mut a = [0u8; N];
        a.iter_mut().zip(b).for_each(|(a, b)| *a = *b);
        Ok(a)
    }

    fn u32(&mut self, field: &str) -> Result<u32, String> {
        self.array(field).map(u32::from_le_bytes)
    }

    fn u64(&mut self, field: &str) -> Result<u64, String> {
        self.array(field).map(u64::from_le_bytes)
    }

    /// A u32 length prefix, then that many bytes; returns them.
    fn prefixed(&mut self, field: &str) -> Result<&'a [u8], String> {
        let n = self.u32(field)?;
        self.take(n as usize, field)
    }

    /// A string: its bytes must also be UTF-8 for the crate to accept them, but that check
    /// costs nothing to leave to it; only the size matters here.
    fn string(&mut self, field: &str) -> Result<(), String> {
        self.prefixed(field).map(|_| ())
    }

    /// A map<string, string>: a u32 byte length, then key/value strings filling it exactly.
    fn string_map(&mut self, field: &str) -> Result<(), String> {
        let bytes = self.prefixed(field)?;
        let mut inner = Fields {
            body: bytes,
            at: 0,
            record: self.record,
        };
        while inner.left() > 0 {
            inner.string(field)?;
            inner.string(field)?;
        }
        Ok(())
    }

    /// A u32 byte length, then entries of `entry` bytes each (int maps, tuple arrays).
    fn fixed_entries(&mut self, entry: usize, field: &str) -> Result<(), String> {
        let bytes = self.prefixed(field)?;
        if bytes.len() % entry != 0 {
            return Err(format!(
                "{} record: {field} holds {} bytes, not a whole number of {entry}-byte entries",
                self.record,
                bytes.len()
            ));
        }
        Ok(())
    }
}

/// Whether the record with `opcode` and `body` has every length-prefixed field inside its
/// body; the error names the record and field. Unknown opcodes pass (the crate skips them).
pub fn check_record(opcode: u8, body: &[u8]) -> Result<(), String> {
    let name = match opcode {
        op::HEADER => "Header",
        op::FOOTER => "Footer",
        op::SCHEMA => "Schema",
        op::CHANNEL => "Channel",
        op::MESSAGE => "Message",
        op::CHUNK => "Chunk",
        op::MESSAGE_INDEX => "MessageIndex",
        op::CHUNK_INDEX => "ChunkIndex",
        op::ATTACHMENT => "Attachment",
        op::ATTACHMENT_INDEX => "AttachmentIndex",
        op::STATISTICS => "Statistics",
        op::METADATA => "Metadata",
        op::METADATA_INDEX => "MetadataIndex",
        op::SUMMARY_OFFSET => "SummaryOffset",
        op::DATA_END => "DataEnd",
        _ => return Ok(()),
    };
    let mut f = Fields {
        body,
        at: 0,
        record: name,
    };
    match opcode {
        op::HEADER => {
            f.string("profile")?;
            f.string("library")?;
        }
        op::FOOTER => f.fixed(20, "summary offsets and CRC")?,
        op::SCHEMA => {
            f.fixed(2, "id")?;
            f.string("name")?;
            f.string("encoding")?;
            f.prefixed("data")?;
        }
        op::CHANNEL => {
            f.fixed(4, "ids")?;
            f.string("topic")?;
            f.string("message_encoding")?;
            f.string_map("metadata")?;
        }
        op::MESSAGE => f.fixed(22, "header")?,
        op::CHUNK => {
            f.fixed(28, "times, size and CRC")?;
            f.string("compression")?;
            let n = f.u64("records length")?;
            if n > f.left() as u64 {
                return Err(format!(
                    "Chunk record: records length {n} exceeds the {} bytes left",
                    f.left()
                ));
            }
        }
        op::MESSAGE_INDEX => {
            f.fixed(2, "channel_id")?;
            f.fixed_entries(16, "records")?;
        }
        op::CHUNK_INDEX => {
            f.fixed(32, "times and chunk position")?;
            f.fixed_entries(10, "message_index_offsets")?;
            f.fixed(8, "message_index_length")?;
            f.string("compression")?;
            f.fixed(16, "sizes")?;
        }
        op::ATTACHMENT => {
            f.fixed(16, "times")?;
            f.string("name")?;
            f.string("media_type")?;
            let n = f.u64("data length")?;
            // The data is followed by a 4-byte CRC, which the crate slices off unchecked.
            if n > f.left().saturating_sub(4) as u64 || f.left() < 4 {
                return Err(format!(
                    "Attachment record: data length {n} and CRC exceed the {} bytes left",
                    f.left()
                ));
            }
        }
        op::ATTACHMENT_INDEX => {
            f.fixed(40, "offsets, times and size")?;
            f.string("name")?;
            f.string("media_type")?;
        }
        op::STATISTICS => {
            f.fixed(42, "counts and times")?;
            f.fixed_entries(10, "channel_message_counts")?;
        }
        op::METADATA => {
            f.string("name")?;
            f.string_map("metadata")?;
        }
        op::METADATA_INDEX => {
            f.fixed(16, "offset and length")?;
            f.string("name")?;
        }
        op::SUMMARY_OFFSET => f.fixed(17, "group")?,
        op::DATA_END => f.fixed(4, "CRC")?,
        _ => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &[u8]) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s);
        v
    }

    fn lying_string(claim: u32, s: &[u8]) -> Vec<u8> {
        let mut v = claim.to_le_bytes().to_vec();
        v.extend_from_slice(s);
        v
    }

    #[test]
    fn sound_records_pass() {
        let header = [string(b"ros2"), string(b"mfp")].concat();
        assert_eq!(check_record(op::HEADER, &header), Ok(()));
        let mut channel = vec![1, 0, 1, 0];
        channel.extend(string(b"/agents"));
        channel.extend(string(b"json"));
        let map = [string(b"k"), string(b"v")].concat();
        channel.extend(string(&map));
        assert_eq!(check_record(op::CHANNEL, &channel), Ok(()));
        let mut msg = vec![0u8; 22];
        msg.extend_from_slice(b"{}");
        assert_eq!(check_record(op::MESSAGE, &msg), Ok(()));
        let mut attachment = vec![0u8; 16];
        attachment.extend(string(b"a"));
        attachment.extend(string(b"b"));
        attachment.extend(3u64.to_le_bytes());
        attachment.extend([1, 2, 3, 0, 0, 0, 0]);
        assert_eq!(check_record(op::ATTACHMENT, &attachment), Ok(()));
        let mut stats = vec![0u8; 42];
        stats.extend(string(&[0u8; 20]));
        assert_eq!(check_record(op::STATISTICS, &stats), Ok(()));
        assert_eq!(check_record(0x99, &[1, 2, 3]), Ok(()));
    }

    #[test]
    fn the_header_string_claiming_1_9_gb_is_refused() {
        let header = [lying_string(1_900_000_000, b"ros2"), string(b"mfp")].concat();
        let e = check_record(op::HEADER, &header).unwrap_err();
        assert!(
            e.contains("Header record: profile needs 1900000000 bytes"),
            "{e}"
        );
    }

    #[test]
    fn every_prefixed_field_is_bounded() {
        // A map whose byte length fits but whose inner string claims more than the map.
        let inner = [lying_string(1 << 30, b"k"), string(b"v")].concat();
        let mut channel = vec![1, 0, 1, 0];
        channel.extend(string(b"/t"));
        channel.extend(string(b"json"));
        channel.extend(string(&inner));
        assert!(check_record(op::CHANNEL, &channel)
            .unwrap_err()
            .contains("metadata"));
        let mut schema = vec![1, 0];
        schema.extend(string(b"s"));
        schema.extend(string(b"jsonschema"));
        schema.extend(lying_string(u32::MAX, b"{}"));
        assert!(check_record(op::SCHEMA, &schema)
            .unwrap_err()
            .contains("data"));
        let mut index = vec![0u8; 32];
        index.extend(string(&[0u8; 7]));
        assert!(check_record(op::CHUNK_INDEX, &index)
            .unwrap_err()
            .contains("whole number"));
        let mut metadata = string(b"m");
        metadata.extend(lying_string(100, b""));
        assert!(check_record(op::METADATA, &metadata).is_err());
        let mut chunk = vec![0u8; 28];
        chunk.extend(string(b"zstd"));
        chunk.extend((1u64 << 59).to_le_bytes());
        assert!(check_record(op::CHUNK, &chunk)
            .unwrap_err()
            .contains("records length"));
    }

    #[test]
    fn an_attachment_too_short_for_its_crc_is_refused() {
        // The crate slices `body[header_len..len - 4]`, which panics when fewer than 4 bytes
        // follow the header.
        let mut attachment = vec![0u8; 16];
        attachment.extend(string(b""));
        attachment.extend(string(b""));
        attachment.extend(0u64.to_le_bytes());
        attachment.extend([0, 0]);
        assert!(check_record(op::ATTACHMENT, &attachment).is_err());
    }

    #[test]
    fn truncated_fixed_fields_are_refused() {
        for (opcode, n) in [
            (op::FOOTER, 19),
            (op::MESSAGE, 21),
            (op::SUMMARY_OFFSET, 16),
            (op::DATA_END, 3),
            (op::ATTACHMENT_INDEX, 39),
        ] {
            assert!(check_record(opcode, &vec![0u8; n]).is_err(), "{opcode}");
        }
    }
}
