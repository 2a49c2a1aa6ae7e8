//! The rollout's execution order depends on the number of threads (whole modes per thread, the
//! modes left over split into row blocks that synchronise per step); none of that may change a
//! bit. Every thread count and pool kind must reproduce the calling-thread result exactly, for
//! mode counts that divide evenly among the threads and ones that do not, scenes too small to
//! split, and every rollout family.

mod common;

use common::{small_config, walking};
use mfp_core::{Model, PointOfView, Prediction, Rollout, Workspace};

fn futures(n: usize, steps: usize) -> Vec<Vec<[f64; 2]>> {
    (0..n)
        .map(|i| {
            (0..steps)
                .map(|t| {
                    [
                        3.0 * i as f64 + 0.8 * t as f64,
                        -2.0 * i as f64 + 0.1 * t as f64,
                    ]
                })
                .collect()
        })
        .collect()
}

#[test]
fn every_thread_count_gives_the_calling_thread_result_bit_for_bit() {
    for modes in [1, 2, 3, 4] {
        let cfg = small_config(modes, PointOfView::Rotate);
        let model = Model::random(&cfg, 11 + modes as u64).unwrap();
        // 1 and 5: too few to split; 8, 13, 16, 40: row blocks (13 and 40 with a short last one).
        for n in [1, 5, 8, 9, 13, 16, 17, 25, 40] {
            let scene = walking([10.0, -4.0], n, cfg.hist_steps);
            let fut = futures(n, cfg.fut_steps);
            let given = vec![(n / 2, fut[n / 2].clone())];
            let rollouts = [
                Rollout::Interactive,
                Rollout::Independent,
                Rollout::Causal(&fut),
                Rollout::Hypothetical(&given),
            ];
            let mut reference: Vec<Vec<f32>> = Vec::new();
            let mut sequential = Workspace::with_threads(1);
            let mut out = Prediction::default();
            for r in rollouts {
                model
                    .predict_into(&mut sequential, &scene, r, &mut out)
                    .unwrap();
                reference.push(out.raw().to_vec());
                assert!(out.raw().iter().all(|v| v.is_finite()));
            }
            // 0: rayon's global pool; 2, 3, 4: own pools (4 > modes for most K).
            for threads in [0, 2, 3, 4] {
                let mut ws = Workspace::with_threads(threads);
                // Twice: a reused workspace keeps its plan and buffers and must agree too.
                for _ in 0..2 {
                    for (r, want) in rollouts.iter().zip(&reference) {
                        model.predict_into(&mut ws, &scene, *r, &mut out).unwrap();
                        assert!(
                            out.raw() == &want[..],
                            "K = {modes}, N = {n}, {threads} threads, {r:?}: differs from the \
                             calling thread"
                        );
                    }
                }
            }
        }
    }
}
