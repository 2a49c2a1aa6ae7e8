//! Planning by hypothetical rollouts: the disc probability against closed form and Monte Carlo,
//! risk and likelihood orderings on the shipped vehicle model, and bad input.

use mfp_core::disc::disc_probability;
use mfp_core::planning::PlanOptions;
use mfp_core::{Agent, MfpError, Model, ModelConfig, Path2, Rollout, Scene};
use nalgebra::{Matrix2, Vector2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

fn vehicle_model() -> Model {
    Model::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../weights/default.safetensors"
    ))
    .expect("weights/default.safetensors is part of the repository")
}

/// An agent that has driven at constant velocity `v` (m/s) and is now at `now`.
fn driver(now: [f64; 2], v: [f64; 2], model: &Model) -> Agent {
    let (h, dt) = (model.hist_steps(), model.config().dt);
    let hist: Vec<[f64; 2]> = (0..h)
        .map(|i| {
            let back = (h - 1 - i) as f64 * dt;
            [now[0] - v[0] * back, now[1] - v[1] * back]
        })
        .collect();
    Agent::new(&hist)
}

/// The ego at (0, −16) driving +y at 8 m/s and a car at (−16, 0) driving +x at 8 m/s: both
/// reach the crossing point (0, 0) in 2 s.
fn crossing(model: &Model) -> Scene {
    Scene::new(vec![
        driver([0.0, -16.0], [0.0, 8.0], model),
        driver([-16.0, 0.0], [8.0, 0.0], model),
    ])
}

/// The ego's plan along +y from y = −16 with speed profile `speed(time)`.
fn along_y(model: &Model, speed: impl Fn(f64) -> f64) -> Path2 {
    let dt = model.config().dt;
    let mut y = -16.0;
    (1..=model.fut_steps())
        .map(|s| {
            y += speed((s as f64 - 0.5) * dt) * dt;
            [0.0, y]
        })
        .collect()
}

fn go(model: &Model) -> Path2 {
    along_y(model, |_| 8.0)
}

/// Brake at 4 m/s² to a stop at y = −8, short of the crossing.
fn yield_plan(model: &Model) -> Path2 {
    along_y(model, |t| (8.0 - 4.0 * t).max(0.0))
}

