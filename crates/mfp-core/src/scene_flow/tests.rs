use super::*;

fn memory(capacity: usize) -> SceneMemory {
    SceneMemory::new(FlowParams::PEDESTRIANS, capacity).unwrap()
}

fn sample(time: f64, position: [f64; 2], velocity: [f64; 2]) -> FlowSample {
    FlowSample {
        time,
        position,
        velocity,
    }
}

/// Constant velocity as the path sums it, step by step.
fn straight(p: [f64; 2], v: [f64; 2], steps: usize) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let mut q = p;
    for _ in 0..steps {
        q = [q[0] + v[0], q[1] + v[1]];
        out.push(q);
    }
    out
}

fn path(mem: &SceneMemory, p: [f64; 2], v: [f64; 2], steps: usize) -> Vec<[f64; 2]> {
    let mut out = vec![[0.0; 2]; steps];
    mem.flow_path(p, v, &mut out);
    out
}

/// A field of samples flowing along +y around the origin.
fn northward(mem: &mut SceneMemory) {
    let mut batch = Vec::new();
    for i in -5..=5 {
        for j in -5..=20 {
            batch.push(sample(0.0, [i as f64 * 0.5, j as f64 * 0.5], [0.0, 0.5]));
        }
    }
    mem.observe(&batch).unwrap();
}

#[test]
fn nothing_remembered_nobody_moving_or_no_relaxation_is_constant_velocity_bit_for_bit() {
    let (p, v) = ([1.5, -2.0], [0.4, 0.1]);
    assert_eq!(path(&memory(8), p, v, 12), straight(p, v, 12));
    let mut mem = memory(1000);
    northward(&mut mem);
    // Standing (slower than min_speed): no direction to turn.
    let slow = [0.03, 0.0];
    assert_eq!(path(&mem, p, slow, 12), straight(p, slow, 12));
    let mut params = FlowParams::PEDESTRIANS;
    params.relax = 0.0;
    let mut frozen = SceneMemory::new(params, 1000).unwrap();
    northward(&mut frozen);
    assert_eq!(path(&frozen, p, v, 12), straight(p, v, 12));
}

#[test]
fn the_flow_turns_the_agent_and_keeps_its_speed() {
    let mut mem = memory(1000);
    northward(&mut mem);
    // Heading north-east into a northward flow: the path bends north, every step as long as
    // the first.
    let v = [0.35, 0.35];
    let out = path(&mem, [0.0, 0.0], v, 12);
    let mut prev = [0.0, 0.0];
    let speed0 = speed(v);
    let mut angle_prev = std::f64::consts::FRAC_PI_4;
    for (s, q) in out.iter().enumerate() {
        let d = [q[0] - prev[0], q[1] - prev[1]];
        assert!((speed(d) - speed0).abs() < 1e-12, "step {s}: {d:?}");
        let angle = d[1].atan2(d[0]);
        assert!(
            angle > angle_prev - 1e-12,
            "step {s} turns away from the flow"
        );
        angle_prev = angle;
        prev = *q;
    }
    assert!(
        angle_prev > 1.2,
        "after 12 steps the heading is {angle_prev} rad"
    );
}

/// A lane along +y: samples every 5 cm at x = 0, 0.8 m per step for y < 0 and 0.4 beyond.
fn slowing_lane(params: FlowParams) -> SceneMemory {
    let mut mem = SceneMemory::new(params, 1000).unwrap();
    let batch: Vec<FlowSample> = (-100..=200)
        .map(|j| {
            let y = j as f64 * 0.05;
            sample(0.0, [0.0, y], [0.0, if y < 0.0 { 0.8 } else { 0.4 }])
        })
        .collect();
    mem.observe(&batch).unwrap();
    mem
}

