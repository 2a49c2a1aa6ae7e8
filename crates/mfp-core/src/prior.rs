//! The motion priors (`prior = "constant_velocity"` or `"constant_turn_rate"`): the network's
//! means are deviations from each agent's extrapolated path, so a zero output layer predicts
//! exactly that path. All geometry in f64, in the agent's point of view.
//!
//! `base[n, t] = y_mean[t] + Σ_{s=1}^{t+1} Rot(a_s) v[n]` is what a zero network mean stands
//! for at future step t (0-based), `Rot(a)` the counter-clockwise turn by a: the velocity `v`
//! turns by the turn rate `w` at the first step, by γ·w at the next, …, its length unchanged,
//! so `a_s = w·(1 + γ + … + γ^{s−1})` ([`turn_angle`]; γ = `prior_turn_decay`, 1 by default:
//! `a_s = s·w`). The constant-velocity prior is `w = 0`, `base[n, t] = y_mean[t] + (t + 1) · v[n]`;
//! without a prior it is `y_mean[t]`.

use nalgebra::Vector2;

use crate::pov::{Frame, MIN_HEADING_DISPLACEMENT};
use crate::scene_flow::{FlowParams, SceneMemory};
use crate::variants::Prior;

/// Velocity per step of agent `history` (oldest first) in `frame`'s point of view: the
/// least-squares slope of position against step index over the last `fit_steps` points
/// (2 = the last displacement). Zero for fewer than two points.
///
/// The point of view is affine (`Rᵀ (p − origin)`), so fitting the local points is fitting the
/// world points and rotating the slope; the local points are small, so no precision is lost far
/// from the world origin.
pub fn prior_velocity(frame: &Frame, history: &[Vector2<f64>], fit_steps: usize) -> [f64; 2] {
    let f = fit_steps.min(history.len());
    if f < 2 {
        return [0.0; 2];
    }
    let centre = (f - 1) as f64 / 2.0;
    let (mut num, mut den) = (Vector2::zeros(), 0.0);
    for (i, p) in history.iter().skip(history.len() - f).enumerate() {
        let x = i as f64 - centre;
        num += x * frame.to_local(*p);
        den += x * x;
    }
    [num.x / den, num.y / den]
}

/// The scene-flow prior's speed trend of agent `history` (oldest first): the least-squares slope,
/// in metres per step per step, of its last `fit` step speeds `|x_i − x_{i−1}|` (fewer when the
/// history is shorter). Zero below two speeds. Speeds do not depend on the frame, so the world
/// points are used as they are.
pub fn speed_trend(history: &[Vector2<f64>], fit: usize) -> f64 {
    let n = fit.min(history.len().saturating_sub(1));
    if n < 2 {
        return 0.0;
    }
    let centre = (n - 1) as f64 / 2.0;
    let recent = &history[history.len() - n - 1..];
    let (mut num, mut den) = (0.0, 0.0);
    for (i, pair) in recent.windows(2).enumerate() {
        let x = i as f64 - centre;
        num += x * (pair[1] - pair[0]).norm();
        den += x * x;
    }
    num / den
}

/// Turn rate per step (radians, counter-clockwise positive) of agent `history` (oldest first):
/// the signed angle from the displacement `turn_steps` = k steps before the last one to the last
/// one, divided by k. Measured on the local points (as the velocity is) so nothing is lost far
/// from the world origin.
///
/// Zero when the history has fewer than k + 2 points, or when either displacement is shorter
/// than [`MIN_HEADING_DISPLACEMENT`] (a standing agent has no heading to turn, the same
/// threshold as the heading estimate).
pub fn prior_turn_rate(frame: &Frame, history: &[Vector2<f64>], turn_steps: usize) -> f64 {
    let (h, k) = (history.len(), turn_steps);
    if k == 0 || h < k + 2 {
        return 0.0;
    }
    let loc = |i: usize| frame.to_local(history[i]);
    let d1 = loc(h - 1) - loc(h - 2);
    let d0 = loc(h - 1 - k) - loc(h - 2 - k);
    if d1.norm() < MIN_HEADING_DISPLACEMENT || d0.norm() < MIN_HEADING_DISPLACEMENT {
        return 0.0;
    }
    let cross = d0.x * d1.y - d0.y * d1.x;
    cross.atan2(d0.dot(&d1)) / k as f64
}

/// `base[n, t]` of an agent with prior velocity `v` and no turn at future step `t` (0-based).
pub fn base(y_mean: [f32; 2], v: [f64; 2], t: usize) -> [f64; 2] {
    let s = (t + 1) as f64;
    [y_mean[0] as f64 + s * v[0], y_mean[1] as f64 + s * v[1]]
}

/// Heading change `a_s` after `s` future steps (1-based) of a turn rate `w` that shrinks by
/// `decay` γ every step: `w·(1 + γ + … + γ^{s−1})`. γ = 1 is `s·w`, computed exactly so, as
/// before the decay existed (the same bits for old files); γ < 1 takes the closed form
/// `w·(1 − γ^s)/(1 − γ)` of each step on its own, so no rounding accumulates over the steps
/// (γ = 0: `a_s = w`, one turn and then straight on).
pub fn turn_angle(w: f64, decay: f64, s: usize) -> f64 {
    if decay == 1.0 {
        s as f64 * w
    } else {
        (1.0 - decay.powf(s as f64)) / (1.0 - decay) * w
    }
}

