//! Models that travel: a model is sent as exactly its file (`to_bytes`), and a scene without
//! agents has an empty prediction instead of an error.

use mfp_core::{Agent, Model, ModelConfig, Prediction, Rollout, Scene, Workspace};

fn config() -> ModelConfig {
    let mut c = ModelConfig::reference(2);
    c.fut_steps = 6;
    c.encoder_size = 16;
    c.decoder_size = 32;
    c
}

fn scene(n: usize) -> Scene {
    Scene::new(
        (0..n)
            .map(|i| {
                let pts: Vec<[f64; 2]> = (0..16)
                    .map(|t| [i as f64 * 5.0 + 0.4 * t as f64, (i % 2) as f64 * 3.5])
                    .collect();
                Agent::new(&pts)
            })
            .collect(),
    )
}

fn means(p: &Prediction) -> Vec<f64> {
    let mut out = Vec::new();
    for n in 0..p.n_agents() {
        for k in 0..p.modes() {
            out.push(p.mode_prob(n, k));
            for t in 0..p.fut_steps() {
                let m = p.mean(n, k, t);
                out.extend([m.x, m.y, p.cov(n, k, t)[(0, 0)]]);
            }
        }
    }
    out
}

#[test]
fn to_bytes_is_the_model_file_and_round_trips() {
    let file = mfp_core::model::random_model_bytes(&config(), 7).unwrap();
    let model = Model::from_bytes(&file).unwrap();
    assert_eq!(model.to_bytes(), &file[..]);
    let copy = Model::from_bytes(model.to_bytes()).unwrap();
    assert_eq!(copy.hash(), model.hash());
    // A clone shares the bytes and predicts bit for bit the same.
    let clone = model.clone();
    assert_eq!(clone.to_bytes(), &file[..]);
    let s = scene(3);
    let a = model.predict(&s, Rollout::Interactive).unwrap();
    let b = copy.predict(&s, Rollout::Interactive).unwrap();
    assert_eq!(means(&a), means(&b));
}

#[test]
fn an_empty_scene_predicts_nothing() {
    let model = Model::random(&config(), 1).unwrap();
    for rollout in [Rollout::Interactive, Rollout::Independent] {
        let p = model.predict(&Scene::default(), rollout).unwrap();
        assert_eq!(
            (p.n_agents(), p.modes(), p.fut_steps()),
            (0, 2, 6),
            "{rollout:?}"
        );
        assert!(p.sample(4, 0).is_empty());
    }
    let l = model.log_likelihood(&Scene::default(), &[]).unwrap();
    assert!(l.trajectory.is_empty() && l.marginal.is_empty() && l.posterior.is_empty());
    // Plans or futures for agents that are not there are still errors.
    let plan = vec![(0usize, vec![[0.0, 0.0]; 6])];
    let e = model
        .predict(&Scene::default(), Rollout::Hypothetical(&plan))
        .unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
    let futs = vec![vec![[0.0, 0.0]; 6]];
    assert!(model.log_likelihood(&Scene::default(), &futs).is_err());
}

#[test]
fn buffers_reused_across_an_empty_scene_give_the_same_prediction() {
    let model = Model::random(&config(), 2).unwrap();
    let fresh = model.predict(&scene(4), Rollout::Interactive).unwrap();
    let (mut ws, mut out) = (Workspace::with_threads(1), Prediction::default());
    model
        .predict_into(&mut ws, &scene(4), Rollout::Interactive, &mut out)
        .unwrap();
    model
        .predict_into(&mut ws, &Scene::default(), Rollout::Interactive, &mut out)
        .unwrap();
    assert_eq!(out.n_agents(), 0);
    model
        .predict_into(&mut ws, &scene(4), Rollout::Interactive, &mut out)
        .unwrap();
    assert_eq!(means(&out), means(&fresh));
}
