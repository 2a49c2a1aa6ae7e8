//! The place's own past motion (`training/mfp_train/scene_flow.py`, weights/README.md "A lead"):
//! a bounded memory of the motion seen in a scene, and the path of an agent that keeps its speed
//! while its velocity turns, step by step, toward the flow of the remembered agents that passed
//! the same place going the same way.
//!
//! At future step s the velocity `v_s` (a displacement per step, world frame) relaxes toward the
//! kernel average `f(p_s)` of the remembered velocities `V_j` at positions `P_j`:
//!
//! ```text
//! w_j = exp(-|p_s - P_j|² / 2h²) · max(0, cos∠(v_s, V_j))^m     (0 beyond `CUTOFF_RADII`·h)
//! f = Σ w_j V_j / Σ w_j,   c = Σ w_j / (Σ w_j + κ)
//! v_{s+1} = |v_0| · unit((1 − βc) v_s + βc f)
//! ```
//!
//! With `speed_power` γ > 0 the speed follows the place as well, relative to the agent's own
//! pace: with `S = Σ w_j |V_j| / Σ w_j` the remembered speed where the agent is (`S_0`, `c_0` at
//! its present position), step s moves at `|v_0| · (1 + c_0 c_s ((S_s / S_0)^γ − 1))`, so an agent
//! heading where the others slowed down (a crossing, a queue, a door) slows by the same ratio;
//! γ = 0 keeps the speed, and a step with `c_s = 0` keeps the velocity it had.
//!
//! With a speed trend (`trend_fit` L ≥ 2, `trend_steps` K ≥ 1) a moving agent also keeps
//! changing its speed the way it just did: with `a` the least-squares slope of its last L step
//! speeds ([`crate::prior::speed_trend`]), step s = 1, 2, … moves the velocity above times
//! `max(0, |v_0| + a·min(s, K)) / |v_0|` — a car that was braking keeps braking for K steps and
//! stops rather than reverses. It needs no memory ([`FlowParams::trend_path`]); L = 0 is the
//! path above bit for bit.
//!
//! An empty memory, a place nobody passed, or an agent slower than `min_speed` give constant
//! velocity exactly. Samples slower than `min_speed` (parked, standing) are not remembered.
//! Nothing here allocates once the memory has reached its capacity (and seen its largest
//! batch): the grid index is a sorted vector into which each batch is merged in place.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::error::{MfpError, Result};

/// Radii beyond which a remembered sample weighs nothing (`exp(-8)` ≈ 3e-4 at 4), so a query
/// reads only the 3 × 3 grid cells around the agent.
pub const CUTOFF_RADII: f64 = 4.0;

/// Largest memory a caller may ask for (the grid index stores sample slots as `u32`).
pub const MAX_CAPACITY: usize = 1 << 24;

/// The prior's parameters, as `scene_flow` in a model file's config.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowParams {
    /// Kernel radius h, metres: how near a remembered sample must be.
    pub radius: f64,
    /// β in [0, 1]: how far each step turns toward the flow (0: constant velocity).
    pub relax: f64,
    /// m ≥ 0: only samples going the agent's way count (0: every direction alike).
    pub direction_power: f64,
    /// κ > 0: the kernel mass at which the flow is trusted half-way.
    pub confidence: f64,
    /// Metres per step below which an agent or a sample is not moving.
    pub min_speed: f64,
    /// Seconds a memory keeps (the model was trained with memories this long).
    pub memory_seconds: f64,
    /// γ ≥ 0: how the speed follows the ratio of the place's remembered speeds (0: kept; absent
    /// from files written before it, and not written when 0, so those stay byte-identical).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub speed_power: f64,
    /// L: step speeds in the speed trend's slope (0: no trend; absent from older files, and not
    /// written when 0).
    #[serde(default, skip_serializing_if = "is_zero_count")]
    pub trend_fit: usize,
    /// K: future steps the speed trend continues for (then the speed holds).
    #[serde(default, skip_serializing_if = "is_zero_count")]
    pub trend_steps: usize,
    /// P: the last P modes' base is the path without the speed trend, the others' with it, so
    /// the mode head can choose per agent (0: every mode shares the one path; not written when 0).
    #[serde(default, skip_serializing_if = "is_zero_count")]
    pub plain_modes: usize,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn is_zero_count(v: &usize) -> bool {
    *v == 0
}

