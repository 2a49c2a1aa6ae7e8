//! Reading MCAP files as real tools write them, without loading them whole: through the
//! summary's chunk index in log-time order when the file has one, else streaming records in
//! file order (chunked or not, any compression the `mcap` crate reads). Reading stops at the
//! first corrupt or truncated record; what came before it is kept.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::sync::Arc;

use mcap::sans_io::indexed_reader::{
    IndexedReadEvent, IndexedReader, IndexedReaderOptions, ReadOrder,
};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::{Channel, Summary};

use crate::error::{CliError, CliResult};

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
    Stream(Box<mcap::io::MessageReader<BufReader<File>>>),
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

/// Whether the chunk record at `index` reads, decompresses and matches its CRC.
fn chunk_is_sound(file: &mut File, index: &mcap::records::ChunkIndex) -> bool {
    let Ok(len) = usize::try_from(index.chunk_length) else {
        return false;
    };
    if len > RECORD_LIMIT {
        return false;
    }
    let mut record = vec![0u8; len];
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
        .with_record_length_limit(RECORD_LIMIT);
    let mut reader = LinearReader::new_with_options(opts);
    let mut given = false;
    while let Some(event) = reader.next_event() {
        match event {
            Err(_) => return false,
            // The CRC is checked before the chunk's first record comes out.
            Ok(LinearReadEvent::Record { .. }) => return true,
            Ok(LinearReadEvent::ReadRequest(_)) => {
                if given {
                    return true;
                }
                reader.insert(record.len()).copy_from_slice(&record);
                reader.notify_read(record.len());
                given = true;
            }
        }
    }
    true
}

fn read_summary(file: &mut File) -> mcap::McapResult<Option<Summary>> {
    let mut reader = SummaryReader::new();
    while let Some(event) = reader.next_event() {
        match event? {
            SummaryReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need))?;
                reader.notify_read(n);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let at = file.seek(to)?;
                reader.notify_seeked(at);
            }
        }
    }
    Ok(reader.finish())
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
        let opts = LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(RECORD_LIMIT);
        Ok(McapInput {
            source: Source::Stream(Box::new(mcap::io::MessageReader::new_with_options(
                BufReader::new(file),
                opts,
            ))),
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
            Source::Stream(reader) => reader.next().map(|r| {
                r.map(|m| Msg {
                    channel: m.channel,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                    data: m.data.into_owned(),
                })
                .map_err(|e| e.to_string())
            }),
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