#[test]
fn with_a_speed_power_the_agent_slows_where_the_place_slowed_by_the_same_ratio() {
    // h 0.5 m (cutoff 2 m), kappa tiny (c = 1 within 1e-9): an agent at y = -3 sees only the
    // 0.8 m/step samples, from y = 2 on only the 0.4 ones, so its pace there is exactly
    // |v_0| (0.4 / 0.8)^gamma; it goes along the lane, so it never turns.
    for gamma in [0.0, 0.5, 1.0, 2.0] {
        let mut params = FlowParams::PEDESTRIANS;
        (params.radius, params.confidence, params.speed_power) = (0.5, 1e-12, gamma);
        let mem = slowing_lane(params);
        let out = path(&mem, [0.0, -3.0], [0.0, 0.5], 40);
        let want = 0.5 * 0.5f64.powf(gamma);
        let mut checked = 0;
        for w in out.windows(2).filter(|w| w[0][1] >= 2.0) {
            let step = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
            assert!(step[0].abs() < 1e-12, "gamma {gamma}: {step:?}");
            assert!(
                (step[1] - want).abs() < 1e-9,
                "gamma {gamma}: {} vs {want}",
                step[1]
            );
            checked += 1;
        }
        assert!(
            checked > 5,
            "gamma {gamma}: only {checked} steps past y = 2"
        );
    }
    // Where the place kept one pace the ratio is 1: the agent keeps its own speed.
    let mut params = FlowParams::PEDESTRIANS;
    params.speed_power = 1.0;
    let mut mem = SceneMemory::new(params, 1000).unwrap();
    northward(&mut mem);
    for w in path(&mem, [0.0, 0.0], [0.0, 0.3], 12).windows(2) {
        let (a, b) = (w[0], w[1]);
        assert!(((b[1] - a[1]) - 0.3).abs() < 1e-12 && (b[0] - a[0]).abs() < 1e-12);
    }
}

