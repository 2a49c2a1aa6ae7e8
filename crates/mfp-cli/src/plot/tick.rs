//! What `plot` reads from a replay output: the tick to draw (pass 1 over the log) and the true
//! future of its agents (pass 2), both through the typed messages.
// Reads untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::collections::HashMap;

use mfp_core::AgentId;

use crate::error::CliResult;
use crate::fail;
use crate::mcap_in::McapInput;
use crate::messages::PREDICTIONS_TOPIC as PRED_TOPIC;
use crate::messages::{agent_id, AgentStates, Message, PredictedAgent, Predictions, AGENT_STATES};

/// A predicted agent of the drawn tick, with what its message said of the whole prediction.
#[derive(Debug, Clone)]
pub struct TickAgent {
    pub agent: PredictedAgent,
    /// The message's seconds per step (its true future spans that many seconds a step).
    pub dt: f64,
    /// The name of the model that predicted it (empty: not given).
    pub model: String,
}

/// One tick's predictions: several models predict at one time in separate messages (adjacent
/// in log-time order), drawn together.
#[derive(Debug, Clone)]
pub struct Tick {
    pub time_ns: u64,
    /// The first message's `dt`.
    pub dt: f64,
    pub agents: Vec<TickAgent>,
}

/// The chosen tick and the log's extent.
pub struct Chosen {
    pub tick: Tick,
    pub first_time: u64,
    pub last_time: u64,
}

fn tick_of(time_ns: u64, msg: Predictions) -> Tick {
    let (dt, model) = (msg.dt, msg.model.name);
    let agents = msg
        .agents
        .into_iter()
        // An agent without a valid id can be neither named nor matched to its future.
        .filter(|a| a.id.is_some())
        .map(|agent| TickAgent {
            agent,
            dt,
            model: model.clone(),
        })
        .collect();
    Tick {
        time_ns,
        dt,
        agents,
    }
}

/// Pass 1: the tick closest to `time` (seconds since the log's first message), else the one
/// with the most agents; with `wanted`, only ticks that predict that agent.
pub fn choose(input: &str, time: Option<f64>, wanted: Option<&str>) -> CliResult<Chosen> {
    let mut first_time: Option<u64> = None;
    let mut last_time: u64 = 0;
    let mut best: Option<Tick> = None;
    let mut best_key = f64::NEG_INFINITY;
    let mut group: Option<Tick> = None;
    let mut consider = |g: Option<Tick>, first_time: Option<u64>| {
        let Some(g) = g else { return };
        if let Some(id) = wanted {
            let has = g.agents.iter().any(|a| names(&a.agent, id));
            if !has {
                return;
            }
        }
        let key = match time {
            Some(t) => {
                let t0 = first_time.unwrap_or(0);
                -((g.time_ns.saturating_sub(t0)) as f64 * 1e-9 - t).abs()
            }
            None => g.agents.len() as f64,
        };
        if key > best_key {
            best_key = key;
            best = Some(g);
        }
    };
    for item in McapInput::open(input)? {
        let Ok(m) = item else { break };
        first_time = Some(first_time.map_or(m.log_time, |t| t.min(m.log_time)));
        last_time = last_time.max(m.log_time);
        if m.channel.topic != PRED_TOPIC {
            continue;
        }
        let Ok(msg) = Predictions::from_json(&m.data) else {
            continue;
        };
        let tick = tick_of(m.log_time, msg);
        match &mut group {
            Some(g) if g.time_ns == m.log_time => g.agents.extend(tick.agents),
            _ => consider(group.replace(tick), first_time),
        }
    }
    consider(group.take(), first_time);
    let Some(tick) = best else {
        if let Some(id) = wanted {
            fail!("{input}: agent {id} is never predicted (no {PRED_TOPIC} message holds it)");
        }
        fail!("{input}: no {PRED_TOPIC} messages (is this a `mfp-cli replay` output?)");
    };
    Ok(Chosen {
        tick,
        first_time: first_time.unwrap_or(0),
        last_time,
    })
}

/// Whether `--agent id` names this agent (`7` names both `7` and `"7"`).
pub fn names(a: &PredictedAgent, id: &str) -> bool {
    a.id.as_ref().is_some_and(|i| agent_id::key(i) == id)
}

/// Pass 2: every agent's observed positions after the tick, up to `horizon_end` (ns), from the
/// log's `mfp.AgentStates` messages (bare `NaN` tokens included).
pub fn true_futures(
    input: &str,
    tick_time: u64,
    horizon_end: u64,
    agents: &[TickAgent],
) -> CliResult<Vec<Vec<(f64, f64)>>> {
    let ids: HashMap<&AgentId, usize> = agents
        .iter()
        .enumerate()
        .filter_map(|(i, a)| Some((a.agent.id.as_ref()?, i)))
        .collect();
    let mut truth: Vec<Vec<(f64, f64)>> = vec![Vec::new(); agents.len()];
    for item in McapInput::open(input)? {
        let Ok(m) = item else { break };
        if m.log_time <= tick_time || m.log_time > horizon_end {
            continue;
        }
        if m.channel
            .schema
            .as_ref()
            .is_none_or(|s| s.name != AGENT_STATES)
        {
            continue;
        }
        let Ok(msg) = AgentStates::from_json(&m.data) else {
            continue;
        };
        for a in &msg.agents {
            let slot = a.id.as_ref().and_then(|id| ids.get(id));
            if let (Some(t), Some(p)) = (slot.and_then(|&i| truth.get_mut(i)), a.position()) {
                t.push(p);
            }
        }
    }
    Ok(truth)
}
