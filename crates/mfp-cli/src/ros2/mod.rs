//! ROS 2 logs (rosbag2's MCAP storage: message encoding `cdr`, schema encoding `ros2msg`):
//! Autoware `TrackedObjects` / `PredictedObjects` channels read as agent states, and the
//! predictions written back as Autoware `PredictedObjects` on `/mfp/predicted_objects`.
//!
//! Replay reaches this module through [`Ros2`] only: [`Ros2::decode`] turns one message of a
//! recognised channel into the same agent-state records the JSON path produces, and
//! [`Ros2::write_tick`] writes one `PredictedObjects` per predicted tick.

pub mod autoware;
pub mod cdr;
pub mod msg;
pub mod schema;

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use mcap::Channel;
use mfp_core::AgentId;
use serde_json::{json, Value};

use crate::error::{CliError, CliResult};
use crate::mcap_out::{AtomicMcap, McapSink};
use crate::viz::TickView;
use autoware::{AgentRecord, Kept};
use cdr::{CdrError, Endian};
use msg::{Header, PredictedObjects, TrackedObjects};
use schema::{short_name, PREDICTED_OBJECTS, TRACKED_OBJECTS};

pub const PREDICTED_OBJECTS_TOPIC: &str = "/mfp/predicted_objects";

/// What rosbag2 records as a channel's `offered_qos_profiles`: reliable, volatile, keep last.
pub const QOS_PROFILES: &str = "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  \
deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    \
nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    \
nsec: 854775807\n  avoid_ros_namespace_conventions: false\n";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Tracked,
    Predicted,
}

/// Whether a schema name is one of the agent-state messages read here.
pub fn is_agent_schema(name: &str) -> bool {
    let s = short_name(name);
    s == short_name(TRACKED_OBJECTS) || s == short_name(PREDICTED_OBJECTS)
}

/// Whether `ch` can be read, and as what; the reason when not.
fn classify(ch: &Channel<'_>) -> Result<Kind, String> {
    let Some(s) = &ch.schema else {
        return Err("no schema".into());
    };
    let kind = match short_name(&s.name) {
        n if n == short_name(TRACKED_OBJECTS) => Kind::Tracked,
        n if n == short_name(PREDICTED_OBJECTS) => Kind::Predicted,
        _ => {
            return Err(format!(
                "schema `{}` is not TrackedObjects or PredictedObjects",
                s.name
            ))
        }
    };
    if ch.message_encoding != "cdr" {
        return Err(format!(
            "message encoding `{}` (only cdr is read)",
            ch.message_encoding
        ));
    }
    if s.encoding != "ros2msg" {
        return Err(format!(
            "schema encoding `{}` (only ros2msg is read)",
            s.encoding
        ));
    }
    let text = std::str::from_utf8(&s.data)
        .map_err(|_| format!("schema `{}`: text is not UTF-8", s.name))?;
    // Some recorders store no definition; the name is all there is to go by.
    if !text.trim().is_empty() {
        schema::check_layout(&s.name, text).map_err(|e| format!("schema `{}`: {e}", s.name))?;
    }
    Ok(kind)
}

/// The count key of an undecodable message.
fn cdr_reason(e: &CdrError) -> &'static str {
    match e {
        CdrError::NoHeader(_) => "message: CDR shorter than its encapsulation header",
        CdrError::Encapsulation(_) => "message: CDR encapsulation other than plain CDR",
        CdrError::Truncated => "message: CDR truncated, or a length prefix past its end",
        CdrError::Trailing(_) => "message: CDR bytes left over after the message",
        CdrError::Invalid(_) => "message: CDR field invalid",
    }
}

/// One decoded message: its time (header stamp, else log time) and its objects as records.
pub struct Decoded {
    pub time_ns: u64,
    pub agents: Vec<AgentRecord>,
}

#[derive(Default)]
struct ChannelCount {
    schema: String,
    messages: u64,
    undecodable: u64,
    first_error: Option<String>,
}

/// Input objects not seen for this long are forgotten (their predictions need them no more).
const KEEP_NS: u64 = 60_000_000_000;

/// The ROS 2 side of one replay: channels recognised and skipped, the input objects' ids,
/// classifications and shapes for the output, and the output channel.
#[derive(Default)]
pub struct Ros2 {
    channels: HashMap<u16, Result<Kind, String>>,
    recognised: BTreeMap<String, ChannelCount>,
    /// Topic → (reason, messages).
    skipped: BTreeMap<String, (String, u64)>,
    kept: HashMap<String, (u64, Kept)>,
    frame_id: Option<String>,
    out_channel: Option<u16>,
    written: u64,
    objects_written: u64,
    decoded: u64,
}

