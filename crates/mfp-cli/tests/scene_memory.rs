//! SCENE.json's `memory` for scene_flow models: `mfp-cli predict` and `loglik` give what the
//! engine gives in process with the same samples; other models and malformed memories fail
//! with one line naming the file.

use std::process::{Command, Output};
use std::sync::Arc;

use mfp_core::scene_flow::{FlowParams, FlowSample, SceneMemory};
use mfp_core::{Agent, Model, Rollout, Scene};
use serde_json::{json, Value};

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");

mod common;
use common::{json_means, s, tmp_dir};

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn stdout_json(out: &Output) -> Value {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "failed: {err}");
    serde_json::from_slice(&out.stdout).unwrap()
}

fn fails(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success() && err.lines().count() == 1, "{err:?}");
    for n in needles {
        assert!(err.contains(n), "{err:?} does not name {n:?}");
    }
}

fn walk(y: f64) -> Vec<[f64; 2]> {
    (0..4).map(|t| [t as f64 * 0.5, y]).collect()
}

/// What the walkers would have seen: people ahead of them turning left.
fn samples() -> Vec<FlowSample> {
    (0..40)
        .map(|i| FlowSample {
            time: i as f64 * 0.1,
            position: [2.0 + 0.1 * i as f64, (i % 4) as f64 - 1.5],
            velocity: [0.35, 0.35],
        })
        .collect()
}

fn memory_json(samples: &[FlowSample]) -> Value {
    json!({
        "positions": samples.iter().map(|s| s.position).collect::<Vec<_>>(),
        "velocities": samples.iter().map(|s| s.velocity).collect::<Vec<_>>(),
        "times": samples.iter().map(|s| s.time).collect::<Vec<_>>(),
    })
}

#[test]
fn a_scene_memory_reaches_scene_flow_models_and_only_them() {
    let dir = tmp_dir("scene-memory");
    let cv_config = common::small_config("cv", 2, 4, 5, 0.4).with_constant_velocity(2);
    let flow = FlowParams {
        radius: 1.5,
        relax: 0.5,
        ..FlowParams::PEDESTRIANS
    };
    let flow_config = cv_config.clone().with_scene_flow(2, flow);
    let write = |name: &str, c| {
        let p = dir.join(format!("{name}.safetensors"));
        std::fs::write(&p, mfp_core::model::random_model_bytes(c, 3).unwrap()).unwrap();
        s(&p)
    };
    let (cv_file, flow_file) = (write("cv", &cv_config), write("flow", &flow_config));
    let agents = json!([{"id": 1, "history": walk(0.0)}, {"id": 2, "history": walk(1.0)}]);
    let plain = dir.join("plain.json");
    let remembering = dir.join("memory.json");
    std::fs::write(&plain, json!({"agents": agents}).to_string()).unwrap();
    let with_memory = json!({"agents": agents, "memory": memory_json(&samples())});
    std::fs::write(&remembering, with_memory.to_string()).unwrap();
    let (plain, remembering) = (s(&plain), s(&remembering));

    let predict = |model: &str, scene: &str| run(&["predict", "--model", model, "--scene", scene]);
    let got = json_means(&stdout_json(&predict(&flow_file, &remembering)));
    let without = json_means(&stdout_json(&predict(&flow_file, &plain)));
    // In process: the same samples in a SceneMemory.
    let model = Model::load(&flow_file).unwrap();
    let mut memory = SceneMemory::new(flow, 64).unwrap();
    memory.observe(&samples()).unwrap();
    let scene = Scene::new(vec![Agent::new(&walk(0.0)), Agent::new(&walk(1.0))]);
    let pred = model
        .predict(
            &scene.clone().with_memory(Arc::new(memory)),
            Rollout::Interactive,
        )
        .unwrap();
    let want = common::prediction_means(&pred);
    let worst = got
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-9, "CLI vs in process: {worst}");
    let moved = got
        .iter()
        .zip(&without)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(moved > 0.05, "the memory moved the means by only {moved} m");

    // loglik reads it too.
    let fut = dir.join("fut.json");
    let f: Vec<[f64; 2]> = (1..6)
        .map(|t| [1.5 + 0.5 * t as f64, 0.2 * t as f64])
        .collect();
    std::fs::write(&fut, json!({"futures": {"1": f, "2": f}}).to_string()).unwrap();
    let loglik = |scene: &str| {
        let doc = stdout_json(&run(&[
            "loglik",
            "--model",
            &flow_file,
            "--scene",
            scene,
            "--futures",
            &s(&fut),
        ]));
        doc["agents"][0]["trajectory_loglik"].as_f64().unwrap()
    };
    assert!((loglik(&remembering) - loglik(&plain)).abs() > 1e-6);

    // A model without the prior refuses the memory; malformed memories are named.
    fails(
        &predict(&cv_file, &remembering),
        &["memory.json", "no scene_flow prior"],
    );
    let bad = |name: &str, memory: Value, needles: &[&str]| {
        let p = dir.join(name);
        std::fs::write(&p, json!({"agents": agents, "memory": memory}).to_string()).unwrap();
        fails(&predict(&flow_file, &s(&p)), needles);
    };
    bad(
        "short.json",
        json!({"positions": [[0.0, 0.0]], "velocities": []}),
        &["short.json", "memory", "1 positions but 0 velocities"],
    );
    bad(
        "times.json",
        json!({"positions": [[0.0, 0.0]], "velocities": [[0.5, 0.0]], "times": [0.0, 1.0]}),
        &["times.json", "2 times for 1 positions"],
    );
    bad(
        "nan.json",
        json!({"positions": [[0.0, "x"]], "velocities": [[0.5, 0.0]]}),
        &["nan.json", "memory", "position 0"],
    );
    bad(
        "key.json",
        json!({"positions": [], "velocities": [], "speed": 1}),
        &["key.json", "unknown key `speed`"],
    );
}
