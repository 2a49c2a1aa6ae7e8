//! An MCAP output written to a temporary file beside its destination and renamed over it only
//! once complete: a failed run leaves nothing half-done behind.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use mcap::{Channel, WriteOptions, Writer};

use crate::error::{CliError, CliResult};

pub struct AtomicMcap {
    dest: PathBuf,
    tmp: PathBuf,
    writer: Option<Writer<BufWriter<File>>>,
    /// Input channel id → output channel id.
    copied: HashMap<u16, u16>,
    sequences: HashMap<u16, u32>,
}

/// `.<name>.<pid>.tmp` in `dest`'s directory: written first, renamed onto `dest` only when
/// complete, so a failure never leaves a half-written destination (same file system, so the
/// rename is atomic).
pub fn temp_beside(dest: &Path, default_name: &str) -> PathBuf {
    let dir = match dest.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = dest
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| default_name.into());
    dir.join(format!(".{name}.{}.tmp", std::process::id()))
}

fn err(path: &Path, e: impl std::fmt::Display) -> CliError {
    CliError(format!("{}: cannot write: {e}", path.display()))
}

impl AtomicMcap {
    pub fn create(dest: &Path) -> CliResult<Self> {
        Self::create_with_profile(dest, "")
    }

    /// [`create`](Self::create) with the header's `profile` set (`ros2` for a rosbag2-style log).
    pub fn create_with_profile(dest: &Path, profile: &str) -> CliResult<Self> {
        let tmp = temp_beside(dest, "out.mcap");
        let file = File::create(&tmp).map_err(|e| err(dest, e))?;
        let opts = WriteOptions::new()
            .profile(profile)
            .compression(Some(mcap::Compression::Zstd))
            .library(format!("mfp-cli/{}", env!("CARGO_PKG_VERSION")));
        let writer = opts.create(BufWriter::new(file)).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            err(dest, e)
        })?;
        Ok(AtomicMcap {
            dest: dest.to_path_buf(),
            tmp,
            writer: Some(writer),
            copied: HashMap::new(),
            sequences: HashMap::new(),
        })
    }

    fn w(&mut self) -> CliResult<&mut Writer<BufWriter<File>>> {
        match self.writer.as_mut() {
            Some(w) => Ok(w),
            None => Err(CliError(format!(
                "{}: output already finished",
                self.dest.display()
            ))),
        }
    }

    /// A new channel with a JSON schema; returns its id.
    pub fn add_json_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &str,
    ) -> CliResult<u16> {
        let dest = self.dest.clone();
        let w = self.w()?;
        let sid = w
            .add_schema(schema_name, "jsonschema", schema.as_bytes())
            .map_err(|e| err(&dest, e))?;
        w.add_channel(sid, topic, "json", &BTreeMap::new())
            .map_err(|e| err(&dest, e))
    }

    /// Copy one input message, registering its channel (and schema) on first sight.
    pub fn copy(
        &mut self,
        channel: &Channel<'_>,
        log_time: u64,
        publish_time: u64,
        sequence: u32,
        data: &[u8],
    ) -> CliResult<()> {
        let dest = self.dest.clone();
        let id = match self.copied.get(&channel.id) {
            Some(&id) => id,
            None => {
                let w = self.w()?;
                let sid = match &channel.schema {
                    Some(s) => w
                        .add_schema(&s.name, &s.encoding, &s.data)
                        .map_err(|e| err(&dest, e))?,
                    None => 0,
                };
                let id = w
                    .add_channel(
                        sid,
                        &channel.topic,
                        &channel.message_encoding,
                        &channel.metadata,
                    )
                    .map_err(|e| err(&dest, e))?;
                self.copied.insert(channel.id, id);
                id
            }
        };
        let header = MessageHeader {
            channel_id: id,
            sequence,
            log_time,
            publish_time,
        };
        self.w()?
            .write_to_known_channel(&header, data)
            .map_err(|e| err(&dest, e))
    }

    /// Write a message on a channel made by [`add_json_channel`](Self::add_json_channel).
    pub fn write(&mut self, channel_id: u16, time: u64, data: &[u8]) -> CliResult<()> {
        let dest = self.dest.clone();
        let seq = self.sequences.entry(channel_id).or_insert(0);
        *seq = seq.wrapping_add(1);
        let header = MessageHeader {
            channel_id,
            sequence: *seq,
            log_time: time,
            publish_time: time,
        };
        self.w()?
            .write_to_known_channel(&header, data)
            .map_err(|e| err(&dest, e))
    }

    /// An MCAP metadata record (`name`, string key/values), e.g. the replay summary.
    pub fn metadata(&mut self, name: &str, values: BTreeMap<String, String>) -> CliResult<()> {
        let dest = self.dest.clone();
        self.w()?
            .write_metadata(&mcap::records::Metadata {
                name: name.to_string(),
                metadata: values,
            })
            .map_err(|e| err(&dest, e))
    }

    /// Finish the file and move it into place.
    pub fn commit(mut self) -> CliResult<()> {
        let dest = self.dest.clone();
        let mut w = self.writer.take().ok_or_else(|| err(&dest, "finished"))?;
        w.finish().map_err(|e| err(&dest, e))?;
        let mut buf = w.into_inner();
        buf.flush().map_err(|e| err(&dest, e))?;
        let file = buf.into_inner().map_err(|e| err(&dest, e.error()))?;
        file.sync_all().map_err(|e| err(&dest, e))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.dest).map_err(|e| err(&dest, e))
    }
}

/// Where channels are added and messages written: an [`AtomicMcap`], or the replay's writer
/// thread in front of one (so the ROS 2 output can go to either).
pub trait McapSink {
    /// A new channel with any schema and message encoding (e.g. `ros2msg` / `cdr`); returns
    /// its id.
    fn add_channel(
        &mut self,
        topic: &str,
        schema: (&str, &str, &[u8]),
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> CliResult<u16>;

    /// [`AtomicMcap::write`] on a channel made by `add_channel`, taking the bytes (a writer
    /// thread keeps them).
    fn write_owned(&mut self, channel_id: u16, time: u64, data: Vec<u8>) -> CliResult<()>;
}

impl McapSink for AtomicMcap {
    fn add_channel(
        &mut self,
        topic: &str,
        schema: (&str, &str, &[u8]),
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> CliResult<u16> {
        let dest = self.dest.clone();
        let w = self.w()?;
        let (name, encoding, data) = schema;
        let sid = w
            .add_schema(name, encoding, data)
            .map_err(|e| err(&dest, e))?;
        w.add_channel(sid, topic, message_encoding, metadata)
            .map_err(|e| err(&dest, e))
    }

    fn write_owned(&mut self, channel_id: u16, time: u64, data: Vec<u8>) -> CliResult<()> {
        self.write(channel_id, time, &data)
    }
}

impl Drop for AtomicMcap {
    fn drop(&mut self) {
        // Not committed (or the rename failed): remove the partial file.
        if let Some(w) = self.writer.take() {
            drop(w.into_inner());
        }
        let _ = std::fs::remove_file(&self.tmp);
    }
}