impl FlowParams {
    /// The parameters the pedestrian validation chose (h 2 m, β 0.2; 0.05 m per 0.4 s step).
    pub const PEDESTRIANS: FlowParams = FlowParams {
        radius: 2.0,
        relax: 0.2,
        direction_power: 4.0,
        confidence: 1.0,
        min_speed: 0.05,
        memory_seconds: 30.0,
        speed_power: 0.0,
        trend_fit: 0,
        trend_steps: 0,
        plain_modes: 0,
    };

    /// Refuses parameters outside their ranges, naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, why: &str, v: f64| {
            Err(MfpError::argument(
                &format!("scene_flow.{field}"),
                format!("{why}, got {v}"),
            ))
        };
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return bad("radius", "must be a positive number of metres", self.radius);
        }
        if !(0.0..=1.0).contains(&self.relax) {
            return bad("relax", "must lie in [0, 1]", self.relax);
        }
        if !(self.direction_power.is_finite() && self.direction_power >= 0.0) {
            return bad(
                "direction_power",
                "must be finite and >= 0",
                self.direction_power,
            );
        }
        if !(self.confidence.is_finite() && self.confidence > 0.0) {
            return bad("confidence", "must be finite and > 0", self.confidence);
        }
        if !(self.min_speed.is_finite() && self.min_speed >= 0.0) {
            return bad("min_speed", "must be finite and >= 0", self.min_speed);
        }
        if !(self.speed_power.is_finite() && self.speed_power >= 0.0) {
            return bad("speed_power", "must be finite and >= 0", self.speed_power);
        }
        if self.trend_fit == 1 {
            return Err(MfpError::argument(
                "scene_flow.trend_fit",
                "must be 0 (no speed trend) or at least 2 speeds, got 1",
            ));
        }
        if (self.trend_fit > 0) != (self.trend_steps > 0) {
            return Err(MfpError::argument(
                "scene_flow.trend_steps",
                format!(
                    "a speed trend needs both trend_fit and trend_steps (got {} and {})",
                    self.trend_fit, self.trend_steps
                ),
            ));
        }
        if self.plain_modes > 0 && !self.has_trend() {
            return Err(MfpError::argument(
                "scene_flow.plain_modes",
                format!(
                    "modes without the speed trend need a speed trend (got {} with trend_fit 0)",
                    self.plain_modes
                ),
            ));
        }
        if !(self.memory_seconds.is_finite() && self.memory_seconds > 0.0) {
            return bad(
                "memory_seconds",
                "must be a positive number of seconds",
                self.memory_seconds,
            );
        }
        Ok(())
    }

    fn cell(&self) -> f64 {
        CUTOFF_RADII * self.radius
    }

    /// Whether paths carry a speed trend (so even an empty memory changes constant velocity).
    pub fn has_trend(&self) -> bool {
        self.trend_fit > 0 && self.trend_steps > 0
    }

    /// [`SceneMemory::flow_path_trended`] with nothing remembered: constant velocity with the
    /// speed trend `trend` (metres per step per step).
    pub fn trend_path(
        &self,
        position: [f64; 2],
        velocity: [f64; 2],
        trend: f64,
        out: &mut [[f64; 2]],
    ) {
        walk(self, None, position, velocity, trend, out);
    }
}

/// One remembered observation: where an agent was at `time` and its displacement over the last
/// model step (world frame, metres per step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowSample {
    pub time: f64,
    pub position: [f64; 2],
    pub velocity: [f64; 2],
}

/// One sample as the grid index holds it: its cell and slot (the sort key) and what a query
/// reads, inline, so that a query scans each cell's run contiguously instead of fetching the
/// samples from all over the memory.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    cell: (i64, i64),
    slot: u32,
    position: [f64; 2],
    velocity: [f64; 2],
    /// |velocity| and its inverse (stored samples are faster than `min_speed` ≥ 0, so finite).
    speed: f64,
    inv_speed: f64,
}

