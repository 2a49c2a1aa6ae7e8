//! Online use: feed timestamped agent states as they arrive, ask for a model-ready [`Scene`](crate::Scene) at
//! any time.
//!
//! A [`Tracker`] keeps, per agent, a bounded ring buffer of positions resampled onto the model's
//! tick grid (multiples of `dt` on the common clock, so every agent's history is sampled at the
//! same instants) by linear interpolation between consecutive observations, plus the latest raw
//! observation. [`Tracker::scene_at`] builds histories of exactly `hist_steps` positions ending at
//! the requested time for the agents with enough history.
//!
//! ```
//! use mfp_core::online::{AgentId, Tracker, TrackerConfig};
//!
//! let mut tracker = Tracker::new(TrackerConfig::new(0.1, 3));
//! // Irregular samples of a walk along x at 1 m/s, times in nanoseconds.
//! for t_ms in [0u64, 70, 130, 210, 260, 330] {
//!     let t = t_ms as f64 / 1000.0;
//!     tracker.observe(t_ms * 1_000_000, 7u64, t, 0.0, None).unwrap();
//! }
//! let at = tracker.scene_at(300_000_000);
//! assert_eq!(at.ids, vec![AgentId::Int(7)]);
//! let h = &at.scene.agents[0].history;
//! assert!((h[0].x - 0.1).abs() < 1e-12 && (h[2].x - 0.3).abs() < 1e-12);
//! ```

use std::collections::{HashMap, VecDeque};
use std::sync::Arc;

use nalgebra::Vector2;

use crate::error::Result as MfpResult;
use crate::model::{Model, Rollout};
use crate::prediction::Prediction;
use crate::scene::Agent;
use crate::scene_flow::{FlowSample, SceneMemory, MAX_CAPACITY};
use crate::workspace::Workspace;

pub use crate::agent_id::AgentId;
pub use crate::tracking::{ObserveError, SceneAt, Skipped, TrackerConfig};

#[derive(Debug, Clone)]
struct Track {
    /// `(tick index, position)`, consecutive ticks, oldest first.
    ticks: VecDeque<(i64, Vector2<f64>)>,
    /// Latest raw observation.
    last_ns: u64,
    last: Vector2<f64>,
    heading: Option<f64>,
    /// Whether the scene memory remembers this agent's motion.
    remembered: bool,
}

/// Per-agent bounded histories resampled to the model's tick grid. See the module docs.
#[derive(Debug, Clone)]
pub struct Tracker {
    config: TrackerConfig,
    dt_ns: u64,
    tracks: HashMap<AgentId, Track>,
    /// Agents in order of first appearance (stable scene order).
    order: Vec<AgentId>,
    /// What moved, with a `scene_flow` config: shared with the scenes it lends it to.
    memory: Option<Arc<SceneMemory>>,
    /// The latest tick time the memory has seen.
    memory_ns: Option<u64>,
    /// One tick's samples (reused).
    samples: Vec<FlowSample>,
}

impl Tracker {
    /// A tracker; `dt` is clamped to at least 1 ns and `keep_ticks` to at least `hist_steps + 1`.
    pub fn new(mut config: TrackerConfig) -> Self {
        let dt_ns = if config.dt.is_finite() {
            (config.dt * 1e9).round().max(1.0) as u64
        } else {
            1
        };
        config.hist_steps = config.hist_steps.max(1);
        config.keep_ticks = config.keep_ticks.max(config.hist_steps + 1);
        config.memory_capacity = config.memory_capacity.clamp(1, MAX_CAPACITY);
        // A model's validated config always gives valid parameters; others give no memory.
        let memory = config
            .scene_flow
            .and_then(|p| SceneMemory::new(p, config.memory_capacity).ok())
            .map(Arc::new);
        Tracker {
            config,
            dt_ns,
            tracks: HashMap::new(),
            order: Vec::new(),
            memory,
            memory_ns: None,
            samples: Vec::new(),
        }
    }

