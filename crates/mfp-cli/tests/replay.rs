//! `mfp-cli replay / convert / plot` end to end, on MCAP logs written by a third-party writer
//! (the Python `mcap` package, `tests/make_logs.py`, one committed file per layout), on a slice of
//! the real ETH/UCY data converted by us, and on corrupt inputs.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mfp_core::model::random_model_bytes;
use mfp_core::{Agent, Model, ModelConfig, Rollout, Scene};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");
const LAYOUTS: [&str; 4] = [
    "chunked_lz4",
    "chunked_zstd",
    "unchunked_noindex",
    "no_summary",
];

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

mod common;
use common::{s, tmp_dir};

fn config(dt: f64, hist: usize, fut: usize) -> ModelConfig {
    common::small_config("replay-test", 3, hist, fut, dt)
}

/// A random-weight model file matching the test logs (10 Hz) or ETH/UCY (0.4 s).
fn model_file(dir: &Path, dt: f64, hist: usize, fut: usize) -> String {
    let p = dir.join("model.safetensors");
    std::fs::write(&p, random_model_bytes(&config(dt, hist, fut), 3).unwrap()).unwrap();
    s(&p)
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}
fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// Exit non-zero (not a panic) with exactly one line on stderr.
fn assert_one_line_failure(o: &Output, want: &str) {
    let err = stderr(o);
    assert!(!o.status.success(), "should fail: {}", stdout(o));
    assert_ne!(o.status.code(), Some(101), "panicked: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("mfp-cli: error: "), "{err}");
    assert!(err.contains(want), "`{want}` not in: {err}");
}

fn replay(input: &str, out: &Path, model: &str, extra: &[&str]) -> (Output, Value) {
    let metrics = out.with_extension("metrics.json");
    let mut args = vec![
        "replay",
        input,
        "--out",
        out.to_str().unwrap(),
        "--model",
        model,
        "--metrics-json",
        metrics.to_str().unwrap(),
        "--threads",
        "1",
    ];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "replay failed: {}", stderr(&o));
    let m: Value = serde_json::from_str(&std::fs::read_to_string(&metrics).unwrap()).unwrap();
    (o, m)
}

/// Topic → (schema name, message encoding, messages), read back with the Rust `mcap` reader.
type Topics = BTreeMap<String, (String, String, usize)>;
type Preds = Vec<(u64, Value)>;

fn read_back(path: &Path) -> (Topics, Preds) {
    let mut topics = BTreeMap::new();
    let mut preds = Vec::new();
    let reader = mcap::io::MessageReader::new(BufReader::new(File::open(path).unwrap()));
    for m in reader {
        let m = m.expect("output reads cleanly");
        let schema = m
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        let e = topics.entry(m.channel.topic.clone()).or_insert((
            schema,
            m.channel.message_encoding.clone(),
            0,
        ));
        e.2 += 1;
        if m.channel.topic == "/mfp/predictions" {
            preds.push((m.log_time, serde_json::from_slice(&m.data).unwrap()));
        }
        if m.channel.topic == "/mfp/scene" {
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            assert!(v["entities"].is_array() && v["deletions"].is_array());
        }
    }
    // The summary must be there and agree.
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("output has a summary");
    let total: u64 = summary.stats.unwrap().message_count;
    assert_eq!(total as usize, topics.values().map(|t| t.2).sum::<usize>());
    (topics, preds)
}

