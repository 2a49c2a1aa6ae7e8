//! What a [`Tracker`](crate::online::Tracker) is configured with, refuses, and returns.

use std::fmt;

use crate::agent_id::AgentId;
use crate::config::{ModelConfig, Prior};
use crate::scene::Scene;
use crate::scene_flow::FlowParams;

/// How a [`Tracker`](crate::online::Tracker) resamples and forgets.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerConfig {
    /// Model step in seconds; ticks are the multiples of `dt` since time 0 of the clock.
    pub dt: f64,
    /// Positions per history (the model's `hist_steps`).
    pub hist_steps: usize,
    /// Tick samples kept per agent (at least `hist_steps + 1`); callers that want to look back
    /// further (e.g. to score a prediction against what happened) raise it.
    pub keep_ticks: usize,
    /// Seconds without an observation after which an agent is dropped; a later observation
    /// of the same id starts a fresh history.
    pub timeout: f64,
    /// Repeat the oldest position for agents with a shorter history instead of skipping them.
    pub pad: bool,
    /// Seconds past an agent's latest observation that [`Tracker::scene_at`](crate::online::Tracker::scene_at) may extrapolate
    /// (constant velocity) its current position; beyond that the agent is stale and skipped.
    pub max_extrapolation: f64,
    /// With a model's `scene_flow` prior: the tracker keeps a memory of what moved (every
    /// agent's displacement over the last tick, each tick a scene is taken) and lends it to its
    /// scenes. `None`: no memory.
    pub scene_flow: Option<FlowParams>,
    /// Samples the memory keeps at most (the oldest go first).
    pub memory_capacity: usize,
}

/// Samples a tracker's scene memory keeps when the config does not say (a crowd of 100
/// agents over 30 s at 0.4 s steps is 7 500).
pub const DEFAULT_MEMORY_CAPACITY: usize = 1 << 16;

impl TrackerConfig {
    /// `dt` seconds per tick, `hist_steps` positions per history; a 1 s timeout, no padding,
    /// extrapolation up to one `dt`.
    pub fn new(dt: f64, hist_steps: usize) -> Self {
        TrackerConfig {
            dt,
            hist_steps,
            keep_ticks: hist_steps + 1,
            timeout: 1.0,
            pad: false,
            max_extrapolation: dt,
            scene_flow: None,
            memory_capacity: DEFAULT_MEMORY_CAPACITY,
        }
    }
    /// The model's `dt` and `hist_steps`, and a scene memory when its prior reads one.
    pub fn for_model(config: &ModelConfig) -> Self {
        let mut c = TrackerConfig::new(config.dt, config.hist_steps);
        if config.prior == Prior::SceneFlow {
            c.scene_flow = config.scene_flow;
        }
        c
    }
}

/// Why an observation was refused. The tracker's state is unchanged.
#[derive(Debug, Clone, PartialEq)]
pub enum ObserveError {
    /// A position or heading is NaN or infinite.
    NonFinite,
    /// Earlier than this agent's latest observation.
    TimeBackwards { last_ns: u64, time_ns: u64 },
    /// At the same time as this agent's latest observation.
    Duplicate { time_ns: u64 },
}

impl fmt::Display for ObserveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ObserveError::NonFinite => f.write_str("position or heading is not finite"),
            ObserveError::TimeBackwards { last_ns, time_ns } => write!(
                f,
                "time goes backwards ({time_ns} ns after an observation at {last_ns} ns)"
            ),
            ObserveError::Duplicate { time_ns } => {
                write!(f, "second observation at the same time ({time_ns} ns)")
            }
        }
    }
}

impl std::error::Error for ObserveError {}

/// Agents left out of a scene, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Skipped {
    /// Observed for less than `hist_steps` ticks before the requested time (and no `pad`).
    pub short_history: usize,
    /// Latest observation too old to extrapolate to the requested time.
    pub stale: usize,
}

/// What [`Tracker::scene_at`](crate::online::Tracker::scene_at) returns: the scene, the id of each of its agents, and who was left
/// out.
#[derive(Debug, Clone, Default)]
pub struct SceneAt {
    pub scene: Scene,
    pub ids: Vec<AgentId>,
    pub skipped: Skipped,
}