impl Ros2 {
    /// The agent-state records of one message on an agent channel whose message encoding is
    /// `cdr`, or the count key of why it was skipped (the details go into the summary).
    pub fn decode(
        &mut self,
        ch: &Channel<'_>,
        log_time: u64,
        data: &[u8],
    ) -> Result<Decoded, &'static str> {
        let kind = self
            .channels
            .entry(ch.id)
            .or_insert_with(|| classify(ch))
            .clone();
        let kind = match kind {
            Ok(kind) => kind,
            Err(reason) => {
                self.skipped
                    .entry(ch.topic.clone())
                    .or_insert((reason, 0))
                    .1 += 1;
                return Err("message: ROS 2 channel not read (why: ros2.skipped_channels)");
            }
        };
        let count = self.recognised.entry(ch.topic.clone()).or_default();
        if count.schema.is_empty() {
            count.schema = ch
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default();
        }
        count.messages += 1;
        let decoded = match kind {
            Kind::Tracked => cdr::decode::<TrackedObjects>(data)
                .map(|m| (m.header, m.objects.iter().map(autoware::tracked).collect())),
            Kind::Predicted => cdr::decode::<PredictedObjects>(data).map(|m| {
                (
                    m.header,
                    m.objects.iter().map(autoware::predicted).collect(),
                )
            }),
        };
        let (header, objects): (Header, Vec<(AgentRecord, Kept)>) = match decoded {
            Ok(d) => d,
            Err(e) => {
                count.undecodable += 1;
                count.first_error.get_or_insert_with(|| e.to_string());
                return Err(cdr_reason(&e));
            }
        };
        let time_ns = autoware::stamp_ns(&header.stamp).unwrap_or(log_time);
        if !header.frame_id.is_empty() && self.frame_id.as_deref() != Some(&header.frame_id) {
            self.frame_id = Some(header.frame_id);
        }
        self.decoded += 1;
        if self.decoded.is_multiple_of(1024) {
            self.kept
                .retain(|_, (seen, _)| seen.saturating_add(KEEP_NS) >= time_ns);
        }
        let mut agents = Vec::with_capacity(objects.len());
        for (rec, kept) in objects {
            self.kept.insert(rec.id.clone(), (time_ns, kept));
            agents.push(rec);
        }
        Ok(Decoded { time_ns, agents })
    }

    /// A channel replay does not read as agent states: listed when it is a ROS 2 one.
    pub fn note_other(&mut self, ch: &Channel<'_>, topic_filter: Option<&str>) {
        if ch.message_encoding != "cdr" {
            return;
        }
        let name = ch.schema.as_ref().map_or("", |s| s.name.as_str());
        let entry = self.skipped.entry(ch.topic.clone()).or_insert_with(|| {
            let reason = match topic_filter {
                Some(t) if is_agent_schema(name) => format!("not the --topic `{t}`"),
                _ => format!("schema `{name}` holds no agent states (copied)"),
            };
            (reason, 0)
        });
        entry.1 += 1;
    }

    /// One `PredictedObjects` on `/mfp/predicted_objects` for a predicted tick, once a ROS 2
    /// channel was read: every predicted agent that came from a ROS 2 object.
    /// Whether [`write_tick`](Self::write_tick) writes anything: a ROS 2 agent channel was read.
    pub fn writes_output(&self) -> bool {
        !self.recognised.is_empty()
    }

    pub fn write_tick(&mut self, out: &mut impl McapSink, view: &TickView<'_>) -> CliResult<()> {
        if self.recognised.is_empty() {
            return Ok(());
        }
        let ch = match self.out_channel {
            Some(ch) => ch,
            None => {
                let ch = add_ros2_channel(out, PREDICTED_OBJECTS_TOPIC, PREDICTED_OBJECTS)?;
                self.out_channel = Some(ch);
                ch
            }
        };
        let dt = view.model.config().dt;
        let objects: Vec<_> = view
            .ids
            .iter()
            .enumerate()
            .filter_map(|(n, id)| {
                let AgentId::Str(s) = id else { return None };
                let (_, kept) = self.kept.get(s)?;
                let now = view.scene.agents.get(n)?.history.last()?;
                Some(autoware::predicted_object(
                    kept,
                    [now.x, now.y],
                    view.pred,
                    n,
                    dt,
                ))
            })
            .collect();
        self.objects_written += objects.len() as u64;
        let msg = PredictedObjects {
            header: Header {
                stamp: autoware::ros_time(view.time_ns),
                frame_id: self
                    .frame_id
                    .clone()
                    .unwrap_or_else(|| view.frame_id.into()),
            },
            objects,
        };
        let data = cdr::encode(&msg, Endian::Little)
            .map_err(|e| CliError(format!("{PREDICTED_OBJECTS_TOPIC}: cannot encode: {e}")))?;
        self.written += 1;
        out.write_owned(ch, view.time_ns, data)
    }

    /// `" (ROS 2 channels not read: /t: why; …)"` when some were skipped, for an error line.
    pub fn skipped_note(&self) -> String {
        let mut parts: Vec<String> = self
            .skipped
            .iter()
            .map(|(t, (why, _))| format!("{t}: {why}"))
            .collect();
        for (t, c) in &self.recognised {
            if let Some(e) = &c.first_error {
                parts.push(format!(
                    "{t}: {} of {} messages undecodable, first: {e}",
                    c.undecodable, c.messages
                ));
            }
        }
        if parts.is_empty() {
            String::new()
        } else {
            format!(" (ROS 2 channels not read: {})", parts.join("; "))
        }
    }

    /// The `ros2` part of the replay summary; `None` when the input had no ROS 2 channel.
    pub fn summary(&self) -> Option<Value> {
        if self.recognised.is_empty() && self.skipped.is_empty() {
            return None;
        }
        let recognised: BTreeMap<&String, Value> = self
            .recognised
            .iter()
            .map(|(t, c)| {
                (
                    t,
                    json!({"schema": c.schema, "messages": c.messages,
                           "undecodable": c.undecodable, "first_error": c.first_error}),
                )
            })
            .collect();
        let skipped: BTreeMap<&String, Value> = self
            .skipped
            .iter()
            .map(|(t, (reason, n))| (t, json!({"reason": reason, "messages": n})))
            .collect();
        Some(json!({
            "recognised_channels": recognised,
            "skipped_channels": skipped,
            "output": self.out_channel.map(|_| json!({
                "topic": PREDICTED_OBJECTS_TOPIC,
                "schema": PREDICTED_OBJECTS,
                "messages": self.written,
                "objects": self.objects_written,
            })),
        }))
    }
}

