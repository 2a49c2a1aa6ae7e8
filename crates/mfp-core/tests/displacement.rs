//! Displacement history inputs (`history_input = "displacement"`): what the encoder sees is
//! checked against closed forms, and the prediction is invariant to what it must be.
//!
//! - An agent moving by exactly `displacement_mean` every step feeds zeros: its encoding is the
//!   one a position-input model with the same weights and one history step fewer gives a
//!   stationary agent (zero local positions), so step 0 feeds nothing.
//! - Scaling each displacement component and its mean and std by the same factor changes no
//!   encoder input.
//! - Translating the whole scene translates every mean by the same vector and changes nothing
//!   else, in every rollout, both points of view, with and without the prior.

use mfp_core::weights::tensor_layout;
use mfp_core::{Agent, Model, ModelConfig, PointOfView, Prediction, Rollout, Scene};

const H: usize = 7;
const T: usize = 5;

fn config(pov: PointOfView) -> ModelConfig {
    let mut c = ModelConfig::reference(3).with_displacement_inputs([0.4, -0.15], [0.5, 0.2]);
    c.hist_steps = H;
    c.fut_steps = T;
    c.encoder_size = 12;
    c.decoder_size = 10;
    c.input_embedding_size = 6;
    c.dyn_embedding_size = 6;
    c.nbr_atten_embedding_size = 10;
    c.dec_nbr_enc_size = 4;
    c.point_of_view = pov;
    c.bidirectional = pov == PointOfView::Rotate;
    c
}

/// Curved walks with different speeds around `origin`.
fn scene(origin: [f64; 2], n: usize) -> Scene {
    Scene::new(
        (0..n)
            .map(|i| {
                let (v, w) = (0.3 + 0.2 * i as f64, 0.05 * i as f64 - 0.1);
                let h: Vec<[f64; 2]> = (0..H)
                    .map(|t| {
                        let t = t as f64;
                        let a = w * t + i as f64;
                        [
                            origin[0] + 3.0 * i as f64 + v * t * a.cos(),
                            origin[1] - 2.0 * i as f64 + v * t * a.sin() + 0.01 * t * t,
                        ]
                    })
                    .collect();
                Agent::new(&h)
            })
            .collect(),
    )
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn a_walk_at_the_mean_displacement_feeds_zeros_and_step_zero_feeds_nothing() {
    let disp = config(PointOfView::Translate);
    let mut pos = disp.clone();
    pos.history_input = mfp_core::HistoryInput::Position;
    pos.hist_steps = H - 1;
    // Same layout and seed: the same weights (tensor shapes do not depend on the history).
    let (md, mp) = (
        Model::random(&disp, 11).unwrap(),
        Model::random(&pos, 11).unwrap(),
    );
    assert_eq!(tensor_layout(&disp), tensor_layout(&pos));
    let (mean, _) = disp.displacement_stats();
    let walk: Vec<[f64; 2]> = (0..H)
        .map(|t| [1e5 + mean[0] * t as f64, -2e5 + mean[1] * t as f64])
        .collect();
    let enc_d = md.encode(&Scene::new(vec![Agent::new(&walk)])).unwrap();
    let still = Agent::new(&[[7.0, 8.0]; H - 1]);
    let enc_p = mp.encode(&Scene::new(vec![still])).unwrap();
    let d = max_diff(&enc_d.raw_enc, &enc_p.raw_enc);
    // The walk's displacements are f64 differences ~1e5 m from the origin: a few nm off the mean.
    assert!(d < 1e-6, "raw_enc differs by {d:e}");
    assert!(
        enc_p.raw_enc.iter().any(|&x| x.abs() > 1e-3),
        "a trivial encoding"
    );
    // With the oldest position moved, the displacement model's encoding changes (it is read).
    let mut moved = walk.clone();
    moved[0][0] -= 0.3;
    let enc_m = md.encode(&Scene::new(vec![Agent::new(&moved)])).unwrap();
    assert!(max_diff(&enc_m.raw_enc, &enc_d.raw_enc) > 1e-4);
}

#[test]
fn scaling_displacements_with_their_statistics_changes_no_encoder_input() {
    let a = config(PointOfView::Translate);
    let (sx, sy) = (2.5, 0.5);
    let (m, s) = a.displacement_stats();
    let b = a
        .clone()
        .with_displacement_inputs([m[0] * sx, m[1] * sy], [s[0] * sx, s[1] * sy]);
    let (ma, mb) = (Model::random(&a, 5).unwrap(), Model::random(&b, 5).unwrap());
    let sa = scene([0.0, 0.0], 1);
    let h: Vec<[f64; 2]> = sa.agents[0]
        .history
        .iter()
        .map(|p| [p.x * sx, p.y * sy])
        .collect();
    let (ea, eb) = (
        ma.encode(&sa).unwrap(),
        mb.encode(&Scene::new(vec![Agent::new(&h)])).unwrap(),
    );
    let d = max_diff(&ea.raw_enc, &eb.raw_enc);
    assert!(d < 1e-6, "raw_enc differs by {d:e}");
}

fn means(p: &Prediction) -> Vec<[f64; 2]> {
    let mut v = vec![];
    for n in 0..p.n_agents() {
        for k in 0..p.modes() {
            for t in 0..p.fut_steps() {
                let m = p.mean(n, k, t);
                v.push([m.x, m.y]);
            }
        }
    }
    v
}

#[test]
fn translating_the_scene_translates_the_prediction() {
    let shift = [4.2e6, -3.1e6];
    for pov in [PointOfView::Translate, PointOfView::Rotate] {
        for prior in [false, true] {
            let mut c = config(pov);
            if prior {
                c = c.with_constant_velocity(3);
                c.remove_y_mean = false;
            }
            let model = Model::random(&c, 21).unwrap();
            let (a, b) = (scene([0.0, 0.0], 4), scene(shift, 4));
            let plan: Vec<[f64; 2]> = (1..=T).map(|t| [0.5 * t as f64, 0.1]).collect();
            let moved: Vec<[f64; 2]> = plan
                .iter()
                .map(|p| [p[0] + shift[0], p[1] + shift[1]])
                .collect();
            let (ga, gb) = (vec![(2, plan)], vec![(2, moved)]);
            for (ra, rb) in [
                (Rollout::Interactive, Rollout::Interactive),
                (Rollout::Independent, Rollout::Independent),
                (Rollout::Hypothetical(&ga), Rollout::Hypothetical(&gb)),
            ] {
                let (pa, pb) = (
                    model.predict(&a, ra).unwrap(),
                    model.predict(&b, rb).unwrap(),
                );
                let what = format!("{pov:?} prior {prior} {ra:?}");
                // Every network output is the same to f32 rounding of the local inputs.
                let d = max_diff(pa.raw(), pb.raw());
                assert!(d < 1e-5, "{what}: raw outputs differ by {d:e}");
                for (x, y) in means(&pa).iter().zip(means(&pb)) {
                    let e = (x[0] + shift[0] - y[0])
                        .abs()
                        .max((x[1] + shift[1] - y[1]).abs());
                    assert!(e < 1e-4, "{what}: mean {x:?} + shift vs {y:?}");
                }
            }
        }
    }
}
