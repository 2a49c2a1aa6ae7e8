//! Criterion benchmarks of the scene_flow prior: what remembering one tick costs
//! (`SceneMemory::observe` at a full memory: evict, push, merge into the index), the flow paths
//! of 16 agents alone (speed kept, and following the place's speeds as the shipped model's), and
//! a whole prediction (16 vehicles, reference architecture K = 3) against the constant-velocity
//! prior with the same weights, for memories of 0, 4 096 and 65 536 samples (the tracker's
//! default capacity). `cargo bench -p mfp-benches --bench scene_flow`.

use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mfp_benches::traffic_scene;
use mfp_core::scene_flow::{FlowParams, FlowSample, SceneMemory};
use mfp_core::{Model, ModelConfig, Prediction, Rollout, Workspace};

/// The vehicle parameters of the nuScenes validation (h 1 m, β 1; 0.2 m per 0.2 s step).
const VEHICLES: FlowParams = FlowParams {
    radius: 1.0,
    relax: 1.0,
    direction_power: 4.0,
    confidence: 1.0,
    min_speed: 0.2,
    memory_seconds: 30.0,
    speed_power: 0.0,
    trend_fit: 0,
    trend_steps: 0,
    plain_modes: 0,
};

/// The shipped vehicle model's: κ 0.25 and the speed following the place's (γ 0.75), which
/// sums the remembered speeds as well.
const VEHICLES_SPEED: FlowParams = FlowParams {
    confidence: 0.25,
    speed_power: 0.75,
    ..VEHICLES
};

/// One tick of `n` vehicles driving along four lanes 400 m long (2-4 m per step), at `time`.
fn tick(n: usize, time: f64) -> Vec<FlowSample> {
    (0..n)
        .map(|i| {
            let along = ((i * 37) % 400) as f64 - 100.0 + 10.0 * time;
            let speed = 2.0 + (i % 5) as f64 * 0.5;
            FlowSample {
                time,
                position: [along % 400.0 - 100.0, (i % 4) as f64 * 3.5],
                velocity: [speed, 0.01 * (i % 3) as f64],
            }
        })
        .collect()
}

/// A memory holding `samples` samples (ticks of 256 vehicles at 10 Hz).
fn memory(samples: usize, capacity: usize) -> SceneMemory {
    memory_with(VEHICLES, samples, capacity)
}

fn memory_with(params: FlowParams, samples: usize, capacity: usize) -> SceneMemory {
    let mut m = SceneMemory::new(params, capacity).expect("memory");
    let mut t = 0.0;
    while m.len() < samples {
        let batch = tick(256.min(samples - m.len()), t);
        m.observe(&batch).expect("observe");
        t += 0.1;
    }
    m
}

fn observe(c: &mut Criterion) {
    let mut g = c.benchmark_group("scene_flow_observe");
    g.sample_size(20);
    for capacity in [4096, 65_536] {
        let mut m = memory(capacity, capacity);
        let mut t = 100.0;
        g.bench_with_input(BenchmarkId::new("tick_256", capacity), &capacity, |b, _| {
            b.iter(|| {
                t += 0.1;
                m.observe(&tick(256, t)).expect("observe")
            })
        });
    }
    g.finish();
}

/// The prior's own cost: the 25-step flow paths of the 16 vehicles of `predict`'s scene.
fn paths(c: &mut Criterion) {
    let mut g = c.benchmark_group("scene_flow_paths");
    g.sample_size(20);
    let scene = traffic_scene(16, 16, 0.2);
    let starts: Vec<([f64; 2], [f64; 2])> = scene
        .agents
        .iter()
        .map(|a| {
            let (p, q) = (
                a.history[a.history.len() - 1],
                a.history[a.history.len() - 2],
            );
            ([p.x, p.y], [p.x - q.x, p.y - q.y])
        })
        .collect();
    let mut out = vec![[0.0; 2]; 25];
    for (name, params) in [("agents_16", VEHICLES), ("agents_16_speed", VEHICLES_SPEED)] {
        for samples in [4096, 65_536] {
            let m = memory_with(params, samples, 65_536);
            g.bench_with_input(BenchmarkId::new(name, samples), &m, |b, m| {
                b.iter(|| {
                    for &(p, v) in &starts {
                        m.flow_path(p, v, &mut out);
                    }
                })
            });
        }
    }
    g.finish();
}

fn predict(c: &mut Criterion) {
    let mut g = c.benchmark_group("scene_flow_predict");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(500));
    let cv = ModelConfig::reference(3).with_constant_velocity(2);
    let flow = cv.clone().with_scene_flow(2, VEHICLES);
    let (cv, flow) = (
        Model::random(&cv, 42).expect("cv model"),
        Model::random(&flow, 42).expect("flow model"),
    );
    let scene = traffic_scene(16, 16, 0.2);
    let mut ws = Workspace::with_threads(1);
    let mut out = Prediction::default();
    g.bench_function("constant_velocity", |b| {
        b.iter(|| {
            cv.predict_into(&mut ws, &scene, Rollout::Interactive, &mut out)
                .expect("predict")
        })
    });
    for samples in [0, 4096, 65_536] {
        let s = scene.clone().with_memory(Arc::new(memory(samples, 65_536)));
        g.bench_with_input(BenchmarkId::new("scene_flow", samples), &s, |b, s| {
            b.iter(|| {
                flow.predict_into(&mut ws, s, Rollout::Interactive, &mut out)
                    .expect("predict")
            })
        });
    }
    g.finish();
}

criterion_group!(benches, observe, paths, predict);
criterion_main!(benches);
