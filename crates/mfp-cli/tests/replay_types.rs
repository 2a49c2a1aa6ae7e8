//! `mfp-cli replay` with a model per agent class (vehicle / pedestrian / cyclist) on mixed logs,
//! and the calibration (highest-density-region coverage) it reports.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::process::Command;

use mfp_core::model::random_model_bytes;
use mfp_core::scene_flow::FlowParams;
use mfp_core::{Model, ModelConfig};
use serde_json::{json, Value};

mod common;
use common::{s, tmp_dir};

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");
const T0: u64 = 1_700_000_000_000_000_000;

fn model_file(dir: &Path, name: &str, modes: usize, dt: f64, hist: usize, fut: usize) -> String {
    let p = dir.join(format!("{name}.safetensors"));
    let config = common::small_config(name, modes, hist, fut, dt);
    std::fs::write(&p, random_model_bytes(&config, 11).unwrap()).unwrap();
    s(&p)
}

/// An `mfp.AgentStates` log: per frame (time since T0 in ns) the agents' JSON states.
fn write_log(path: &Path, frames: &[(u64, Vec<Value>)]) {
    let file = std::io::BufWriter::new(File::create(path).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    let schema = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../schemas/mfp.AgentStates.json"),
    )
    .unwrap();
    let sid = w
        .add_schema("mfp.AgentStates", "jsonschema", &schema)
        .unwrap();
    let cid = w
        .add_channel(sid, "/agents", "json", &BTreeMap::new())
        .unwrap();
    for (i, (t, agents)) in frames.iter().enumerate() {
        let header = mcap::records::MessageHeader {
            channel_id: cid,
            sequence: i as u32,
            log_time: T0 + t,
            publish_time: T0 + t,
        };
        let data = serde_json::to_vec(&json!({ "agents": agents })).unwrap();
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
}

/// 20 s at 10 Hz of a street: three vehicles (labels `car`, `Truck`, none), three pedestrians
/// (`pedestrian`, `Person`, and `PEDESTRIAN` on the first message only), one `bicycle`. Car 1
/// drives past the pedestrians; `with_car1 = false` leaves it out.
fn mixed_log(path: &Path, with_car1: bool) {
    let frames: Vec<(u64, Vec<Value>)> = (0..200u64)
        .map(|f| {
            let t = f as f64 * 0.1;
            let mut a = Vec::new();
            if with_car1 {
                a.push(json!({"id": 1, "x": -20.0 + 4.0 * t, "y": 1.0, "type": "car"}));
            }
            a.push(json!({"id": 2, "x": 8.0 * t, "y": -3.5, "type": "Truck"}));
            a.push(json!({"id": "v3", "x": 60.0 - 6.0 * t, "y": -7.0}));
            a.push(json!({"id": "p-a", "x": 1.2 * t, "y": 4.0 + 0.1 * (t * 0.7).sin(), "type": "pedestrian"}));
            a.push(json!({"id": "p-b", "x": 20.0 - 1.0 * t, "y": 5.0, "type": "Person"}));
            let mut c = json!({"id": 9, "x": 5.0, "y": 3.0 + 0.3 * t});
            if f == 0 {
                c["type"] = json!("PEDESTRIAN");
            }
            a.push(c);
            a.push(json!({"id": "bike", "x": 3.0 * t, "y": 2.0, "type": "bicycle"}));
            (f * 100_000_000, a)
        })
        .collect();
    write_log(path, &frames);
}

fn replay(input: &Path, out: &Path, extra: &[&str]) -> Value {
    let metrics = out.with_extension("metrics.json");
    let mut args = vec![
        "replay".to_string(),
        s(input),
        "--out".into(),
        s(out),
        "--metrics-json".into(),
        s(&metrics),
        "--threads".into(),
        "1".into(),
    ];
    args.extend(extra.iter().map(|a| a.to_string()));
    let o = Command::new(BIN).args(&args).output().unwrap();
    assert!(
        o.status.success(),
        "replay failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let mut m: Value = serde_json::from_str(&std::fs::read_to_string(&metrics).unwrap()).unwrap();
    m["stdout"] = json!(text);
    m
}

/// The `/mfp/predictions` messages: (log time, message).
fn predictions(path: &Path) -> Vec<(u64, Value)> {
    let reader = mcap::io::MessageReader::new(BufReader::new(File::open(path).unwrap()));
    reader
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/mfp/predictions")
        .map(|m| (m.log_time, serde_json::from_slice(&m.data).unwrap()))
        .collect()
}

fn id_str(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        v => v.to_string(),
    }
}

const VEHICLES: [&str; 3] = ["1", "2", "v3"];
const PEDESTRIANS: [&str; 3] = ["p-a", "p-b", "9"];

/// Every message is one model's, and holds exactly the agents of its classes.
fn check_each_agent_is_predicted_by_its_class_model(
    preds: &[(u64, Value)],
    models: &BTreeMap<&str, (String, f64)>,
) -> BTreeMap<String, BTreeSet<String>> {
    let mut by_model: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (t, p) in preds {
        let hash = p["model"]["hash"].as_str().unwrap();
        let types: Vec<&str> = p["model"]["types"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        for a in p["agents"].as_array().unwrap() {
            let id = id_str(&a["id"]);
            let class = a["class"].as_str().unwrap();
            let want = if VEHICLES.contains(&id.as_str()) {
                "vehicle"
            } else if PEDESTRIANS.contains(&id.as_str()) {
                "pedestrian"
            } else {
                "cyclist"
            };
            assert_eq!(class, want, "{id}");
            assert!(types.contains(&class), "{id} in a {types:?} message");
            let (h, dt) = &models[class];
            assert_eq!(hash, h, "{id} predicted by the wrong model");
            assert_eq!(p["dt"].as_f64(), Some(*dt));
            assert_eq!((t - T0) % (dt * 1e9).round() as u64, 0, "{id} off its grid");
            by_model.entry(hash.to_string()).or_default().insert(id);
        }
    }
    by_model
}

#[test]
fn explicit_models_per_class_predict_their_agents_and_see_every_neighbour() {
    let dir = tmp_dir("types");
    let veh = model_file(&dir, "veh", 3, 0.1, 4, 6);
    let ped = model_file(&dir, "ped", 2, 0.4, 3, 4);
    let (veh_hash, ped_hash) = (
        Model::load(&veh).unwrap().hash().to_string(),
        Model::load(&ped).unwrap().hash().to_string(),
    );
    let (log, alone) = (dir.join("mixed.mcap"), dir.join("alone.mcap"));
    mixed_log(&log, true);
    mixed_log(&alone, false);
    let flags = [
        "--model".to_string(),
        format!("vehicle={veh}"),
        "--model".into(),
        format!("PEDESTRIAN={ped}"),
    ];
    let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
    let out = dir.join("mixed.mfp.mcap");
    let m = replay(&log, &out, &flags);
    assert_eq!(
        m["agents_by_type"],
        json!({"vehicle": 3, "pedestrian": 3, "cyclist": 1})
    );
    assert_eq!(
        m["agent_type_labels"]["(none)"], 1,
        "{}",
        m["agent_type_labels"]
    );
    let models = m["models"].as_array().unwrap();
    assert_eq!(models.len(), 2, "{models:?}");
    assert_eq!(models[0]["types"], json!(["vehicle", "cyclist"]));
    assert_eq!(models[1]["types"], json!(["pedestrian"]));
    assert_eq!(models[1]["name"], "ped");
    let expect: BTreeMap<&str, (String, f64)> = [
        ("vehicle", (veh_hash.clone(), 0.1)),
        ("cyclist", (veh_hash.clone(), 0.1)),
        ("pedestrian", (ped_hash.clone(), 0.4)),
    ]
    .into_iter()
    .collect();
    let preds = predictions(&out);
    assert_eq!(preds.len() as u64, m["predicted_ticks"].as_u64().unwrap());
    let by_model = check_each_agent_is_predicted_by_its_class_model(&preds, &expect);
    assert_eq!(by_model[&veh_hash].len(), 4);
    assert_eq!(by_model[&ped_hash].len(), 3);
    assert_eq!(m["agents_never_predicted"], 0);
    // Per class scores, each on its model's horizons; no pool across 0.6 s and 1.6 s.
    let bt = &m["metrics_by_type"];
    assert_eq!(bt["pedestrian"]["fut_steps"], 4);
    assert_eq!(bt["pedestrian"]["modes"], 2);
    assert_eq!(bt["pedestrian"]["model"]["name"], "ped");
    assert_eq!(bt["vehicle"]["fut_steps"], 6);
    assert!(bt["cyclist"]["scored"].as_u64().unwrap() > 50, "{bt}");
    assert_eq!(m["metrics"]["pooled"], false);
    let scored: u64 = ["vehicle", "pedestrian", "cyclist"]
        .iter()
        .map(|c| bt[c]["scored"].as_u64().unwrap())
        .sum();
    assert_eq!(m["metrics"]["scored"].as_u64(), Some(scored));
    // Calibration per class at its capped horizons (1 s → 1.2 s, 3 s and 5 s → 1.6 s).
    let cal = bt["pedestrian"]["calibration"]["at"].as_array().unwrap();
    let hs: Vec<f64> = cal
        .iter()
        .map(|c| c["horizon_s"].as_f64().unwrap())
        .collect();
    assert_eq!(hs, vec![1.2, 1.6]);
    for c in cal {
        for key in ["mfp_in_50", "mfp_in_90", "cv_in_50", "cv_in_90"] {
            let v = c[key].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&v), "{key} {v}");
        }
        assert!(c["mfp_in_50"].as_f64() <= c["mfp_in_90"].as_f64());
        assert_eq!(c["ideal_90"], 0.9);
    }
    let text = m["stdout"].as_str().unwrap();
    for want in [
        "scoring: vehicle (model veh)",
        "scoring: pedestrian (model ped)",
        "in 90% region @1.6s",
        "agents by type: vehicle 3, pedestrian 3, cyclist 1",
    ] {
        assert!(text.contains(want), "`{want}` not in:\n{text}");
    }

    // `plot` draws both models' agents of one time.
    let png = dir.join("mixed.png");
    let o = Command::new(BIN)
        .args(["plot", &s(&out), "--out", &s(&png), "--time", "8"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let line = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(line.contains("7 agents"), "{line}");

    // Car 1 is a neighbour of the pedestrians: without it their predictions change, while they
    // are still predicted by the same model at the same ticks.
    let out2 = dir.join("alone.mfp.mcap");
    replay(&alone, &out2, &flags);
    let preds2 = predictions(&out2);
    let ped_msgs = |p: &[(u64, Value)]| -> BTreeMap<u64, Value> {
        p.iter()
            .filter(|(_, v)| v["model"]["hash"] == ped_hash.as_str())
            .map(|(t, v)| (*t, v.clone()))
            .collect()
    };
    let (with, without) = (ped_msgs(&preds), ped_msgs(&preds2));
    assert_eq!(
        with.keys().collect::<Vec<_>>(),
        without.keys().collect::<Vec<_>>()
    );
    let mut differ = 0;
    for (t, p) in &with {
        let q = &without[t];
        assert_eq!(p["agents"].as_array().unwrap().len(), 3);
        for (a, b) in p["agents"]
            .as_array()
            .unwrap()
            .iter()
            .zip(q["agents"].as_array().unwrap())
        {
            assert_eq!(a["id"], b["id"]);
            assert_eq!(a["history"], b["history"]);
            if a["modes"] != b["modes"] {
                differ += 1;
            }
        }
    }
    assert!(
        differ > with.len(),
        "car 1 never changed a pedestrian's prediction"
    );

    // One model for every agent: a single model, every agent in every message, pooled scores.
    let out3 = dir.join("one.mfp.mcap");
    let one = replay(&log, &out3, &["--model", &veh]);
    assert_eq!(one["models"].as_array().unwrap().len(), 1);
    assert_eq!(
        one["models"][0]["types"],
        json!(["vehicle", "pedestrian", "cyclist"])
    );
    let preds3 = predictions(&out3);
    assert!(preds3
        .iter()
        .any(|(_, p)| p["agents"].as_array().unwrap().len() == 7));
    let pooled = &one["metrics"];
    let bt = &one["metrics_by_type"];
    let sum: u64 = ["vehicle", "pedestrian", "cyclist"]
        .iter()
        .map(|c| bt[c]["scored"].as_u64().unwrap())
        .sum();
    assert_eq!(pooled["scored"].as_u64(), Some(sum));
    let text = one["stdout"].as_str().unwrap();
    assert!(text.contains("scoring: all agents:"), "{text}");
    // Same model twice is one model; a cyclist model of its own is a third.
    let bike = model_file(&dir, "bike", 2, 0.2, 3, 5);
    let arg = [
        format!("vehicle={veh}"),
        format!("pedestrian={veh}"),
        format!("cyclist={bike}"),
    ];
    let three = replay(
        &log,
        &dir.join("c.mfp.mcap"),
        &["--model", &arg[0], "--model", &arg[1], "--model", &arg[2]],
    );
    let ms = three["models"].as_array().unwrap();
    assert_eq!(ms.len(), 2, "{ms:?}");
    assert_eq!(ms[0]["types"], json!(["vehicle", "pedestrian"]));
    assert_eq!(ms[1]["types"], json!(["cyclist"]));
    assert_eq!(three["metrics_by_type"]["cyclist"]["model"]["name"], "bike");
}

fn bundled(name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../weights")
        .join(name);
    p.is_file().then_some(p)
}

#[test]
fn the_embedded_vehicle_and_pedestrian_models_predict_their_classes() {
    let (Some(veh), Some(ped)) = (
        bundled("default.safetensors"),
        bundled("pedestrian.safetensors"),
    ) else {
        println!("SKIPPED: weights/default.safetensors or weights/pedestrian.safetensors absent at build time");
        eprintln!("SKIPPED: weights/default.safetensors or weights/pedestrian.safetensors absent at build time");
        return;
    };
    let (veh, ped) = (Model::load(&veh).unwrap(), Model::load(&ped).unwrap());
    let dir = tmp_dir("embedded");
    let log = dir.join("mixed.mcap");
    mixed_log(&log, true);
    let out = dir.join("mixed.mfp.mcap");
    let m = replay(&log, &out, &[]);
    let models = m["models"].as_array().unwrap();
    assert_eq!(models.len(), 2, "{models:?}");
    assert_eq!(models[0]["source"], "embedded weights/default.safetensors");
    assert_eq!(
        models[1]["source"],
        "embedded weights/pedestrian.safetensors"
    );
    let expect: BTreeMap<&str, (String, f64)> = [
        ("vehicle", (veh.hash().to_string(), veh.config().dt)),
        ("cyclist", (veh.hash().to_string(), veh.config().dt)),
        ("pedestrian", (ped.hash().to_string(), ped.config().dt)),
    ]
    .into_iter()
    .collect();
    let by_model = check_each_agent_is_predicted_by_its_class_model(&predictions(&out), &expect);
    assert_eq!(by_model[veh.hash()].len(), 4);
    assert_eq!(by_model[ped.hash()].len(), 3);
    for class in ["vehicle", "pedestrian", "cyclist"] {
        assert!(
            m["metrics_by_type"][class]["scored"].as_u64().unwrap() > 0,
            "{class}: {}",
            m["metrics_by_type"]
        );
    }
}

/// Constant-velocity agents observed with isotropic Gaussian noise: the CV error at each
/// horizon is an isotropic Gaussian of one variance, so the CV Gaussian fitted on the log
/// covers close to 50 % / 90 % of the true positions.
#[test]
fn the_cv_baseline_is_calibrated_on_constant_velocity_with_gaussian_noise() {
    let dir = tmp_dir("calib");
    let model = model_file(&dir, "m", 2, 0.1, 4, 6);
    // Box-Muller on a fixed LCG: the test needs no random-number crate.
    let mut state = 12345u64;
    let mut uniform = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let mut normal = || {
        let (u, v) = (uniform(), uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    };
    let frames: Vec<(u64, Vec<Value>)> = (0..300u64)
        .map(|f| {
            let t = f as f64 * 0.1;
            let agents = (0..12)
                .map(|i| {
                    let (vx, vy) = (1.0 + 0.2 * i as f64, 0.5 - 0.1 * i as f64);
                    json!({"id": i, "type": "car",
                        "x": 10.0 * i as f64 + vx * t + 0.05 * normal(),
                        "y": vy * t + 0.05 * normal()})
                })
                .collect();
            (f * 100_000_000, agents)
        })
        .collect();
    let log = dir.join("noisy.mcap");
    write_log(&log, &frames);
    let m = replay(&log, &dir.join("noisy.mfp.mcap"), &["--model", &model]);
    let cal = &m["metrics"]["calibration"]["at"][0];
    assert_eq!(cal["horizon_s"], 0.6, "{cal}");
    let (c50, c90) = (
        cal["cv_in_50"].as_f64().unwrap(),
        cal["cv_in_90"].as_f64().unwrap(),
    );
    assert!((c50 - 0.5).abs() < 0.05, "{cal}");
    assert!((c90 - 0.9).abs() < 0.03, "{cal}");
    assert!(cal["mfp_scored"].as_u64().unwrap() > 2000, "{cal}");
    assert_eq!(m["metrics"]["calibration"]["hdr_samples"], 1000);
}

#[test]
fn bad_model_flags_fail_with_one_line() {
    let dir = tmp_dir("flags");
    let log = dir.join("l.mcap");
    mixed_log(&log, true);
    let veh = model_file(&dir, "veh", 2, 0.1, 4, 6);
    let out = s(&dir.join("o.mcap"));
    for (args, want) in [
        (
            vec!["--model".to_string(), format!("truck={veh}")],
            "`truck` is not a model class",
        ),
        (
            vec![
                "--model".into(),
                format!("vehicle={veh}"),
                "--model".into(),
                format!("Vehicle={veh}"),
            ],
            "given twice",
        ),
        (
            vec!["--model".into(), veh.clone(), "--model".into(), veh.clone()],
            "given twice",
        ),
        (
            vec!["--model".into(), "pedestrian=".into()],
            "no model file",
        ),
        (
            vec![
                "--model".into(),
                format!("pedestrian={}", s(&dir.join("none.st"))),
            ],
            "none.st",
        ),
        (
            vec![
                "--model".into(),
                veh.clone(),
                "--hdr-samples".into(),
                "0".into(),
            ],
            "--hdr-samples",
        ),
    ] {
        let mut a = vec!["replay".to_string(), s(&log), "--out".into(), out.clone()];
        a.extend(args);
        let o = Command::new(BIN).args(&a).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && o.status.code() != Some(101), "{a:?}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains(want), "`{want}` not in {err}");
        assert!(!Path::new(&out).exists());
    }
}

/// The pedestrians' means of every prediction message of `model_hash`, by (time, id).
fn pedestrian_means(path: &Path, model_hash: &str) -> BTreeMap<(u64, String), Vec<f64>> {
    let mut out = BTreeMap::new();
    for (t, p) in predictions(path) {
        if p["model"]["hash"] != model_hash {
            continue;
        }
        for a in p["agents"].as_array().unwrap() {
            let means: Vec<f64> = a["modes"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|m| {
                    m["mean"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .flat_map(|p| p.as_array().unwrap().clone())
                })
                .map(|v| v.as_f64().unwrap())
                .collect();
            out.insert((t, id_str(&a["id"])), means);
        }
    }
    out
}

/// 12 s at 10 Hz: pedestrians one after another along a walkway that runs east and, with
/// `bend`, turns north at x = 6 m; with `car`, an agent of that label drives north-east across
/// the walkway.
fn walkway_log(path: &Path, bend: bool, car: Option<&str>) {
    let frames = (0..120u64)
        .map(|f| {
            let t = f as f64 * 0.1;
            let mut a = Vec::new();
            for k in 0..6 {
                let s = 1.3 * (t - 1.5 * k as f64);
                if s < 0.0 {
                    continue;
                }
                let (x, y) = if bend && s > 6.0 {
                    (6.0, s - 6.0)
                } else {
                    (s, 0.0)
                };
                a.push(json!({"id": format!("p{k}"), "x": x, "y": y, "type": "pedestrian"}));
            }
            if let Some(label) = car {
                a.push(
                    json!({"id": "car", "x": -4.0 + 2.0 * t, "y": -5.0 + 2.0 * t, "type": label}),
                );
            }
            (f * 100_000_000, a)
        })
        .collect::<Vec<_>>();
    write_log(path, &frames);
}

#[test]
fn a_scene_flow_pedestrian_model_remembers_its_own_class_and_turns_with_it() {
    let dir = tmp_dir("flow");
    let veh = model_file(&dir, "veh", 2, 0.2, 6, 5);
    // The same weights (the layout does not depend on the prior) with and without the memory.
    let cv_config = common::small_config("ped", 2, 4, 4, 0.4).with_constant_velocity(2);
    let flow = FlowParams {
        radius: 2.0,
        relax: 0.5,
        ..FlowParams::PEDESTRIANS
    };
    let flow_config = cv_config.clone().with_scene_flow(2, flow);
    let write = |name: &str, c: &ModelConfig| {
        let p = dir.join(format!("{name}.safetensors"));
        std::fs::write(&p, random_model_bytes(c, 11).unwrap()).unwrap();
        (s(&p), Model::load(&p).unwrap().hash().to_string())
    };
    let ((cv, cv_hash), (fl, fl_hash)) = (write("cv", &cv_config), write("flow", &flow_config));
    let run_with = |bend: bool, car: Option<&str>, ped: &str, hash: &str, extra: &[&str]| {
        let tag = format!("{bend}-{car:?}-{}-{}", ped.len(), extra.len());
        let (log, out) = (
            dir.join(format!("{tag}.mcap")),
            dir.join(format!("{tag}.mfp.mcap")),
        );
        walkway_log(&log, bend, car);
        let (vehicle, pedestrian) = (format!("vehicle={veh}"), format!("pedestrian={ped}"));
        let mut flags = vec!["--model", vehicle.as_str(), "--model", pedestrian.as_str()];
        flags.extend_from_slice(extra);
        replay(&log, &out, &flags);
        // The walkers' means (the car, when it is a pedestrian, left out).
        let mut m = pedestrian_means(&out, hash);
        m.retain(|(_, id), _| id.starts_with('p'));
        assert!(!m.is_empty());
        m
    };
    let run =
        |bend: bool, car: Option<&str>, ped: &str, hash: &str| run_with(bend, car, ped, hash, &[]);
    let worst = |a: &BTreeMap<(u64, String), Vec<f64>>, b: &BTreeMap<(u64, String), Vec<f64>>| {
        assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
        a.iter()
            .flat_map(|(k, v)| v.iter().zip(&b[k]).map(|(x, y)| (x - y).abs()))
            .fold(0.0f64, f64::max)
    };
    // A straight walkway: the walkers' own flow points where they go, so it turns nobody.
    let d = worst(
        &run(false, None, &cv, &cv_hash),
        &run(false, None, &fl, &fl_hash),
    );
    assert!(
        d < 1e-6,
        "straight walkway: the memory moved a mean by {d} m"
    );
    // The bend: the walkers who reach it after the first ones turn with them.
    let d = worst(
        &run(true, None, &cv, &cv_hash),
        &run(true, None, &fl, &fl_hash),
    );
    assert!(
        d > 0.2,
        "bent walkway: the memory moved the means by only {d} m"
    );
    // --no-scene-memory: the scene_flow model is the constant-velocity one again, bit for bit.
    let plain = run_with(true, None, &fl, &fl_hash, &["--no-scene-memory"]);
    assert_eq!(worst(&run(true, None, &cv, &cv_hash), &plain), 0.0);
    // The car crossing at 45° is in the pedestrian model's scene either way (a neighbour, rolled
    // out with the same prior); only as a pedestrian does it enter the memory and turn them.
    let as_car = run(false, Some("car"), &fl, &fl_hash);
    let as_pedestrian = run(false, Some("pedestrian"), &fl, &fl_hash);
    let d = worst(&as_car, &as_pedestrian);
    assert!(
        d > 1e-3,
        "the car's label changed the walkers' means by only {d} m"
    );
}