impl Entry {
    fn of(s: &FlowSample, slot: usize, cell: f64) -> Entry {
        Entry {
            cell: cell_of(s.position, cell),
            slot: slot as u32,
            position: s.position,
            velocity: s.velocity,
            speed: speed(s.velocity),
            inv_speed: 1.0 / speed(s.velocity),
        }
    }
    fn key(&self) -> ((i64, i64), u32) {
        (self.cell, self.slot)
    }
}

/// What a scene has seen move: at most `capacity` samples of the last `memory_seconds` (the
/// oldest go first), indexed on a grid of cells `CUTOFF_RADII · radius` wide.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneMemory {
    params: FlowParams,
    capacity: usize,
    samples: VecDeque<FlowSample>,
    /// Every sample, sorted by (cell, slot in `samples`): a cell's samples are one contiguous run.
    index: Vec<Entry>,
    /// The newest batch's index entries, sorted before they are merged into `index`.
    fresh: Vec<Entry>,
    /// `samples` are in time order (the usual case: each tick after the last), so the newest is
    /// the back and the expired ones are a prefix: `observe` then scans nothing.
    in_order: bool,
}

impl SceneMemory {
    /// An empty memory for `params`, keeping `params.memory_seconds` and at most `capacity`
    /// samples (1..=[`MAX_CAPACITY`]), allocated up front.
    pub fn new(params: FlowParams, capacity: usize) -> Result<Self> {
        params.validate()?;
        if capacity == 0 || capacity > MAX_CAPACITY {
            return Err(MfpError::argument(
                "capacity",
                format!("must lie in 1..={MAX_CAPACITY}, got {capacity}"),
            ));
        }
        Ok(SceneMemory {
            params,
            capacity,
            samples: VecDeque::with_capacity(capacity),
            index: Vec::with_capacity(capacity),
            fresh: Vec::new(),
            in_order: true,
        })
    }

    pub fn params(&self) -> &FlowParams {
        &self.params
    }
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// Samples remembered now.
    pub fn len(&self) -> usize {
        self.samples.len()
    }
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
    /// The remembered samples, oldest observed first.
    pub fn samples(&self) -> impl Iterator<Item = &FlowSample> {
        self.samples.iter()
    }
    /// Forget everything (a new scene or a relocalised map frame).
    pub fn clear(&mut self) {
        self.samples.clear();
        self.index.clear();
        self.in_order = true;
    }

    /// Remember a batch of observations (one tick's agents, say), then forget what is older
    /// than `memory_seconds` before the newest sample and what exceeds the capacity. Samples slower than
    /// `min_speed` are skipped (they carry no direction). A non-finite sample refuses the whole
    /// batch, naming its index, and leaves the memory as it was.
    pub fn observe(&mut self, batch: &[FlowSample]) -> Result<()> {
        for (i, s) in batch.iter().enumerate() {
            let finite =
                s.time.is_finite() && s.position.iter().chain(&s.velocity).all(|v| v.is_finite());
            if !finite {
                return Err(MfpError::argument(
                    "samples",
                    format!("sample {i} is not finite: {s:?}"),
                ));
            }
        }
        let old_len = self.samples.len();
        let (mut evicted, mut pushed) = (0, 0);
        for s in batch {
            if speed(s.velocity) > self.params.min_speed {
                if self.samples.len() == self.capacity {
                    self.samples.pop_front();
                    evicted += 1;
                }
                if self.samples.back().is_some_and(|b| s.time < b.time) {
                    self.in_order = false;
                }
                self.samples.push_back(*s);
                pushed += 1;
            }
        }
        let mut out_of_order = false;
        let newest = if self.in_order {
            self.samples.back().map(|s| s.time)
        } else {
            self.samples.iter().map(|s| s.time).reduce(f64::max)
        };
        if let Some(newest) = newest {
            let oldest_kept = newest - self.params.memory_seconds;
            // Observations arriving in time order expire from the front.
            while self.samples.front().is_some_and(|s| s.time < oldest_kept) {
                self.samples.pop_front();
                evicted += 1;
            }
            if !self.in_order && self.samples.iter().any(|s| s.time < oldest_kept) {
                self.samples.retain(|s| s.time >= oldest_kept);
                out_of_order = true;
            }
        }
        if !self.in_order {
            // Rare (late observations): whether what is left is in order again.
            let mut times = self.samples.iter().map(|s| s.time);
            let first = times.next();
            self.in_order = times
                .try_fold(first.unwrap_or(0.0), |prev, t| (t >= prev).then_some(t))
                .is_some();
        }
        if out_of_order || evicted >= old_len {
            self.reindex();
        } else {
            // Only old samples left, all from the front: the old entries stay sorted.
            self.merge_newest(evicted, pushed);
        }
        Ok(())
    }