/// A python3 with the `mcap` package, if any.
fn python_with_mcap() -> Option<String> {
    let mut candidates = vec![];
    if let Ok(p) = std::env::var("MFP_TEST_PYTHON") {
        candidates.push(p);
    }
    candidates.push("python3".into());
    candidates.into_iter().find(|p| {
        Command::new(p)
            .args(["-c", "import mcap.reader"])
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

const PY_READ: &str = r#"
import json, sys
from mcap.reader import make_reader
counts, preds = {}, 0
with open(sys.argv[1], "rb") as f:
    r = make_reader(f)
    for schema, channel, message in r.iter_messages():
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        if channel.topic == "/mfp/predictions":
            d = json.loads(message.data)
            assert d["time_ns"] == message.log_time
            preds += len(d["agents"])
    s = r.get_summary()
    schemas = {c.topic: s.schemas[c.schema_id].name for c in s.channels.values()}
    # Our messages against the shipped JSON schemas, where jsonschema is installed.
    validated = 0
    try:
        import jsonschema, os
        docs = {n: json.load(open(os.path.join(sys.argv[2], n + ".json")))
                for n in ["mfp.Predictions", "foxglove.SceneUpdate", "mfp.AgentStates"]}
        f.seek(0)
        for schema, channel, message in make_reader(f).iter_messages():
            if schema.name in docs and validated < 60:
                jsonschema.validate(json.loads(message.data), docs[schema.name])
                validated += 1
    except ImportError:
        validated = -1
print(json.dumps({"counts": counts, "agent_predictions": preds, "schemas": schemas, "validated": validated}))
"#;

#[test]
fn every_layout_of_a_third_party_log_replays_to_the_same_valid_output() {
    let dir = tmp_dir("layouts");
    let model = model_file(&dir, 0.1, 4, 6);
    let python = python_with_mcap();
    if python.is_none() {
        println!("SKIPPED: Python reader check (no python3 with the `mcap` package; set MFP_TEST_PYTHON)");
        eprintln!("SKIPPED: Python reader check (no python3 with the `mcap` package; set MFP_TEST_PYTHON)");
    }
    let mut reference: Option<Vec<(u64, Value)>> = None;
    for layout in LAYOUTS {
        let input = data(&format!("{layout}.mcap"));
        let out = dir.join(format!("{layout}.mfp.mcap"));
        let (o, m) = replay(&s(&input), &out, &model, &[]);
        let text = stdout(&o);
        assert!(
            text.contains("scoring:") && text.contains("ADE (m)"),
            "{text}"
        );
        let expect_layout = if layout.starts_with("chunked") {
            "indexed"
        } else {
            "streamed"
        };
        assert_eq!(m["layout"], expect_layout, "{layout}");
        assert_eq!(m["skipped"], serde_json::json!({}), "{layout}");
        assert_eq!(m["agents"], 4);
        assert!(m["metrics"]["scored"].as_u64().unwrap() > 10, "{m}");
        let (topics, preds) = read_back(&out);
        // Input channels copied through with their schemas; ours added.
        assert_eq!(topics["/tracks"].0, "mfp.AgentStates");
        assert_eq!(
            topics["/tracks"].2 as u64,
            m["agent_messages"].as_u64().unwrap()
        );
        assert_eq!(topics["/weather"].0, "acme.Weather");
        assert_eq!(topics["/mfp/predictions"].0, "mfp.Predictions");
        assert_eq!(
            topics["/mfp/scene"],
            ("foxglove.SceneUpdate".into(), "json".into(), preds.len())
        );
        assert_eq!(preds.len() as u64, m["predicted_ticks"].as_u64().unwrap());
        let agents: u64 = preds
            .iter()
            .map(|p| p.1["agents"].as_array().unwrap().len() as u64)
            .sum();
        assert_eq!(agents, m["predictions"].as_u64().unwrap());
        // Ticks are multiples of dt on the log's clock.
        for (t, p) in &preds {
            assert_eq!(*t % 100_000_000, 0);
            assert_eq!(p["time_ns"].as_u64(), Some(*t));
            assert_eq!(p["model"]["name"], "replay-test");
        }
        match &reference {
            None => reference = Some(preds),
            Some(r) => assert_eq!(r, &preds, "{layout} predicts differently"),
        }
        if let Some(py) = &python {
            let schemas = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../schemas");
            let o = Command::new(py)
                .args(["-c", PY_READ, &s(&out), &s(&schemas)])
                .output()
                .unwrap();
            assert!(o.status.success(), "python reader: {}", stderr(&o));
            let v: Value = serde_json::from_slice(&o.stdout).unwrap();
            assert_eq!(
                v["counts"]["/mfp/predictions"].as_u64(),
                m["predicted_ticks"].as_u64()
            );
            assert_eq!(v["agent_predictions"].as_u64(), m["predictions"].as_u64());
            assert_eq!(v["schemas"]["/mfp/scene"], "foxglove.SceneUpdate");
            match v["validated"].as_i64() {
                Some(-1) => {
                    println!("SKIPPED: JSON schema validation (no `jsonschema` Python package)")
                }
                n => assert!(n.unwrap() > 0, "{v}"),
            }
        }
    }
}

#[test]
fn predictions_in_the_log_are_the_engines_on_the_resampled_histories() {
    let dir = tmp_dir("engine");
    let model_path = model_file(&dir, 0.1, 4, 6);
    let model = Model::load(&model_path).unwrap();
    let out = dir.join("o.mcap");
    replay(&s(&data("chunked_zstd.mcap")), &out, &model_path, &[]);
    let (_, preds) = read_back(&out);
    let (_, p) = preds
        .iter()
        .max_by_key(|p| p.1["agents"].as_array().unwrap().len())
        .unwrap();
    let agents = p["agents"].as_array().unwrap();
    assert!(agents.len() >= 3);
    let scene = Scene::new(
        agents
            .iter()
            .map(|a| {
                let h: Vec<[f64; 2]> = a["history"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|q| [q[0].as_f64().unwrap(), q[1].as_f64().unwrap()])
                    .collect();
                let mut ag = Agent::new(&h);
                if a["id"] == 7 {
                    ag = ag.with_heading(0.3f64.atan2(1.2));
                }
                ag
            })
            .collect(),
    );
    let pred = model.predict(&scene, Rollout::Interactive).unwrap();
    for (n, a) in agents.iter().enumerate() {
        for k in 0..3 {
            assert!((a["mode_probs"][k].as_f64().unwrap() - pred.mode_prob(n, k)).abs() < 1e-5);
            for t in 0..6 {
                let m = pred.mean(n, k, t);
                let got = &a["modes"][k]["mean"][t];
                assert!((got[0].as_f64().unwrap() - m.x).abs() < 1e-4, "{n} {k} {t}");
                assert!((got[1].as_f64().unwrap() - m.y).abs() < 1e-4);
            }
        }
    }
    // Agent 7 moves at constant velocity: its resampled history lies exactly on its line.
    let a7 = agents.iter().find(|a| a["id"] == 7).unwrap();
    let tick = p["time_ns"].as_u64().unwrap();
    for (j, q) in a7["history"].as_array().unwrap().iter().enumerate() {
        let t = (tick - 1_700_000_000_000_000_000) as f64 * 1e-9 - (3 - j) as f64 * 0.1;
        assert!(
            (q[0].as_f64().unwrap() - (1.0 + 1.2 * t)).abs() < 1e-5,
            "{q} at {t}"
        );
        assert!((q[1].as_f64().unwrap() - (-4.0 + 0.3 * t)).abs() < 1e-5);
    }
}

#[test]
fn every_pad_and_independent_change_what_is_predicted() {
    let dir = tmp_dir("flags");
    let model = model_file(&dir, 0.1, 4, 6);
    let input = s(&data("chunked_lz4.mcap"));
    let (_, base) = replay(&input, &dir.join("a.mcap"), &model, &[]);
    let (_, every) = replay(&input, &dir.join("b.mcap"), &model, &["--every", "2"]);
    let (_, pad) = replay(&input, &dir.join("c.mcap"), &model, &["--pad"]);
    let (_, ind) = replay(
        &input,
        &dir.join("d.mcap"),
        &model,
        &["--rollout", "independent"],
    );
    let pt = |m: &Value| m["predicted_ticks"].as_u64().unwrap();
    let np = |m: &Value| m["predictions"].as_u64().unwrap();
    let ticks = |f: &str| -> Vec<u64> {
        read_back(&dir.join(f))
            .1
            .iter()
            .map(|p| p.0 / 100_000_000)
            .collect()
    };
    let even: Vec<u64> = ticks("a.mcap").into_iter().filter(|t| t % 2 == 0).collect();
    assert_eq!(ticks("b.mcap"), even);
    assert_eq!(pt(&every), even.len() as u64);
    assert!(pt(&base) > 40, "{base}");
    assert!(np(&pad) > np(&base));
    assert!(base["agent_ticks_short_history"].as_u64().unwrap() > 0);
    assert_eq!(pad["agent_ticks_short_history"], 0);
    assert_eq!(ind["rollout"], "independent");
    assert_eq!(np(&ind), np(&base));
    // Default output path: beside the input, `<stem>.mfp.mcap`.
    let copy = dir.join("log.mcap");
    std::fs::copy(&input, &copy).unwrap();
    let o = run(&["replay", &s(&copy), "--model", &model]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join("log.mfp.mcap").is_file());
}

#[test]
fn messy_messages_are_skipped_and_counted_by_kind() {
    let dir = tmp_dir("messy");
    let model = model_file(&dir, 0.1, 4, 6);
    let (o, m) = replay(&s(&data("messy.mcap")), &dir.join("o.mcap"), &model, &[]);
    let sk = &m["skipped"];
    assert_eq!(sk["message: invalid JSON"], 1, "{sk}");
    assert_eq!(
        sk["message: JSON is not an mfp.AgentStates message"], 1,
        "{sk}"
    );
    assert_eq!(sk["agent state: position missing or not finite"], 1, "{sk}");
    assert_eq!(sk["agent state: time goes backwards"], 1, "{sk}");
    assert!(
        stdout(&o).contains("skipped: agent state"),
        "{}",
        stdout(&o)
    );
    assert!(m["metrics"]["scored"].as_u64().unwrap() > 10);
    read_back(&dir.join("o.mcap"));
}

fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

#[test]
fn corrupt_files_keep_what_is_safe_and_never_leave_half_outputs() {
    let dir = tmp_dir("corrupt");
    let model = model_file(&dir, 0.1, 4, 6);
    for layout in LAYOUTS {
        let bytes = std::fs::read(data(&format!("{layout}.mcap"))).unwrap();
        // Truncated in the middle: what came before is replayed, and the run says so.
        let cut = dir.join(format!("{layout}-cut.mcap"));
        std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
        let out = dir.join(format!("{layout}-cut.mfp.mcap"));
        let o = run(&["replay", &s(&cut), "--model", &model, "--out", &s(&out)]);
        assert!(o.status.success(), "{layout}: {}", stderr(&o));
        assert!(
            stdout(&o).contains("reading stopped early"),
            "{layout}: {}",
            stdout(&o)
        );
        read_back(&out);
        // A flipped byte in the data section: either a clean stop (CRC or decompression) or
        // a bad message, never a panic.
        let mut bad = bytes.clone();
        let at = bytes.len() / 3;
        bad[at] ^= 0x5a;
        let badp = dir.join(format!("{layout}-bad.mcap"));
        std::fs::write(&badp, &bad).unwrap();
        let out = dir.join(format!("{layout}-bad.mfp.mcap"));
        let o = run(&["replay", &s(&badp), "--model", &model, "--out", &s(&out)]);
        assert_ne!(o.status.code(), Some(101), "{layout}: {}", stderr(&o));
        if o.status.success() {
            read_back(&out);
        } else {
            assert_one_line_failure(&o, "");
            assert!(!out.exists());
        }
    }
    // A bad CRC in one chunk of an indexed file: that chunk is left out, the rest replayed.
    for layout in ["chunked_lz4", "chunked_zstd"] {
        let bytes = std::fs::read(data(&format!("{layout}.mcap"))).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() >= 3, "{layout}");
        let at = summary.chunk_indexes[1].compressed_data_offset().unwrap() as usize + 20;
        let mut bad = bytes.clone();
        bad[at] ^= 0x01;
        let p = dir.join(format!("{layout}-crc.mcap"));
        std::fs::write(&p, &bad).unwrap();
        let out = dir.join(format!("{layout}-crc.mfp.mcap"));
        let (_, m) = replay(&s(&p), &out, &model, &[]);
        assert_eq!(
            m["skipped"]["input: corrupt chunk (CRC or decompression), left out"], 1,
            "{layout}: {}",
            m["skipped"]
        );
        assert!(m["agent_messages"].as_u64().unwrap() < 62);
        assert!(m["predictions"].as_u64().unwrap() > 0);
        read_back(&out);
    }
    // Nothing readable: one line, no output.
    let bytes = std::fs::read(data("chunked_zstd.mcap")).unwrap();
    for (name, content) in [
        ("empty.mcap", Vec::new()),
        ("magic-only.mcap", bytes[..8].to_vec()),
        ("text.mcap", b"hello, not an mcap".to_vec()),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, &content).unwrap();
        let out = dir.join(format!("{name}.out.mcap"));
        let o = run(&["replay", &s(&p), "--model", &model, "--out", &s(&out)]);
        assert_one_line_failure(&o, name);
        assert!(!out.exists(), "{name}");
    }
    // A file whose chunks are all bad CRCs is not half-written either.
    let mut bad = bytes.clone();
    for i in (200..bytes.len() - 400).step_by(97) {
        bad[i] ^= 0xff;
    }
    let p = dir.join("shredded.mcap");
    std::fs::write(&p, &bad).unwrap();
    let o = run(&[
        "replay",
        &s(&p),
        "--model",
        &model,
        "--out",
        &s(&dir.join("shredded.out.mcap")),
    ]);
    assert_ne!(o.status.code(), Some(101), "{}", stderr(&o));
    assert!(leftovers(&dir).is_empty(), "{:?}", leftovers(&dir));
}

#[test]
fn unknown_schemas_missing_inputs_and_models_fail_with_one_line() {
    let dir = tmp_dir("fail");
    let model = model_file(&dir, 0.1, 4, 6);
    let input = s(&data("chunked_zstd.mcap"));
    // Only an unknown schema on the named topic: read, nothing predicted, counted.
    let (_, m) = replay(
        &input,
        &dir.join("w.mcap"),
        &model,
        &["--topic", "/weather"],
    );
    assert_eq!(m["predictions"], 0);
    assert!(
        m["skipped"]["message: JSON is not an mfp.AgentStates message"]
            .as_u64()
            .unwrap()
            > 0
    );
    let o = run(&[
        "replay",
        &input,
        "--model",
        &model,
        "--topic",
        "/nope",
        "--out",
        &s(&dir.join("n.mcap")),
    ]);
    assert_one_line_failure(&o, "no JSON messages on topic `/nope`");
    assert!(!dir.join("n.mcap").exists());
    // A log without any agent-state channel.
    let only_weather = dir.join("weather.mcap");
    {
        let file = std::io::BufWriter::new(File::create(&only_weather).unwrap());
        let mut w = mcap::Writer::new(file).unwrap();
        let sid = w.add_schema("acme.Weather", "jsonschema", b"{}").unwrap();
        let cid = w
            .add_channel(sid, "/weather", "json", &BTreeMap::new())
            .unwrap();
        for i in 0..5u64 {
            let header = mcap::records::MessageHeader {
                channel_id: cid,
                sequence: i as u32,
                log_time: i * 1_000_000,
                publish_time: 0,
            };
            w.write_to_known_channel(&header, br#"{"rain": 1}"#)
                .unwrap();
        }
        w.finish().unwrap();
    }
    let o = run(&[
        "replay",
        &s(&only_weather),
        "--model",
        &model,
        "--out",
        &s(&dir.join("ow.mcap")),
    ]);
    assert_one_line_failure(
        &o,
        "no channel with schema `mfp.AgentStates` (topics: /weather (acme.Weather))",
    );
    assert!(!dir.join("ow.mcap").exists());
    let o = run(&["replay", &s(&dir.join("missing.mcap")), "--model", &model]);
    assert_one_line_failure(&o, "missing.mcap: cannot read");
    let o = run(&[
        "replay",
        &input,
        "--model",
        &s(&dir.join("nomodel.safetensors")),
        "--out",
        &s(&dir.join("x.mcap")),
    ]);
    assert_one_line_failure(&o, "nomodel.safetensors");
    let o = run(&["replay", &input, "--model", &model, "--out", &input]);
    assert_one_line_failure(&o, "overwrite the input");
    let o = run(&[
        "replay",
        &input,
        "--model",
        &model,
        "--every",
        "0",
        "--out",
        &s(&dir.join("e.mcap")),
    ]);
    assert_one_line_failure(&o, "--every");
    let bundled = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/default.safetensors");
    if !bundled.exists() {
        let o = run(&["replay", &input, "--out", &s(&dir.join("d.mcap"))]);
        assert_one_line_failure(&o, "no default model is bundled");
    }
    assert!(leftovers(&dir).is_empty());
}

fn eth_slice() -> Option<String> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/eth_ucy/all_data/biwi_hotel.txt");
    std::fs::read_to_string(p).ok()
}

#[test]
#[cfg_attr(
    not(mfp_shared_eth_ucy),
    ignore = "needs the ETH/UCY data in ../shared/data/eth_ucy (README: Data)"
)]
fn a_converted_slice_of_real_eth_ucy_data_replays_and_scores() {
    let Some(text) = eth_slice() else {
        println!("SKIPPED: ETH/UCY data not found in ../shared/data/eth_ucy");
        eprintln!("SKIPPED: ETH/UCY data not found in ../shared/data/eth_ucy");
        return;
    };
    let dir = tmp_dir("eth");
    // The first ~120 s of BIWI HOTEL.
    let first = text
        .lines()
        .next()
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse::<f64>()
        .unwrap();
    let slice: String = text
        .lines()
        .filter(|l| {
            l.split_whitespace()
                .next()
                .and_then(|f| f.parse::<f64>().ok())
                .is_some_and(|f| f < first + 3000.0)
        })
        .map(|l| format!("{l}\n"))
        .collect();
    let src = dir.join("hotel.txt");
    std::fs::write(&src, slice).unwrap();
    let log = dir.join("hotel.mcap");
    let o = run(&[
        "convert",
        "--format",
        "eth-ucy",
        &s(&src),
        "--out",
        &s(&log),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("frames"), "{}", stdout(&o));
    let model = model_file(&dir, 0.4, 8, 12);
    let out = dir.join("hotel.mfp.mcap");
    let (o, m) = replay(&s(&log), &out, &model, &[]);
    println!("{}", stdout(&o));
    let sc = &m["metrics"];
    assert!(sc["scored"].as_u64().unwrap() > 50, "{sc}");
    // Constant velocity on pedestrians over 4.8 s: under a metre on average.
    let cv_ade = sc["cv"]["ade"].as_f64().unwrap();
    assert!(cv_ade > 0.05 && cv_ade < 1.0, "{cv_ade}");
    assert!(sc["mfp"]["nll"].as_f64().unwrap().is_finite());
    assert_eq!(sc["nll_at"].as_array().unwrap().len(), 4);
    assert!(sc["mfp"]["min_ade"].as_f64().unwrap() <= sc["mfp"]["ade"].as_f64().unwrap());
    // Ticks every 0.4 s from the log's clock.
    let (_, preds) = read_back(&out);
    assert!(preds.iter().all(|(t, _)| t % 400_000_000 == 0));
    // And a picture of one tick.
    let png = dir.join("frame.png");
    let o = run(&["plot", &s(&out), "--out", &s(&png), "--time", "60"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(bytes.len() > 5_000);
}

#[test]
fn ngsim_and_argoverse_csvs_convert_to_replayable_logs() {
    let dir = tmp_dir("convert");
    let mut ngsim = String::from("Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,Global_Y,v_Length,v_Width,v_Class\n");
    let mut argo = String::from("track_id,timestep,position_x,position_y,heading,object_type\n");
    for f in 0..60u64 {
        for v in 1..4u64 {
            let y_ft = 100.0 * v as f64 + 40.0 * f as f64 * 0.1;
            ngsim.push_str(&format!(
                "{v},{f},60,{},{},{y_ft},0,0,15,6,2\n",
                1_118_846_980_200 + 100 * f,
                12.0 * v as f64
            ));
            argo.push_str(&format!(
                "veh-{v},{f},{},{},0.0,vehicle\n",
                1.5 * f as f64 * 0.1,
                3.5 * v as f64
            ));
        }
    }
    let model = model_file(&dir, 0.1, 4, 6);
    for (fmt, text) in [("ngsim", ngsim), ("argoverse", argo)] {
        let src = dir.join(format!("{fmt}.csv"));
        std::fs::write(&src, text).unwrap();
        let log = dir.join(format!("{fmt}.mcap"));
        let o = run(&["convert", "--format", fmt, &s(&src), "--out", &s(&log)]);
        assert!(o.status.success(), "{fmt}: {}", stderr(&o));
        let (_, m) = replay(&s(&log), &dir.join(format!("{fmt}.mfp.mcap")), &model, &[]);
        assert_eq!(m["agents"], 3, "{fmt}");
        // Straight lines at constant speed: the CV baseline is exact.
        assert!(
            m["metrics"]["cv"]["ade"].as_f64().unwrap() < 1e-6,
            "{fmt}: {}",
            m["metrics"]
        );
    }
    let o = run(&[
        "convert",
        "--format",
        "argoverse",
        &s(&dir.join("ngsim.csv")),
        "--out",
        &s(&dir.join("x.mcap")),
    ]);
    assert_one_line_failure(&o, "no `track_id` column");
    assert!(!dir.join("x.mcap").exists());
}
