//! Latency percentiles of interactive predictions on the reference architecture (K = 3), with a
//! reused workspace: `cargo run --release -p mfp-benches --example latency -- [--threads T] [N ...]`.

use std::time::Instant;

use mfp_benches::{reference_model, traffic_scene};
use mfp_core::{Prediction, Rollout, Workspace};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let threads = args
        .iter()
        .position(|a| a == "--threads")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let sizes: Vec<usize> = args
        .iter()
        .enumerate()
        .filter(|(i, _)| *i == 0 || args[i - 1] != "--threads")
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![1, 16, 128]
    } else {
        sizes
    };
    let base = rss_kib();
    let model = reference_model(3);
    let params: usize = mfp_core::weights::tensor_layout(model.config())
        .iter()
        .map(|(_, s)| s.iter().product::<usize>())
        .sum();
    println!(
        "weights {:.2} MB f32; resident before the model {:.1} MB",
        params as f64 * 4.0 / 1e6,
        base as f64 / 1024.0
    );
    let mut ws = Workspace::with_threads(threads);
    let mut out = Prediction::default();
    println!(
        "threads = {}, isa = {:?}",
        ws.threads(),
        mfp_core::nn::kernels::isa()
    );
    for n in sizes {
        let scene = traffic_scene(n, 16, 0.2);
        let reps = (2000 / n).clamp(10, 200);
        let mut times: Vec<f64> = (0..reps + 3)
            .map(|_| {
                let t = Instant::now();
                model
                    .predict_into(&mut ws, &scene, Rollout::Interactive, &mut out)
                    .expect("predict");
                t.elapsed().as_secs_f64() * 1e3
            })
            .skip(3)
            .collect();
        times.sort_by(|a, b| a.total_cmp(b));
        let ws_mb = ws.heap_bytes() as f64 / 1e6;
        let p = |q: f64| times[((times.len() - 1) as f64 * q) as usize];
        println!(
            "N = {n:4}  median {:8.3} ms  p90 {:8.3} ms  p99 {:8.3} ms  workspace {ws_mb:.2} MB",
            p(0.5),
            p(0.9),
            p(0.99)
        );
    }
    println!(
        "resident now {:.1} MB (+{:.1} MB over the process before loading the model: weights and \
         workspace); peak {:.1} MB (includes the transient copies while loading)",
        rss_kib() as f64 / 1024.0,
        (rss_kib().saturating_sub(base)) as f64 / 1024.0,
        hwm_kib() as f64 / 1024.0
    );
}

fn status_kib(key: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(key))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}
fn rss_kib() -> u64 {
    status_kib("VmRSS:")
}
fn hwm_kib() -> u64 {
    status_kib("VmHWM:")
}
