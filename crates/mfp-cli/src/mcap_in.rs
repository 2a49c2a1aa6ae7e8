//! Reading MCAP files as real tools write them, without loading them whole: through the
//! summary's chunk index in log-time order when the file has one, else streaming records in
//! file order (chunked or not, any compression the `mcap` crate reads). Reading stops at the
//! first corrupt or truncated record; what came before it is kept.
//!
//! Every record body passes `mcap_check::check_record` before the `mcap` crate parses it, so
//! the summary and the streamed records are read by the crate's record-level (sans-io) readers
//! here rather than by its all-in-one readers, which parse unchecked.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::sync::Arc;

use mcap::read::ChannelAccumulator;
use mcap::records::{op, Record};
use mcap::sans_io::indexed_reader::{
    IndexedReadEvent, IndexedReader, IndexedReaderOptions, ReadOrder,
};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::{Channel, Summary};

use crate::error::{CliError, CliResult};
use crate::mcap_check::check_record;

/// One message with its channel.
pub struct Msg {
    pub channel: Arc<Channel<'static>>,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

enum Source {
    Indexed {
        file: File,
        summary: Box<Summary>,
        reader: Box<IndexedReader>,
        buf: Vec<u8>,
    },
    Stream(Box<Stream>),
}

/// Records of the data section in file order, chunks decompressed, channels accumulated.
struct Stream {
    file: BufReader<File>,
    reader: LinearReader,
    channels: ChannelAccumulator<'static>,
    /// The current record's body (reused).
    body: Vec<u8>,
}

/// Messages of one MCAP file. After an error, `next` returns `None`.
pub struct McapInput {
    source: Source,
    done: bool,
    /// Message count from the summary's statistics, when present.
    pub message_count: Option<u64>,
    /// "indexed" or "streamed".
    pub layout: &'static str,
    /// Chunks of an indexed file left out because they failed their CRC or did not decompress.
    pub bad_chunks: usize,
}

/// Records longer than this are treated as corruption rather than allocated.
const RECORD_LIMIT: usize = 1 << 30;

/// The longest record (or decompressed chunk) a file of `file_len` bytes may hold: at most 64
/// times its size (JSON logs compress 5–20×), at least 64 MiB, never more than `RECORD_LIMIT`.
/// A chunk header is untrusted: a 23-byte file claiming a 1 GiB chunk gets 64 MiB at most.
fn record_limit(file_len: u64) -> usize {
    let scaled = usize::try_from(file_len.saturating_mul(64)).unwrap_or(RECORD_LIMIT);
    scaled.clamp(64 << 20, RECORD_LIMIT)
}

/// Bytes handed to a reader per read request. The reader asks for a whole record at once (up
/// to its claimed length); feeding it in pieces makes its buffer grow only with bytes that
/// really are in the file (fuzz finding: 688 MB zero-filled for a 23-byte file).
const READ_SIZE: usize = 1 << 16;

/// Whether the chunk record at `index` reads, decompresses, matches its CRC and holds only
/// records whose fields fit (`check_record`).
fn chunk_is_sound(file: &mut File, index: &mcap::records::ChunkIndex) -> bool {
    let Ok(len) = usize::try_from(index.chunk_length) else {
        return false;
    };
    let file_len = file.metadata().map_or(0, |m| m.len());
    if len > RECORD_LIMIT || len as u64 > file_len {
        return false;
    }
    let mut record = vec![0u8; len];
    let limit = record_limit(file_len);
    if file
        .seek(SeekFrom::Start(index.chunk_start_offset))
        .and_then(|_| file.read_exact(&mut record))
        .is_err()
    {
        return false;
    }
    let opts = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(limit);
    let mut reader = LinearReader::new_with_options(opts);
    let mut given = false;
    while let Some(event) = reader.next_event() {
        match event {
            Err(_) => return false,
            // The CRC is checked before the chunk's first record comes out.
            Ok(LinearReadEvent::Record { opcode, data }) => {
                if check_record(opcode, data).is_err() {
                    return false;
                }
            }
            Ok(LinearReadEvent::ReadRequest(_)) => {
                if given {
                    // Everything was given: what is left is the end of the chunk.
                    reader.notify_read(0);
                    continue;
                }
                reader.insert(record.len()).copy_from_slice(&record);
                reader.notify_read(record.len());
                given = true;
            }
        }
    }
    true
}

/// The next record's opcode, its body copied into `body` once `check_record` passed it;
/// answers the reader's read requests from `file` on the way. (The copy keeps the record's
/// borrow of the reader from outliving the loop that feeds it.)
fn next_record<R: Read>(
    reader: &mut LinearReader,
    file: &mut R,
    body: &mut Vec<u8>,
) -> Option<Result<u8, String>> {
    loop {
        match reader.next_event()? {
            Err(e) => return Some(Err(e.to_string())),
            Ok(LinearReadEvent::Record { opcode, data }) => {
                if let Err(e) = check_record(opcode, data) {
                    return Some(Err(e));
                }
                body.clear();
                body.extend_from_slice(data);
                return Some(Ok(opcode));
            }
            Ok(LinearReadEvent::ReadRequest(need)) => {
                match file.read(reader.insert(need.min(READ_SIZE))) {
                    Ok(n) => reader.notify_read(n),
                    Err(e) => return Some(Err(e.to_string())),
                }
            }
        }
    }
}

/// Footer record (opcode, length, 20-byte body) and the closing magic.
const TAIL: u64 = 1 + 8 + 20 + 8;

/// The summary section (schemas, channels, chunk indexes, statistics), or `None` when the file
/// has none. Its records are checked like any other before they are parsed.
fn read_summary(file: &mut File) -> Result<Option<Summary>, String> {
    let file_len = file.metadata().map_err(|e| e.to_string())?.len();
    if file_len < 8 + TAIL {
        return Ok(None);
    }
    let mut tail = [0u8; TAIL as usize];
    file.seek(SeekFrom::Start(file_len - TAIL))
        .and_then(|_| file.read_exact(&mut tail))
        .map_err(|e| e.to_string())?;
    if &tail[29..] != mcap::MAGIC || tail[0] != op::FOOTER {
        return Err("no footer and closing magic at the end".into());
    }
    let mut start = [0u8; 8];
    start.copy_from_slice(&tail[9..17]);
    let summary_start = u64::from_le_bytes(start);
    if summary_start == 0 {
        return Ok(None);
    }
    if summary_start < 8 || summary_start > file_len - TAIL {
        return Err(format!(
            "footer points the summary at byte {summary_start} of {file_len}"
        ));
    }
    file.seek(SeekFrom::Start(summary_start))
        .map_err(|e| e.to_string())?;
    let limit = usize::try_from(file_len - summary_start).unwrap_or(RECORD_LIMIT);
    let opts = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_record_length_limit(limit.min(record_limit(file_len)));
    let mut reader = LinearReader::new_with_options(opts);
    let mut channels = ChannelAccumulator::default();
    let mut channel_ids = Vec::new();
    let mut summary = Summary::default();
    let mut file = BufReader::new(file);
    let mut body = Vec::new();
    while let Some(opcode) = next_record(&mut reader, &mut file, &mut body) {
        let opcode = opcode?;
        if opcode == op::FOOTER {
            break;
        }
        match mcap::parse_record(opcode, &body).map_err(|e| e.to_string())? {
            Record::Schema { header, data } => channels
                .add_schema_from_slice(header, &data)
                .map_err(|e| e.to_string())?,
            Record::Channel(channel) => {
                channel_ids.push(channel.id);
                channels.add_channel(channel).map_err(|e| e.to_string())?;
            }
            Record::ChunkIndex(index) => summary.chunk_indexes.push(index),
            Record::Statistics(stats) => summary.stats = Some(stats),
            Record::AttachmentIndex(index) => summary.attachment_indexes.push(index),
            Record::MetadataIndex(index) => summary.metadata_indexes.push(index),
            _ => {}
        }
    }
    for id in channel_ids {
        if let Some(channel) = channels.get(id) {
            if let Some(schema) = &channel.schema {
                summary.schemas.insert(schema.id, schema.clone());
            }
            summary.channels.insert(id, channel);
        }
    }
    Ok(Some(summary))
}

impl Stream {
    /// The next message of the data section; `None` at its end.
    fn next_message(&mut self) -> Option<Result<Msg, String>> {
        loop {
            let opcode = match next_record(&mut self.reader, &mut self.file, &mut self.body)? {
                Ok(opcode) => opcode,
                Err(e) => return Some(Err(e)),
            };
            // The summary after the data end repeats what was read; stop there.
            if opcode == op::DATA_END || opcode == op::FOOTER {
                return None;
            }
            let record = match mcap::parse_record(opcode, &self.body) {
                Ok(r) => r,
                Err(e) => return Some(Err(e.to_string())),
            };
            let added = match record {
                Record::Schema { header, data } => {
                    self.channels.add_schema_from_slice(header, &data)
                }
                Record::Channel(channel) => self.channels.add_channel(channel),
                Record::Message { header, data } => {
                    let Some(channel) = self.channels.get(header.channel_id) else {
                        return Some(Err(format!(
                            "message {} on unknown channel {}",
                            header.sequence, header.channel_id
                        )));
                    };
                    return Some(Ok(Msg {
                        channel,
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: data.into_owned(),
                    }));
                }
                _ => Ok(()),
            };
            if let Err(e) = added {
                return Some(Err(e.to_string()));
            }
        }
    }
}

impl McapInput {
    pub fn open(path: &str) -> CliResult<Self> {
        let open = || File::open(path).map_err(|e| CliError(format!("{path}: cannot read: {e}")));
        let mut file = open()?;
        let mut magic = [0u8; 8];
        if file.read_exact(&mut magic).is_err() || magic != mcap::MAGIC {
            return Err(CliError(format!(
                "{path}: not an MCAP file (no MCAP magic at the start)"
            )));
        }
        // The index is a shortcut; a file whose summary cannot be read is streamed instead.
        let summary = file
            .seek(SeekFrom::Start(0))
            .ok()
            .and_then(|_| read_summary(&mut file).ok().flatten());
        if let Some(mut summary) = summary {
            if !summary.chunk_indexes.is_empty() {
                let before = summary.chunk_indexes.len();
                summary
                    .chunk_indexes
                    .retain(|index| chunk_is_sound(&mut file, index));
                let bad_chunks = before - summary.chunk_indexes.len();
                let opts = IndexedReaderOptions::new().with_order(ReadOrder::LogTime);
                if let Ok(reader) = IndexedReader::new_with_options(&summary, opts) {
                    let message_count = summary.stats.as_ref().map(|s| s.message_count);
                    return Ok(McapInput {
                        source: Source::Indexed {
                            file,
                            summary: Box::new(summary),
                            reader: Box::new(reader),
                            buf: Vec::new(),
                        },
                        done: false,
                        message_count,
                        layout: "indexed",
                        bad_chunks,
                    });
                }
            }
        }
        let file = open()?;
        let file_len = file.metadata().map_or(0, |m| m.len());
        let opts = LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(record_limit(file_len));
        Ok(McapInput {
            source: Source::Stream(Box::new(Stream {
                file: BufReader::new(file),
                reader: LinearReader::new_with_options(opts),
                channels: ChannelAccumulator::default(),
                body: Vec::new(),
            })),
            done: false,
            message_count: None,
            layout: "streamed",
            bad_chunks: 0,
        })
    }

