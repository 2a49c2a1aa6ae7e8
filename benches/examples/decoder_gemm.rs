//! Times the packed GEMM on the reference network's decoder shapes (K = 3 modes, decoder 2×128
//! bidirectional, 25 steps): per step and mode the dynamic input gates (k = 10), four
//! recurrent products (k = 128), the second layer's input gates (k = 256) and the output layer,
//! each mode with its own weights, as the interactive rollout runs them on one thread. Prints
//! GFLOP/s per row count over this thread's CPU time; `--peak G` adds the share of a measured sgemm peak.
//!
//!     cargo run --release -p mfp-benches --example decoder_gemm -- [--rows 1 16 128] [--reps 5] [--peak 145] [--precision f32|f16|bf16]

use mfp_core::nn::kernels::clock::thread_cpu_seconds as thread_seconds;
use mfp_core::nn::kernels::{self, gemm, PackedMatrix, Precision};

struct Mode {
    dyn_ih: PackedMatrix,
    hh: [PackedMatrix; 4],
    ih1: PackedMatrix,
    out: PackedMatrix,
}

fn matrix(n: usize, k: usize, seed: usize, precision: Precision) -> PackedMatrix {
    let w: Vec<f32> = (0..n * k)
        .map(|i| ((i * 7 + seed) as f32 * 0.618).sin() * 0.1)
        .collect();
    let p = PackedMatrix::pack(&w, n, k, 0..k);
    p.with_precision(precision)
        .expect("small weights fit every precision")
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let list = |flag: &str, default: &[f64]| -> Vec<f64> {
        match args.iter().position(|a| a == flag) {
            Some(i) => args[i + 1..]
                .iter()
                .take_while(|a| !a.starts_with("--"))
                .map(|a| a.parse().expect("a number"))
                .collect(),
            None => default.to_vec(),
        }
    };
    let rows_list = list("--rows", &[1.0, 16.0, 128.0]);
    let reps = list("--reps", &[5.0])[0] as usize;
    let peak = list("--peak", &[0.0])[0];
    let precision = match args
        .iter()
        .position(|a| a == "--precision")
        .map(|i| args[i + 1].as_str())
    {
        None | Some("f32") => Precision::F32,
        Some("f16") => Precision::F16,
        Some("bf16") => Precision::Bf16,
        Some(other) => panic!("--precision f32|f16|bf16, not {other}"),
    };
    let (hd, steps) = (128usize, 25usize);
    let modes: Vec<Mode> = (0..3)
        .map(|m| Mode {
            dyn_ih: matrix(6 * hd, 10, m, precision),
            hh: std::array::from_fn(|i| matrix(3 * hd, hd, 10 * m + i, precision)),
            ih1: matrix(6 * hd, 2 * hd, 100 + m, precision),
            out: matrix(5, 2 * hd, 200 + m, precision),
        })
        .collect();
    for &rows in &rows_list {
        let rows = rows as usize;
        let x: Vec<f32> = (0..rows * 2 * hd).map(|i| (i as f32 * 0.1).cos()).collect();
        let mut gi = vec![0.0f32; rows * 6 * hd];
        let mut gh = vec![0.0f32; rows * 3 * hd];
        let mut out = vec![0.0f32; rows * 5];
        let flop = 2.0
            * (rows * steps * 3) as f64
            * (6 * hd * 10 + 4 * 3 * hd * hd + 6 * hd * 2 * hd + 5 * 2 * hd) as f64;
        let mut best = f64::INFINITY;
        let mut times = Vec::new();
        for _ in 0..reps {
            let t = thread_seconds();
            for _ in 0..steps {
                for m in &modes {
                    gemm(&x, 2 * hd, rows, &m.dyn_ih, None, &mut gi, 6 * hd, true);
                    for (i, hh) in m.hh.iter().enumerate() {
                        gemm(
                            &x[(i % 2) * hd..],
                            2 * hd,
                            rows,
                            hh,
                            None,
                            &mut gh,
                            3 * hd,
                            false,
                        );
                    }
                    gemm(&x, 2 * hd, rows, &m.ih1, None, &mut gi, 6 * hd, false);
                    gemm(&x, 2 * hd, rows, &m.out, None, &mut out, 5, false);
                }
            }
            let s = thread_seconds() - t;
            best = best.min(s);
            times.push(s);
        }
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2];
        let gf = flop / median / 1e9;
        let share = if peak > 0.0 {
            format!(" ({:.0} % of {peak} GFLOP/s)", 100.0 * gf / peak)
        } else {
            String::new()
        };
        println!(
            "{precision:?} rows {rows:4}: median {:8.3} ms, best {:8.3} ms, {gf:6.1} GFLOP/s{share} [{:?}] checksum {}",
            median * 1e3,
            best * 1e3,
            kernels::isa(),
            gi.iter().chain(&gh).chain(&out).sum::<f32>()
        );
    }
}
