//! `mfp-cli convert`: public trajectory datasets → `mfp.AgentStates` MCAP logs (one message per
//! frame on `/agents`, log_time = the frame's time).
//!
//! - ETH/UCY (`frame ped x y`, whitespace separated, metres): frames are numbered in steps
//!   (10 in the distributed files) of `dt` seconds (0.4 s); the step is detected as the smallest
//!   positive difference between frame numbers.
//! - NGSIM (FHWA trajectory files): CSV with a header (`Vehicle_ID, Frame_ID, Global_Time,
//!   Local_X, Local_Y, v_Class, …`) or the original header-less whitespace columns; feet →
//!   metres; time from `Global_Time` (ms), else `Frame_ID · dt` (0.1 s).
//! - Argoverse-2 style CSV with a header: `track_id, timestep, position_x, position_y
//!   [, heading][, object_type]`; time = `timestep · dt` (0.1 s).
//! - An `mfp.AgentStates` MCAP log (e.g. to turn it into a ROS 2 one); time = log time.
//!
//! `--to ros2` writes a rosbag2-style MCAP of Autoware `TrackedObjects` (CDR) instead, so every
//! dataset also replays through the ROS 2 path.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::collections::BTreeMap;
use std::path::Path;

use mfp_core::AgentId;

use crate::error::{CliError, CliResult};
use crate::fail;
use crate::mcap_out::AtomicMcap;
use crate::messages::{
    agent_id, AgentState, AgentStates, Message, AGENT_STATES, AGENT_STATES_SCHEMA,
};

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Format {
    EthUcy,
    Ngsim,
    Argoverse,
    /// An `mfp.AgentStates` MCAP log.
    Mcap,
}

/// What `convert` writes.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Target {
    /// `mfp.AgentStates` JSON.
    Json,
    /// Autoware `TrackedObjects` (CDR, rosbag2 layout).
    Ros2,
}

struct Row {
    time_ns: u64,
    id: AgentId,
    x: f64,
    y: f64,
    heading: Option<f64>,
    kind: Option<String>,
}

const FEET: f64 = 0.3048;

/// Seconds → MCAP nanoseconds, or an error naming the row: a time before 0 or past u64
/// nanoseconds (~584 years) would otherwise be clamped, merging distinct frames into one.
fn secs_ns(path: &str, line: usize, what: &str, s: f64) -> CliResult<u64> {
    let ns = (s * 1e9).round();
    // 2^64 is exactly representable; every f64 below it fits a u64.
    if ns.is_finite() && (0.0..18_446_744_073_709_551_616.0).contains(&ns) {
        return Ok(ns as u64);
    }
    fail!("{path}:{line}: {what} gives a time of {s} s, outside the 0 to ~584 years an MCAP log can hold")
}

/// A field as shown in an error: control characters escaped, at most 40 characters.
fn shown(s: &str) -> String {
    let s = s.trim();
    let mut out: String = s.chars().take(40).flat_map(char::escape_debug).collect();
    if s.chars().nth(40).is_some() {
        out.push('…');
    }
    out
}

fn num(path: &str, line: usize, what: &str, s: &str) -> CliResult<f64> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(CliError(format!(
            "{path}:{line}: {what} `{}` is not a finite number",
            shown(s)
        ))),
    }
}

/// An id column under the one agent-id rule (`messages::agent_id`).
fn id_field(path: &str, line: usize, what: &str, s: &str) -> CliResult<AgentId> {
    agent_id::from_text(s).ok_or_else(|| CliError(format!("{path}:{line}: {what} is empty")))
}

fn eth_ucy(path: &str, text: &str, dt: f64) -> CliResult<Vec<Row>> {
    let mut raw = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let (frame, ped, x, y) = match f.as_slice() {
            [] => continue,
            [first, ..] if first.starts_with('#') => continue,
            [frame, ped, x, y, ..] => (*frame, *ped, *x, *y),
            _ => fail!(
                "{path}:{}: expected `frame ped x y`, found {} columns",
                i + 1,
                f.len()
            ),
        };
        let frame = num(path, i + 1, "frame", frame)?;
        let x = num(path, i + 1, "x", x)?;
        let y = num(path, i + 1, "y", y)?;
        raw.push((i + 1, frame, id_field(path, i + 1, "ped", ped)?, x, y));
    }
    let mut frames: Vec<f64> = raw.iter().map(|r| r.1).collect();
    frames.sort_by(f64::total_cmp);
    frames.dedup();
    let step = frames
        .iter()
        .zip(frames.iter().skip(1))
        .map(|(a, b)| b - a)
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min);
    let step = if step.is_finite() { step } else { 1.0 };
    let first = frames.first().copied().unwrap_or(0.0);
    raw.into_iter()
        .map(|(line, frame, id, x, y)| {
            Ok(Row {
                time_ns: secs_ns(path, line, "frame", (frame - first) / step * dt)?,
                id,
                x,
                y,
                heading: None,
                kind: Some("pedestrian".into()),
            })
        })
        .collect()
}

