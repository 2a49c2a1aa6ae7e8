//! Hand-built hostile MCAP files (issue 7): huge record lengths, channels on missing schemas,
//! conflicting redefinitions of schemas and channels, gigantic messages. `replay.rs` covers
//! truncation, flipped bytes, bad chunk CRCs and shredded files. Every case ends in a one-line
//! error or a replay of what is sound — never a panic, never a half-written output.

use std::path::Path;
use std::process::Command;

use mfp_core::model::random_model_bytes;

mod common;

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");
const MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn rec(op: u8, body: &[u8]) -> Vec<u8> {
    let mut out = vec![op];
    out.extend((body.len() as u64).to_le_bytes());
    out.extend(body);
    out
}
fn st(s: &str) -> Vec<u8> {
    let mut out = (s.len() as u32).to_le_bytes().to_vec();
    out.extend(s.as_bytes());
    out
}
fn header() -> Vec<u8> {
    rec(0x01, &[st(""), st("hostile")].concat())
}
fn schema(id: u16, name: &str) -> Vec<u8> {
    let data = b"{}";
    let mut b = id.to_le_bytes().to_vec();
    b.extend(st(name));
    b.extend(st("jsonschema"));
    b.extend((data.len() as u32).to_le_bytes());
    b.extend(data);
    rec(0x03, &b)
}
fn channel(id: u16, schema_id: u16, topic: &str) -> Vec<u8> {
    let mut b = id.to_le_bytes().to_vec();
    b.extend(schema_id.to_le_bytes());
    b.extend(st(topic));
    b.extend(st("json"));
    b.extend(0u32.to_le_bytes());
    rec(0x04, &b)
}
fn message(ch: u16, seq: u32, t: u64, data: &[u8]) -> Vec<u8> {
    let mut b = ch.to_le_bytes().to_vec();
    b.extend(seq.to_le_bytes());
    b.extend(t.to_le_bytes());
    b.extend(t.to_le_bytes());
    b.extend(data);
    rec(0x05, &b)
}
fn footer() -> Vec<u8> {
    let mut out = rec(0x0F, &0u32.to_le_bytes());
    out.extend(rec(0x02, &[0u8; 20]));
    out.extend(MAGIC);
    out
}
fn states(t: u64) -> Vec<u8> {
    let x = t as f64 * 1e-9;
    format!(r#"{{"agents": [{{"id": 1, "x": {x}, "y": 0}}, {{"id": 2, "x": 0, "y": {x}}}]}}"#)
        .into_bytes()
}
/// A valid streamed log: 40 ticks of two agents at 10 Hz.
fn good_messages() -> Vec<u8> {
    (0..40u64)
        .flat_map(|k| message(1, k as u32, k * 100_000_000, &states(k * 100_000_000)))
        .collect()
}

fn file(parts: &[Vec<u8>]) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    for p in parts {
        out.extend(p);
    }
    out
}

/// Replay `bytes`; returns (exit code, stdout, stderr, output exists).
fn replay(dir: &Path, name: &str, bytes: &[u8]) -> (Option<i32>, String, String, bool) {
    replay_within(dir, name, bytes, None)
}

/// `replay`, optionally with the process's address space limited to `limit_mib` (`ulimit -v`):
/// an allocation of a claimed size then fails (and aborts) instead of being granted lazily.
fn replay_within(
    dir: &Path,
    name: &str,
    bytes: &[u8],
    limit_mib: Option<u64>,
) -> (Option<i32>, String, String, bool) {
    let model = dir.join("model.safetensors");
    if !model.exists() {
        let mut c = common::reference_config(2, 4, 3, 0.1);
        (c.encoder_size, c.decoder_size) = (8, 8);
        std::fs::write(&model, random_model_bytes(&c, 1).unwrap()).unwrap();
    }
    let input = dir.join(format!("{name}.mcap"));
    std::fs::write(&input, bytes).unwrap();
    let out = dir.join(format!("{name}.out.mcap"));
    let mut cmd = match limit_mib {
        None => Command::new(BIN),
        Some(mib) => {
            let mut c = Command::new("sh");
            c.args([
                "-c",
                &format!("ulimit -v {} && exec \"$0\" \"$@\"", mib * 1024),
                BIN,
            ]);
            c
        }
    };
    let o = cmd
        .args(["replay", &input.display().to_string()])
        .args(["--model", &model.display().to_string()])
        .args(["--out", &out.display().to_string()])
        .output()
        .unwrap();
    let leftovers: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{name}: {leftovers:?}");
    let (so, se) = (
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    );
    assert_ne!(o.status.code(), Some(101), "{name} panicked: {se}");
    if !o.status.success() {
        assert_eq!(se.trim_end().lines().count(), 1, "{name}: {se}");
        assert!(!out.exists(), "{name}: failed but left an output");
    }
    (o.status.code(), so, se, out.exists())
}

#[test]
fn the_hand_built_log_replays() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = file(&[
        header(),
        schema(1, "mfp.AgentStates"),
        channel(1, 1, "/agents"),
        good_messages(),
        footer(),
    ]);
    let (code, so, _, out) = replay(dir.path(), "good", &bytes);
    assert_eq!(code, Some(0), "{so}");
    assert!(out);
}