/// The summary's `ros2` part as lines for the terminal.
pub fn summary_lines(s: &Value) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(m) = s["recognised_channels"].as_object() {
        for (topic, c) in m {
            let mut line = format!(
                "ROS 2 input {topic} ({}): {} messages",
                c["schema"].as_str().unwrap_or(""),
                c["messages"]
            );
            if c["undecodable"].as_u64().unwrap_or(0) > 0 {
                line += &format!(
                    ", {} undecodable (first: {})",
                    c["undecodable"],
                    c["first_error"].as_str().unwrap_or("")
                );
            }
            out.push(line);
        }
    }
    if let Some(m) = s["skipped_channels"].as_object() {
        for (topic, c) in m {
            out.push(format!(
                "ROS 2 channel {topic} not read: {} ({} messages)",
                c["reason"].as_str().unwrap_or(""),
                c["messages"]
            ));
        }
    }
    if let Some(o) = s["output"].as_object() {
        out.push(format!(
            "ROS 2 output {} ({}): {} messages, {} objects",
            o["topic"].as_str().unwrap_or(""),
            o["schema"].as_str().unwrap_or(""),
            o["messages"],
            o["objects"]
        ));
    }
    out
}

fn qos_metadata() -> BTreeMap<String, String> {
    BTreeMap::from([("offered_qos_profiles".to_string(), QOS_PROFILES.to_string())])
}

/// A CDR channel of message type `msg` on `topic`, with its full ros2msg schema text and the QoS
/// metadata rosbag2 writes.
fn add_ros2_channel(out: &mut impl McapSink, topic: &str, msg: &str) -> CliResult<u16> {
    let text = schema::concatenated(msg);
    out.add_channel(
        topic,
        (msg, "ros2msg", text.as_bytes()),
        "cdr",
        &qos_metadata(),
    )
}

/// A rosbag2-style MCAP (profile `ros2`) with one `TrackedObjects` channel.
pub struct TrackedObjectsBag {
    out: AtomicMcap,
    channel: u16,
}

impl TrackedObjectsBag {
    pub fn create(dest: &Path, topic: &str) -> CliResult<Self> {
        let mut out = AtomicMcap::create_with_profile(dest, "ros2")?;
        let channel = add_ros2_channel(&mut out, topic, TRACKED_OBJECTS)?;
        Ok(TrackedObjectsBag { out, channel })
    }

    pub fn write(&mut self, log_time: u64, msg: &TrackedObjects) -> CliResult<()> {
        let data = cdr::encode(msg, Endian::Little)
            .map_err(|e| CliError(format!("cannot encode TrackedObjects: {e}")))?;
        self.out.write(self.channel, log_time, &data)
    }

    pub fn commit(self) -> CliResult<()> {
        self.out.commit()
    }
}