    /// Keep agent `id`'s motion out of the scene memory (another class than the model
    /// predicts: a pedestrian model's memory should not learn the road from the cars), until it
    /// is dropped. Returns whether the agent is tracked.
    pub fn exclude_from_memory(&mut self, id: &AgentId) -> bool {
        self.tracks
            .get_mut(id)
            .map(|t| t.remembered = false)
            .is_some()
    }

    /// The scene memory (with a `scene_flow` config), as the latest scene saw it.
    pub fn memory(&self) -> Option<&SceneMemory> {
        self.memory.as_deref()
    }

    /// Remember every agent's displacement over the tick ending at `time_ns` (once per tick
    /// time, later ones only). The memory is copied first if a scene still holds it.
    fn remember(&mut self, time_ns: u64) {
        if self.memory.is_none() || self.memory_ns.is_some_and(|t| t >= time_ns) {
            return;
        }
        self.memory_ns = Some(time_ns);
        let mut samples = std::mem::take(&mut self.samples);
        samples.clear();
        for t in self
            .order
            .iter()
            .filter_map(|id| self.tracks.get(id))
            .filter(|t| t.remembered)
        {
            let now = self.position_for_scene(t, time_ns);
            let before = time_ns
                .checked_sub(self.dt_ns)
                .and_then(|tp| self.position_for_scene(t, tp));
            if let (Some(p), Some(q)) = (now, before) {
                samples.push(FlowSample {
                    time: time_ns as f64 * 1e-9,
                    position: [p.x, p.y],
                    velocity: [p.x - q.x, p.y - q.y],
                });
            }
        }
        if let Some(memory) = self.memory.as_mut() {
            // Tracked positions are finite (observe refuses others), so this cannot fail.
            let _ = Arc::make_mut(memory).observe(&samples);
        }
        self.samples = samples;
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }
    /// The tick length in nanoseconds.
    pub fn dt_ns(&self) -> u64 {
        self.dt_ns
    }
    /// Number of agents currently tracked.
    pub fn len(&self) -> usize {
        self.tracks.len()
    }
    pub fn is_empty(&self) -> bool {
        self.tracks.is_empty()
    }
    /// Ids currently tracked, in order of first appearance.
    pub fn ids(&self) -> &[AgentId] {
        &self.order
    }
    /// Time of the tick `index` (ns).
    pub fn tick_time(&self, index: u64) -> u64 {
        index.saturating_mul(self.dt_ns)
    }
    /// Index of the latest tick at or before `time_ns`.
    pub fn tick_at_or_before(&self, time_ns: u64) -> u64 {
        time_ns / self.dt_ns
    }
    /// Latest observation time of an agent.
    pub fn last_seen(&self, id: &AgentId) -> Option<u64> {
        self.tracks.get(id).map(|t| t.last_ns)
    }

