//! The README's planning example: `cargo run -p mfp-core --example planning`; `tests/readme.rs`
//! runs it and checks that the README shows exactly the code between the markers.

pub fn main() -> Result<(), mfp_core::MfpError> {
    // README: begin
    use mfp_core::planning::PlanOptions;
    use mfp_core::{Agent, Model, ModelConfig, Scene};

    let mut config = ModelConfig::reference(3);
    (config.hist_steps, config.fut_steps) = (4, 5);
    let model = Model::random(&config, 7)?;
    let walk = |y: f64| Agent::new(&[[0.0, y], [0.4, y], [0.8, y], [1.2, y]]);
    let scene = Scene::new(vec![walk(0.0), walk(2.0)]);
    let keep: Vec<[f64; 2]> = (1..=5).map(|t| [1.2 + 0.4 * t as f64, 0.0]).collect();
    let swerve: Vec<[f64; 2]> = (1..=5)
        .map(|t| [1.2 + 0.4 * t as f64, 0.4 * t as f64])
        .collect();
    let scores = model.score_plans(&scene, 0, &[keep, swerve], &PlanOptions::default())?;
    let (p, ll) = (scores[1].p_within, scores[1].log_likelihood);
    assert!((0.0..=1.0).contains(&p) && ll.is_finite());
    // README: end
    println!("swerve: P(within the safety radius) = {p:.3}, log-likelihood {ll:.2}");
    Ok(())
}