    /// The index after `evicted` samples left the front and the last `pushed` arrived: the
    /// survivors' slots shift down, the newcomers' entries are sorted and merged in from the back
    /// (linear in the memory, where a rebuild sorts it all).
    fn merge_newest(&mut self, evicted: usize, pushed: usize) {
        let cell = self.params.cell();
        let gone = evicted as u32;
        self.index.retain_mut(|e| {
            let keep = e.slot >= gone;
            e.slot = e.slot.wrapping_sub(gone);
            keep
        });
        let first = self.samples.len() - pushed;
        self.fresh.clear();
        self.fresh.extend(
            self.samples
                .range(first..)
                .enumerate()
                .map(|(i, s)| Entry::of(s, first + i, cell)),
        );
        self.fresh.sort_unstable_by_key(Entry::key);
        let (mut i, mut j) = (self.index.len(), self.fresh.len());
        if let Some(&pad) = self.fresh.first() {
            self.index.resize(i + j, pad);
        }
        while j > 0 {
            let k = i + j - 1;
            if i > 0 && self.index[i - 1].key() > self.fresh[j - 1].key() {
                self.index[k] = self.index[i - 1];
                i -= 1;
            } else {
                self.index[k] = self.fresh[j - 1];
                j -= 1;
            }
        }
    }

    fn reindex(&mut self) {
        let cell = self.params.cell();
        self.index.clear();
        self.index.extend(
            self.samples
                .iter()
                .enumerate()
                .map(|(slot, s)| Entry::of(s, slot, cell)),
        );
        self.index.sort_unstable_by_key(Entry::key);
    }

    /// The kernel mass, the weighted velocity sum and the weighted speed sum (Σw, Σw·V, Σw·|V|)
    /// at `p` for an agent heading along the unit vector `heading`.
    fn flow_at(&self, p: [f64; 2], heading: [f64; 2]) -> Flow {
        let prm = &self.params;
        let (cx, cy) = cell_of(p, prm.cell());
        let reach2 = (CUTOFF_RADII * prm.radius).powi(2);
        let inv_2h2 = 1.0 / (2.0 * prm.radius * prm.radius);
        let mut f = Flow::default();
        let (y0, y1) = (cy.saturating_sub(1), cy.saturating_add(1));
        for x in cx.saturating_sub(1)..=cx.saturating_add(1) {
            // Cells (x, y0..=y1) are one contiguous run of the sorted index.
            let lo = self.index.partition_point(|e| e.cell < (x, y0));
            let run = self.index[lo..]
                .iter()
                .take_while(|e| e.cell.0 == x && e.cell.1 <= y1);
            for e in run {
                let d = [p[0] - e.position[0], p[1] - e.position[1]];
                let d2 = d[0] * d[0] + d[1] * d[1];
                if d2 > reach2 {
                    continue;
                }
                let cos = (heading[0] * e.velocity[0] + heading[1] * e.velocity[1]) * e.inv_speed;
                if cos <= 0.0 && prm.direction_power > 0.0 {
                    continue; // going the other way or across: weight 0
                }
                let w = (-d2 * inv_2h2).exp() * direction_weight(cos.max(0.0), prm.direction_power);
                f.mass += w;
                f.sum[0] += w * e.velocity[0];
                f.sum[1] += w * e.velocity[1];
                f.speed_sum += w * e.speed;
            }
        }
        f
    }