    /// Record that agent `id` was at `(x, y)` (heading in radians, optional) at `time_ns`.
    pub fn observe(
        &mut self,
        time_ns: u64,
        id: impl Into<AgentId>,
        x: f64,
        y: f64,
        heading: Option<f64>,
    ) -> Result<(), ObserveError> {
        if !(x.is_finite() && y.is_finite() && heading.is_none_or(f64::is_finite)) {
            return Err(ObserveError::NonFinite);
        }
        let id = id.into();
        let p = Vector2::new(x, y);
        let dt = self.dt_ns;
        let keep = self.config.keep_ticks;
        let timeout_ns = secs_to_ns(self.config.timeout);
        let fresh = |track: &mut Option<Track>| {
            let mut ticks = VecDeque::with_capacity(keep);
            if time_ns.is_multiple_of(dt) {
                ticks.push_back(((time_ns / dt) as i64, p));
            }
            *track = Some(Track {
                ticks,
                last_ns: time_ns,
                last: p,
                heading,
                remembered: true,
            });
        };
        match self.tracks.get_mut(&id) {
            None => {
                let mut t = None;
                fresh(&mut t);
                if let Some(t) = t {
                    self.tracks.insert(id.clone(), t);
                    self.order.push(id);
                }
            }
            Some(track) => {
                if time_ns < track.last_ns {
                    return Err(ObserveError::TimeBackwards {
                        last_ns: track.last_ns,
                        time_ns,
                    });
                }
                if time_ns == track.last_ns {
                    return Err(ObserveError::Duplicate { time_ns });
                }
                if time_ns - track.last_ns > timeout_ns {
                    // Gone for longer than the timeout: do not interpolate across the gap.
                    let mut t = None;
                    fresh(&mut t);
                    if let Some(t) = t {
                        *track = t;
                    }
                    return Ok(());
                }
                // Ticks in (last, time], the last `keep` of them at most.
                let first = track.last_ns / dt + 1;
                let end = time_ns / dt;
                if end >= first {
                    let start = first.max(end.saturating_sub(keep as u64 - 1));
                    if start != first {
                        track.ticks.clear();
                    }
                    let (t0, p0) = (track.last_ns, track.last);
                    let span = (time_ns - t0) as f64;
                    for k in start..=end {
                        let w = (k * dt - t0) as f64 / span;
                        let q = if k * dt == time_ns {
                            p
                        } else {
                            p0 + (p - p0) * w
                        };
                        if track.ticks.len() == keep {
                            track.ticks.pop_front();
                        }
                        track.ticks.push_back((k as i64, q));
                    }
                }
                track.last_ns = time_ns;
                track.last = p;
                track.heading = heading;
            }
        }
        Ok(())
    }

    /// Drop the agents not observed within `timeout` before `now_ns`; returns how many.
    pub fn prune(&mut self, now_ns: u64) -> usize {
        let timeout_ns = secs_to_ns(self.config.timeout);
        let before = self.tracks.len();
        self.tracks
            .retain(|_, t| now_ns <= t.last_ns || now_ns - t.last_ns <= timeout_ns);
        let tracks = &self.tracks;
        self.order.retain(|id| tracks.contains_key(id));
        before - self.tracks.len()
    }

    /// Forget one agent.
    pub fn remove(&mut self, id: &AgentId) -> bool {
        let had = self.tracks.remove(id).is_some();
        if had {
            self.order.retain(|i| i != id);
        }
        had
    }

    /// Position of `id` at `time_ns` from what was observed: linear interpolation of the
    /// resampled ticks and the latest observation; `None` outside the kept window or after the
    /// latest observation (no extrapolation).
    pub fn observed_at(&self, id: &AgentId, time_ns: u64) -> Option<Vector2<f64>> {
        self.tracks
            .get(id)
            .and_then(|t| self.interpolate(t, time_ns))
    }

    fn interpolate(&self, t: &Track, time_ns: u64) -> Option<Vector2<f64>> {
        if time_ns == t.last_ns {
            return Some(t.last);
        }
        if time_ns > t.last_ns {
            return None;
        }
        let dt = self.dt_ns;
        // Knots: the tick samples, then the latest observation.
        let (&(k0, _), &(kn, pn)) = (t.ticks.front()?, t.ticks.back()?);
        let t0 = k0 as u64 * dt;
        if time_ns < t0 {
            return None;
        }
        let tn = kn as u64 * dt;
        if time_ns >= tn {
            if time_ns == tn {
                return Some(pn);
            }
            let w = (time_ns - tn) as f64 / (t.last_ns - tn) as f64;
            return Some(pn + (t.last - pn) * w);
        }
        let i = ((time_ns - t0) / dt) as usize;
        let (ka, pa) = t.ticks[i];
        let ta = ka as u64 * dt;
        if time_ns == ta {
            return Some(pa);
        }
        let pb = t.ticks[i + 1].1;
        Some(pa + (pb - pa) * ((time_ns - ta) as f64 / dt as f64))
    }