/// `out[t] = base[n, t]` for every future step (`y_mean.len()`, as many as `out` holds) of an
/// agent with prior velocity `v` turning by `w` at the first step and by `decay` times the
/// previous turn at every later one ([`turn_angle`]). `w = 0` is [`base`] itself, bit for bit:
/// summing `v` t + 1 times would round differently from `(t + 1) · v`.
pub fn base_path(y_mean: &[[f32; 2]], v: [f64; 2], w: f64, decay: f64, out: &mut [[f64; 2]]) {
    if w == 0.0 {
        for (t, (ym, b)) in y_mean.iter().zip(out).enumerate() {
            *b = base(*ym, v, t);
        }
        return;
    }
    // The running sum of the turned velocities; each Rot(a_s) from its own angle, so rounding
    // does not accumulate in the rotation.
    let mut d = [0.0f64; 2];
    for (t, (ym, b)) in y_mean.iter().zip(out).enumerate() {
        let (sin, cos) = turn_angle(w, decay, t + 1).sin_cos();
        d[0] += cos * v[0] - sin * v[1];
        d[1] += sin * v[0] + cos * v[1];
        *b = [ym[0] as f64 + d[0], ym[1] as f64 + d[1]];
    }
}

/// What an encoding knows of each agent's prior: the velocity and turn rate in its point of
/// view, and (scene-flow prior with a memory or a speed trend) its flow path in the world frame.
pub(crate) struct PriorState<'a> {
    pub velocity: &'a [[f64; 2]],
    pub turn_rate: &'a [f64],
    /// `[N, fut_steps]` world positions; empty: no memory and no speed trend, constant velocity.
    pub flow: &'a [[f64; 2]],
    pub frames: &'a [Frame],
}

/// The scene-flow prior's world paths, `[N, steps]` row-major into `out`: each agent (its
/// `histories`, oldest first, and its `(frame, velocity in that frame)`) walked through `memory`
/// with its speed trend. Left empty — constant velocity, bit for bit — when there is no memory (or
/// an empty one) and the parameters have no speed trend.
pub(crate) fn flow_paths_into<'a>(
    params: &FlowParams,
    memory: Option<&SceneMemory>,
    histories: impl Iterator<Item = &'a [Vector2<f64>]>,
    (frames, velocity): (&[Frame], &[[f64; 2]]),
    steps: usize,
    out: &mut Vec<[f64; 2]>,
) {
    out.clear();
    let memory = memory.filter(|m| !m.is_empty());
    if memory.is_none() && !params.has_trend() {
        return;
    }
    out.resize(frames.len() * steps, [0.0; 2]);
    for (((frame, v), path), history) in frames
        .iter()
        .zip(velocity)
        .zip(out.chunks_exact_mut(steps))
        .zip(histories)
    {
        let world = frame.rotation * Vector2::new(v[0], v[1]);
        let (position, velocity) = ([frame.origin.x, frame.origin.y], [world.x, world.y]);
        let trend = if params.has_trend() {
            speed_trend(history, params.trend_fit)
        } else {
            0.0
        };
        match memory {
            Some(m) => m.flow_path_trended(position, velocity, trend, path),
            None => params.trend_path(position, velocity, trend, path),
        }
    }
}

/// Every agent's base path, `[N, fut_steps]` row-major into `out`, once per prediction, so the
/// rollout's feedback and the assembled means read it instead of summing rotations per step.
/// Empty without a prior (the means are then relative to `y_mean` alone). `decay` is the
/// config's `prior_turn_decay` (only the turn-rate prior turns). Reuses `out`'s buffer: no
/// allocation once it has seen a scene of this size.
pub(crate) fn base_paths_into(
    prior: Prior,
    y_mean: &[[f32; 2]],
    state: &PriorState<'_>,
    decay: f64,
    out: &mut Vec<[f64; 2]>,
) {
    out.clear();
    let steps = y_mean.len();
    if prior == Prior::None || steps == 0 {
        return;
    }
    out.resize(state.velocity.len() * steps, [0.0; 2]);
    let flows = (prior == Prior::SceneFlow && state.flow.len() == out.len())
        .then(|| state.flow.chunks_exact(steps));
    if let Some(flows) = flows {
        // The flow path in each agent's point of view.
        for ((path, flow), frame) in out.chunks_exact_mut(steps).zip(flows).zip(state.frames) {
            for ((b, ym), p) in path.iter_mut().zip(y_mean).zip(flow) {
                let l = frame.to_local(Vector2::new(p[0], p[1]));
                *b = [ym[0] as f64 + l.x, ym[1] as f64 + l.y];
            }
        }
        return;
    }
    for (n, (v, path)) in state
        .velocity
        .iter()
        .zip(out.chunks_exact_mut(steps))
        .enumerate()
    {
        let w = match prior {
            Prior::None | Prior::ConstantVelocity | Prior::SceneFlow => 0.0,
            // An encoding built by hand may lack the rates: no turn then.
            Prior::ConstantTurnRate => state.turn_rate.get(n).copied().unwrap_or(0.0),
        };
        base_path(y_mean, *v, w, decay, path);
    }
}

#[cfg(test)]
mod tests {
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
    }
}
