//! One model of a run with everything that lives on its tick grid.

use std::collections::VecDeque;

use mfp_core::online::{Tracker, TrackerConfig};
use mfp_core::Model;

use super::args::{ReplayArgs, ReplayModel};
use super::pipeline::TickCtx;
use crate::agent_type::AgentType;
use crate::error::CliResult;
use crate::fail;
use crate::replay_output::OutputProfile;
use crate::score::{Horizons, Pending};

/// Each model has its own `dt` and history length, so its own [`Tracker`] fed with every agent
/// state (all agents are its neighbours), its own ticks, and its own predictions waiting for
/// their futures. It outputs and scores only the agents of its classes.
pub struct Slot<'a> {
    pub model: &'a Model,
    pub classes: Vec<AgentType>,
    pub source: &'a str,
    /// `vehicle+cyclist`: the classes, as messages and the summary name them.
    pub label: String,
    pub tracker: Tracker,
    pub pending: VecDeque<Pending>,
    pub horizons: Horizons,
    pub ellipse_steps: Vec<usize>,
    /// Next tick to process.
    pub next_tick: Option<u64>,
    pub score_lag: u64,
    pub timeout_ticks: u64,
    pub ticks: u64,
    pub predicted_ticks: u64,
    pub agent_predictions: u64,
    pub short_history: u64,
    pub stale: u64,
    pub predict_secs: f64,
    /// Scene entities published at the latest written tick (deleted by id when several models
    /// share the scene topic).
    pub entities: Vec<String>,
    /// The same for the latest submitted tick: what the next job assumes it deletes.
    pub entities_submitted: Vec<String>,
    /// Submitted ticks not yet written, oldest first.
    pub in_flight: VecDeque<u64>,
}

impl<'a> Slot<'a> {
    pub fn new(m: &'a ReplayModel, args: &ReplayArgs<'_>) -> CliResult<Self> {
        let cfg = m.model.config();
        if !(cfg.dt.is_finite() && cfg.dt > 0.0) {
            fail!(
                "model `{}`: dt {} is not a positive number of seconds",
                cfg.name,
                cfg.dt
            );
        }
        let mut tcfg = TrackerConfig::for_model(cfg);
        tcfg.pad = args.pad;
        tcfg.timeout = args.timeout;
        // Sensors rarely tick exactly at the model's rate: carry an agent up to two steps past
        // its latest observation (constant velocity) before calling it stale.
        tcfg.max_extrapolation = 2.0 * cfg.dt;
        if !args.scene_memory {
            tcfg.scene_flow = None;
        }
        let dt_ns = (cfg.dt * 1e9).round().max(1.0);
        let score_lag = (args.timeout * 1e9 / dt_ns).ceil() as u64 + 1;
        tcfg.keep_ticks = cfg.hist_steps + cfg.fut_steps + score_lag as usize + 2;
        // Ellipses at a third, two thirds and the end of the horizon.
        let f = cfg.fut_steps;
        let mut ellipse_steps: Vec<usize> = [f / 3, 2 * f / 3, f]
            .iter()
            .filter(|&&t| t >= 1)
            .map(|t| t - 1)
            .collect();
        ellipse_steps.dedup();
        let tracker = Tracker::new(tcfg);
        let timeout_ticks = (args.timeout * 1e9 / tracker.dt_ns() as f64).ceil() as u64 + 1;
        Ok(Slot {
            model: &m.model,
            classes: m.classes.clone(),
            source: &m.source,
            label: m
                .classes
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join("+"),
            tracker,
            pending: VecDeque::new(),
            horizons: Horizons {
                dt: cfg.dt,
                fut_steps: cfg.fut_steps,
                modes: cfg.modes,
            },
            ellipse_steps,
            next_tick: None,
            score_lag,
            timeout_ticks,
            ticks: 0,
            predicted_ticks: 0,
            agent_predictions: 0,
            short_history: 0,
            stale: 0,
            predict_secs: 0.0,
            entities: Vec::new(),
            entities_submitted: Vec::new(),
            in_flight: VecDeque::new(),
        })
    }

    /// What the workers need of this model's ticks.
    pub fn ctx<'c>(
        &self,
        args: &'c ReplayArgs<'_>,
        profile: OutputProfile,
        multi: bool,
    ) -> TickCtx<'c>
    where
        'a: 'c,
    {
        TickCtx {
            model: self.model,
            model_classes: self.classes.iter().map(|c| c.name()).collect(),
            ellipse_steps: self.ellipse_steps.clone(),
            lifetime_ns: self.tracker.dt_ns().saturating_mul(args.every),
            prefix: if multi {
                format!("{}/", self.label)
            } else {
                String::new()
            },
            independent: args.independent,
            frame_id: args.frame_id,
            covariances: profile.covariances,
            scene: profile.scene,
            horizons: self.horizons.clone(),
        }
    }

    /// The last tick to process before (or at, when `inclusive`) `time`; `None` when there is
    /// none yet. The first message only sets the first tick (at or after it).
    pub fn last_tick(&mut self, time: u64, inclusive: bool) -> Option<u64> {
        let dt = self.tracker.dt_ns();
        if self.next_tick.is_none() {
            self.next_tick = Some(time.div_ceil(dt));
            return None;
        }
        if inclusive {
            Some(time / dt)
        } else if time == 0 {
            None
        } else {
            Some((time - 1) / dt)
        }
    }
}
