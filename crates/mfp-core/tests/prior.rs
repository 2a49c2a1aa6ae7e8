//! The motion priors: a network whose output layer gives zero means predicts exactly the
//! constant-velocity (or constant-turn-rate) extrapolation of each agent's history, in every
//! rollout, both points of view, far from the origin. The extrapolation is computed here from the
//! world history by the normal equations of the line fit, independently of the engine's centred
//! least squares, and for the turn rate from the world displacements (the angle between two
//! displacements does not depend on the point of view); a decaying turn rate's angles by a running
//! geometric sum, not the engine's closed form. The scene-flow prior: without a memory the
//! constant-velocity model itself; with one, the memory's flow path; with a speed trend, the
//! trended path, in every mode or (`plain_modes`) in the first ones and the plain path in the rest.

use std::sync::Arc;

use mfp_core::scene_flow::{FlowParams, FlowSample, SceneMemory};
use mfp_core::weights::{serialize_model, tensor_layout};
use mfp_core::{Agent, Model, ModelConfig, PointOfView, Prediction, Rollout, Scene, Workspace};

const H: usize = 8;
const T: usize = 6;
const N: usize = 10;
/// Two units in the last place of the scene's 4.2e6 m coordinates (1 ulp = 0.93 nm there): the
/// mean and the extrapolation each round once when the offset is added to the position.
const TOL: f64 = 2.0 * f64::EPSILON * 4.2e6;

fn config(pov: PointOfView, fit: usize) -> ModelConfig {
    let mut c = ModelConfig::reference(3).with_constant_velocity(fit);
    c.hist_steps = H;
    c.fut_steps = T;
    c.encoder_size = 16;
    c.decoder_size = 12;
    c.input_embedding_size = 8;
    c.dyn_embedding_size = 8;
    c.nbr_atten_embedding_size = 12;
    c.dec_nbr_enc_size = 4;
    c.point_of_view = pov;
    c.bidirectional = pov == PointOfView::Rotate;
    c.remove_y_mean = false;
    c
}

/// Deterministic weights in ±1/√fan_in; with `zero_means` the mean rows and biases of every
/// `op.k` are zero, so the network's means are exactly 0 whatever it is fed.
fn model(c: &ModelConfig, zero_means: bool) -> Model {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    };
    let tensors: Vec<(String, Vec<usize>, Vec<f32>)> = tensor_layout(c)
        .into_iter()
        .map(|(name, shape)| {
            let fan_in = if shape.len() >= 2 {
                shape[1..].iter().product()
            } else {
                shape[0]
            };
            let bound = 1.0 / (fan_in.max(1) as f32).sqrt();
            let mut v: Vec<f32> = (0..shape.iter().product::<usize>())
                .map(|_| next() * bound)
                .collect();
            let is_op = name.starts_with("op.") && !name.starts_with("op_modes");
            if zero_means && is_op {
                // weight [5, D]: rows 0 and 1; bias [5]: entries 0 and 1.
                let row = if shape.len() == 2 { shape[1] } else { 1 };
                v[..2 * row].iter_mut().for_each(|x| *x = 0.0);
            }
            (name, shape, v)
        })
        .collect();
    Model::from_bytes(&serialize_model(c, &tensors).expect("serialize")).expect("model")
}

/// Curved, noisy paths around UTM-like coordinates, heading every which way.
fn scene() -> Scene {
    let agents = (0..N)
        .map(|a| {
            let af = a as f64;
            let (th, speed) = (0.9 * af, 2.0 + 0.7 * af);
            let pts: Vec<[f64; 2]> = (0..H)
                .map(|t| {
                    let tf = t as f64;
                    let wobble = 0.13 * ((7 * a + 3 * t) as f64).sin();
                    let turn = th + 0.08 * tf;
                    [
                        4.2e6 + 9.0 * af + speed * tf * turn.cos() + wobble,
                        -3.1e6 - 6.0 * af + speed * tf * turn.sin() - 0.5 * wobble,
                    ]
                })
                .collect();
            Agent::new(&pts)
        })
        .collect();
    Scene::new(agents)
}