#[test]
fn speed_power_is_optional_in_a_file_and_written_only_when_used() {
    let old = r#"{"radius":2.0,"relax":0.2,"direction_power":4.0,"confidence":1.0,"min_speed":0.05,"memory_seconds":30.0}"#;
    let params: FlowParams = serde_json::from_str(old).unwrap();
    assert_eq!(params, FlowParams::PEDESTRIANS);
    assert_eq!(serde_json::to_string(&params).unwrap(), old);
    let mut with = params;
    with.speed_power = 0.5;
    let text = serde_json::to_string(&with).unwrap();
    assert!(text.ends_with(r#","speed_power":0.5}"#), "{text}");
    assert_eq!(serde_json::from_str::<FlowParams>(&text).unwrap(), with);
    with.speed_power = -1.0;
    let err = SceneMemory::new(with, 8).unwrap_err().to_string();
    assert!(err.contains("scene_flow.speed_power"), "{err}");
}

#[test]
fn samples_going_the_other_way_or_beyond_the_cutoff_do_not_count() {
    let (p, v) = ([0.0, 0.0], [0.0, -0.5]);
    let mut mem = memory(1000);
    northward(&mut mem);
    assert_eq!(path(&mem, p, v, 12), straight(p, v, 12));
    // One sample going north-east, just inside and just outside the cutoff east of an agent
    // going north (which stays on x = 0: the sample's pull is along +x).
    let h = FlowParams::PEDESTRIANS.radius;
    for (x, counts) in [
        (CUTOFF_RADII * h - 1e-6, true),
        (CUTOFF_RADII * h + 1e-6, false),
    ] {
        let mut one = memory(8);
        one.observe(&[sample(0.0, [x, 0.0], [0.3, 0.3])]).unwrap();
        let first = path(&one, [0.0, 0.0], [0.0, 0.4], 1)[0];
        assert_eq!(first[0] > 0.0, counts, "sample at {x}: {first:?}");
    }
}

#[test]
fn the_grid_finds_what_a_search_of_every_sample_finds() {
    // Pseudo-random samples over 60 m (many cells, negative coordinates included), compared
    // with the kernel summed over every sample.
    let mut state = 12345u64;
    let mut rnd = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut batch = Vec::new();
    for _ in 0..3000 {
        let pos = [rnd() * 60.0 - 30.0, rnd() * 60.0 - 30.0];
        let a: f64 = rnd() * 0.8 + 0.3;
        let pace = 0.2 + 0.6 * rnd(); // speeds vary, so the speed sum is not the mass times one pace
        batch.push(sample(0.0, pos, [pace * a.cos(), pace * a.sin()]));
    }
    let mut mem = memory(4096);
    mem.observe(&batch).unwrap();
    let prm = FlowParams::PEDESTRIANS;
    for q in 0..200 {
        let p = [rnd() * 60.0 - 30.0, rnd() * 60.0 - 30.0];
        let a: f64 = rnd() * std::f64::consts::TAU;
        let heading = [a.cos(), a.sin()];
        let f = mem.flow_at(p, heading);
        let (mut m2, mut s2, mut v2) = (0.0, [0.0; 2], 0.0);
        for s in &batch {
            let d2 = (p[0] - s.position[0]).powi(2) + (p[1] - s.position[1]).powi(2);
            if d2 <= (CUTOFF_RADII * prm.radius).powi(2) {
                let cos =
                    (heading[0] * s.velocity[0] + heading[1] * s.velocity[1]) / speed(s.velocity);
                let w = (-d2 / (2.0 * prm.radius.powi(2))).exp()
                    * cos.max(0.0).powf(prm.direction_power);
                m2 += w;
                s2[0] += w * s.velocity[0];
                s2[1] += w * s.velocity[1];
                v2 += w * speed(s.velocity);
            }
        }
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + m2);
        assert!(close(f.mass, m2), "query {q}: {} vs {m2}", f.mass);
        assert!(
            close(f.sum[0], s2[0]) && close(f.sum[1], s2[1]),
            "query {q}"
        );
        assert!(close(f.speed_sum, v2), "query {q}: {} vs {v2}", f.speed_sum);
    }
}

#[test]
fn merging_each_batch_into_the_index_gives_what_a_rebuild_gives() {
    // Batches of 0-40 samples (a sixth standing), mostly in time order, now and then late
    // (expiring from the middle) or larger than the whole memory; capacity and span both bind.
    let mut state = 777u64;
    let mut rnd = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut params = FlowParams::PEDESTRIANS;
    params.memory_seconds = 3.0;
    let mut mem = SceneMemory::new(params, 64).unwrap();
    // The rules of `observe` as written, with no shortcuts: what the memory must hold.
    let mut want: Vec<FlowSample> = Vec::new();
    let (mut t, mut merged) = (0.0, 0);
    for round in 0..400 {
        t += 0.1;
        let n = if round % 97 == 96 {
            90
        } else {
            (rnd() * 40.0) as usize
        };
        let late = round % 13 == 12;
        let batch: Vec<_> = (0..n)
            .map(|i| {
                let time = if late { t - 2.5 - rnd() } else { t };
                let v = if i % 6 == 0 { 0.01 } else { 0.4 };
                sample(time, [rnd() * 40.0 - 20.0, rnd() * 40.0 - 20.0], [v, 0.1])
            })
            .collect();
        let before = mem.len();
        mem.observe(&batch).unwrap();
        for s in batch
            .iter()
            .filter(|s| speed(s.velocity) > params.min_speed)
        {
            if want.len() == 64 {
                want.remove(0);
            }
            want.push(*s);
        }
        if let Some(newest) = want.iter().map(|s| s.time).reduce(f64::max) {
            want.retain(|s| s.time >= newest - params.memory_seconds);
        }
        assert_eq!(
            mem.samples().copied().collect::<Vec<_>>(),
            want,
            "round {round}"
        );
        let mut rebuilt = mem.clone();
        rebuilt.reindex();
        assert_eq!(mem.index, rebuilt.index, "round {round}");
        assert_eq!(mem.index.len(), mem.len());
        merged += usize::from(before > 0 && !late && n < 64);
    }
    assert!(merged > 300, "only {merged} batches took the merge path");
}

#[test]
fn the_memory_keeps_its_span_and_its_capacity() {
    let mut params = FlowParams::PEDESTRIANS;
    params.memory_seconds = 2.0;
    let mut mem = SceneMemory::new(params, 5).unwrap();
    for t in 0..4 {
        let tick: Vec<_> = (0..2)
            .map(|i| sample(t as f64, [i as f64, t as f64], [0.0, 0.5]))
            .collect();
        mem.observe(&tick).unwrap();
    }
    // The capacity keeps the newest 5 of the 8 samples; the span (t >= 3 - 2) all of those.
    let times: Vec<f64> = mem.samples().map(|s| s.time).collect();
    assert_eq!(times, vec![1.0, 2.0, 2.0, 3.0, 3.0]);
    mem.observe(&[sample(10.0, [0.0, 0.0], [0.5, 0.0])])
        .unwrap();
    assert_eq!(mem.len(), 1);
    // Standing samples are not remembered.
    mem.observe(&[sample(10.0, [0.0, 0.0], [0.01, 0.0])])
        .unwrap();
    assert_eq!(mem.len(), 1);
    mem.clear();
    assert!(mem.is_empty());
    assert_eq!(
        path(&mem, [0.0, 0.0], [0.5, 0.0], 3),
        straight([0.0, 0.0], [0.5, 0.0], 3)
    );
}

#[test]
fn untrusted_input_is_refused_by_name_and_changes_nothing() {
    let mut mem = memory(8);
    mem.observe(&[sample(0.0, [0.0, 0.0], [0.5, 0.0])]).unwrap();
    let err = mem
        .observe(&[
            sample(1.0, [0.0, 0.0], [0.5, 0.0]),
            sample(1.0, [f64::NAN, 0.0], [0.5, 0.0]),
        ])
        .unwrap_err();
    assert!(err.to_string().contains("sample 1 is not finite"), "{err}");
    assert_eq!(mem.len(), 1);
    let mut p = FlowParams::PEDESTRIANS;
    p.radius = 0.0;
    let err = SceneMemory::new(p, 8).unwrap_err().to_string();
    assert!(err.contains("scene_flow.radius"), "{err}");
    p = FlowParams::PEDESTRIANS;
    p.relax = 1.5;
    assert!(p
        .validate()
        .unwrap_err()
        .to_string()
        .contains("scene_flow.relax"));
    p = FlowParams::PEDESTRIANS;
    p.memory_seconds = f64::INFINITY;
    assert!(p
        .validate()
        .unwrap_err()
        .to_string()
        .contains("scene_flow.memory_seconds"));
    assert!(SceneMemory::new(FlowParams::PEDESTRIANS, 0)
        .unwrap_err()
        .to_string()
        .contains("`capacity`"));
    // Far from the origin the grid saturates rather than overflowing.
    let mut far = memory(8);
    far.observe(&[sample(0.0, [1e300, -1e300], [0.5, 0.0])])
        .unwrap();
    let out = path(&far, [1e300, -1e300], [0.5, 0.0], 2);
    assert!(out.iter().all(|q| q[0].is_finite() && q[1].is_finite()));
}

fn trended(params: FlowParams) -> FlowParams {
    FlowParams {
        trend_fit: 5,
        trend_steps: 3,
        ..params
    }
}

#[test]
fn a_speed_trend_changes_the_pace_for_its_steps_then_holds_it() {
    // Nothing remembered: constant velocity whose speed grows by 0.1 m per step for 3 steps.
    let prm = trended(FlowParams::PEDESTRIANS);
    let (p, v) = ([1.0, 2.0], [0.0, 0.5]);
    let mut out = vec![[0.0; 2]; 6];
    prm.trend_path(p, v, 0.1, &mut out);
    let ys: Vec<f64> = out.iter().map(|q| q[1] - p[1]).collect();
    let want = [0.6, 1.3, 2.1, 2.9, 3.7, 4.5];
    for (y, w) in ys.iter().zip(want) {
        assert!((y - w).abs() < 1e-12, "{ys:?}");
    }
    assert!(out.iter().all(|q| q[0] == p[0]));
    // The same through an empty memory.
    let mut via_memory = vec![[0.0; 2]; 6];
    SceneMemory::new(prm, 8)
        .unwrap()
        .flow_path_trended(p, v, 0.1, &mut via_memory);
    assert_eq!(via_memory, out);
}

#[test]
fn a_braking_agent_stops_and_never_reverses() {
    let prm = trended(FlowParams::PEDESTRIANS);
    let (p, v) = ([0.0, 0.0], [0.4, 0.0]);
    let mut out = vec![[0.0; 2]; 8];
    prm.trend_path(p, v, -0.3, &mut out);
    // Steps of 0.1, then 0 (0.4 - 0.6 clamps), then held at 0.
    assert!((out[0][0] - 0.1).abs() < 1e-12, "{out:?}");
    assert!(out.windows(2).all(|w| w[1][0] >= w[0][0]));
    assert!(
        out[1..].iter().all(|q| (q[0] - 0.1).abs() < 1e-12),
        "{out:?}"
    );
}

#[test]
fn no_trend_or_a_standing_agent_walks_the_path_without_one_bit_for_bit() {
    let prm = trended(FlowParams::PEDESTRIANS);
    let mut mem = SceneMemory::new(prm, 1000).unwrap();
    northward(&mut mem);
    let (p, v) = ([0.2, 0.0], [0.3, 0.3]);
    let mut plain = vec![[0.0; 2]; 12];
    mem.flow_path(p, v, &mut plain);
    let mut zero = vec![[0.0; 2]; 12];
    mem.flow_path_trended(p, v, 0.0, &mut zero);
    assert_eq!(plain, zero);
    // Standing (below min_speed): constant velocity whatever the trend.
    let slow = [0.03, 0.0];
    let mut standing = vec![[0.0; 2]; 12];
    mem.flow_path_trended(p, slow, 0.5, &mut standing);
    assert_eq!(standing, straight(p, slow, 12));
    // With the trend the flow still turns the agent north, and it speeds up.
    let mut faster = vec![[0.0; 2]; 12];
    mem.flow_path_trended(p, v, 0.05, &mut faster);
    assert!(faster[11][1] > plain[11][1]);
}

#[test]
fn a_trend_needs_both_counts_and_at_least_two_speeds() {
    let ok = trended(FlowParams::PEDESTRIANS);
    assert!(ok.validate().is_ok() && ok.has_trend());
    assert!(!FlowParams::PEDESTRIANS.has_trend());
    for (fit, steps, field) in [
        (1, 3, "trend_fit"),
        (5, 0, "trend_steps"),
        (0, 3, "trend_steps"),
    ] {
        let bad = FlowParams {
            trend_fit: fit,
            trend_steps: steps,
            ..FlowParams::PEDESTRIANS
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains(field), "{fit}, {steps}: {err}");
    }
}

#[test]
fn trend_counts_round_trip_and_stay_out_of_files_without_them() {
    let json = serde_json::to_string(&FlowParams::PEDESTRIANS).unwrap();
    assert!(!json.contains("trend"), "{json}");
    let with = trended(FlowParams::PEDESTRIANS);
    let back: FlowParams = serde_json::from_str(&serde_json::to_string(&with).unwrap()).unwrap();
    assert_eq!(back, with);
    // A count written as a float (an exporter's mistake) is refused, not truncated.
    let bad = json.replace('}', ",\"trend_fit\":10.0,\"trend_steps\":5}");
    assert!(serde_json::from_str::<FlowParams>(&bad).is_err());
}
