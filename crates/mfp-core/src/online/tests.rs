use super::*;
use crate::config::ModelConfig;

const MS: u64 = 1_000_000;

fn line(t_ns: u64) -> (f64, f64) {
    let t = t_ns as f64 * 1e-9;
    (3.0 + 1.5 * t, -2.0 + 0.5 * t)
}

#[test]
fn irregular_samples_of_a_line_resample_exactly_onto_it() {
    let mut cfg = TrackerConfig::new(0.1, 5);
    cfg.keep_ticks = 20;
    let mut tr = Tracker::new(cfg);
    // Irregular, off-grid sampling, some gaps longer than dt.
    let times = [
        13, 40, 155, 170, 333, 401, 420, 615, 700, 777, 912, 1003, 1250,
    ];
    for &t in &times {
        let (x, y) = line(t * MS);
        tr.observe(t * MS, 1u64, x, y, None).unwrap();
    }
    for tick in 1..=12u64 {
        let p = tr.observed_at(&AgentId::Int(1), tick * 100 * MS).unwrap();
        let (x, y) = line(tick * 100 * MS);
        assert!((p.x - x).abs() < 1e-12 && (p.y - y).abs() < 1e-12, "{tick}");
    }
    assert!(tr.observed_at(&AgentId::Int(1), 0).is_none());
    assert!(tr.observed_at(&AgentId::Int(1), 1300 * MS).is_none());
    let at = tr.scene_at(1200 * MS);
    assert_eq!(at.scene.len(), 1);
    for (j, p) in at.scene.agents[0].history.iter().enumerate() {
        let (x, y) = line((800 + 100 * j as u64) * MS);
        assert!((p.x - x).abs() < 1e-12 && (p.y - y).abs() < 1e-12);
    }
    // Off-grid request times interpolate the same line.
    let at = tr.scene_at(1234 * MS);
    let (x, _) = line(1234 * MS);
    assert!((at.scene.agents[0].position().x - x).abs() < 1e-12);
    // Extrapolation up to one dt past the latest observation, at the line's velocity.
    let at = tr.scene_at(1320 * MS);
    let (x, y) = line(1320 * MS);
    let p = at.scene.agents[0].position();
    assert!((p.x - x).abs() < 1e-9 && (p.y - y).abs() < 1e-9);
    let at = tr.scene_at(1400 * MS);
    assert_eq!((at.scene.len(), at.skipped.stale), (0, 1));
}

#[test]
fn short_histories_are_skipped_or_padded() {
    let mut tr = Tracker::new(TrackerConfig::new(0.1, 4));
    for k in 0..6u64 {
        tr.observe(k * 100 * MS, "a", k as f64, 0.0, Some(0.0))
            .unwrap();
    }
    for k in 4..6u64 {
        tr.observe(k * 100 * MS, "b", 10.0 + k as f64, 0.0, None)
            .unwrap();
    }
    let at = tr.scene_at(500 * MS);
    assert_eq!(at.ids, vec![AgentId::from("a")]);
    assert_eq!(at.skipped.short_history, 1);
    assert_eq!(at.scene.agents[0].heading, Some(0.0));
    let xs: Vec<f64> = at.scene.agents[0].history.iter().map(|p| p.x).collect();
    assert_eq!(xs, vec![2.0, 3.0, 4.0, 5.0]);

    let mut cfg = TrackerConfig::new(0.1, 4);
    cfg.pad = true;
    let mut tr2 = Tracker::new(cfg);
    for k in 4..6u64 {
        tr2.observe(k * 100 * MS, 9u64, k as f64, 1.0, None)
            .unwrap();
    }
    let at = tr2.scene_at(500 * MS);
    let xs: Vec<f64> = at.scene.agents[0].history.iter().map(|p| p.x).collect();
    assert_eq!(xs, vec![4.0, 4.0, 4.0, 5.0]);
    at.scene.validate(4).unwrap();
}

#[test]
fn bad_observations_are_refused_and_change_nothing() {
    let mut tr = Tracker::new(TrackerConfig::new(0.1, 2));
    tr.observe(200 * MS, 1u64, 0.0, 0.0, None).unwrap();
    assert_eq!(
        tr.observe(100 * MS, 1u64, 5.0, 0.0, None),
        Err(ObserveError::TimeBackwards {
            last_ns: 200 * MS,
            time_ns: 100 * MS
        })
    );
    assert_eq!(
        tr.observe(200 * MS, 1u64, 5.0, 0.0, None),
        Err(ObserveError::Duplicate { time_ns: 200 * MS })
    );
    assert_eq!(
        tr.observe(300 * MS, 1u64, f64::NAN, 0.0, None),
        Err(ObserveError::NonFinite)
    );
    assert_eq!(
        tr.observe(300 * MS, 2u64, 0.0, 0.0, Some(f64::INFINITY)),
        Err(ObserveError::NonFinite)
    );
    assert_eq!(tr.len(), 1);
    tr.observe(300 * MS, 1u64, 1.0, 0.0, None).unwrap();
    let at = tr.scene_at(300 * MS);
    let xs: Vec<f64> = at.scene.agents[0].history.iter().map(|p| p.x).collect();
    assert_eq!(xs, vec![0.0, 1.0]);
}