/// Header-driven CSV: column index by (case-insensitive) name.
struct Csv<'a> {
    header: Vec<String>,
    lines: Vec<(usize, Vec<&'a str>)>,
}

fn split_fields(line: &str) -> Vec<&str> {
    if line.contains(',') {
        line.split(',').map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

fn csv<'a>(text: &'a str) -> Csv<'a> {
    let mut it = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let header = it
        .next()
        .map(|(_, l)| {
            split_fields(l)
                .iter()
                .map(|s| s.to_ascii_lowercase())
                .collect()
        })
        .unwrap_or_default();
    Csv {
        header,
        lines: it.map(|(i, l)| (i + 1, split_fields(l))).collect(),
    }
}

impl Csv<'_> {
    fn col(&self, names: &[&str]) -> Option<usize> {
        names
            .iter()
            .find_map(|n| self.header.iter().position(|h| h == n))
    }
}

fn ngsim(path: &str, text: &str, dt: f64) -> CliResult<Vec<Row>> {
    let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    let has_header = first.chars().any(|c| c.is_ascii_alphabetic());
    let (lines, id_c, frame_c, time_c, x_c, y_c, class_c): (
        Vec<(usize, Vec<&str>)>,
        _,
        _,
        _,
        _,
        _,
        _,
    ) = if has_header {
        let c = csv(text);
        let need = |names: &[&str], what: &str| {
            c.col(names)
                .ok_or_else(|| CliError(format!("{path}: no `{what}` column in the header")))
        };
        let id_c = need(&["vehicle_id"], "Vehicle_ID")?;
        let frame_c = need(&["frame_id"], "Frame_ID")?;
        let x_c = need(&["local_x"], "Local_X")?;
        let y_c = need(&["local_y"], "Local_Y")?;
        let time_c = c.col(&["global_time"]);
        let class_c = c.col(&["v_class"]);
        (c.lines, id_c, frame_c, time_c, x_c, y_c, class_c)
    } else {
        // The FHWA column order: Vehicle_ID Frame_ID Total_Frames Global_Time Local_X Local_Y … v_Class (10).
        let lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| (i + 1, split_fields(l)))
            .collect();
        (lines, 0, 1, Some(3), 4, 5, Some(10))
    };
    let mut rows = Vec::with_capacity(lines.len());
    let mut t0: Option<f64> = None;
    for (ln, f) in &lines {
        let get = |c: usize, what: &str| {
            f.get(c)
                .copied()
                .ok_or_else(|| CliError(format!("{path}:{ln}: missing column {what}")))
        };
        let id = id_field(path, *ln, "Vehicle_ID", get(id_c, "Vehicle_ID")?)?;
        // Milliseconds since the first row (epoch milliseconds lose precision as seconds).
        let ms = match time_c.and_then(|c| f.get(c)) {
            Some(t) => num(path, *ln, "Global_Time", t)?,
            None => num(path, *ln, "Frame_ID", get(frame_c, "Frame_ID")?)? * dt * 1000.0,
        };
        let t0 = *t0.get_or_insert(ms);
        let secs = (ms - t0) / 1000.0;
        let x = num(path, *ln, "Local_X", get(x_c, "Local_X")?)? * FEET;
        let y = num(path, *ln, "Local_Y", get(y_c, "Local_Y")?)? * FEET;
        let kind = class_c.and_then(|c| f.get(c)).map(|v| {
            match v.trim() {
                "1" => "motorcycle",
                "2" => "car",
                "3" => "truck",
                other => other,
            }
            .to_string()
        });
        rows.push((*ln, secs, id, x, y, kind));
    }
    // Times relative to the first row, shifted so the earliest is 0.
    let min = rows.iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
    let what = if time_c.is_some() {
        "Global_Time"
    } else {
        "Frame_ID"
    };
    rows.into_iter()
        .map(|(ln, s, id, x, y, kind)| {
            Ok(Row {
                time_ns: secs_ns(path, ln, what, s - min)?,
                id,
                x,
                y,
                heading: None,
                kind,
            })
        })
        .collect()
}

