//! The README's Rust quick start: `cargo run -p mfp-core --example quick_start`;
//! `tests/readme.rs` runs it and checks that the README shows exactly the code between the
//! markers.

pub fn main() -> Result<(), mfp_core::MfpError> {
    // README: begin
    use mfp_core::{Agent, Model, ModelConfig, Rollout, Scene};

    // A real model: Model::load("weights/eth_ucy_hotel.safetensors"); here seeded random weights.
    let mut config = ModelConfig::reference(3);
    config.hist_steps = 4;
    config.fut_steps = 5;
    let model = Model::random(&config, 7)?;
    let walk = |y: f64| Agent::new(&[[0.0, y], [0.4, y], [0.8, y], [1.2, y]]);
    let scene = Scene::new(vec![walk(0.0), walk(2.0)]);

    let pred = model.predict(&scene, Rollout::Interactive)?;
    let m = pred.mean(0, 0, 4);
    println!(
        "P(mode 0) = {:.3}, mean at 1 s = ({:.2}, {:.2})",
        pred.mode_prob(0, 0),
        m.x,
        m.y
    );

    // What would agent 1 do if agent 0 drove this plan? (paper Sec. 3.2)
    let plan: Vec<[f64; 2]> = (1..=5).map(|t| [1.2 + 0.4 * t as f64, 0.5]).collect();
    let what_if = model.predict(&scene, Rollout::Hypothetical(&[(0, plan)]))?;
    let _ = what_if.mean(1, 0, 4);

    // Exact trajectory log-likelihood (nats) of what really happened.
    let futures: Vec<Vec<[f64; 2]>> = (0..2)
        .map(|a| {
            (1..=5)
                .map(|t| [1.2 + 0.4 * t as f64, 2.0 * a as f64])
                .collect()
        })
        .collect();
    let lik = model.log_likelihood(&scene, &futures)?;
    assert!(lik.trajectory.iter().all(|l| l.is_finite()));
    // README: end
    Ok(())
}
