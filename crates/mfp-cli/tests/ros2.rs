//! ROS 2 (CDR) in and out: the message layouts against fixtures written by a third-party CDR
//! implementation (rosbags, `tests/ros2/make_cdr_fixtures.py`), `convert --to ros2` replayed
//! end to end with its `PredictedObjects` output read back, and hostile bags (truncated
//! messages, lying lengths, wrong or unknown schema texts) counted, never a panic.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mfp_cli::ros2::cdr::{self, Endian};
use mfp_cli::ros2::msg::{PredictedObjects, TrackedObjects};
use mfp_cli::ros2::{autoware, schema};
use mfp_core::model::random_model_bytes;
use serde_json::Value;

mod common;
use common::{s, tmp_dir};

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/ros2")
        .join(name)
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn ok(o: &Output) -> String {
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "failed: {err}\n{out}");
    out
}

/// Decode each byte order of a fixture, compare every field (by name, as JSON) with what the
/// third-party writer put in, and re-encode to the same bytes.
fn fixture_round_trip<T>(stem: &str)
where
    T: serde::de::DeserializeOwned + serde::Serialize + PartialEq + std::fmt::Debug,
{
    let want: Value =
        serde_json::from_str(&std::fs::read_to_string(data(&format!("{stem}.json"))).unwrap())
            .unwrap();
    for (tag, endian) in [("le", Endian::Little), ("be", Endian::Big)] {
        let bytes = std::fs::read(data(&format!("{stem}.{tag}.cdr"))).unwrap();
        let msg: T = cdr::decode(&bytes).unwrap_or_else(|e| panic!("{stem}.{tag}: {e}"));
        let got = serde_json::to_value(&msg).unwrap();
        assert_eq!(got, want, "{stem}.{tag}: fields differ");
        assert_eq!(
            cdr::encode(&msg, endian).unwrap(),
            bytes,
            "{stem}.{tag}: re-encoded bytes differ"
        );
        // Every truncation is an error, never a panic.
        for cut in (0..bytes.len()).step_by(7) {
            assert!(
                cdr::decode::<T>(&bytes[..cut]).is_err(),
                "{stem}.{tag} cut at {cut}"
            );
        }
    }
}

#[test]
fn tracked_objects_match_a_third_party_encoder_field_by_field() {
    fixture_round_trip::<TrackedObjects>("tracked_objects");
}

#[test]
fn predicted_objects_match_a_third_party_encoder_field_by_field() {
    fixture_round_trip::<PredictedObjects>("predicted_objects");
}

#[test]
fn tracked_objects_become_agent_records() {
    let bytes = std::fs::read(data("tracked_objects.le.cdr")).unwrap();
    let msg: TrackedObjects = cdr::decode(&bytes).unwrap();
    let recs: Vec<_> = msg.objects.iter().map(|o| autoware::tracked(o).0).collect();
    // Object 0: CAR then PEDESTRIAN with a higher probability, orientation AVAILABLE.
    assert_eq!(recs[0].id, "0102030405060708090a0b0c0d0e0f10");
    assert_eq!(recs[0].kind, "pedestrian");
    let p = msg.objects[0].kinematics.pose_with_covariance.pose;
    assert_eq!((recs[0].x, recs[0].y), (p.position.x, p.position.y));
    assert_eq!(recs[0].heading, p.orientation.yaw());
    assert!(recs[0].heading.is_some());
    // Object 1: BICYCLE, SIGN_UNKNOWN orientation → no heading; object 2: no class → vehicle.
    assert_eq!((recs[1].kind, recs[1].heading), ("cyclist", None));
    assert_eq!((recs[2].kind, recs[2].heading), ("vehicle", None));
}

/// A small model at 10 Hz: 4 history steps, 6 future steps, 3 modes.
fn model(dir: &Path) -> String {
    let cfg = common::small_config("ros2-test", 3, 4, 6, 0.1);
    let p = dir.join("model.safetensors");
    std::fs::write(&p, random_model_bytes(&cfg, 5).unwrap()).unwrap();
    s(&p)
}