fn argoverse(path: &str, text: &str, dt: f64) -> CliResult<Vec<Row>> {
    let c = csv(text);
    let need = |names: &[&str], what: &str| {
        c.col(names)
            .ok_or_else(|| CliError(format!("{path}: no `{what}` column in the header")))
    };
    let id_c = need(&["track_id"], "track_id")?;
    let ts_c = need(&["timestep"], "timestep")?;
    let x_c = need(&["position_x"], "position_x")?;
    let y_c = need(&["position_y"], "position_y")?;
    let h_c = c.col(&["heading"]);
    let k_c = c.col(&["object_type"]);
    let mut rows = Vec::with_capacity(c.lines.len());
    for (ln, f) in &c.lines {
        let get = |col: usize, what: &str| {
            f.get(col)
                .copied()
                .ok_or_else(|| CliError(format!("{path}:{ln}: missing column {what}")))
        };
        let ts = num(path, *ln, "timestep", get(ts_c, "timestep")?)?;
        let heading = match h_c.and_then(|col| f.get(col)) {
            Some(h) if !h.trim().is_empty() => Some(num(path, *ln, "heading", h)?),
            _ => None,
        };
        rows.push(Row {
            time_ns: secs_ns(path, *ln, "timestep", ts * dt)?,
            id: id_field(path, *ln, "track_id", get(id_c, "track_id")?)?,
            x: num(path, *ln, "position_x", get(x_c, "position_x")?)?,
            y: num(path, *ln, "position_y", get(y_c, "position_y")?)?,
            heading,
            kind: k_c
                .and_then(|col| f.get(col))
                .filter(|s| !s.is_empty())
                .map(|s| s.to_string()),
        });
    }
    Ok(rows)
}

pub struct ConvertArgs<'a> {
    pub format: Format,
    pub input: &'a str,
    pub out: &'a str,
    pub dt: Option<f64>,
    pub topic: &'a str,
}

/// The agent states of an `mfp.AgentStates` log (every such channel), at their log times.
fn mcap_log(path: &str) -> CliResult<Vec<Row>> {
    let mut rows = Vec::new();
    for (i, m) in crate::mcap_in::McapInput::open(path)?.enumerate() {
        let m = m.map_err(|e| CliError(format!("{path}: {e}")))?;
        if m.channel
            .schema
            .as_ref()
            .is_none_or(|s| s.name != AGENT_STATES)
        {
            continue;
        }
        let bad = |what: &str| {
            CliError(format!(
                "{path}: message {i} on `{}`: {what}",
                m.channel.topic
            ))
        };
        let msg = AgentStates::from_json(&m.data).map_err(|e| match e.classify() {
            serde_json::error::Category::Data => bad("not an mfp.AgentStates message"),
            _ => bad("not JSON"),
        })?;
        for a in msg.agents {
            let Some((x, y)) = a.position() else {
                return Err(bad("an agent without numbers x and y"));
            };
            let Some(id) = a.id else {
                return Err(bad(
                    "an agent whose id is not an integer or a non-empty string",
                ));
            };
            rows.push(Row {
                time_ns: m.log_time,
                id,
                x,
                y,
                heading: a.heading,
                kind: a.kind,
            });
        }
    }
    Ok(rows)
}

/// Convert and write `mfp.AgentStates` JSON; returns (frames, rows, agents).
pub fn run(a: &ConvertArgs<'_>) -> CliResult<(usize, usize, usize)> {
    run_to(a, Target::Json)
}

/// Convert and write `target`; returns (frames, rows, agents).
pub fn run_to(a: &ConvertArgs<'_>, target: Target) -> CliResult<(usize, usize, usize)> {
    run_at(a, target, crate::convert_time::StartTime::Default)
}

