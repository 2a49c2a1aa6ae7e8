use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, PI, SQRT_2};

use super::*;

#[test]
fn two_points_give_the_last_displacement_in_the_point_of_view() {
    let h = [
        Vector2::new(4.0e6 - 3.0, 1.0),
        Vector2::new(4.0e6 + 0.5, 2.0),
        Vector2::new(4.0e6 + 1.5, 2.0),
    ];
    let v = prior_velocity(&Frame::translate(h[2]), &h, 2);
    assert_eq!(v, [1.0, 0.0]);
    // Rotated by +90°: world +x is local -y.
    let v = prior_velocity(&Frame::rotate(h[2], std::f64::consts::FRAC_PI_2), &h, 2);
    assert!((v[0]).abs() < 1e-12 && (v[1] + 1.0).abs() < 1e-12, "{v:?}");
}

#[test]
fn the_speed_trend_is_the_slope_of_the_last_step_speeds() {
    // Steps of 1, 1, 2, 3, 4 m along a bent line: the last three speeds 2, 3, 4 rise by 1
    // per step, all five (1, 1, 2, 3, 4) by 0.8.
    let mut h = vec![Vector2::new(4.0e6, 0.0)];
    for (i, d) in [1.0, 1.0, 2.0, 3.0, 4.0].into_iter().enumerate() {
        let dir = if i % 2 == 0 {
            Vector2::new(1.0, 0.0)
        } else {
            Vector2::new(0.0, 1.0)
        };
        h.push(h[i] + d * dir);
    }
    assert!((speed_trend(&h, 3) - 1.0).abs() < 1e-9);
    assert!((speed_trend(&h, 5) - 0.8).abs() < 1e-9);
    // More speeds asked for than the history has: all of them.
    assert_eq!(speed_trend(&h, 50), speed_trend(&h, 5));
    // Fewer than two speeds: no trend.
    assert_eq!(speed_trend(&h[4..], 5), 0.0);
    assert_eq!(speed_trend(&h, 1), 0.0);
    assert_eq!(speed_trend(&[], 5), 0.0);
}

#[test]
fn least_squares_slope_of_a_noisy_line() {
    // x = 2 t + noise (+0.1, -0.1, -0.1, +0.1): even noise has zero slope, the fit is 2.
    let xs = [0.1, 1.9, 3.9, 6.1];
    let h: Vec<_> = xs.iter().map(|&x| Vector2::new(x, 0.0)).collect();
    let v = prior_velocity(&Frame::translate(h[3]), &h, 4);
    assert!((v[0] - 2.0).abs() < 1e-12 && v[1] == 0.0, "{v:?}");
    // 3 points: x = [1.9, 3.9, 6.1] → slope (6.1 − 1.9) / 2.
    let v = prior_velocity(&Frame::translate(h[3]), &h, 3);
    assert!((v[0] - 2.1).abs() < 1e-12, "{v:?}");
}

/// `n` points on the circle of radius `r` about `c` (far from the origin), `ds` of arc
/// apart, counter-clockwise for `ds > 0`: every chord turns by `ds / r` from the last.
fn arc(c: [f64; 2], r: f64, ds: f64, n: usize) -> Vec<Vector2<f64>> {
    (0..n)
        .map(|i| {
            let a = 0.3 + i as f64 * ds / r;
            Vector2::new(c[0] + r * a.cos(), c[1] + r * a.sin())
        })
        .collect()
}

fn frames(h: &[Vector2<f64>]) -> [Frame; 2] {
    let now = h[h.len() - 1];
    [Frame::translate(now), Frame::rotate(now, 2.1)]
}

#[test]
fn a_circle_turns_at_its_curvature_times_the_step() {
    // 12.5 m radius, 1.5 m per step: w = 0.12 rad per step, whatever k and the view.
    for ds in [1.5, -1.5] {
        let h = arc([4.2e6, -3.1e6], 12.5, ds, 8);
        for f in frames(&h) {
            for k in 1..=6 {
                let w = prior_turn_rate(&f, &h, k);
                // Positions round to 1 nm at 4e6 m: angles to about 1e-9.
                assert!((w - ds / 12.5).abs() < 1e-8, "ds {ds} k {k}: {w}");
            }
        }
    }
}

