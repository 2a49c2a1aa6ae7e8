//! The engine's scene-flow path against its definition, `training/mfp_train/scene_flow.py`
//! (numpy, float64), on the synthetic place of `training/make_scene_flow_fixture.py`: the
//! speed-keeping prior, the speed ratio on a place whose walkers slow along the bend, and that
//! with the speed trend of agents braking and pulling away.

use std::path::Path;

mod common;

use mfp_core::prior::speed_trend;
use mfp_core::scene_flow::{FlowParams, SceneMemory, CUTOFF_RADII};
use nalgebra::Vector2;
use safetensors::{Dtype, SafeTensors};

fn f64s(st: &SafeTensors<'_>, name: &str) -> Vec<f64> {
    let t = st
        .tensor(name)
        .unwrap_or_else(|_| panic!("no tensor {name}"));
    assert_eq!(t.dtype(), Dtype::F64, "{name}");
    t.data()
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

#[test]
fn the_engine_walks_the_path_numpy_walks() {
    walks_the_path_numpy_walks("scene_flow.flow.safetensors", false);
}

#[test]
fn the_engine_walks_the_path_numpy_walks_with_the_speed_ratio() {
    walks_the_path_numpy_walks("scene_flow_speed.flow.safetensors", true);
}

#[test]
fn the_engine_walks_the_path_numpy_walks_with_the_speed_trend() {
    walks_the_path_numpy_walks("scene_flow_trend.flow.safetensors", true);
}

fn walks_the_path_numpy_walks(file: &str, speed_ratio: bool) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(file);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&header.metadata().as_ref().unwrap()["mfp.scene_flow"]).unwrap();
    assert_eq!(meta["cutoff_radii"].as_f64(), Some(CUTOFF_RADII));
    let params: FlowParams = serde_json::from_value(meta["params"].clone()).unwrap();
    assert_eq!(params.speed_power > 0.0, speed_ratio, "{file}: {params:?}");
    let steps = meta["steps"].as_u64().unwrap() as usize;
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let batch = common::flow_samples(&f64s(&st, "mem_pos"), &f64s(&st, "mem_vel"));
    let mut memory = SceneMemory::new(params, batch.len()).unwrap();
    memory.observe(&batch).unwrap();
    let (pos, vel, expected) = (
        f64s(&st, "agent_pos"),
        f64s(&st, "agent_vel"),
        f64s(&st, "expected"),
    );
    // With a speed trend: each agent's history, its trend the engine's own slope of it.
    let hist = params.has_trend().then(|| f64s(&st, "agent_hist"));
    // Values per agent: 2 per history position.
    let per_agent = hist.as_ref().map_or(0, |h| 2 * h.len() / pos.len());
    let mut worst: f64 = 0.0;
    let mut out = vec![[0.0; 2]; steps];
    for (n, (p, v)) in pos.chunks_exact(2).zip(vel.chunks_exact(2)).enumerate() {
        let trend = hist.as_ref().map_or(0.0, |h| {
            let pts: Vec<Vector2<f64>> = h[n * per_agent..][..per_agent]
                .chunks_exact(2)
                .map(|q| Vector2::new(q[0], q[1]))
                .collect();
            speed_trend(&pts, params.trend_fit)
        });
        memory.flow_path_trended([p[0], p[1]], [v[0], v[1]], trend, &mut out);
        for (s, q) in out.iter().enumerate() {
            let e = &expected[(n * steps + s) * 2..][..2];
            worst = worst.max((q[0] - e[0]).abs()).max((q[1] - e[1]).abs());
        }
    }
    eprintln!("{file}: worst deviation from numpy: {worst:e} m");
    assert!(
        worst < 1e-9,
        "{file}: worst deviation from numpy: {worst:e} m"
    );
}