/// World-frame velocity of `history` fitted to its last `fit` points: the slope of the line
/// through (i, p_i − p_now) by the normal equations.
fn velocity(history: &[[f64; 2]], fit: usize) -> [f64; 2] {
    let now = history[history.len() - 1];
    let pts = &history[history.len() - fit..];
    let n = fit as f64;
    let sx: f64 = (0..fit).map(|i| i as f64).sum();
    let sxx: f64 = (0..fit).map(|i| (i * i) as f64).sum();
    let slope = |d: usize| {
        let sy: f64 = pts.iter().map(|p| p[d] - now[d]).sum();
        let sxy: f64 = pts
            .iter()
            .enumerate()
            .map(|(i, p)| i as f64 * (p[d] - now[d]))
            .sum();
        (n * sxy - sx * sy) / (n * sxx - sx * sx)
    };
    [slope(0), slope(1)]
}

/// World-frame constant-velocity path of `history`: [`velocity`] extrapolated from p_now.
fn expected(history: &[[f64; 2]], fit: usize) -> Vec<[f64; 2]> {
    let now = history[history.len() - 1];
    let v = velocity(history, fit);
    (1..=T)
        .map(|s| [now[0] + s as f64 * v[0], now[1] + s as f64 * v[1]])
        .collect()
}

/// World-frame turn-rate path (docs/model-format.md): the [`velocity`] turned by `w` at the first
/// step and by `decay` times the previous turn at each later one, `w` the angle from the
/// displacement `k` steps before the last to the last, over k (0 when either is under 1 mm).
fn expected_turning(history: &[[f64; 2]], fit: usize, k: usize, decay: f64) -> Vec<[f64; 2]> {
    let now = history[history.len() - 1];
    let v = velocity(history, fit);
    let disp = |i: usize| {
        let (a, b) = (history[i - 1], history[i]);
        [b[0] - a[0], b[1] - a[1]]
    };
    let (d1, d0) = (disp(H - 1), disp(H - 1 - k));
    let long = |d: [f64; 2]| d[0].hypot(d[1]) >= 1e-3;
    let w = if long(d0) && long(d1) {
        (d0[0] * d1[1] - d0[1] * d1[0]).atan2(d0[0] * d1[0] + d0[1] * d1[1]) / k as f64
    } else {
        0.0
    };
    let (mut off, mut angle, mut turn) = ([0.0, 0.0], 0.0, w);
    (1..=T)
        .map(|_| {
            angle += turn;
            turn *= decay;
            let (sin, cos) = angle.sin_cos();
            off[0] += cos * v[0] - sin * v[1];
            off[1] += sin * v[0] + cos * v[1];
            [now[0] + off[0], now[1] + off[1]]
        })
        .collect()
}

fn max_err(pred: &Prediction, want: &[Vec<[f64; 2]>]) -> f64 {
    max_err_modes(pred, want, 0..pred.modes())
}

/// [`max_err`] over the modes `modes` only.
fn max_err_modes(pred: &Prediction, want: &[Vec<[f64; 2]>], modes: std::ops::Range<usize>) -> f64 {
    let mut worst = 0.0f64;
    for (n, w) in want.iter().enumerate() {
        if pred.is_fixed(n) {
            continue;
        }
        for k in modes.clone() {
            for (t, p) in w.iter().enumerate() {
                let m = pred.mean(n, k, t);
                worst = worst.max((m.x - p[0]).abs()).max((m.y - p[1]).abs());
            }
        }
    }
    worst
}

/// Every agent's history as plain points.
fn histories(scene: &Scene) -> Vec<Vec<[f64; 2]>> {
    scene
        .agents
        .iter()
        .map(|a| a.history.iter().map(|p| [p.x, p.y]).collect())
        .collect()
}

/// The interactive, independent and hypothetical predictions, the last with agent 0 driving a
/// plan 1 m beside `path` (its own prior path), so the others see a plan that is not their prior.
fn three_rollouts(
    model: &Model,
    scene: &Scene,
    path: &[[f64; 2]],
) -> Vec<(&'static str, Prediction)> {
    let plan: Vec<[f64; 2]> = path.iter().map(|p| [p[0] + 1.0, p[1]]).collect();
    let given = [(0usize, plan)];
    [
        ("interactive", Rollout::Interactive),
        ("independent", Rollout::Independent),
        ("hypothetical", Rollout::Hypothetical(&given)),
    ]
    .into_iter()
    .map(|(what, rollout)| (what, model.predict(scene, rollout).expect("predict")))
    .collect()
}