#[test]
fn left_turns_are_positive_and_right_turns_negative() {
    // East, then north-east (left, +45°) or south-east (right, −45°), k = 1.
    let left = [[0.0, 0.0], [1.0, 0.0], [2.0, 1.0]];
    let right = [[0.0, 0.0], [1.0, 0.0], [2.0, -1.0]];
    for (pts, want) in [(left, PI / 4.0), (right, -PI / 4.0)] {
        let h: Vec<_> = pts.iter().map(|p| Vector2::new(p[0], p[1])).collect();
        for f in frames(&h) {
            let w = prior_turn_rate(&f, &h, 1);
            assert!((w - want).abs() < 1e-12, "{w} vs {want}");
        }
    }
    // A sharp left of 150° is +150°, not a right turn of 210°; halved over k = 2.
    let a = 150f64.to_radians();
    let sharp: Vec<_> = [[0.0, 0.0], [1.0, 0.0], [1.0 + a.cos(), a.sin()]]
        .iter()
        .map(|p| Vector2::new(p[0], p[1]))
        .collect();
    let w = prior_turn_rate(&Frame::translate(sharp[2]), &sharp, 1);
    assert!((w - a).abs() < 1e-12, "{w}");
    let mut longer = vec![Vector2::new(-1.0, 0.0)];
    longer.extend(&sharp);
    let w = prior_turn_rate(&Frame::translate(longer[3]), &longer, 2);
    assert!((w - a / 2.0).abs() < 1e-12, "{w}");
}

#[test]
fn straight_lines_short_histories_and_standing_agents_do_not_turn() {
    let line: Vec<_> = (0..6)
        .map(|i| Vector2::new(4.2e6 + 1.3 * i as f64, -3.1e6))
        .collect();
    for k in 1..=4 {
        assert_eq!(prior_turn_rate(&Frame::translate(line[5]), &line, k), 0.0);
    }
    let diagonal: Vec<_> = (0..6)
        .map(|i| Vector2::new(4.2e6 + 0.7 * i as f64, -3.1e6 - 1.1 * i as f64))
        .collect();
    for f in frames(&diagonal) {
        assert!(prior_turn_rate(&f, &diagonal, 3).abs() < 1e-8);
    }
    // k + 2 points are needed; k = 0 measures nothing.
    let h = arc([5.0, 5.0], 3.0, 1.0, 4);
    let f = Frame::translate(h[3]);
    assert_ne!(prior_turn_rate(&f, &h, 2), 0.0);
    assert_eq!(prior_turn_rate(&f, &h, 3), 0.0);
    assert_eq!(prior_turn_rate(&f, &h[..3], 2), 0.0);
    assert_eq!(prior_turn_rate(&f, &h, 0), 0.0);
    // A displacement under 1 mm carries no heading: stopped now, or stopped k steps ago.
    let mut stopped = h.clone();
    stopped[3] = stopped[2] + Vector2::new(0.0, 0.9e-3);
    assert_eq!(
        prior_turn_rate(&Frame::translate(stopped[3]), &stopped, 2),
        0.0
    );
    let mut started = h.clone();
    started[0] = started[1] + Vector2::new(-0.6e-3, 0.6e-3);
    assert_eq!(prior_turn_rate(&f, &started, 2), 0.0);
    assert_ne!(prior_turn_rate(&f, &started, 1), 0.0);
}

#[test]
fn no_turn_is_the_constant_velocity_path_bit_for_bit() {
    let y_mean = [
        [0.25, -0.5],
        [0.1, 0.3],
        [-0.7, 0.05],
        [0.0, 0.0],
        [1.5, -2.5],
    ];
    let v = [0.1, 1.0 / 3.0];
    for decay in [1.0, 0.5, 0.0] {
        let mut path = [[f64::NAN; 2]; 5];
        base_path(&y_mean, v, 0.0, decay, &mut path);
        for (t, b) in path.iter().enumerate() {
            assert_eq!(*b, base(y_mean[t], v, t), "decay {decay} step {t}");
        }
    }
}

#[test]
fn no_decay_is_the_constant_turn_rate_path_bit_for_bit() {
    // The sum as it was computed before the decay existed: Rot((t + 1)·w) v, step by step.
    let y_mean = [[0.25, -0.5], [0.1, 0.3], [-0.7, 0.05], [1.5, -2.5]];
    let v = [0.9, -1.0 / 3.0];
    for w in [0.37, -0.08, 1e-9] {
        let mut path = [[f64::NAN; 2]; 4];
        base_path(&y_mean, v, w, 1.0, &mut path);
        let mut d = [0.0f64; 2];
        for (t, b) in path.iter().enumerate() {
            let (sin, cos) = ((t + 1) as f64 * w).sin_cos();
            d[0] += cos * v[0] - sin * v[1];
            d[1] += sin * v[0] + cos * v[1];
            let want = [y_mean[t][0] as f64 + d[0], y_mean[t][1] as f64 + d[1]];
            assert_eq!(*b, want, "w {w} step {t}");
        }
    }
}

