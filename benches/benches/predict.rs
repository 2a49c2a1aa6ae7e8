//! End-to-end predictions on the reference architecture.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mfp_benches::{reference_model, traffic_scene};
use mfp_core::Rollout;

fn predict(c: &mut Criterion) {
    let mut g = c.benchmark_group("predict");
    g.sample_size(10);
    for modes in [1, 3, 5] {
        let model = reference_model(modes);
        for n in [1, 4, 16, 64, 128] {
            if modes != 3 && n > 16 {
                continue;
            }
            let scene = traffic_scene(n, 16, 0.2);
            for (name, rollout) in [
                ("interactive", Rollout::Interactive),
                ("independent", Rollout::Independent),
            ] {
                g.bench_with_input(
                    BenchmarkId::new(format!("{name}/k{modes}"), n),
                    &scene,
                    |b, s| b.iter(|| model.predict(s, rollout).unwrap()),
                );
            }
        }
    }
    g.finish();
}

criterion_group!(benches, predict);
criterion_main!(benches);
