//! `Model::from_bytes` on arbitrary bytes (seeded with small valid model files): an error or a
//! model, never a panic; a model that loads must also predict, score a future and sample.

use mfp_core::{Agent, Model, Rollout, Scene};

/// One fuzz input; panics only on a finding.
pub fn run(data: &[u8]) {
    let Ok(model) = Model::from_bytes(data) else {
        return;
    };
    // Only small models are run: the loader accepts big ones, the fuzzer has no time for them.
    let c = model.config();
    if c.hist_steps * c.fut_steps * c.modes > 2000 || c.use_context {
        return;
    }
    let hist: Vec<[f64; 2]> = (0..c.hist_steps).map(|t| [0.3 * t as f64, 0.1]).collect();
    let scene = Scene::new(vec![Agent::new(&hist), Agent::new(&hist).with_heading(1.0)]);
    let Ok(pred) = model.predict(&scene, Rollout::Interactive) else {
        return;
    };
    // The path density and the samples read the config's time correlation, when it has one.
    let future: Vec<[f64; 2]> = (0..c.fut_steps).map(|t| [0.3 * t as f64, 0.2]).collect();
    let _ = pred.likelihood(&[future.clone(), future]);
    let _ = pred.sample(2, 0);
}