#[test]
fn a_halving_turn_rate_turns_by_the_geometric_sum() {
    // w = π/2, γ = 1/2: the velocity (2, 0) points at π/2, 3π/4, 7π/8, 15π/16 after 1..4
    // steps; half-angle formulas give cos, sin of π/8 and π/16.
    let want_angles = [FRAC_PI_2, 3.0 * PI / 4.0, 7.0 * PI / 8.0, 15.0 * PI / 16.0];
    for (s, a) in (1..).zip(want_angles) {
        assert!(
            (turn_angle(FRAC_PI_2, 0.5, s) - a).abs() < 1e-15,
            "step {s}"
        );
    }
    let h = FRAC_1_SQRT_2;
    let (c8, s8) = ((2.0 + SQRT_2).sqrt() / 2.0, (2.0 - SQRT_2).sqrt() / 2.0);
    let (c16, s16) = ((2.0 + 2.0 * c8).sqrt() / 2.0, (2.0 - 2.0 * c8).sqrt() / 2.0);
    let want = [
        [0.0, 2.0],
        [-2.0 * h, 2.0 + 2.0 * h],
        [-2.0 * h - 2.0 * c8, 2.0 + 2.0 * h + 2.0 * s8],
        [
            -2.0 * h - 2.0 * c8 - 2.0 * c16,
            2.0 + 2.0 * h + 2.0 * s8 + 2.0 * s16,
        ],
    ];
    let mut path = [[f64::NAN; 2]; 4];
    base_path(&[[0.0; 2]; 4], [2.0, 0.0], FRAC_PI_2, 0.5, &mut path);
    for (t, (b, w)) in path.iter().zip(&want).enumerate() {
        assert!(
            (b[0] - w[0]).abs() < 1e-14 && (b[1] - w[1]).abs() < 1e-14,
            "step {t}: {b:?} vs {w:?}"
        );
    }
}

#[test]
fn a_zero_decay_turns_once_and_then_goes_straight_on() {
    let (v, w) = ([1.5, 0.5], 0.3);
    for s in 1..=50 {
        assert_eq!(turn_angle(w, 0.0, s), w, "step {s}");
    }
    let mut path = [[f64::NAN; 2]; 6];
    base_path(&[[0.0; 2]; 6], v, w, 0.0, &mut path);
    let (sin, cos) = w.sin_cos();
    let turned = [cos * v[0] - sin * v[1], sin * v[0] + cos * v[1]];
    for (t, b) in path.iter().enumerate() {
        let m = (t + 1) as f64;
        assert!(
            (b[0] - m * turned[0]).abs() < 1e-12 && (b[1] - m * turned[1]).abs() < 1e-12,
            "step {t}: {b:?}"
        );
    }
}

#[test]
fn the_turning_path_is_a_regular_polygon_on_its_circle() {
    // A quarter turn over T steps: Σ_{s=1}^{m} e^{i s w} = e^{i (m+1) w/2} sin(m w/2) / sin(w/2)
    // and every vertex lies on the circle of radius |v| / (2 sin(w/2)) about
    // c = −v e^{iw} / (e^{iw} − 1) = v (−1/2 + i/2 · cot(w/2)).
    const T: usize = 12;
    let w = FRAC_PI_2 / T as f64;
    let v = [0.8, -0.6];
    let y_mean = [[0.0f32; 2]; T];
    let mut path = [[0.0; 2]; T];
    base_path(&y_mean, v, w, 1.0, &mut path);
    let rot = |a: f64, x: [f64; 2]| {
        let (s, c) = a.sin_cos();
        [c * x[0] - s * x[1], s * x[0] + c * x[1]]
    };
    let half_cot = 0.5 / (w / 2.0).tan();
    let centre = [-0.5 * v[0] - half_cot * v[1], -0.5 * v[1] + half_cot * v[0]];
    let radius = 1.0 / (2.0 * (w / 2.0).sin());
    for (t, b) in path.iter().enumerate() {
        let m = (t + 1) as f64;
        let g = (m * w / 2.0).sin() / (w / 2.0).sin();
        let r = rot((m + 1.0) * w / 2.0, v);
        let want = [g * r[0], g * r[1]];
        assert!(
            (b[0] - want[0]).abs() < 1e-12 && (b[1] - want[1]).abs() < 1e-12,
            "step {t}: {b:?} vs {want:?}"
        );
        let d = (b[0] - centre[0]).hypot(b[1] - centre[1]);
        assert!(
            (d - radius).abs() < 1e-9,
            "step {t}: {d} from the centre, not {radius}"
        );
    }
    // After T steps the velocity points a quarter turn round: the last chord is R(π/2) v.
    let last = [
        path[T - 1][0] - path[T - 2][0],
        path[T - 1][1] - path[T - 2][1],
    ];
    let quarter = rot(FRAC_PI_2, v);
    assert!((last[0] - quarter[0]).abs() < 1e-12 && (last[1] - quarter[1]).abs() < 1e-12);
    // y_mean is added on top, per step.
    let y_mean: Vec<[f32; 2]> = (0..T).map(|t| [t as f32 * 0.5, -1.0]).collect();
    let mut shifted = [[0.0; 2]; T];
    base_path(&y_mean, v, w, 1.0, &mut shifted);
    for (t, (s, p)) in shifted.iter().zip(&path).enumerate() {
        assert_eq!(*s, [p[0] + t as f64 * 0.5, p[1] - 1.0]);
    }
}

