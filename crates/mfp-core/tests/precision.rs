//! Opt-in reduced-precision weight storage (`Model::with_weight_precision`): the f32 option is
//! the loaded model bit for bit, f16/bf16 change the predictions by what their rounding
//! explains, measured on every parity fixture after the full horizon of the interactive rollout.

mod common;

use common::{case_names, Case};
use mfp_core::{Model, Prediction, Rollout, WeightPrecision};

/// max |mean difference| in metres over agents, modes and every step of the horizon.
fn max_mean_diff(a: &Prediction, b: &Prediction) -> f64 {
    let mut worst = 0.0f64;
    for n in 0..a.n_agents() {
        for k in 0..a.modes() {
            for t in 0..a.fut_steps() {
                worst = worst.max((a.mean(n, k, t) - b.mean(n, k, t)).abs().max());
            }
        }
    }
    worst
}

fn predict(model: &Model, case: &Case) -> Prediction {
    model
        .predict(&case.scene(), Rollout::Interactive)
        .expect("predict")
}

#[test]
fn f32_option_is_the_loaded_model_bit_for_bit() {
    for name in case_names() {
        let case = Case::load(&name);
        let model = case.model();
        assert_eq!(model.weight_precision(), WeightPrecision::F32);
        let same = model
            .clone()
            .with_weight_precision(WeightPrecision::F32)
            .unwrap();
        let (a, b) = (predict(&model, &case), predict(&same, &case));
        let bits = |p: &Prediction| p.raw().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b), "{name}");
    }
}

/// Each fixture's figure is printed (`--nocapture`) for docs/model-format.md. The bounds are
/// sanity limits about ten times what was measured (worst f16 8.9e-4 m, bf16 8.4e-3 m on
/// these fixtures): the tight, derived bound is the kernel's
/// (`reduced_precision_products_stay_within_the_rounding_bound` in mfp-kernels).
#[test]
fn reduced_precision_changes_means_by_little_and_converts_every_matrix() {
    for (prec, limit) in [(WeightPrecision::F16, 0.01), (WeightPrecision::Bf16, 0.1)] {
        let mut worst = 0.0f64;
        for name in case_names() {
            let case = Case::load(&name);
            let model = case.model();
            let half = model.clone().with_weight_precision(prec).unwrap();
            assert_eq!(half.weight_precision(), prec);
            let d = max_mean_diff(&predict(&model, &case), &predict(&half, &case));
            println!("{name:<28} {prec:?}: max |mean diff| after the horizon {d:.2e} m");
            assert!(d > 0.0, "{name} {prec:?}: nothing changed");
            assert!(d < limit, "{name} {prec:?}: {d} m");
            worst = worst.max(d);
            // Widening back to f32 keeps the rounded weights: the same predictions.
            let back = half
                .clone()
                .with_weight_precision(WeightPrecision::F32)
                .unwrap();
            assert_eq!(back.weight_precision(), WeightPrecision::F32);
            assert_eq!(
                predict(&back, &case).raw(),
                predict(&half, &case).raw(),
                "{name}"
            );
        }
        println!("all fixtures {prec:?}: worst {worst:.2e} m");
    }
}