#[test]
fn zero_output_layer_predicts_constant_velocity_exactly() {
    let scene = scene();
    let hist = histories(&scene);
    for pov in [PointOfView::Translate, PointOfView::Rotate] {
        for fit in [2, 4] {
            let model = model(&config(pov, fit), true);
            let want: Vec<_> = hist.iter().map(|h| expected(h, fit)).collect();
            // The last displacement, spelled out, for fit 2.
            if fit == 2 {
                let h = &hist[3];
                let d = [h[H - 1][0] - h[H - 2][0], h[H - 1][1] - h[H - 2][1]];
                assert!((want[3][2][0] - (h[H - 1][0] + 3.0 * d[0])).abs() < 1e-9);
            }
            for (what, pred) in three_rollouts(&model, &scene, &want[0]) {
                let err = max_err(&pred, &want);
                println!("{pov:?} fit {fit} {what}: max |mean - cv| {err:.2e} m");
                assert!(
                    err <= TOL,
                    "{pov:?} fit {fit} {what}: {err:e} m off the constant-velocity path"
                );
            }
        }
    }
}

#[test]
fn zero_output_layer_predicts_the_constant_turn_rate_path_exactly() {
    let scene = scene();
    let hist = histories(&scene);
    for pov in [PointOfView::Translate, PointOfView::Rotate] {
        for (fit, k, decay) in [
            (2, 1, 1.0),
            (2, 2, 1.0),
            (4, 3, 1.0),
            (2, 2, 0.9),
            (4, 5, 0.0),
        ] {
            let c = config(pov, fit).with_constant_turn_rate(fit, k);
            let model = model(&c.with_turn_decay(decay), true);
            let turning = |g| -> Vec<_> {
                hist.iter()
                    .map(|h| expected_turning(h, fit, k, g))
                    .collect()
            };
            let (want, constant) = (turning(decay), turning(1.0));
            let cv: Vec<_> = hist.iter().map(|h| expected(h, fit)).collect();
            let case = format!("{pov:?} fit {fit} k {k} decay {decay}");
            for (what, pred) in three_rollouts(&model, &scene, &want[0]) {
                let err = max_err(&pred, &want);
                println!("{case} {what}: max |mean - ctr| {err:.2e} m");
                assert!(err <= TOL, "{case} {what}: {err:e} m off the turning path");
                // The paths curve (0.08 rad per step): the turn is no rounding matter, and
                // neither is the decay.
                assert!(max_err(&pred, &cv) > 0.05, "{case} {what}");
                if decay < 1.0 {
                    let off = max_err(&pred, &constant);
                    println!("{case} {what}: {off:.2e} m off the constant turn rate");
                    assert!(off > 0.05, "{case} {what}");
                }
            }
        }
    }
}

/// Row-block tasks (several threads, N ≥ 8) feed back the same prior positions as one task per
/// mode: identical results, bit for bit.
#[test]
fn prior_feedback_is_the_same_on_any_thread_count() {
    let scene = scene();
    for (pov, turn) in [
        (PointOfView::Translate, false),
        (PointOfView::Rotate, false),
        (PointOfView::Rotate, true),
    ] {
        let c = config(pov, 3);
        let c = if turn {
            c.with_constant_turn_rate(3, 2)
        } else {
            c
        };
        let model = model(&c, false);
        let (mut one, mut four) = (Workspace::with_threads(1), Workspace::with_threads(4));
        let (mut a, mut b) = (Prediction::default(), Prediction::default());
        model
            .predict_into(&mut one, &scene, Rollout::Interactive, &mut a)
            .unwrap();
        model
            .predict_into(&mut four, &scene, Rollout::Interactive, &mut b)
            .unwrap();
        assert_eq!(a.raw(), b.raw());
        assert_eq!(a.pos_enc(), b.pos_enc());
        // A non-zero network really moves the means off the prior path.
        let hist: Vec<Vec<[f64; 2]>> = scene
            .agents
            .iter()
            .map(|g| g.history.iter().map(|p| [p.x, p.y]).collect())
            .collect();
        let want: Vec<_> = hist.iter().map(|h| expected(h, 3)).collect();
        assert!(max_err(&a, &want) > 1e-3);
    }
}

