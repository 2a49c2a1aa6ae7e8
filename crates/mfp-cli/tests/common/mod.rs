//! Scaffolding shared by the CLI's integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use mfp_core::ModelConfig;

/// The reference architecture at its own layer sizes (slow enough to interrupt, as large as a
/// shipped model): `modes` modes, `hist` / `fut` steps of `dt` seconds.
pub fn reference_config(modes: usize, hist: usize, fut: usize, dt: f64) -> ModelConfig {
    let mut c = ModelConfig::reference(modes);
    (c.hist_steps, c.fut_steps, c.dt) = (hist, fut, dt);
    c
}

/// The reference architecture shrunk to test size: `modes` modes, `hist` / `fut` steps.
pub fn small_config(name: &str, modes: usize, hist: usize, fut: usize, dt: f64) -> ModelConfig {
    let mut c = reference_config(modes, hist, fut, dt);
    c.name = name.into();
    c.input_embedding_size = 8;
    c.encoder_size = 12;
    c.dyn_embedding_size = 8;
    c.nbr_atten_embedding_size = 10;
    c.dec_nbr_enc_size = 4;
    c.decoder_size = 16;
    c
}

/// A fresh, empty directory per call.
pub fn tmp_dir(tag: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let d = std::env::temp_dir().join(format!("mfp-cli-test-{}-{tag}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn s(p: &Path) -> String {
    p.to_str().unwrap().to_string()
}

/// Every mean of a PRED.json document, agent by agent, mode by mode, step by step: x, y.
pub fn json_means(doc: &serde_json::Value) -> Vec<f64> {
    let mut out = Vec::new();
    for a in doc["agents"].as_array().unwrap() {
        for m in a["modes"].as_array().unwrap() {
            for p in m["mean"].as_array().unwrap() {
                out.extend(p.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()));
            }
        }
    }
    out
}

/// The same means of an in-process prediction, in the same order.
pub fn prediction_means(pred: &mfp_core::Prediction) -> Vec<f64> {
    let (agents, modes, steps) = (pred.n_agents(), pred.modes(), pred.fut_steps());
    (0..agents)
        .flat_map(|n| (0..modes).flat_map(move |k| (0..steps).map(move |t| (n, k, t))))
        .flat_map(|(n, k, t)| {
            let m = pred.mean(n, k, t);
            [m.x, m.y]
        })
        .collect()
}
