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

use nalgebra::Vector2;

use crate::error::Result as MfpResult;
use crate::model::{Model, Rollout};
use crate::prediction::Prediction;
use crate::scene::Agent;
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
}

/// Per-agent bounded histories resampled to the model's tick grid. See the module docs.
#[derive(Debug, Clone)]
pub struct Tracker {
    config: TrackerConfig,
    dt_ns: u64,
    tracks: HashMap<AgentId, Track>,
    /// Agents in order of first appearance (stable scene order).
    order: Vec<AgentId>,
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
        Tracker {
            config,
            dt_ns,
            tracks: HashMap::new(),
            order: Vec::new(),
        }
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
    pub fn scene_at(&mut self, time_ns: u64) -> SceneAt {
        self.prune(time_ns);
        self.peek_scene_at(time_ns)
    }

    /// As [`scene_at`](Self::scene_at), without dropping timed-out agents.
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
mod tests {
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
}