#[test]
fn timeouts_drop_agents_and_gaps_restart_histories() {
    let mut cfg = TrackerConfig::new(0.1, 3);
    cfg.timeout = 0.5;
    let mut tr = Tracker::new(cfg);
    for k in 0..5u64 {
        tr.observe(k * 100 * MS, 1u64, k as f64, 0.0, None).unwrap();
        tr.observe(k * 100 * MS, 2u64, k as f64, 1.0, None).unwrap();
    }
    for k in 5..12u64 {
        tr.observe(k * 100 * MS, 1u64, k as f64, 0.0, None).unwrap();
    }
    assert_eq!(tr.scene_at(1100 * MS).ids, vec![AgentId::Int(1)]);
    assert_eq!(tr.len(), 1);
    // Agent 1 vanishes for longer than the timeout, comes back: a fresh history.
    tr.observe(2000 * MS, 1u64, 50.0, 0.0, None).unwrap();
    let at = tr.scene_at(2000 * MS);
    assert_eq!((at.scene.len(), at.skipped.short_history), (0, 1));
}

#[test]
fn predict_at_runs_the_model_on_the_tracked_scene() {
    let mut config = ModelConfig::reference(2);
    config.hist_steps = 3;
    config.fut_steps = 4;
    config.dt = 0.1;
    let model = Model::random(&config, 1).unwrap();
    let mut tr = Tracker::new(TrackerConfig::for_model(&config));
    for k in 0..4u64 {
        tr.observe(k * 100 * MS, 1u64, k as f64 * 0.1, 0.0, None)
            .unwrap();
        tr.observe(k * 100 * MS, "b", 0.0, k as f64 * 0.1, None)
            .unwrap();
    }
    let (mut ws, mut out) = (Workspace::with_threads(1), Prediction::default());
    let at = tr
        .predict_at(&model, &mut ws, 300 * MS, Rollout::Interactive, &mut out)
        .unwrap();
    assert_eq!(at.ids, vec![AgentId::Int(1), AgentId::from("b")]);
    let direct = model.predict(&at.scene, Rollout::Interactive).unwrap();
    assert_eq!(out.mean(1, 0, 3), direct.mean(1, 0, 3));
    assert!(tr
        .predict_at(&model, &mut ws, 50_000 * MS, Rollout::Interactive, &mut out)
        .is_err());
}

#[test]
fn memory_per_agent_is_bounded() {
    let mut cfg = TrackerConfig::new(0.1, 3);
    cfg.keep_ticks = 6;
    let mut tr = Tracker::new(cfg);
    for k in 0..10_000u64 {
        tr.observe(k * 37 * MS, 1u64, k as f64, 0.0, None).unwrap();
    }
    let track = tr.tracks.get(&AgentId::Int(1)).unwrap();
    assert!(track.ticks.len() <= 6 && track.ticks.capacity() < 64);
    // A jump of many ticks inside the timeout keeps only the newest ones, consecutive.
    tr.observe(10_000 * 37 * MS + 900 * MS, 1u64, 0.0, 0.0, None)
        .unwrap();
    let track = tr.tracks.get(&AgentId::Int(1)).unwrap();
    let ks: Vec<i64> = track.ticks.iter().map(|t| t.0).collect();
    assert!(ks.windows(2).all(|w| w[1] == w[0] + 1), "{ks:?}");
}

#[test]
fn a_scene_flow_tracker_remembers_every_tick_once_and_lends_its_memory() {
    use crate::scene_flow::FlowParams;
    let model = ModelConfig::reference(2).with_scene_flow(2, FlowParams::PEDESTRIANS);
    let mut cfg = TrackerConfig::for_model(&model);
    assert_eq!(cfg.scene_flow, Some(FlowParams::PEDESTRIANS));
    cfg.memory_capacity = 5;
    let mut tr = Tracker::new(cfg);
    // Two walkers on the tick grid (0.2 s), the second one standing.
    for tick in 0..6u64 {
        let t = tick * 200 * MS;
        let (x, y) = line(t);
        tr.observe(t, 1u64, x, y, None).unwrap();
        tr.observe(t, 2u64, 10.0, 10.0, None).unwrap();
    }
    // Tick 0 has no displacement yet; peeking remembers nothing.
    let _ = tr.peek_scene_at(1000 * MS);
    assert_eq!(tr.memory().map(|m| m.len()), Some(0));
    for tick in 0..=5u64 {
        let at = tr.scene_at(tick * 200 * MS);
        assert!(at.scene.memory.is_some());
    }
    // The same tick again adds nothing.
    let at = tr.scene_at(1000 * MS);
    let memory = tr.memory().unwrap();
    assert_eq!(
        memory.len(),
        5,
        "five moving displacements, the standing one skipped"
    );
    let (x0, y0) = line(0);
    let (x1, y1) = line(200 * MS);
    let first = memory.samples().next().unwrap();
    assert_eq!(first.time, 0.2);
    assert!((first.position[0] - x1).abs() < 1e-12 && (first.position[1] - y1).abs() < 1e-12);
    assert!(
        (first.velocity[0] - (x1 - x0)).abs() < 1e-12
            && (first.velocity[1] - (y1 - y0)).abs() < 1e-12
    );
    assert_eq!(at.scene.memory.as_deref(), Some(memory));
    // An excluded agent adds nothing more (the newest sample stays the one at 1 s).
    let newest = |tr: &Tracker| {
        tr.memory()
            .unwrap()
            .samples()
            .map(|s| s.time)
            .fold(0.0, f64::max)
    };
    assert_eq!(newest(&tr), 1.0);
    assert!(tr.exclude_from_memory(&AgentId::Int(1)));
    for tick in 6..8u64 {
        let (x, y) = line(tick * 200 * MS);
        tr.observe(tick * 200 * MS, 1u64, x, y, None).unwrap();
        let _ = tr.scene_at(tick * 200 * MS);
    }
    assert_eq!(newest(&tr), 1.0);
    // A tracker without the prior keeps none.
    let plain = Tracker::new(TrackerConfig::for_model(
        &ModelConfig::reference(2).with_constant_velocity(2),
    ));
    assert!(plain.memory().is_none());
}