/// [`run_to`] with the log placed at `start` on the clock (`--start-time`, convert_time.rs).
pub fn run_at(
    a: &ConvertArgs<'_>,
    target: Target,
    start: crate::convert_time::StartTime,
) -> CliResult<(usize, usize, usize)> {
    let dt = a.dt.unwrap_or(match a.format {
        Format::EthUcy => 0.4,
        Format::Ngsim | Format::Argoverse | Format::Mcap => 0.1,
    });
    if !(dt.is_finite() && dt > 0.0) {
        fail!("--dt must be a positive number of seconds");
    }
    if a.input.ends_with(".parquet") {
        fail!(
            "{}: parquet is not supported; export the table to CSV first",
            a.input
        );
    }
    let rows = if a.format == Format::Mcap {
        mcap_log(a.input)?
    } else {
        text_rows(a, dt)?
    };
    if rows.is_empty() {
        fail!("{}: no trajectory rows", a.input);
    }
    let mut rows = rows;
    let first = rows.iter().map(|r| r.time_ns).min().unwrap_or(0);
    let last = rows.iter().map(|r| r.time_ns).max().unwrap_or(0);
    // The text formats count from their first row; an MCAP input keeps its log times.
    let relative = a.format != Format::Mcap;
    // The overflow is this file's times plus the argument: the error names both.
    let shift = crate::convert_time::shift(start, relative, first, last)
        .map_err(|e| CliError(format!("{}: {}", a.input, e.0)))?;
    for r in &mut rows {
        // In range: `shift` checked the last time, and the first one is >= 0 after it.
        r.time_ns = u64::try_from(i128::from(r.time_ns) + shift).unwrap_or(r.time_ns);
    }
    let mut frames: BTreeMap<u64, Vec<Row>> = BTreeMap::new();
    let mut agents = std::collections::HashSet::new();
    let n_rows = rows.len();
    for r in rows {
        agents.insert(r.id.clone());
        frames.entry(r.time_ns).or_default().push(r);
    }
    match target {
        Target::Json => write_json(a, &frames)?,
        Target::Ros2 => write_ros2(a, &frames)?,
    }
    Ok((frames.len(), n_rows, agents.len()))
}

/// The rows of a text dataset.
fn text_rows(a: &ConvertArgs<'_>, dt: f64) -> CliResult<Vec<Row>> {
    let bytes =
        std::fs::read(a.input).map_err(|e| CliError(format!("{}: cannot read: {e}", a.input)))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let line = 1 + bytes.iter().take(at).filter(|&&b| b == b'\n').count();
        CliError(format!(
            "{}:{line}: not UTF-8 text (byte {at} is 0x{:02x})",
            a.input,
            bytes.get(at).copied().unwrap_or(0)
        ))
    })?;
    match a.format {
        Format::EthUcy => eth_ucy(a.input, &text, dt),
        Format::Ngsim => ngsim(a.input, &text, dt),
        Format::Argoverse => argoverse(a.input, &text, dt),
        Format::Mcap => mcap_log(a.input),
    }
}

fn write_json(a: &ConvertArgs<'_>, frames: &BTreeMap<u64, Vec<Row>>) -> CliResult<()> {
    let mut out = AtomicMcap::create(Path::new(a.out))?;
    let ch = out.add_json_channel(a.topic, AGENT_STATES, AGENT_STATES_SCHEMA)?;
    for (t, rows) in frames {
        let msg = AgentStates {
            agents: rows
                .iter()
                .map(|r| AgentState {
                    heading: r.heading,
                    kind: r.kind.clone(),
                    ..AgentState::at(r.id.clone(), r.x, r.y)
                })
                .collect(),
        };
        out.write(ch, *t, msg.to_json().as_bytes())?;
    }
    out.commit()
}

