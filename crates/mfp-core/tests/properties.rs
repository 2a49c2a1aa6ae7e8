//! Properties the math guarantees, on seeded random-weight models: invariances of the point of
//! view, normalisation, the mixture identity of the trajectory likelihood, and agreement of the
//! sampler with the exact density.

mod common;

use common::{small_config, walking as scene};
use mfp_core::{Agent, Model, PointOfView, Rollout, Scene};
use nalgebra::{Matrix2, Rotation2, Vector2};

fn futures(pred: &mfp_core::Prediction, k: usize, shift: f64) -> Vec<Vec<[f64; 2]>> {
    (0..pred.n_agents())
        .map(|n| {
            (0..pred.fut_steps())
                .map(|t| {
                    let m = pred.mean(n, k, t);
                    [m.x + shift, m.y - 0.5 * shift]
                })
                .collect()
        })
        .collect()
}

#[test]
fn predictions_translate_with_the_scene_even_at_utm_scale() {
    let model = Model::random(&small_config(3, PointOfView::Translate), 1).unwrap();
    let a = model
        .predict(&scene([0.0, 0.0], 4, 6), Rollout::Interactive)
        .unwrap();
    let off = [512_345.6, 5_412_987.3];
    let b = model
        .predict(&scene(off, 4, 6), Rollout::Interactive)
        .unwrap();
    for n in 0..4 {
        for k in 0..3 {
            assert!((a.mode_prob(n, k) - b.mode_prob(n, k)).abs() < 1e-6);
            for t in 0..8 {
                let d = b.mean(n, k, t) - a.mean(n, k, t) - Vector2::new(off[0], off[1]);
                assert!(d.norm() < 1e-6, "agent {n} mode {k} step {t}: {d}");
                assert!((b.cov(n, k, t) - a.cov(n, k, t)).norm() < 1e-6);
            }
        }
    }
}

#[test]
fn predictions_rotate_with_the_scene_under_the_rotating_point_of_view() {
    let model = Model::random(&small_config(2, PointOfView::Rotate), 2).unwrap();
    let base = scene([1.0, -2.0], 3, 6);
    let rot = Rotation2::new(0.9);
    let turned = Scene::new(
        base.agents
            .iter()
            .map(|a| Agent {
                history: a.history.iter().map(|p| rot * p).collect(),
                heading: None,
            })
            .collect(),
    );
    let a = model.predict(&base, Rollout::Interactive).unwrap();
    let b = model.predict(&turned, Rollout::Interactive).unwrap();
    for n in 0..3 {
        for k in 0..2 {
            assert!((a.mode_prob(n, k) - b.mode_prob(n, k)).abs() < 1e-5);
            for t in 0..8 {
                assert!((rot * a.mean(n, k, t) - b.mean(n, k, t)).norm() < 1e-4);
                let r = rot.matrix();
                let ca: Matrix2<f64> = r * a.cov(n, k, t) * r.transpose();
                assert!((ca - b.cov(n, k, t)).norm() < 1e-4 * (1.0 + ca.norm()));
            }
        }
    }
}

#[test]
fn mode_probabilities_sum_to_one() {
    for modes in [1, 3, 5] {
        let model = Model::random(&small_config(modes, PointOfView::Translate), 3).unwrap();
        let p = model
            .predict(&scene([0.0, 0.0], 5, 6), Rollout::Independent)
            .unwrap();
        for n in 0..5 {
            let s: f64 = (0..modes).map(|k| p.mode_prob(n, k)).sum();
            assert!((s - 1.0).abs() < 1e-12, "K = {modes}: {s}");
        }
    }
}

/// Independent closed form: log Σ_k π_k Π_t N(y_t; μ_kt, Σ_kt) with Σ inverted by nalgebra.
#[test]
fn trajectory_likelihood_is_the_log_mixture_of_products() {
    let model = Model::random(&small_config(3, PointOfView::Rotate), 4).unwrap();
    let s = scene([3.0, 4.0], 4, 6);
    let pred = model.predict(&s, Rollout::Interactive).unwrap();
    let fut = futures(&pred, 1, 0.3);
    let lik = pred.likelihood(&fut);
    for n in 0..4 {
        let mut mix = 0.0;
        for k in 0..3 {
            let mut prod = 1.0;
            for (t, y) in fut[n].iter().enumerate() {
                let d = Vector2::new(y[0], y[1]) - pred.mean(n, k, t);
                let c = pred.cov(n, k, t);
                let q = (d.transpose() * c.try_inverse().unwrap() * d)[0];
                prod *= (-0.5 * q).exp() / (2.0 * std::f64::consts::PI * c.determinant().sqrt());
            }
            mix += pred.mode_prob(n, k) * prod;
        }
        let want = mix.ln();
        assert!(
            (lik.trajectory[n] - want).abs() < 1e-6 * want.abs().max(1.0),
            "agent {n}"
        );
        let post: f64 = lik.posterior[n * 3..n * 3 + 3].iter().sum();
        assert!((post - 1.0).abs() < 1e-12);
    }
}