/// Three agents along straight lines at 10 Hz for 4 s, as Argoverse-style CSV.
fn csv(dir: &Path) -> String {
    let mut text = String::from("track_id,timestep,position_x,position_y,heading,object_type\n");
    for t in 0..40 {
        let t_ = t as f64 * 0.1;
        text += &format!("7,{t},{},0.0,0.0,vehicle\n", 10.0 * t_);
        text += &format!("ped-3,{t},2.0,{},1.5707963,pedestrian\n", 1.2 * t_);
        text += &format!("c9,{t},{},{},,cyclist\n", -3.0 * t_, 5.0 + 3.0 * t_);
    }
    let p = dir.join("agents.csv");
    std::fs::write(&p, text).unwrap();
    s(&p)
}

/// The messages of `topic` in an MCAP file.
fn messages(path: &Path, topic: &str) -> Vec<(mcap::Channel<'static>, Vec<u8>)> {
    let mut out = Vec::new();
    for m in mfp_cli::mcap_in::McapInput::open(&s(path)).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == topic {
            out.push(((*m.channel).clone(), m.data));
        }
    }
    out
}

fn replay(input: &Path, model: &str, out: &Path, extra: &[&str]) -> Value {
    let metrics = out.with_extension("metrics.json");
    let mut args = vec!["replay", input.to_str().unwrap(), "--model", model];
    args.extend(["--out", out.to_str().unwrap()]);
    args.extend(["--metrics-json", metrics.to_str().unwrap()]);
    args.extend(extra);
    let text = ok(&run(&args));
    assert!(text.contains("ROS 2"), "{text}");
    serde_json::from_str(&std::fs::read_to_string(metrics).unwrap()).unwrap()
}