#[test]
fn huge_record_lengths_stop_reading_without_allocating() {
    let dir = tempfile::tempdir().unwrap();
    for (i, len) in [
        u64::MAX,
        1u64 << 62,
        1u64 << 40,
        (1u64 << 30) + 1,
        1u64 << 29,
    ]
    .into_iter()
    .enumerate()
    {
        let mut huge = vec![0x05u8];
        huge.extend(len.to_le_bytes());
        huge.extend([0u8; 64]);
        let bytes = file(&[
            header(),
            schema(1, "mfp.AgentStates"),
            channel(1, 1, "/agents"),
            good_messages(),
            huge,
        ]);
        let (code, so, _, _) = replay(dir.path(), &format!("huge{i}"), &bytes);
        assert_eq!(code, Some(0), "{len}: {so}");
        assert!(so.contains("reading stopped early"), "{len}: {so}");
    }
}

/// Fuzz finding (`replay_input`): the `mcap` crate reserves whatever a string's u32 length
/// prefix claims before checking that the record holds it (1.9 GB for a 6 kB file), and
/// panics on an attachment too short for its CRC. `mcap_check` bounds every prefixed field by
/// its record before the crate parses it, in the data section, in chunks and in the summary.
#[test]
fn length_prefixes_inside_records_are_bounded_before_parsing() {
    let dir = tempfile::tempdir().unwrap();
    const LIMIT_MIB: u64 = 1024;
    let lying = |claim: u32, s: &str| {
        let mut out = claim.to_le_bytes().to_vec();
        out.extend(s.as_bytes());
        out
    };
    // The control: a sound log replays within the same address-space limit.
    let good = [
        header(),
        schema(1, "mfp.AgentStates"),
        channel(1, 1, "/agents"),
        good_messages(),
    ];
    let (code, so, se, out) = replay_within(
        dir.path(),
        "control",
        &file(&[good.concat(), footer()]),
        Some(LIMIT_MIB),
    );
    assert_eq!(code, Some(0), "{so}{se}");
    assert!(out);

    // Header profile claiming 1.9 GB: nothing is readable.
    let header_lie = rec(0x01, &[lying(1_900_000_000, "ros2"), st("x")].concat());
    let bytes = file(&[header_lie, good[1..].concat(), footer()]);
    let (code, _, se, _) = replay_within(dir.path(), "header", &bytes, Some(LIMIT_MIB));
    assert_eq!(code, Some(1), "{se}");
    assert!(
        se.contains("Header record: profile needs 1900000000 bytes"),
        "{se}"
    );

    // A channel whose topic claims 3.5 GB after 40 good ticks: the sound prefix replays.
    let mut ch = 2u16.to_le_bytes().to_vec();
    ch.extend(1u16.to_le_bytes());
    ch.extend(lying(3_500_000_000, "/x"));
    let bytes = file(&[good.concat(), rec(0x04, &ch), footer()]);
    let (code, so, _, out) = replay_within(dir.path(), "channel", &bytes, Some(LIMIT_MIB));
    assert_eq!(code, Some(0), "{so}");
    assert!(out && so.contains("reading stopped early"), "{so}");

    // An attachment two bytes short of its CRC (the crate slices `len - 4` unchecked).
    let mut att = vec![0u8; 16];
    att.extend(st("a"));
    att.extend(st("b"));
    att.extend(0u64.to_le_bytes());
    att.extend([0u8; 2]);
    let bytes = file(&[good.concat(), rec(0x09, &att), footer()]);
    let (code, so, _, _) = replay_within(dir.path(), "attachment", &bytes, Some(LIMIT_MIB));
    assert_eq!(code, Some(0), "{so}");
    assert!(so.contains("reading stopped early"), "{so}");

    // A summary whose schema name claims 4 GB: the index is dropped, the data streamed.
    let mut data = file(&good);
    data.extend(rec(0x0F, &0u32.to_le_bytes()));
    let summary_start = data.len() as u64;
    let mut sc = 1u16.to_le_bytes().to_vec();
    sc.extend(lying(u32::MAX, "mfp.AgentStates"));
    data.extend(rec(0x03, &sc));
    let mut foot = summary_start.to_le_bytes().to_vec();
    foot.extend([0u8; 12]);
    data.extend(rec(0x02, &foot));
    data.extend(MAGIC);
    let (code, so, se, out) = replay_within(dir.path(), "summary", &data, Some(LIMIT_MIB));
    assert_eq!(code, Some(0), "{so}{se}");
    assert!(out && so.contains("streamed"), "{so}");
}

