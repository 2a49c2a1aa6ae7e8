//! Criterion benchmarks of the hot paths on the reference architecture (decoder 2×128
//! bidirectional, 16 history and 25 future steps): one GRU step, the encoding stage (encoder,
//! attention, mode head), and whole predictions for N ∈ {1, 4, 16, 64, 128}, K ∈ {1, 3, 5},
//! 1 and 2 threads; and the radius policy's neighbour search on sparse crowds, on both sides of
//! the 512-agent switch from the direct scan to the cell grid. `cargo bench -p mfp-benches`.

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mfp_benches::{reference_model, traffic_scene};
use mfp_core::config::NeighborPolicy;
use mfp_core::scene::{Agent, Scene};
use mfp_core::{Prediction, Rollout, Workspace};

fn gru_step(c: &mut Criterion) {
    let model = reference_model(3);
    let gru = &model.params().decoders[0].gru;
    let mut g = c.benchmark_group("gru_step");
    for rows in [1, 16, 128] {
        let x = vec![0.1f32; rows * gru.input_size()];
        let mut state = vec![0.0f32; gru.state_len(rows)];
        let mut out = vec![0.0f32; rows * gru.output_size()];
        g.bench_with_input(BenchmarkId::from_parameter(rows), &rows, |b, &rows| {
            b.iter(|| gru.step(&x, &mut state, rows, &mut out))
        });
    }
    g.finish();
}

fn encode(c: &mut Criterion) {
    let model = reference_model(3);
    let mut g = c.benchmark_group("encode_and_attend");
    for n in [1, 16, 128] {
        let scene = traffic_scene(n, 16, 0.2);
        g.bench_with_input(BenchmarkId::from_parameter(n), &scene, |b, s| {
            b.iter(|| model.encode(s).expect("encode"))
        });
    }
    g.finish();
}

fn predict(c: &mut Criterion) {
    let mut g = c.benchmark_group("predict");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(500));
    for modes in [1, 3, 5] {
        let model = reference_model(modes);
        for n in [1, 4, 16, 64, 128] {
            if modes != 3 && n > 16 {
                continue;
            }
            let scene = traffic_scene(n, 16, 0.2);
            for threads in [1, 2] {
                let mut ws = Workspace::with_threads(threads);
                let mut out = Prediction::default();
                for (name, rollout) in [
                    ("interactive", Rollout::Interactive),
                    ("independent", Rollout::Independent),
                ] {
                    let id = BenchmarkId::new(format!("{name}/k{modes}/t{threads}"), n);
                    g.bench_with_input(id, &scene, |b, s| {
                        b.iter(|| {
                            model
                                .predict_into(&mut ws, s, rollout, &mut out)
                                .expect("predict")
                        })
                    });
                }
            }
        }
    }
    g.finish();
}

/// `n` agents spread uniformly at 100 m² each (about 0.8 neighbours within 5 m), seeded.
fn sparse_crowd(n: usize) -> Scene {
    let side = (n as f64).sqrt() * 10.0;
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * side
    };
    Scene::new((0..n).map(|_| Agent::new(&[[next(), next()]])).collect())
}

fn neighbours(c: &mut Criterion) {
    let mut g = c.benchmark_group("radius_neighbours");
    g.sample_size(20);
    let policy = NeighborPolicy::Radius { radius: 5.0 };
    // 512: the direct O(N²) scan; 513 and up: the grid.
    for n in [512, 513, 2048, 20_000] {
        let scene = sparse_crowd(n);
        g.bench_with_input(BenchmarkId::from_parameter(n), &scene, |b, s| {
            b.iter(|| s.neighbor_lists(&policy).expect("lists"))
        });
    }
    g.finish();
}

criterion_group!(benches, gru_step, encode, predict, neighbours);
criterion_main!(benches);