/// A memory of samples 0.5 m beside every agent's constant-velocity path, moving along it but
/// turned 0.3 rad to the left: where the agents go, the place's flow bends.
fn bent_memory(hist: &[Vec<[f64; 2]>], fit: usize, params: FlowParams) -> SceneMemory {
    let (c, s) = (0.3f64.cos(), 0.3f64.sin());
    let mut samples = Vec::new();
    for h in hist {
        let v = velocity(h, fit);
        for p in expected(h, fit) {
            samples.push(FlowSample {
                time: 0.0,
                position: [p[0] + 0.5, p[1] - 0.5],
                velocity: [c * v[0] - s * v[1], s * v[0] + c * v[1]],
            });
        }
    }
    let mut memory = SceneMemory::new(params, samples.len()).expect("memory");
    memory.observe(&samples).expect("finite");
    memory
}

fn flow_params() -> FlowParams {
    FlowParams {
        radius: 3.0,
        relax: 0.3,
        ..FlowParams::PEDESTRIANS
    }
}

#[test]
fn the_scene_flow_prior_without_a_memory_is_the_constant_velocity_model_bit_for_bit() {
    let scene = scene();
    for pov in [PointOfView::Translate, PointOfView::Rotate] {
        let cv = model(&config(pov, 2), false);
        let flow = model(&config(pov, 2).with_scene_flow(2, flow_params()), false);
        for rollout in [Rollout::Interactive, Rollout::Independent] {
            let (a, b) = (
                cv.predict(&scene, rollout).unwrap(),
                flow.predict(&scene, rollout).unwrap(),
            );
            assert_eq!(a.raw(), b.raw(), "{pov:?}");
            for n in 0..N {
                assert_eq!(a.log_mode_probs(n), b.log_mode_probs(n), "{pov:?}");
                for (k, t) in (0..3).flat_map(|k| (0..T).map(move |t| (k, t))) {
                    assert_eq!(a.mean(n, k, t), b.mean(n, k, t), "{pov:?} agent {n}");
                    assert_eq!(a.cov(n, k, t), b.cov(n, k, t), "{pov:?} agent {n}");
                }
            }
        }
    }
}

#[test]
fn a_zero_output_layer_with_a_memory_predicts_the_flow_path() {
    let scene = scene();
    let hist = histories(&scene);
    for pov in [PointOfView::Translate, PointOfView::Rotate] {
        let params = flow_params();
        let model = model(&config(pov, 2).with_scene_flow(2, params), true);
        let memory = Arc::new(bent_memory(&hist, 2, params));
        let want: Vec<Vec<[f64; 2]>> = hist
            .iter()
            .map(|h| {
                let mut path = vec![[0.0; 2]; T];
                memory.flow_path(h[H - 1], velocity(h, 2), &mut path);
                path
            })
            .collect();
        let cv: Vec<_> = hist.iter().map(|h| expected(h, 2)).collect();
        let with = scene.clone().with_memory(Arc::clone(&memory));
        for (what, pred) in three_rollouts(&model, &with, &want[0]) {
            let err = max_err(&pred, &want);
            println!("{pov:?} {what}: max |mean - flow path| {err:.2e} m");
            // The flow path is rotated into each point of view and back: a few more roundings.
            assert!(
                err <= 4.0 * TOL,
                "{pov:?} {what}: {err:e} m off the flow path"
            );
            assert!(
                max_err(&pred, &cv) > 0.3,
                "{pov:?} {what}: the memory bends nothing"
            );
        }
        // The likelihood sees the same base: the flow path itself is likelier than CV's.
        let lw = model.log_likelihood(&with, &want).unwrap();
        let lc = model.log_likelihood(&with, &cv).unwrap();
        assert!(
            lw.trajectory.iter().zip(&lc.trajectory).all(|(w, c)| w > c),
            "{pov:?}"
        );
    }
}