    /// `out[s]`: the position after s + 1 steps (world frame) of an agent now at `position`
    /// with velocity `velocity` (metres per step), for as many steps as `out` holds.
    pub fn flow_path(&self, position: [f64; 2], velocity: [f64; 2], out: &mut [[f64; 2]]) {
        walk(&self.params, Some(self), position, velocity, 0.0, out);
    }

    /// [`Self::flow_path`] with the speed trend `trend` (metres per step per step, from
    /// [`crate::prior::speed_trend`]); 0, or parameters without a trend, give the same path.
    pub fn flow_path_trended(
        &self,
        position: [f64; 2],
        velocity: [f64; 2],
        trend: f64,
        out: &mut [[f64; 2]],
    ) {
        walk(&self.params, Some(self), position, velocity, trend, out);
    }
}

/// The path of the module docstring; `memory` None walks as an empty memory would.
fn walk(
    prm: &FlowParams,
    memory: Option<&SceneMemory>,
    position: [f64; 2],
    velocity: [f64; 2],
    trend: f64,
    out: &mut [[f64; 2]],
) {
    let speed0 = speed(velocity);
    let moving = speed0 > prm.min_speed;
    let memory = memory.filter(|m| !m.samples.is_empty());
    let turns = prm.relax > 0.0 && moving && memory.is_some();
    let trended = trend != 0.0 && prm.trend_steps > 0 && moving;
    let (mut p, mut v) = (position, velocity);
    // The place's speed S_0 and confidence c_0 where the agent is now (the speed ratio's base).
    let mut start: Option<(f64, f64)> = None;
    for (s, o) in out.iter_mut().enumerate() {
        if let (true, Some(memory)) = (turns, memory) {
            let n = speed(v).max(1e-12);
            let f = memory.flow_at(p, [v[0] / n, v[1] / n]);
            let c = f.mass / (f.mass + prm.confidence);
            let mut pace = speed0;
            if prm.speed_power > 0.0 {
                let here = if f.mass > 0.0 {
                    f.speed_sum / f.mass
                } else {
                    0.0
                };
                let (s0, c0) = *start.get_or_insert((here, c));
                if c > 0.0 && c0 > 0.0 {
                    let ratio = here / s0.max(1e-300);
                    pace = speed0 * (1.0 + c0 * c * (ratio.powf(prm.speed_power) - 1.0));
                }
            }
            if c > 0.0 {
                let flow = [f.sum[0] / f.mass, f.sum[1] / f.mass];
                let (a, b) = (1.0 - prm.relax * c, prm.relax * c);
                let turned = [a * v[0] + b * flow[0], a * v[1] + b * flow[1]];
                let norm = speed(turned);
                // Keep the pace; a blend that cancels (the flow exactly opposite) keeps v.
                if norm > 1e-12 {
                    v = [turned[0] / norm * pace, turned[1] / norm * pace];
                }
            }
        }
        if trended {
            // The trend's pace relative to the present speed (held after K steps, never < 0).
            let k = (s + 1).min(prm.trend_steps) as f64;
            let gain = (speed0 + trend * k).max(0.0) / speed0;
            p = [p[0] + v[0] * gain, p[1] + v[1] * gain];
        } else {
            p = [p[0] + v[0], p[1] + v[1]];
        }
        *o = p;
    }
}

/// What [`SceneMemory::flow_at`] sums over the samples near a point.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Flow {
    mass: f64,
    sum: [f64; 2],
    speed_sum: f64,
}

/// `cos^m`; the usual m = 4 by two squarings (a tenth of `powf`'s time).
fn direction_weight(cos: f64, m: f64) -> f64 {
    if m == 4.0 {
        let c2 = cos * cos;
        c2 * c2
    } else {
        cos.powf(m)
    }
}

fn speed(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

/// The grid cell of `p` (saturating far from the origin: coordinates are finite here).
fn cell_of(p: [f64; 2], cell: f64) -> (i64, i64) {
    ((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64)
}

#[cfg(test)]
mod tests;