    fn next_indexed(
        file: &mut File,
        summary: &Summary,
        reader: &mut IndexedReader,
        buf: &mut Vec<u8>,
    ) -> Option<Result<Msg, String>> {
        loop {
            let event = reader.next_event()?;
            match event {
                Err(e) => return Some(Err(e.to_string())),
                Ok(IndexedReadEvent::ReadChunkRequest { offset, length }) => {
                    // The index is untrusted: a chunk cannot be longer than the file holding it
                    // (fuzz finding: a claimed 2^59 bytes aborted the process in `resize`).
                    let file_len = file.metadata().map_or(0, |m| m.len());
                    if length > RECORD_LIMIT || length as u64 > file_len {
                        return Some(Err(format!(
                            "chunk at byte {offset} claims {length} bytes (file has {file_len})"
                        )));
                    }
                    buf.resize(length, 0);
                    let read = file
                        .seek(SeekFrom::Start(offset))
                        .and_then(|_| file.read_exact(buf));
                    if let Err(e) = read {
                        return Some(Err(format!("chunk at byte {offset}: {e}")));
                    }
                    if let Err(e) = reader.insert_chunk_record_data(offset, buf) {
                        return Some(Err(format!("chunk at byte {offset}: {e}")));
                    }
                }
                Ok(IndexedReadEvent::Message { header, data }) => {
                    let Some(channel) = summary.channels.get(&header.channel_id) else {
                        return Some(Err(format!(
                            "message on unknown channel {}",
                            header.channel_id
                        )));
                    };
                    return Some(Ok(Msg {
                        channel: channel.clone(),
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: data.to_vec(),
                    }));
                }
            }
        }
    }
}

impl Iterator for McapInput {
    /// A message, or the reason reading stopped.
    type Item = Result<Msg, String>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let item = match &mut self.source {
            Source::Indexed {
                file,
                summary,
                reader,
                buf,
            } => Self::next_indexed(file, summary, reader, buf),
            Source::Stream(stream) => stream.next_message(),
        };
        match item {
            Some(Err(e)) => {
                self.done = true;
                Some(Err(e))
            }
            None => {
                self.done = true;
                None
            }
            ok => ok,
        }
    }
}