#[test]
fn a_zero_output_layer_with_a_speed_trend_predicts_the_trended_path_with_or_without_a_memory() {
    for plain_modes in [0, 1, 2] {
        trended_and_plain_modes(FlowParams {
            trend_fit: 5,
            trend_steps: 4,
            plain_modes,
            ..flow_params()
        });
    }
}

/// The first `3 - plain_modes` modes of a zero output layer predict the trended path, the others
/// the path without the trend, in every rollout, with and without a memory.
fn trended_and_plain_modes(params: FlowParams) {
    let scene = scene();
    let hist = histories(&scene);
    let first_plain = 3 - params.plain_modes;
    // Each agent's own speed trend, from its world history (the engine's definition).
    let trends: Vec<f64> = hist
        .iter()
        .map(|h| {
            let pts: Vec<_> = h
                .iter()
                .map(|p| nalgebra::Vector2::new(p[0], p[1]))
                .collect();
            mfp_core::prior::speed_trend(&pts, 5)
        })
        .collect();
    assert!(trends.iter().any(|a| a.abs() > 1e-3), "{trends:?}");
    for pov in [PointOfView::Translate, PointOfView::Rotate] {
        let model = model(&config(pov, 2).with_scene_flow(2, params), true);
        let memory = Arc::new(bent_memory(&hist, 2, params));
        let cv: Vec<_> = hist.iter().map(|h| expected(h, 2)).collect();
        for with_memory in [false, true] {
            let paths = |trended: bool| -> Vec<Vec<[f64; 2]>> {
                hist.iter()
                    .zip(&trends)
                    .map(|(h, &a)| {
                        let a = if trended { a } else { 0.0 };
                        let mut path = vec![[0.0; 2]; T];
                        if with_memory {
                            memory.flow_path_trended(h[H - 1], velocity(h, 2), a, &mut path);
                        } else {
                            params.trend_path(h[H - 1], velocity(h, 2), a, &mut path);
                        }
                        path
                    })
                    .collect()
            };
            let (want, plain) = (paths(true), paths(false));
            let given = if with_memory {
                scene.clone().with_memory(Arc::clone(&memory))
            } else {
                scene.clone()
            };
            let what_p = format!("plain_modes {}", params.plain_modes);
            for (what, pred) in three_rollouts(&model, &given, &want[0]) {
                let err = max_err_modes(&pred, &want, 0..first_plain);
                let err_plain = max_err_modes(&pred, &plain, first_plain..3);
                println!(
                    "{pov:?} {what_p} memory {with_memory} {what}: max |mean - trended path| \
                     {err:.2e} m, |mean - plain path| {err_plain:.2e} m"
                );
                assert!(
                    err <= 4.0 * TOL && err_plain <= 4.0 * TOL,
                    "{pov:?} {what_p} {what}: {err:e} / {err_plain:e} m off the paths"
                );
                assert!(
                    max_err_modes(&pred, &cv, 0..first_plain) > 0.05,
                    "{pov:?} {what}: the trend changes nothing"
                );
                if params.plain_modes > 0 {
                    assert!(
                        max_err_modes(&pred, &want, first_plain..3) > 0.05,
                        "{pov:?} {what_p} {what}: the plain modes have the trend"
                    );
                }
            }
        }
    }
}

#[test]
fn a_memory_is_refused_by_other_priors_and_for_other_parameters() {
    let scene = scene();
    let hist = histories(&scene);
    let memory = Arc::new(bent_memory(&hist, 2, flow_params()));
    let cv = model(&config(PointOfView::Rotate, 2), false);
    let err = cv
        .predict(
            &scene.clone().with_memory(Arc::clone(&memory)),
            Rollout::Interactive,
        )
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`memory`") && err.contains("no scene_flow prior"),
        "{err}"
    );
    let other = FlowParams {
        radius: 1.0,
        ..flow_params()
    };
    let flow = model(
        &config(PointOfView::Rotate, 2).with_scene_flow(2, other),
        false,
    );
    let err = flow
        .predict(&scene.with_memory(memory), Rollout::Interactive)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`memory`") && err.contains("built for"),
        "{err}"
    );
}
