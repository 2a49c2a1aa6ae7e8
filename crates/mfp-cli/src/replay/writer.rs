//! The replay's output, written here or on a thread of its own.
//!
//! Serialising and zstd-compressing the output chunks is a large part of what the reading
//! thread would otherwise do besides tracking (issue 15). With several threads the
//! [`AtomicMcap`] lives on a writer thread that receives the records, in the order they are
//! sent, through a bounded channel (so memory stays bounded when compression falls behind):
//! the same writer gets the same records in the same order, so the file is byte for byte the
//! one the inline writer makes. An error on the writer thread ends it; the next send (or
//! [`Output::finish`]) returns that error, the same line the inline writer gives.

use std::collections::BTreeMap;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

use crate::error::{CliError, CliResult};
use crate::mcap_in::Msg;
use crate::mcap_out::{AtomicMcap, McapSink};

/// Records in flight to the writer thread at most.
const QUEUE: usize = 256;

/// A new channel, answered with its id.
struct NewChannel {
    topic: String,
    schema: (String, String, Vec<u8>),
    message_encoding: String,
    metadata: BTreeMap<String, String>,
    reply: SyncSender<CliResult<u16>>,
}

enum Record {
    Copy(Msg),
    Write(u16, u64, Vec<u8>),
    Channel(Box<NewChannel>),
}

/// The output MCAP, inline or behind its writer thread.
pub enum Output {
    Inline(Box<AtomicMcap>),
    Thread(WriterThread),
}

/// The sending end of the writer thread.
pub struct WriterThread {
    tx: Option<SyncSender<Record>>,
    handle: Option<JoinHandle<CliResult<AtomicMcap>>>,
}

impl WriterThread {
    /// Wait for the thread to end and return what it returned.
    fn join(&mut self) -> CliResult<AtomicMcap> {
        drop(self.tx.take());
        match self.handle.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            _ => Err(stopped()),
        }
    }

    fn send(&mut self, r: Record) -> CliResult<()> {
        if let Some(tx) = &self.tx {
            if tx.send(r).is_ok() {
                return Ok(());
            }
        }
        // The thread ended: its error is the one to report.
        self.join().and(Err(stopped()))
    }
}

fn stopped() -> CliError {
    CliError("replay: the output writer stopped".into())
}

/// The writer thread: every record into `out`, in order; returns `out` once the sender is
/// dropped, or the first error (dropping `out` removes the partial file).
fn serve(mut out: AtomicMcap, rx: Receiver<Record>) -> CliResult<AtomicMcap> {
    for r in rx {
        match r {
            Record::Copy(m) => {
                out.copy(&m.channel, m.log_time, m.publish_time, m.sequence, &m.data)?
            }
            Record::Write(ch, time, data) => out.write(ch, time, &data)?,
            Record::Channel(c) => {
                let (name, encoding, data) = &c.schema;
                let id = out.add_channel(
                    &c.topic,
                    (name, encoding, data),
                    &c.message_encoding,
                    &c.metadata,
                );
                let failed = id.is_err();
                let _ = c.reply.send(id);
                if failed {
                    return Err(stopped());
                }
            }
        }
    }
    Ok(out)
}

impl Output {
    /// `out`, on a writer thread of its own when `threaded`.
    pub fn new(out: AtomicMcap, threaded: bool) -> Output {
        if !threaded {
            return Output::Inline(Box::new(out));
        }
        let (tx, rx) = sync_channel(QUEUE);
        let handle = std::thread::spawn(move || serve(out, rx));
        Output::Thread(WriterThread {
            tx: Some(tx),
            handle: Some(handle),
        })
    }

    /// Copy one input message (see [`AtomicMcap::copy`]).
    pub fn copy(&mut self, m: Msg) -> CliResult<()> {
        match self {
            Output::Inline(out) => {
                out.copy(&m.channel, m.log_time, m.publish_time, m.sequence, &m.data)
            }
            Output::Thread(t) => t.send(Record::Copy(m)),
        }
    }

    /// Everything is sent: the output, written up to here, to add the metadata to and commit.
    pub fn finish(self) -> CliResult<AtomicMcap> {
        match self {
            Output::Inline(out) => Ok(*out),
            Output::Thread(mut t) => t.join(),
        }
    }
}

impl McapSink for Output {
    fn add_channel(
        &mut self,
        topic: &str,
        schema: (&str, &str, &[u8]),
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> CliResult<u16> {
        let t = match self {
            Output::Inline(out) => {
                return out.add_channel(topic, schema, message_encoding, metadata)
            }
            Output::Thread(t) => t,
        };
        let (reply, answer) = sync_channel(1);
        let (name, encoding, data) = schema;
        t.send(Record::Channel(Box::new(NewChannel {
            topic: topic.into(),
            schema: (name.into(), encoding.into(), data.to_vec()),
            message_encoding: message_encoding.into(),
            metadata: metadata.clone(),
            reply,
        })))?;
        match answer.recv() {
            Ok(id) => id,
            Err(_) => t.join().and(Err(stopped())),
        }
    }

    fn write_owned(&mut self, channel_id: u16, time: u64, data: Vec<u8>) -> CliResult<()> {
        match self {
            Output::Inline(out) => out.write(channel_id, time, &data),
            Output::Thread(t) => t.send(Record::Write(channel_id, time, data)),
        }
    }
}

impl Drop for WriterThread {
    /// A replay that failed: let the writer thread end (removing its partial file) first.
    fn drop(&mut self) {
        if self.handle.is_some() {
            let _ = self.join();
        }
    }
}