#[test]
fn a_converted_dataset_replays_through_the_ros2_path() {
    let dir = tmp_dir("ros2-e2e");
    let model = model(&dir);
    let bag = dir.join("agents_ros2.mcap");
    let o = run(&[
        "convert",
        "--format",
        "argoverse",
        &csv(&dir),
        "--to",
        "ros2",
        "--topic",
        "/objects",
        "--out",
        &s(&bag),
    ]);
    assert!(ok(&o).contains("40 frames, 120 agent states, 3 agents"));
    let msgs = messages(&bag, "/objects");
    assert_eq!(msgs.len(), 40);
    let (ch, _) = &msgs[0];
    let sch = ch.schema.as_ref().unwrap();
    assert_eq!(
        (sch.name.as_str(), sch.encoding.as_str()),
        (schema::TRACKED_OBJECTS, "ros2msg")
    );
    assert_eq!(ch.message_encoding, "cdr");
    assert!(ch.metadata.contains_key("offered_qos_profiles"));

    let out = dir.join("out.mcap");
    let m = replay(&bag, &model, &out, &[]);
    assert_eq!(m["agents"], 3);
    assert!(m["predictions"].as_u64().unwrap() > 50, "{m}");
    assert_eq!(m["ros2"]["recognised_channels"]["/objects"]["messages"], 40);
    assert_eq!(
        m["ros2"]["recognised_channels"]["/objects"]["undecodable"],
        0
    );
    assert_eq!(m["ros2"]["output"]["messages"], m["predicted_ticks"]);
    assert_eq!(m["ros2"]["output"]["objects"], m["predictions"]);

    // The output: input ids, classes and shapes; K paths of 1 + 6 poses; confidences sum to 1.
    let input: TrackedObjects = cdr::decode(&msgs[10].1).unwrap();
    let by_id: BTreeMap<_, _> = input
        .objects
        .iter()
        .map(|o| (o.object_id.uuid, o))
        .collect();
    let preds = messages(&out, "/mfp/predicted_objects");
    assert_eq!(preds.len() as u64, m["predicted_ticks"].as_u64().unwrap());
    let (ch, _) = &preds[0];
    let sch = ch.schema.as_ref().unwrap();
    assert_eq!(sch.name, schema::PREDICTED_OBJECTS);
    assert_eq!(
        std::str::from_utf8(&sch.data).unwrap(),
        schema::concatenated(schema::PREDICTED_OBJECTS)
    );
    let jsons = messages(&out, "/mfp/predictions");
    assert_eq!(jsons.len(), preds.len(), "the JSON companion stays");
    for (_, bytes) in &preds {
        let p: PredictedObjects = cdr::decode(bytes).unwrap();
        assert_eq!(p.header.frame_id, "map");
        assert_eq!(p.objects.len(), 3);
        for o in &p.objects {
            let src = by_id[&o.object_id.uuid];
            assert_eq!(o.classification, src.classification);
            assert_eq!(o.shape, src.shape);
            let k = &o.kinematics;
            assert_eq!(k.predicted_paths.len(), 3);
            let sum: f32 = k.predicted_paths.iter().map(|p| p.confidence).sum();
            assert!((sum - 1.0).abs() < 1e-5, "confidences sum to {sum}");
            for path in &k.predicted_paths {
                assert_eq!(path.path.len(), 7);
                assert_eq!(path.time_step, autoware::ros_duration(0.1));
                assert_eq!(path.path[0], k.initial_pose_with_covariance.pose);
                for w in path.path.windows(2) {
                    let (dx, dy) = (
                        w[1].position.x - w[0].position.x,
                        w[1].position.y - w[0].position.y,
                    );
                    if dx.hypot(dy) > 1e-3 {
                        let yaw = w[1].orientation.yaw().unwrap();
                        let err = (yaw - dy.atan2(dx) + std::f64::consts::PI)
                            .rem_euclid(std::f64::consts::TAU)
                            - std::f64::consts::PI;
                        assert!(err.abs() < 1e-9, "yaw along travel");
                    }
                }
            }
        }
    }
    // The same agents through the JSON path: identical scores.
    let json_log = dir.join("agents.mcap");
    ok(&run(&[
        "convert",
        "--format",
        "argoverse",
        &csv(&dir),
        "--out",
        &s(&json_log),
    ]));
    let metrics = dir.join("json.metrics.json");
    ok(&run(&[
        "replay",
        &s(&json_log),
        "--model",
        &model,
        "--out",
        &s(&dir.join("json.mcap")),
        "--metrics-json",
        &s(&metrics),
    ]));
    let j: Value = serde_json::from_str(&std::fs::read_to_string(metrics).unwrap()).unwrap();
    assert!(j.get("ros2").is_none());
    assert_eq!(j["predictions"], m["predictions"]);
    let (a, b) = (&j["metrics"]["mfp"]["ade"], &m["metrics"]["mfp"]["ade"]);
    assert!(
        (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() < 1e-6,
        "{a} vs {b}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A bag with the given channels: (topic, schema name, schema text, messages at 10 Hz).
fn bag(path: &Path, channels: &[(&str, &str, &str, Vec<Vec<u8>>)]) {
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(File::create(path).unwrap()))
        .unwrap();
    let mut ids = Vec::new();
    for (topic, name, text, _) in channels {
        let sid = w.add_schema(name, "ros2msg", text.as_bytes()).unwrap();
        ids.push(w.add_channel(sid, topic, "cdr", &BTreeMap::new()).unwrap());
    }
    let longest = channels.iter().map(|c| c.3.len()).max().unwrap_or(0);
    for i in 0..longest {
        for (c, id) in channels.iter().zip(&ids) {
            if let Some(data) = c.3.get(i) {
                let header = mcap::records::MessageHeader {
                    channel_id: *id,
                    sequence: i as u32,
                    log_time: 1_000_000_000 + i as u64 * 100_000_000,
                    publish_time: 0,
                };
                w.write_to_known_channel(&header, data).unwrap();
            }
        }
    }
    w.finish().unwrap();
}

/// 30 frames of two agents moving along x, stamped 0 (log time used).
fn good_messages() -> Vec<Vec<u8>> {
    (0..30)
        .map(|i| {
            let objects = ["1", "2"]
                .iter()
                .enumerate()
                .map(|(a, id)| {
                    autoware::tracked_object(
                        id,
                        i as f64 * (1.0 + a as f64),
                        3.0 * a as f64,
                        None,
                        None,
                    )
                })
                .collect();
            let msg = TrackedObjects {
                header: Default::default(),
                objects,
            };
            cdr::encode(
                &msg,
                if i % 2 == 0 {
                    Endian::Little
                } else {
                    Endian::Big
                },
            )
            .unwrap()
        })
        .collect()
}

#[test]
fn hostile_bags_are_counted_never_a_panic() {
    let dir = tmp_dir("ros2-hostile");
    let model = model(&dir);
    let good = good_messages();
    let text = schema::concatenated(schema::TRACKED_OBJECTS);
    let mut bad = Vec::new();
    // Truncated halfway; a sequence length of 2^32 - 1 objects; a string of 4 GiB; a foreign
    // encapsulation; an empty payload.
    bad.push(good[0][..good[0].len() / 2].to_vec());
    let mut lying = good[0].clone();
    lying[20..24].copy_from_slice(&u32::MAX.to_le_bytes());
    bad.push(lying);
    let mut long_string = good[0].clone();
    long_string[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    bad.push(long_string);
    let mut xcdr2 = good[0].clone();
    xcdr2[1] = 0x07;
    bad.push(xcdr2);
    bad.push(Vec::new());
    let unknown_layout = text.replace("bool is_stationary\n", "");
    let p = dir.join("hostile.mcap");
    bag(
        &p,
        &[
            ("/objects", schema::TRACKED_OBJECTS, &text, good.clone()),
            ("/bad", schema::TRACKED_OBJECTS, &text, bad),
            (
                "/wrong_text",
                schema::TRACKED_OBJECTS,
                "int32 x\nstring y\n",
                good[..3].to_vec(),
            ),
            (
                "/old_layout",
                schema::TRACKED_OBJECTS,
                &unknown_layout,
                good[..4].to_vec(),
            ),
            (
                "/tf",
                "tf2_msgs/msg/TFMessage",
                "geometry_msgs/TransformStamped[] transforms\n",
                vec![vec![0, 1, 0, 0]],
            ),
        ],
    );
    let m = replay(&p, &model, &dir.join("out.mcap"), &[]);
    assert_eq!(m["agents"], 2);
    assert!(m["predictions"].as_u64().unwrap() > 0);
    let sk = &m["skipped"];
    assert_eq!(
        sk["message: CDR truncated, or a length prefix past its end"], 3,
        "{sk}"
    );
    assert_eq!(
        sk["message: CDR encapsulation other than plain CDR"], 1,
        "{sk}"
    );
    assert_eq!(
        sk["message: CDR shorter than its encapsulation header"], 1,
        "{sk}"
    );
    assert_eq!(
        sk["message: ROS 2 channel not read (why: ros2.skipped_channels)"], 7,
        "{sk}"
    );
    let r = &m["ros2"];
    assert_eq!(r["recognised_channels"]["/bad"]["undecodable"], 5);
    assert_eq!(r["recognised_channels"]["/objects"]["undecodable"], 0);
    let wrong = r["skipped_channels"]["/wrong_text"]["reason"]
        .as_str()
        .unwrap();
    assert!(
        wrong.contains("field 0 is `int32 x` in the schema text"),
        "{wrong}"
    );
    let old = r["skipped_channels"]["/old_layout"]["reason"]
        .as_str()
        .unwrap();
    assert!(
        old.contains("TrackedObjectKinematics: field 4 is `(none)`"),
        "{old}"
    );
    assert_eq!(r["skipped_channels"]["/old_layout"]["messages"], 4);
    assert!(r["skipped_channels"]["/tf"]["reason"]
        .as_str()
        .unwrap()
        .contains("holds no agent states"));

    // Only unreadable channels: one line naming why, and no output.
    let p = dir.join("only_bad.mcap");
    bag(
        &p,
        &[(
            "/old_layout",
            schema::TRACKED_OBJECTS,
            &unknown_layout,
            good[..4].to_vec(),
        )],
    );
    let o = run(&[
        "replay",
        &s(&p),
        "--model",
        &model,
        "--out",
        &s(&dir.join("x.mcap")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && o.status.code() != Some(101), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("/old_layout: schema `autoware_perception_msgs/msg/TrackedObjects`: autoware_perception_msgs/TrackedObjectKinematics"), "{err}");
    assert!(!dir.join("x.mcap").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn topic_picks_one_ros2_channel() {
    let dir = tmp_dir("ros2-topic");
    let model = model(&dir);
    let text = schema::concatenated(schema::TRACKED_OBJECTS);
    let good = good_messages();
    let p = dir.join("two.mcap");
    bag(
        &p,
        &[
            ("/a", schema::TRACKED_OBJECTS, &text, good.clone()),
            ("/b", schema::TRACKED_OBJECTS, &text, good),
        ],
    );
    let m = replay(&p, &model, &dir.join("out.mcap"), &["--topic", "/b"]);
    assert_eq!(m["agent_topics"], serde_json::json!({"/b": 30}));
    assert_eq!(
        m["ros2"]["skipped_channels"]["/a"]["reason"],
        "not the --topic `/b`"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_committed_ros2_sample_matches_the_json_one() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../samples");
    let (json, ros) = (
        root.join("highway_sample.mcap"),
        root.join("highway_sample_ros2.mcap"),
    );
    let msgs = messages(&ros, "/agents");
    let jsons = messages(&json, "/agents");
    assert_eq!(msgs.len(), jsons.len());
    for ((_, r), (_, j)) in msgs.iter().zip(&jsons) {
        let r: TrackedObjects = cdr::decode(r).unwrap();
        let j: Value = serde_json::from_slice(j).unwrap();
        let agents = j["agents"].as_array().unwrap();
        assert_eq!(r.objects.len(), agents.len());
        for (o, a) in r.objects.iter().zip(agents) {
            let (rec, _) = autoware::tracked(o);
            let id = match &a["id"] {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            assert_eq!(rec.id, autoware::uuid_hex(&autoware::uuid_for(&id)));
            assert_eq!(rec.x, a["x"].as_f64().unwrap());
            assert_eq!(rec.y, a["y"].as_f64().unwrap());
        }
    }
}

/// The fuzz body (`fuzz/src/cdr_decode.rs` checks: no panic, stable re-encoding) on thousands
/// of deterministic mutations of the fixtures: flipped bytes, and 4-byte windows overwritten
/// with hostile length prefixes, in both byte orders.
#[test]
fn mutated_fixtures_decode_or_fail_cleanly() {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for (sel, stem) in [(0u8, "tracked_objects"), (1, "predicted_objects")] {
        for tag in ["le", "be"] {
            let bytes = std::fs::read(data(&format!("{stem}.{tag}.cdr"))).unwrap();
            for round in 0..1500 {
                let mut m = bytes.clone();
                let at = next() as usize % m.len();
                if round % 2 == 0 {
                    m[at] ^= 1 << (next() % 8);
                } else {
                    let v = [u32::MAX, u32::MAX / 2, 0x7fff_fff0, 1 << 24, 0][next() as usize % 5];
                    let be = next() % 2 == 0;
                    let at = at.min(m.len().saturating_sub(4)) & !3;
                    let b = if be { v.to_be_bytes() } else { v.to_le_bytes() };
                    m[at..at + 4].copy_from_slice(&b);
                }
                let mut input = vec![sel];
                input.extend_from_slice(&m);
                cdr_decode_body(&input);
            }
        }
    }
}

#[path = "../../../fuzz/src/cdr_decode.rs"]
mod cdr_decode;
use cdr_decode::run as cdr_decode_body;
