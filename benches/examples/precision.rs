//! f32 against f16 and bf16 weight storage (`Model::with_weight_precision`) on the reference
//! architecture (K = 3, interactive, one thread, reused workspace), the three timed call by call
//! in turn so that a loaded machine slows them alike, on this thread's CPU time (what the other
//! processes of a shared machine do not inflate); prints medians, each precision's speed-up
//! over f32 and its max |mean difference| from f32 after the full horizon:
//! `cargo run --release -p mfp-benches --example precision -- [--reps R] [N ...]`.

use mfp_benches::{reference_model, traffic_scene};
use mfp_core::nn::kernels::clock::thread_cpu_seconds as thread_seconds;
use mfp_core::{Model, Prediction, Rollout, WeightPrecision, Workspace};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let reps: usize = args
        .iter()
        .position(|a| a == "--reps")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(30);
    let mut sizes: Vec<usize> = args
        .iter()
        .enumerate()
        .filter(|(i, _)| *i == 0 || args[i - 1] != "--reps")
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    if sizes.is_empty() {
        sizes = vec![1, 16, 128];
    }
    let f32_model = reference_model(3);
    let models: Vec<(WeightPrecision, Model)> = [
        WeightPrecision::F32,
        WeightPrecision::F16,
        WeightPrecision::Bf16,
    ]
    .into_iter()
    .map(|p| (p, f32_model.clone().with_weight_precision(p).expect("fits")))
    .collect();
    let mut ws = Workspace::with_threads(1);
    println!("isa = {:?}, reps = {reps}", mfp_core::nn::kernels::isa());
    for n in sizes {
        let scene = traffic_scene(n, 16, 0.2);
        let reps = if n > 64 { reps.div_ceil(3) } else { reps };
        let mut outs: Vec<Prediction> = models.iter().map(|_| Prediction::default()).collect();
        let mut times = vec![Vec::new(); models.len()];
        for rep in 0..reps + 2 {
            for (i, (_, m)) in models.iter().enumerate() {
                let t = thread_seconds();
                m.predict_into(&mut ws, &scene, Rollout::Interactive, &mut outs[i])
                    .expect("predict");
                if rep >= 2 {
                    times[i].push((thread_seconds() - t) * 1e3);
                }
            }
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let base = median(&mut times[0]);
        for (i, (p, _)) in models.iter().enumerate() {
            let mut worst = 0.0f64;
            for a in 0..n {
                for k in 0..outs[i].modes() {
                    for t in 0..outs[i].fut_steps() {
                        let d = outs[i].mean(a, k, t) - outs[0].mean(a, k, t);
                        worst = worst.max(d.abs().max());
                    }
                }
            }
            let m = median(&mut times[i]);
            println!(
                "N = {n:4}  {:<5} median {m:8.3} ms  f32 / this {:.2}x  max |mean - f32 mean| {worst:.1e} m",
                format!("{p:?}"),
                base / m
            );
        }
    }
}
