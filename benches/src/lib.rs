//! Shared scene builders for the benchmarks (and the comparison scripts' Rust side).

use mfp_core::{Agent, Model, ModelConfig, Scene};

/// The reference architecture (K modes, decoder 2x128 bidirectional, 16 history, 25 future
/// steps) with seeded random weights.
pub fn reference_model(modes: usize) -> Model {
    Model::random(&ModelConfig::reference(modes), 42).expect("reference config is valid")
}

/// `n` vehicles on parallel lanes, 10 m apart along the road, 3.5 m across, at 10-20 m/s.
pub fn traffic_scene(n: usize, hist_steps: usize, dt: f64) -> Scene {
    let agents = (0..n)
        .map(|i| {
            let lane = (i % 4) as f64 * 3.5;
            let x0 = (i / 4) as f64 * 10.0;
            let v = 10.0 + (i % 7) as f64;
            let pts: Vec<[f64; 2]> = (0..hist_steps)
                .map(|t| {
                    [
                        x0 + v * dt * t as f64,
                        lane + 0.05 * (t as f64 * 0.3 + i as f64).sin(),
                    ]
                })
                .collect();
            Agent::new(&pts)
        })
        .collect();
    Scene::new(agents)
}
