//! `mfp-cli plot` (`plot::run`, the binary's own path) on an arbitrary replay output.
//!
//! Byte 0 picks the image size (bits 0-1: width 16/40/64/120; bits 2-3: height 16/30/48/90),
//! the layout of the log the target writes (bit 4: chunked) and `--time` (bits 5-7: none, 0,
//! 0.3, 1e300, -1, NaN, inf, 1 s). The rest is either an MCAP file as is (when it starts with the
//! MCAP magic; the reader itself is also fuzzed by `replay_input`) or, to reach the drawing code
//! quickly, one message per line, `<kind> <log_time_ms> <json>`: kind `P` on
//! `/mfp/predictions`, `A` on an `mfp.AgentStates` channel, anything else on another topic; a
//! missing time counts 100 ms per line. The target writes that MCAP (uncompressed), runs plot, and
//! asserts: no panic, a PNG on `Ok`, no output on `Err`, and no temporary file left behind.

use std::collections::BTreeMap;

use mcap::records::MessageHeader;
use mfp_cli::messages::{AGENT_STATES as AGENT_SCHEMA, PREDICTIONS_TOPIC as PRED_TOPIC};

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Scratch directory of this process (input and output files).
pub fn dir() -> std::path::PathBuf {
    crate::scratch::dir("plot")
}

/// The message lines as an uncompressed MCAP log (chunked or not). Written with the `mcap` crate
/// directly: `AtomicMcap` compresses with zstd worker threads, which would dominate the cost.
fn write_log(path: &std::path::Path, lines: &[u8], chunked: bool) {
    let opts = mcap::WriteOptions::new()
        .compression(None)
        .use_chunks(chunked);
    let mut w = opts
        .create(std::io::Cursor::new(Vec::new()))
        .expect("an MCAP writer");
    let mut channel = |schema: &str, topic: &str| {
        let sid = w.add_schema(schema, "jsonschema", b"{}").expect("a schema");
        w.add_channel(sid, topic, "json", &BTreeMap::new())
            .expect("a channel")
    };
    let pred = channel("mfp.Predictions", PRED_TOPIC);
    let agents = channel(AGENT_SCHEMA, "/agents");
    let other = channel("other", "/other");
    for (n, line) in lines.split(|&b| b == b'\n').enumerate() {
        let Some((&kind, rest)) = line.split_first() else {
            continue;
        };
        let channel_id = match kind {
            b'P' => pred,
            b'A' => agents,
            _ => other,
        };
        let rest = rest.strip_prefix(b" ").unwrap_or(rest);
        let digits = rest.iter().take_while(|b| b.is_ascii_digit()).count();
        let ms = std::str::from_utf8(&rest[..digits])
            .ok()
            .and_then(|s| s.parse::<u64>().ok());
        let (ms, json) = match ms {
            Some(ms) => (ms, &rest[digits..]),
            None => (n as u64 * 100, rest),
        };
        let json = json.strip_prefix(b" ").unwrap_or(json);
        let log_time = ms.saturating_mul(1_000_000);
        let header = MessageHeader {
            channel_id,
            sequence: n as u32,
            log_time,
            publish_time: log_time,
        };
        w.write_to_known_channel(&header, json).expect("a message");
    }
    w.finish().expect("the end of the log");
    std::fs::write(path, w.into_inner().into_inner()).expect("write input");
}

/// One fuzz input; panics only on a finding.
pub fn run(data: &[u8]) {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let width = [16, 40, 64, 120][sel as usize & 3];
    let height = [16, 30, 48, 90][(sel as usize >> 2) & 3];
    let time = [
        None,
        Some(0.0),
        Some(0.3),
        Some(1e300),
        Some(-1.0),
        Some(f64::NAN),
        Some(f64::INFINITY),
        Some(1.0),
    ][sel as usize >> 5];
    let input = dir().join("in.mcap");
    let out = dir().join("out.png");
    let _ = std::fs::remove_file(&out);
    if rest.starts_with(MAGIC) {
        std::fs::write(&input, rest).expect("write input");
    } else {
        write_log(&input, rest, sel & 16 != 0);
    }
    let (i, o) = (input.display().to_string(), out.display().to_string());
    match mfp_cli::plot::run(&i, &o, time, width, height) {
        Ok(_) => {
            let png = std::fs::read(&out).expect("a PNG after Ok");
            assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(!msg.contains('\n'), "a multi-line error: {msg}");
            assert!(!out.exists(), "an output after an error: {msg}");
        }
    }
    // Nothing half-written: the directory holds the input and at most the finished output.
    for e in std::fs::read_dir(dir()).expect("read dir").flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        assert!(
            name == "in.mcap" || name == "out.png",
            "left behind: {name}"
        );
    }
}
