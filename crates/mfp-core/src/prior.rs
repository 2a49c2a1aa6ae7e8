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

use crate::config::ModelConfig;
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
    /// With modes without the trend, `[2, N, fut_steps]`: the trended paths, then the plain ones.
    pub flow: &'a [[f64; 2]],
    pub frames: &'a [Frame],
    /// `(modes, plain_modes)`: the last `plain_modes` modes walk the plain paths (0: shared base).
    pub modes: (usize, usize),
}

/// The scene-flow prior's world paths, `[N, steps]` row-major into `out`: each agent (its
/// `histories`, oldest first, and its `(frame, velocity in that frame)`) walked through `memory`
/// with its speed trend. Left empty — constant velocity, bit for bit — when there is no memory (or
/// an empty one) and the parameters have no speed trend. With `plain_modes`, `[2, N, steps]`:
/// those paths, then the same walked without the trend (for the modes that have none).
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
    let one = frames.len() * steps;
    let blocks = if params.plain_modes > 0 { 2 } else { 1 };
    out.resize(blocks * one, [0.0; 2]);
    let (trended, plain) = out.split_at_mut(one);
    for ((((frame, v), path), history), n) in frames
        .iter()
        .zip(velocity)
        .zip(trended.chunks_exact_mut(steps))
        .zip(histories)
        .zip(0..)
    {
        let world = frame.rotation * Vector2::new(v[0], v[1]);
        let (position, velocity) = ([frame.origin.x, frame.origin.y], [world.x, world.y]);
        let trend = if params.has_trend() {
            speed_trend(history, params.trend_fit)
        } else {
            0.0
        };
        let walk = |trend: f64, path: &mut [[f64; 2]]| match memory {
            Some(m) => m.flow_path_trended(position, velocity, trend, path),
            None => params.trend_path(position, velocity, trend, path),
        };
        walk(trend, path);
        if let Some(plain) = plain.get_mut(n * steps..(n + 1) * steps) {
            // Without a trend (a standing agent, a steady speed) the plain path is this one.
            if trend == 0.0 {
                plain.copy_from_slice(path);
            } else {
                walk(0.0, plain);
            }
        }
    }
}

/// Flow paths `flow` (world, `[N, steps]`) in each agent's point of view, plus `y_mean`.
fn flow_in_point_of_view(
    flow: &[[f64; 2]],
    frames: &[Frame],
    y_mean: &[[f32; 2]],
    out: &mut [[f64; 2]],
) {
    let steps = y_mean.len();
    for ((path, flow), frame) in out
        .chunks_exact_mut(steps)
        .zip(flow.chunks_exact(steps))
        .zip(frames)
    {
        for ((b, ym), p) in path.iter_mut().zip(y_mean).zip(flow) {
            let l = frame.to_local(Vector2::new(p[0], p[1]));
            *b = [ym[0] as f64 + l.x, ym[1] as f64 + l.y];
        }
    }
}

/// Every agent's base path, `[N, fut_steps]` row-major into `out`, once per prediction, so the
/// rollout's feedback and the assembled means read it instead of summing rotations per step;
/// `[2, N, fut_steps]` (the trended bases, then the plain ones) when the scene-flow prior has
/// modes without the speed trend: [`mode_base_offset`] says where each mode's starts.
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
    let one = state.velocity.len() * steps;
    let (modes, plain) = state.modes;
    if prior == Prior::SceneFlow && plain > 0 && plain < modes && state.flow.len() == 2 * one {
        // Two bases: the first modes' (trended paths) and the last `plain` modes'.
        out.resize(2 * one, [0.0; 2]);
        for (flow, base) in state.flow.chunks_exact(one).zip(out.chunks_exact_mut(one)) {
            flow_in_point_of_view(flow, state.frames, y_mean, base);
        }
        return;
    }
    out.resize(one, [0.0; 2]);
    if prior == Prior::SceneFlow && state.flow.len() == one {
        flow_in_point_of_view(state.flow, state.frames, y_mean, out);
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

/// Where mode `k`'s base starts in a [`base_paths_into`] buffer of length `len` for `one` =
/// N · fut_steps points per base: the plain block for the last `plain` of `modes` modes when the
/// buffer holds one, else the shared base at 0.
pub(crate) fn mode_base_offset(
    len: usize,
    one: usize,
    (modes, plain): (usize, usize),
    k: usize,
) -> usize {
    if len >= 2 * one && k + plain >= modes {
        one
    } else {
        0
    }
}

/// `(modes, plain_modes)` of a model: what [`PriorState::modes`] and [`mode_base_offset`] read.
pub(crate) fn mode_split(cfg: &ModelConfig) -> (usize, usize) {
    (cfg.modes, cfg.scene_flow.map_or(0, |f| f.plain_modes))
}

#[cfg(test)]
mod tests;