/// The fraction of samples falling in a box equals the exact density integrated over it.
#[test]
fn samples_agree_with_the_exact_marginal_density() {
    let model = Model::random(&small_config(3, PointOfView::Translate), 5).unwrap();
    let pred = model
        .predict(&scene([0.0, 0.0], 2, 6), Rollout::Interactive)
        .unwrap();
    let (num, n, t) = (40_000, 1, 7);
    let samples = pred.sample(num, 11);
    let centre = pred.mean(n, 0, t);
    let half = 2.0 * pred.cov(n, 0, t).diagonal().map(f64::sqrt);
    let inside = (0..num)
        .filter(|s| {
            let p = samples[(s * pred.n_agents() + n) * pred.fut_steps() + t];
            (p - centre).abs() <= half
        })
        .count() as f64
        / num as f64;
    // Midpoint quadrature of the mixture marginal over the box.
    let g = 200;
    let mut mass = 0.0;
    for i in 0..g {
        for j in 0..g {
            let p = centre
                + Vector2::new(
                    half.x * (2.0 * (i as f64 + 0.5) / g as f64 - 1.0),
                    half.y * (2.0 * (j as f64 + 0.5) / g as f64 - 1.0),
                );
            let dens: f64 = (0..3)
                .map(|k| {
                    let l = pred.frame(n).to_local(p);
                    pred.mode_prob(n, k) * pred.local(n, k, t).log_density(l).exp()
                })
                .sum();
            mass += dens * (4.0 * half.x * half.y) / (g * g) as f64;
        }
    }
    let se = (mass * (1.0 - mass) / num as f64).sqrt();
    assert!(
        (inside - mass).abs() < 4.0 * se + 1e-3,
        "sampled {inside}, exact {mass}"
    );
    assert_eq!(
        samples,
        pred.sample(num, 11),
        "sampling is deterministic in the seed"
    );
}

#[test]
fn hypothetical_plans_change_the_others_and_are_reported_as_given() {
    let model = Model::random(&small_config(2, PointOfView::Translate), 6).unwrap();
    let s = scene([0.0, 0.0], 3, 6);
    let free = model.predict(&s, Rollout::Interactive).unwrap();
    let plan: Vec<[f64; 2]> = (0..8).map(|t| [20.0 - t as f64, 5.0]).collect();
    let hyp = model
        .predict(&s, Rollout::Hypothetical(&[(0, plan.clone())]))
        .unwrap();
    assert!(hyp.is_fixed(0) && !hyp.is_fixed(1));
    assert_eq!(hyp.mean(0, 1, 3), Vector2::new(plan[3][0], plan[3][1]));
    let moved = (0..8)
        .map(|t| (hyp.mean(1, 0, t) - free.mean(1, 0, t)).norm())
        .fold(0.0, f64::max);
    assert!(moved > 1e-6, "the others react to the plan");
    // Eq. 6 likelihoods skip the fixed agent.
    let fut = futures(&free, 0, 0.1);
    let lik = model
        .conditional_log_likelihood(&s, &[(0, plan)], &fut)
        .unwrap();
    assert!(!lik.evaluated[0] && lik.trajectory[0].is_nan());
    assert!(lik.evaluated[1] && lik.trajectory[1].is_finite());
}

#[test]
fn predictions_are_deterministic() {
    let model = Model::random(&small_config(3, PointOfView::Translate), 7).unwrap();
    let s = scene([0.0, 0.0], 6, 6);
    let a = model.predict(&s, Rollout::Interactive).unwrap();
    let b = model.predict(&s, Rollout::Interactive).unwrap();
    assert_eq!(a.raw(), b.raw());
}

#[test]
fn points_too_far_for_f32_are_refused_with_the_agent() {
    let model = Model::random(&small_config(2, PointOfView::Translate), 8).unwrap();
    let mut s = scene([0.0, 0.0], 3, 6);
    s.agents[1].history[0].x = 1e300;
    let e = model
        .predict(&s, Rollout::Interactive)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("agent 1") && e.contains("history position 0"),
        "{e}"
    );
    let mut far = scene([0.0, 0.0], 2, 6);
    for p in far.agents[1].history.iter_mut() {
        p.x += 1e9;
    }
    let listed = far.clone().with_neighbors(vec![vec![1], vec![]]);
    let e = model
        .predict(&listed, Rollout::Interactive)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("neighbors of agent 0") && e.contains("agent 1"),
        "{e}"
    );
    // By policy, agents that far apart are not neighbours: each is encoded in its own frame.
    let alone = far.clone().with_neighbors(vec![vec![], vec![]]);
    let a = model.predict(&alone, Rollout::Interactive).unwrap();
    let b = model.predict(&far, Rollout::Interactive).unwrap();
    assert_eq!(a.raw(), b.raw());
}