/// One `TrackedObjects` per frame, stamped with the frame's time, in frame `map`.
fn write_ros2(a: &ConvertArgs<'_>, frames: &BTreeMap<u64, Vec<Row>>) -> CliResult<()> {
    use crate::ros2::{autoware, msg};
    let mut bag = crate::ros2::TrackedObjectsBag::create(Path::new(a.out), a.topic)?;
    for (t, rows) in frames {
        let objects = rows
            .iter()
            .map(|r| {
                let id = agent_id::key(&r.id);
                autoware::tracked_object(&id, r.x, r.y, r.heading, r.kind.as_deref())
            })
            .collect();
        let m = msg::TrackedObjects {
            header: msg::Header {
                stamp: autoware::ros_time(*t),
                frame_id: "map".into(),
            },
            objects,
        };
        bag.write(*t, &m)?;
    }
    bag.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eth_frames_step_by_ten_at_0_4_s() {
        let rows = eth_ucy(
            "t",
            "780\t1.0\t8.46\t3.59\n790\t1.0\t9.57\t3.79\n800\t2.0\t1\t2\n",
            0.4,
        )
        .unwrap();
        let t: Vec<u64> = rows.iter().map(|r| r.time_ns).collect();
        assert_eq!(t, vec![0, 400_000_000, 800_000_000]);
        assert_eq!(rows[0].id, AgentId::Int(1));
    }

    #[test]
    fn ngsim_feet_become_metres() {
        let text = "Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,v_Class\n\
                    5,10,100,1118846980200,10.0,100.0,2\n5,11,100,1118846980300,10.0,110.0,2\n";
        let rows = ngsim("t", text, 0.1).unwrap();
        assert_eq!(rows[1].time_ns, 100_000_000);
        assert!((rows[1].y - 110.0 * 0.3048).abs() < 1e-12);
        assert_eq!(rows[0].kind.as_deref(), Some("car"));
        let raw = "5 10 100 1118846980200 10.0 100.0 0 0 15 6 2\n";
        assert!((ngsim("t", raw, 0.1).unwrap()[0].x - 3.048).abs() < 1e-12);
    }

    #[test]
    fn times_outside_the_mcap_range_are_refused_with_the_line() {
        // Clamping to 0 would have merged timesteps -1 and 0 into one frame.
        let text = "track_id,timestep,position_x,position_y\nA,0,0,0\nA,-1,1,1\n";
        let e = argoverse("t.csv", text, 0.1).err().unwrap().0;
        assert!(
            e.starts_with("t.csv:3: timestep gives a time of -0.1 s"),
            "{e}"
        );
        let text = "track_id,timestep,position_x,position_y\nA,1e12,0,0\n";
        let e = argoverse("t.csv", text, 0.1).err().unwrap().0;
        assert!(e.starts_with("t.csv:2: timestep"), "{e}");
        // Frames 0 and 1e-300 make a step of 1e-300: frame 1 is 1e300 steps later.
        let e = eth_ucy("e.txt", "0 1 0 0\n1e-300 1 0 0\n1 1 0 0\n", 0.4)
            .err()
            .unwrap()
            .0;
        assert!(e.starts_with("e.txt:3: frame gives a time of"), "{e}");
        let text = "Vehicle_ID,Frame_ID,Global_Time,Local_X,Local_Y\n1,1,0,0,0\n1,2,1e300,0,0\n";
        let e = ngsim("n.csv", text, 0.1).err().unwrap().0;
        assert!(e.starts_with("n.csv:3: Global_Time gives a time of"), "{e}");
    }

    #[test]
    fn bad_fields_are_shown_escaped_and_short() {
        let e = eth_ucy("e.txt", "1 1 \u{1b}]0;title\u{7} 0\n", 0.4)
            .err()
            .unwrap()
            .0;
        assert!(e.contains(r"x `\u{1b}]0;title\u{7}`"), "{e}");
        let long = "9".repeat(500) + "x";
        let e = eth_ucy("e.txt", &format!("1 1 {long} 0\n"), 0.4)
            .err()
            .unwrap()
            .0;
        assert!(e.len() < 120 && e.contains('…'), "{e}");
    }

    #[test]
    fn a_file_that_is_not_utf8_names_the_line() {
        let dir = std::env::temp_dir().join(format!("mfp-convert-utf8-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let input = dir.join("in.txt");
        std::fs::write(&input, b"1 1 0 0\n2 1 0 \xff\n").unwrap();
        let (i, o) = (
            input.display().to_string(),
            dir.join("out.mcap").display().to_string(),
        );
        let e = run(&ConvertArgs {
            format: Format::EthUcy,
            input: &i,
            out: &o,
            dt: None,
            topic: "/agents",
        })
        .err()
        .unwrap()
        .0;
        std::fs::remove_dir_all(&dir).ok();
        assert_eq!(e, format!("{i}:2: not UTF-8 text (byte 14 is 0xff)"));
    }

    #[test]
    fn argoverse_csv_with_heading() {
        let text = "track_id,timestep,position_x,position_y,heading,object_type\nA1,3,1.5,2.5,0.25,vehicle\n";
        let rows = argoverse("t", text, 0.1).unwrap();
        assert_eq!(rows[0].time_ns, 300_000_000);
        assert_eq!(rows[0].heading, Some(0.25));
        assert_eq!(rows[0].id, AgentId::from("A1"));
    }
}
