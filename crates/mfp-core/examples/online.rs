//! The README's online example (section "Replay"): a tracker fed tracked objects as they arrive.
//! `cargo run -p mfp-core --example online`; `tests/readme.rs` runs it and checks that the
//! README shows exactly the code between the markers.

pub fn main() -> Result<(), mfp_core::MfpError> {
    // README: begin
    use mfp_core::online::{Tracker, TrackerConfig};
    use mfp_core::{Model, ModelConfig, Prediction, Rollout, Workspace};

    let mut config = ModelConfig::reference(3);
    (config.hist_steps, config.fut_steps, config.dt) = (4, 5, 0.1);
    let model = Model::random(&config, 7)?;
    let mut tracker = Tracker::new(TrackerConfig::for_model(model.config()));
    let (mut ws, mut pred) = (Workspace::with_threads(1), Prediction::default());
    for k in 0..10u64 {
        // Tracked objects as they arrive (time in ns, any id, x, y, heading), here at ~10.5 Hz.
        let t = k * 95_000_000;
        tracker.observe(t, 7u64, 0.1 * k as f64, 0.0, None).unwrap();
        tracker
            .observe(t, "ped-3", 2.0, 0.1 * k as f64, None)
            .unwrap();
    }
    // Histories resampled at 0.5, 0.6, 0.7, 0.8 s; agent n of `pred` is `at.ids[n]`.
    let at = tracker.predict_at(
        &model,
        &mut ws,
        800_000_000,
        Rollout::Interactive,
        &mut pred,
    )?;
    assert_eq!(at.ids.len(), 2);
    // README: end
    Ok(())
}