#[test]
fn disc_probability_matches_the_closed_form_of_a_centred_isotropic_normal() {
    for sigma in [0.05, 0.3, 1.0, 4.0, 50.0] {
        for r in [0.1, 1.0, 3.0, 20.0] {
            let cov = Matrix2::identity() * (sigma * sigma);
            let c = Vector2::new(3.0, -2.0);
            let got = disc_probability(c, &cov, c, r);
            let want = -(-(r * r) / (2.0 * sigma * sigma)).exp_m1();
            assert!(
                (got - want).abs() < 1e-10,
                "sigma {sigma} r {r}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn disc_probability_matches_monte_carlo_for_general_normals() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = 400_000;
    // (mean − centre, σx, σy, ρ, radius)
    let cases = [
        ([1.0, 0.5], 1.0, 0.3, 0.6, 1.5),
        ([0.0, 0.0], 2.0, 0.1, -0.9, 1.0),
        ([3.0, -1.0], 0.5, 2.5, 0.2, 2.0),
        ([0.2, 0.1], 0.01, 0.02, 0.99, 0.015),
        ([5.0, 0.0], 1.5, 1.5, 0.0, 3.0),
    ];
    for (d, sx, sy, rho, r) in cases {
        let c = rho * sx * sy;
        let cov = Matrix2::new(sx * sx, c, c, sy * sy);
        let mean = Vector2::new(d[0], d[1]);
        let got = disc_probability(mean, &cov, Vector2::zeros(), r);
        let l = cov.cholesky().unwrap().l();
        let hits = (0..n)
            .filter(|_| {
                let z = Vector2::new(rng.sample(StandardNormal), rng.sample(StandardNormal));
                (mean + l * z).norm() < r
            })
            .count();
        let mc = hits as f64 / n as f64;
        let se = (mc * (1.0 - mc) / n as f64).sqrt().max(1e-6);
        assert!(
            (got - mc).abs() < 4.5 * se,
            "case {d:?} {sx} {sy} {rho} {r}: {got} vs Monte Carlo {mc} ± {se}"
        );
    }
}

#[test]
fn a_plan_into_the_others_path_is_riskier_than_one_that_keeps_clear() {
    let model = vehicle_model();
    let scene = crossing(&model);
    let plans = [go(&model), yield_plan(&model)];
    let s = model
        .score_plans(&scene, 0, &plans, &PlanOptions::default())
        .unwrap();
    let (g, y) = (&s[0], &s[1]);
    assert!(
        g.p_within > y.p_within + 0.3,
        "go {} vs yield {}",
        g.p_within,
        y.p_within
    );
    let (dg, dy) = (
        g.expected_min_distance.unwrap(),
        y.expected_min_distance.unwrap(),
    );
    assert!(dg + 2.0 < dy, "E[min distance] go {dg} vs yield {dy}");
    for x in &s {
        assert_eq!(x.riskiest_agent, Some(1));
        assert_eq!(x.p_within_agent[0], 0.0);
        assert!(x.p_within_lower <= x.p_within && x.p_within <= x.p_within_upper);
        assert!(x.prediction.is_fixed(0) && !x.prediction.is_fixed(1));
    }
}

#[test]
fn the_egos_most_likely_future_is_the_likeliest_of_its_shifted_variants_under_its_mode() {
    let model = vehicle_model();
    let scene = crossing(&model);
    let pred = model.predict(&scene, Rollout::Interactive).unwrap();
    let best = (0..model.modes())
        .max_by(|&a, &b| pred.mode_prob(0, a).total_cmp(&pred.mode_prob(0, b)))
        .unwrap();
    let own: Path2 = (0..model.fut_steps())
        .map(|t| {
            let m = pred.mean(0, best, t);
            [m.x, m.y]
        })
        .collect();
    let start = [0.0, -16.0];
    let mut plans = vec![own.clone()];
    for dx in [-1.0, -0.5, -0.2, 0.2, 0.5, 1.0] {
        plans.push(own.iter().map(|p| [p[0] + dx, p[1]]).collect());
    }
    for scale in [0.8, 0.95, 1.05, 1.2] {
        plans.push(
            own.iter()
                .map(|p| [p[0], start[1] + scale * (p[1] - start[1])])
                .collect(),
        );
    }
    let s = model
        .score_plans(&scene, 0, &plans, &PlanOptions::default())
        .unwrap();
    // Under the mode it came from (log p_k = log L + log posterior_k − log π_k): the mixture as a
    // whole may favour a variant that moves toward another mode.
    let under_best = |x: &mfp_core::planning::PlanScore| {
        x.log_likelihood + x.mode_posterior[best].ln() - pred.mode_prob(0, best).ln()
    };
    for v in &s[1..] {
        assert!(
            under_best(&s[0]) > under_best(v),
            "own {} vs variant {} {} (under mode {best})",
            under_best(&s[0]),
            v.plan,
            under_best(v)
        );
    }
    // (Which mode the posterior then favours is the model's business: the shipped vehicle model's
    // likeliest mode is a wide one, and a sharper mode near its mean takes that path's posterior.)
    assert!(s[0].mode_posterior.iter().all(|p| (0.0..=1.0).contains(p)));
}

/// The shipped vehicle model's file with its `time_correlation` taken out: the same network
/// with independent steps.
fn independent_steps(model: &Model) -> Model {
    let bytes = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../weights/default.safetensors"
    ))
    .unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let mut info = meta.metadata().clone().unwrap();
    let mut config: serde_json::Value = serde_json::from_str(&info["mfp.config"]).unwrap();
    config.as_object_mut().unwrap().remove("time_correlation");
    info.insert("mfp.config".into(), config.to_string());
    let stripped =
        Model::from_bytes(&safetensors::serialize(st.tensors(), Some(info)).unwrap()).unwrap();
    assert!(stripped.time_correlation().is_none() && model.time_correlation().is_some());
    stripped
}

/// p_within (exact with independent steps) against Monte Carlo over the independent model's
/// samples; p_within_sampled and E[min dist] against Monte Carlo over the samples of the model
/// as shipped, whose steps are correlated, and of the independent one.
#[test]
fn risk_figures_match_monte_carlo_over_the_models_own_samples() {
    let shipped = vehicle_model();
    let independent = independent_steps(&shipped);
    for (model, exact) in [(&independent, true), (&shipped, false)] {
        risk_figures_against_monte_carlo(model, exact);
    }
}

fn risk_figures_against_monte_carlo(model: &Model, exact: bool) {
    let scene = crossing(model);
    // Creeping plans that reach the crossing late, for probabilities away from 0 and 1.
    let plans: Vec<Path2> = [3.0, 5.0, 6.5, 8.0]
        .iter()
        .map(|&v| along_y(model, move |_| v))
        .collect();
    let options = PlanOptions {
        radius: 2.5,
        distance_samples: 20_000,
        seed: 5,
    };
    let s = model.score_plans(&scene, 0, &plans, &options).unwrap();
    let draws = 20_000;
    let (n_a, t_n) = (scene.len(), model.fut_steps());
    for (x, plan) in s.iter().zip(&plans) {
        let samples = x.prediction.sample(draws, 99);
        let (mut hits, mut dsum) = (0usize, 0.0);
        for d in 0..draws {
            let mut best = f64::INFINITY;
            for j in 1..n_a {
                for (t, p) in plan.iter().enumerate() {
                    let q = samples[(d * n_a + j) * t_n + t];
                    best = best.min((q - Vector2::new(p[0], p[1])).norm());
                }
            }
            hits += usize::from(best < options.radius);
            dsum += best;
        }
        let mc = hits as f64 / draws as f64;
        let se = (mc * (1.0 - mc) / draws as f64).sqrt().max(1e-4);
        if exact {
            assert!(
                (x.p_within - mc).abs() < 4.5 * se,
                "plan {}: {} vs Monte Carlo {mc} ± {se}",
                x.plan,
                x.p_within
            );
        }
        // Two independent estimates of one probability.
        let sampled = x.p_within_sampled.unwrap();
        assert!(
            (sampled - mc).abs() < 4.5 * std::f64::consts::SQRT_2 * se,
            "plan {}: sampled {sampled} vs Monte Carlo {mc} ± {se}",
            x.plan
        );
        let md = dsum / draws as f64;
        let tol = 4.5 * std::f64::consts::SQRT_2 * x.expected_min_distance_se.unwrap() + 1e-9;
        assert!(
            (x.expected_min_distance.unwrap() - md).abs() < tol,
            "plan {}: E[min d] {:?} vs {md}",
            x.plan,
            x.expected_min_distance
        );
    }
    assert!(s.iter().any(|x| x.p_within > 0.05 && x.p_within < 0.95));
}

#[test]
fn parallel_scores_equal_one_rollout_per_plan() {
    let model = vehicle_model();
    let scene = crossing(&model);
    let plans = [go(&model), yield_plan(&model)];
    let s = model
        .score_plans(&scene, 0, &plans, &PlanOptions::default())
        .unwrap();
    for (x, plan) in s.iter().zip(&plans) {
        let given = [(0usize, plan.clone())];
        let p = model
            .predict(&scene, Rollout::Hypothetical(&given))
            .unwrap();
        for t in 0..model.fut_steps() {
            for k in 0..model.modes() {
                assert_eq!(p.mean(1, k, t), x.prediction.mean(1, k, t));
            }
        }
    }
    let again = model
        .score_plans(&scene, 0, &plans, &PlanOptions::default())
        .unwrap();
    for (a, b) in s.iter().zip(&again) {
        assert_eq!(a.p_within, b.p_within);
        assert_eq!(a.log_likelihood, b.log_likelihood);
        assert_eq!(a.expected_min_distance, b.expected_min_distance);
    }
}

#[test]
fn bad_plans_are_named_and_never_panic() {
    let mut config = ModelConfig::reference(2);
    (config.hist_steps, config.fut_steps) = (4, 5);
    let model = Model::random(&config, 3).unwrap();
    let walk = |y: f64| Agent::new(&[[0.0, y], [0.4, y], [0.8, y], [1.2, y]]);
    let scene = Scene::new(vec![walk(0.0), walk(2.0)]);
    let ok: Path2 = (1..=5).map(|t| [1.2 + 0.4 * t as f64, 0.0]).collect();
    let o = PlanOptions::default();
    let plan_err = |plans: &[Path2]| match model.score_plans(&scene, 0, plans, &o) {
        Err(MfpError::Plan { plan, reason }) => (plan, reason),
        other => panic!("expected a plan error, got {other:?}"),
    };
    let (i, why) = plan_err(&[ok.clone(), ok[..4].to_vec()]);
    assert_eq!(i, 1);
    assert!(why.contains("4 positions"), "{why}");
    let mut nan = ok.clone();
    nan[2][1] = f64::NAN;
    let (i, why) = plan_err(&[ok.clone(), ok.clone(), nan]);
    assert_eq!((i, why.as_str()), (2, "position 2 is not finite"));
    let mut far = ok.clone();
    far[4] = [1e300, 0.0];
    assert_eq!(plan_err(&[far]).0, 0);

    let arg = |r: mfp_core::Result<_>| match r {
        Err(MfpError::Argument { argument, .. }) => argument,
        other => panic!(
            "expected an argument error, got {:?}",
            other.map(|_: Vec<_>| ())
        ),
    };
    let plans = [ok.clone()];
    assert_eq!(arg(model.score_plans(&scene, 2, &plans, &o)), "ego");
    for radius in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e300] {
        let o = PlanOptions { radius, ..o };
        assert_eq!(arg(model.score_plans(&scene, 0, &plans, &o)), "radius");
    }
    let o0 = PlanOptions {
        distance_samples: 0,
        ..o
    };
    assert_eq!(
        arg(model.score_plans(&scene, 0, &plans, &o0)),
        "distance_samples"
    );
    assert!(model.score_plans(&scene, 0, &[], &o).unwrap().is_empty());

    // The ego alone: nobody to meet.
    let alone = Scene::new(vec![walk(0.0)]);
    let s = model.score_plans(&alone, 0, &plans, &o).unwrap();
    assert_eq!(s[0].p_within, 0.0);
    assert_eq!(s[0].riskiest_agent, None);
    assert_eq!(s[0].expected_min_distance, None);
    assert!(s[0].log_likelihood.is_finite());
}