    /// Position at `time_ns` for a scene: observed, or extrapolated at the latest velocity up to
    /// `max_extrapolation` past the latest observation.
    fn position_for_scene(&self, t: &Track, time_ns: u64) -> Option<Vector2<f64>> {
        if time_ns <= t.last_ns {
            return self.interpolate(t, time_ns);
        }
        let ahead = time_ns - t.last_ns;
        if ahead > secs_to_ns(self.config.max_extrapolation) {
            return None;
        }
        // Velocity from the latest tick sample strictly before the latest observation.
        let velocity = t
            .ticks
            .iter()
            .rev()
            .map(|&(k, p)| (k as u64 * self.dt_ns, p))
            .find(|&(tk, _)| tk < t.last_ns)
            .map(|(tk, p)| (t.last - p) / (t.last_ns - tk) as f64)
            .unwrap_or_else(Vector2::zeros);
        Some(t.last + velocity * ahead as f64)
    }

    /// A scene of every agent with a full history ending at `time_ns` (positions at
    /// `time_ns - (hist_steps-1)·dt, …, time_ns`), in order of first appearance. Agents seen
    /// for a shorter time are padded with their oldest position when `pad` is set, else
    /// counted as skipped. Agents beyond the timeout are dropped first.
    ///
    /// With a scene memory, first remembers every agent's last displacement at `time_ns` (once
    /// per tick time), and the scene carries the memory.
    pub fn scene_at(&mut self, time_ns: u64) -> SceneAt {
        self.prune(time_ns);
        self.remember(time_ns);
        self.peek_scene_at(time_ns)
    }

    /// As [`scene_at`](Self::scene_at), without dropping timed-out agents or remembering.
    pub fn peek_scene_at(&self, time_ns: u64) -> SceneAt {
        let h = self.config.hist_steps;
        let mut out = SceneAt::default();
        let mut hist = Vec::with_capacity(h);
        for id in &self.order {
            let Some(t) = self.tracks.get(id) else {
                continue;
            };
            if self.position_for_scene(t, time_ns).is_none() {
                // Either before its first observation or too long after its latest.
                if time_ns > t.last_ns {
                    out.skipped.stale += 1;
                } else {
                    out.skipped.short_history += 1;
                }
                continue;
            }
            hist.clear();
            let mut short = false;
            for j in (0..h).rev() {
                let back = j as u64 * self.dt_ns;
                let p = time_ns
                    .checked_sub(back)
                    .and_then(|tj| self.position_for_scene(t, tj));
                match p {
                    Some(p) => hist.push(p),
                    None if self.config.pad => hist.push(Vector2::new(f64::NAN, f64::NAN)),
                    None => {
                        short = true;
                        break;
                    }
                }
            }
            if short {
                out.skipped.short_history += 1;
                continue;
            }
            if let Some(first) = hist.iter().copied().find(|p| p.x.is_finite()) {
                for p in hist.iter_mut() {
                    if !p.x.is_finite() {
                        *p = first;
                    }
                }
            }
            out.scene.agents.push(Agent {
                history: hist.clone(),
                heading: t.heading,
            });
            out.ids.push(id.clone());
        }
        out.scene.memory = self.memory.clone();
        out
    }
}

impl Tracker {
    /// Predict every agent with a full history at `time_ns` into `out` (see
    /// [`Model::predict_into`]); the returned [`SceneAt`] names agent `n` of `out` as `ids[n]`.
    /// Fails with [`MfpError::EmptyScene`](crate::MfpError::EmptyScene) when nobody qualifies.
    pub fn predict_at(
        &mut self,
        model: &Model,
        ws: &mut Workspace,
        time_ns: u64,
        rollout: Rollout<'_>,
        out: &mut Prediction,
    ) -> MfpResult<SceneAt> {
        let at = self.scene_at(time_ns);
        // Documented contract of the tracker (a model predicts an empty scene as empty).
        if at.scene.is_empty() {
            return Err(crate::MfpError::EmptyScene);
        }
        model.predict_into(ws, &at.scene, rollout, out)?;
        Ok(at)
    }
}

fn secs_to_ns(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        (s * 1e9).round().min(u64::MAX as f64) as u64
    } else {
        0
    }
}

#[cfg(test)]
mod tests;