/// Fuzz finding (`plot_input`): the reader asks for a whole record at once, and a 23-byte file
/// whose record claims 688 MB made it zero-fill 688 MB (resident) before finding the file too
/// short. Reads are now fed in 64 KiB pieces, and a record may be at most 64 × the file size
/// (at least 64 MiB) long; run under a 400 MiB address-space limit.
#[test]
fn a_claimed_record_length_is_not_allocated_before_its_bytes_arrive() {
    let dir = tempfile::tempdir().unwrap();
    const LIMIT_MIB: u64 = 400;
    let good = file(&[
        header(),
        schema(1, "mfp.AgentStates"),
        channel(1, 1, "/agents"),
        good_messages(),
        footer(),
    ]);
    let (code, so, se, _) = replay_within(dir.path(), "control", &good, Some(LIMIT_MIB));
    assert_eq!(code, Some(0), "{so}{se}");
    for (name, claim) in [("688MB", 688_074_798u64), ("60MiB", 60 << 20)] {
        let mut bytes = MAGIC.to_vec();
        bytes.push(0x05);
        bytes.extend(claim.to_le_bytes());
        bytes.extend(b"\":0");
        let (code, _, se, _) = replay_within(dir.path(), name, &bytes, Some(LIMIT_MIB));
        assert_eq!(code, Some(1), "{name}: {se}");
        assert!(se.contains("cannot read any message"), "{name}: {se}");
    }
    // An 8 MiB log (record limit 512 MiB) whose last record claims 500 MB: under the cap the
    // claim is legal, so only the piecewise reads keep it from being allocated. The sound
    // prefix still replays.
    let mut lying = good[..good.len() - footer().len()].to_vec();
    lying.extend(rec(0x80, &vec![0u8; 8 << 20]));
    lying.push(0x05);
    lying.extend(500_000_000u64.to_le_bytes());
    lying.extend([0u8; 30]);
    let (code, so, _, out) = replay_within(dir.path(), "prefix", &lying, Some(LIMIT_MIB));
    assert_eq!(code, Some(0), "{so}");
    assert!(out && so.contains("reading stopped early"), "{so}");
}

#[test]
fn channels_on_missing_or_conflicting_schemas_are_refused_or_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(&str, Vec<Vec<u8>>)> = vec![
        // A channel whose schema was never defined.
        (
            "missing-schema",
            vec![header(), channel(1, 7, "/agents"), good_messages()],
        ),
        // A schema id redefined with another name, then used.
        (
            "schema-conflict",
            vec![
                header(),
                schema(1, "mfp.AgentStates"),
                schema(1, "other.Thing"),
                channel(1, 1, "/agents"),
                good_messages(),
            ],
        ),
        // A channel id redefined onto another schema and topic mid-file.
        (
            "channel-conflict",
            vec![
                header(),
                schema(1, "mfp.AgentStates"),
                schema(2, "other.Thing"),
                channel(1, 1, "/agents"),
                good_messages(),
                channel(1, 2, "/elsewhere"),
                good_messages(),
            ],
        ),
        // Channels referring to each other's ids in a loop of redefinitions.
        (
            "redefinition-cycle",
            vec![
                header(),
                schema(1, "mfp.AgentStates"),
                channel(1, 1, "/a"),
                channel(2, 1, "/b"),
                channel(1, 1, "/b"),
                channel(2, 1, "/a"),
                good_messages(),
            ],
        ),
        // A message on a channel that does not exist.
        (
            "unknown-channel",
            vec![
                header(),
                schema(1, "mfp.AgentStates"),
                channel(1, 1, "/agents"),
                message(9, 0, 0, b"{}"),
                good_messages(),
            ],
        ),
    ];
    for (name, parts) in cases {
        let mut parts = parts;
        parts.push(footer());
        let (code, so, se, _) = replay(dir.path(), name, &file(&parts));
        println!("{name}: {code:?} {so} {se}");
    }
}

#[test]
fn gigantic_messages_are_skipped_or_refused_not_fatal() {
    let dir = tempfile::tempdir().unwrap();
    // 16 MB of one JSON string; 8 MB of deep nesting; 40 000 agents in one message.
    let big_string = format!("{{\"agents\": \"{}\"}}", "x".repeat(16 << 20));
    let deep = format!("{}{}", "[".repeat(4 << 20), "]".repeat(4 << 20));
    let crowd = {
        let agents: Vec<String> = (0..40_000)
            .map(|i| format!(r#"{{"id": {i}, "x": {}, "y": {}}}"#, i % 200, i / 200))
            .collect();
        format!("{{\"agents\": [{}]}}", agents.join(","))
    };
    let mut parts = vec![
        header(),
        schema(1, "mfp.AgentStates"),
        channel(1, 1, "/agents"),
    ];
    parts.push(message(1, 0, 0, big_string.as_bytes()));
    parts.push(message(1, 1, 1, deep.as_bytes()));
    for k in 0..6u64 {
        parts.push(message(
            1,
            2 + k as u32,
            2 + k * 100_000_000,
            crowd.as_bytes(),
        ));
    }
    parts.push(good_messages());
    parts.push(footer());
    let t0 = std::time::Instant::now();
    let (code, so, se, out) = replay(dir.path(), "gigantic", &file(&parts));
    assert_eq!(code, Some(0), "{so} {se}");
    assert!(out);
    assert!(so.contains("skipped") || so.contains("invalid"), "{so}");
    assert!(t0.elapsed().as_secs() < 120, "{:?}", t0.elapsed());
}