#[test]
fn base_paths_follow_the_prior() {
    let y_mean = [[0.5, 0.25]; 3];
    let (v, w) = ([[1.0, 0.0], [0.0, 2.0]], [0.0, 0.4]);
    let frames = [
        Frame::translate(Vector2::new(3.0, 4.0)),
        Frame::rotate(Vector2::new(-1.0, 2.0), FRAC_PI_2),
    ];
    let state = |flow| PriorState {
        velocity: &v,
        turn_rate: &w,
        flow,
        frames: &frames,
        modes: (3, 0),
    };
    let mut out = vec![[9.0; 2]; 1];
    base_paths_into(Prior::None, &y_mean, &state(&[]), 0.5, &mut out);
    assert!(out.is_empty());
    // The constant-velocity prior ignores any turn rate and decay.
    base_paths_into(Prior::ConstantVelocity, &y_mean, &state(&[]), 0.5, &mut out);
    assert_eq!(out.len(), 6);
    assert_eq!(out[5], base(y_mean[2], v[1], 2));
    let cv = out.clone();
    for decay in [1.0, 0.5] {
        base_paths_into(
            Prior::ConstantTurnRate,
            &y_mean,
            &state(&[]),
            decay,
            &mut out,
        );
        let mut one = [[0.0; 2]; 3];
        base_path(&y_mean, v[1], w[1], decay, &mut one);
        assert_eq!((out[2], &out[3..]), (base(y_mean[2], v[0], 2), &one[..]));
    }
    // The scene-flow prior: without flow paths constant velocity bit for bit; with them,
    // each world path in its agent's point of view (the second one rotated a quarter turn).
    base_paths_into(Prior::SceneFlow, &y_mean, &state(&[]), 0.5, &mut out);
    assert_eq!(out, cv);
    let flow = [
        [3.0, 5.0],
        [3.0, 6.0],
        [4.0, 7.0],
        [-1.0, 3.0],
        [-1.0, 4.0],
        [-2.0, 5.0],
    ];
    base_paths_into(Prior::SceneFlow, &y_mean, &state(&flow), 0.5, &mut out);
    let expected = [
        [0.5, 1.25],
        [0.5, 2.25],
        [1.5, 3.25],
        [1.5, 0.25],
        [2.5, 0.25],
        [3.5, 1.25],
    ];
    for (o, e) in out.iter().zip(expected) {
        assert!(
            (o[0] - e[0]).abs() < 1e-12 && (o[1] - e[1]).abs() < 1e-12,
            "{o:?} vs {e:?}"
        );
    }
    // Two blocks of flow paths and one plain mode of three: modes 0 and 1 read the first
    // base, mode 2 the second (here the first block shifted by 1 m along world x).
    let mut two = flow.to_vec();
    two.extend(flow.iter().map(|p| [p[0] + 1.0, p[1]]));
    let per_mode = PriorState {
        modes: (3, 1),
        ..state(&two)
    };
    base_paths_into(Prior::SceneFlow, &y_mean, &per_mode, 0.5, &mut out);
    assert_eq!(out.len(), 12);
    let shared = {
        let mut o = Vec::new();
        base_paths_into(Prior::SceneFlow, &y_mean, &state(&flow), 0.5, &mut o);
        o
    };
    let base = |k| &out[mode_base_offset(out.len(), 6, (3, 1), k)..][..6];
    assert_eq!((base(0), base(1)), (&shared[..], &shared[..]));
    // The shared buffer has one base for every mode.
    assert!((0..3).all(|k| mode_base_offset(shared.len(), 6, (3, 1), k) == 0));
    assert!((0..3).all(|k| mode_base_offset(out.len(), 6, (3, 0), k) == 0));
    // World +x is +x in agent 0's point of view and -y in agent 1's (turned a quarter).
    for (i, (o, s)) in base(2).iter().zip(&shared).enumerate() {
        let d = if i < 3 { [1.0, 0.0] } else { [0.0, -1.0] };
        assert!((o[0] - s[0] - d[0]).abs() < 1e-12 && (o[1] - s[1] - d[1]).abs() < 1e-12);
    }
}
