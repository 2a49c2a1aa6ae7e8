//! What a replay measured, as a typed [`Summary`]: the counts of the run, each model's share,
//! and the scores pooled and per class. Its JSON is the document `--metrics-json` writes and
//! `mfp.replay` returns.

use std::collections::BTreeMap;

use serde::Serialize;
use serde_json::{json, Value};

use super::shared::Shared;
use super::slot::Slot;
use crate::agent_type::AgentType;
use crate::score::Metrics;

/// A model's name and file hash.
#[derive(Serialize)]
pub struct ModelId {
    pub name: String,
    pub hash: String,
}

/// One model of the run: what it is, the classes it predicted, and its counts.
#[derive(Serialize)]
pub struct ModelSummary {
    pub name: String,
    pub hash: String,
    pub source: String,
    pub types: Vec<&'static str>,
    pub dt: f64,
    pub hist_steps: usize,
    pub fut_steps: usize,
    pub modes: usize,
    pub ticks: u64,
    pub predicted_ticks: u64,
    pub predictions: u64,
    pub agent_ticks_short_history: u64,
    pub agent_ticks_stale: u64,
    pub predict_seconds: f64,
}

/// Where a signal stopped the reading.
#[derive(Serialize)]
pub struct Interrupted {
    pub signal: &'static str,
    pub after_messages: u64,
    pub last_log_time_ns: u64,
}

/// The whole run. Field names are the JSON keys (written sorted, as `serde_json` maps are).
#[derive(Serialize)]
pub struct Summary {
    pub input: String,
    pub output: String,
    pub layout: &'static str,
    /// The vehicle model's (every run has one); `models` lists each model.
    pub model: ModelId,
    pub dt: f64,
    pub hist_steps: usize,
    pub fut_steps: usize,
    pub models: Vec<ModelSummary>,
    pub rollout: &'static str,
    pub messages: u64,
    pub agent_messages: u64,
    pub agent_topics: BTreeMap<String, u64>,
    pub other_messages_copied: u64,
    pub agents: usize,
    pub agents_by_type: BTreeMap<&'static str, usize>,
    pub agent_type_labels: BTreeMap<String, u64>,
    pub agents_predicted: usize,
    pub agents_never_predicted: usize,
    pub ticks: u64,
    pub predicted_ticks: u64,
    pub predictions: u64,
    pub agent_ticks_short_history: u64,
    pub agent_ticks_stale: u64,
    pub future_past_end_of_log: u64,
    pub skipped: BTreeMap<&'static str, u64>,
    pub read_error: Option<String>,
    pub interrupted: Option<Interrupted>,
    pub seconds: f64,
    /// Time spent in `predict_into`, summed over the threads that predicted.
    pub predict_seconds: f64,
    pub ticks_per_second: f64,
    pub agents_per_tick: f64,
    /// Pooled over the classes (see `scores`).
    pub metrics: Value,
    pub metrics_by_type: Value,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ros2: Option<Value>,
    /// Set once the output is on disk.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub output_size: Option<Value>,
}

impl Summary {
    pub fn to_json(&self) -> Value {
        serde_json::to_value(self).unwrap_or(Value::Null)
    }
}

/// What the read loop counted, for [`summarise`].
pub struct ReadCounts {
    pub input: String,
    pub output: String,
    pub layout: &'static str,
    pub messages: u64,
    pub agent_messages: u64,
    pub agent_topics: BTreeMap<String, u64>,
    pub other_messages_copied: u64,
    pub bad_chunks: usize,
    pub read_error: Option<String>,
    pub interrupted: Option<&'static str>,
    pub last_time: u64,
    pub unscored_end: u64,
    pub seconds: f64,
}

fn model_summary(s: &Slot<'_>) -> ModelSummary {
    let c = s.model.config();
    ModelSummary {
        name: c.name.clone(),
        hash: s.model.hash().to_string(),
        source: s.source.to_string(),
        types: s.classes.iter().map(|c| c.name()).collect(),
        dt: c.dt,
        hist_steps: c.hist_steps,
        fut_steps: c.fut_steps,
        modes: c.modes,
        ticks: s.ticks,
        predicted_ticks: s.predicted_ticks,
        predictions: s.agent_predictions,
        agent_ticks_short_history: s.short_history,
        agent_ticks_stale: s.stale,
        predict_seconds: s.predict_secs,
    }
}

/// The summary of a finished run (before its output is on disk).
pub fn summarise(slots: &[Slot<'_>], sh: &Shared<'_>, r: ReadCounts) -> Summary {
    let (metrics, metrics_by_type) = scores(slots, sh);
    let mut skipped = sh.skips.counts().clone();
    if r.bad_chunks > 0 {
        skipped.insert(
            "input: corrupt chunk (CRC or decompression), left out",
            r.bad_chunks as u64,
        );
    }
    if r.read_error.is_some() {
        skipped.insert(
            "input: reading stopped early (corrupt or truncated file)",
            1,
        );
    }
    let main = slots
        .iter()
        .find(|s| s.classes.contains(&AgentType::Vehicle))
        .unwrap_or(&slots[0]);
    let cfg = main.model.config();
    let sum = |f: fn(&Slot<'_>) -> u64| slots.iter().map(f).sum::<u64>();
    let (predicted_ticks, predictions) = (sum(|s| s.predicted_ticks), sum(|s| s.agent_predictions));
    let predict_seconds: f64 = slots.iter().map(|s| s.predict_secs).sum();
    let agents_by_type = AgentType::ALL
        .into_iter()
        .map(|class| {
            let n = sh.seen.iter().filter(|id| sh.class_of(id) == class).count();
            (class.name(), n)
        })
        .collect();
    let mut agent_type_labels: BTreeMap<String, u64> = BTreeMap::new();
    for id in &sh.seen {
        let l = sh
            .labels
            .get(id)
            .cloned()
            .unwrap_or_else(|| "(none)".into());
        *agent_type_labels.entry(l).or_insert(0) += 1;
    }
    Summary {
        input: r.input,
        output: r.output,
        layout: r.layout,
        model: ModelId {
            name: cfg.name.clone(),
            hash: main.model.hash().to_string(),
        },
        dt: cfg.dt,
        hist_steps: cfg.hist_steps,
        fut_steps: cfg.fut_steps,
        models: slots.iter().map(model_summary).collect(),
        rollout: if sh.args.independent {
            "independent"
        } else {
            "interactive"
        },
        messages: r.messages,
        agent_messages: r.agent_messages,
        agent_topics: r.agent_topics,
        other_messages_copied: r.other_messages_copied,
        agents: sh.seen.len(),
        agents_by_type,
        agent_type_labels,
        agents_predicted: sh.predicted.len(),
        agents_never_predicted: sh.seen.len() - sh.predicted.len().min(sh.seen.len()),
        ticks: sum(|s| s.ticks),
        predicted_ticks,
        predictions,
        agent_ticks_short_history: sum(|s| s.short_history),
        agent_ticks_stale: sum(|s| s.stale),
        future_past_end_of_log: r.unscored_end,
        skipped,
        read_error: r.read_error,
        interrupted: r.interrupted.map(|signal| Interrupted {
            signal,
            after_messages: r.messages,
            last_log_time_ns: r.last_time,
        }),
        seconds: r.seconds,
        predict_seconds,
        ticks_per_second: if predict_seconds > 0.0 {
            predicted_ticks as f64 / predict_seconds
        } else {
            0.0
        },
        agents_per_tick: if predicted_ticks > 0 {
            predictions as f64 / predicted_ticks as f64
        } else {
            0.0
        },
        metrics,
        metrics_by_type,
        ros2: sh.ros2.summary(),
        output_size: None,
    }
}

/// The scores as JSON: pooled over the classes when their models' horizons agree (else a
/// note and the totals), and per class.
fn scores(slots: &[Slot<'_>], sh: &Shared<'_>) -> (Value, Value) {
    let mut by_type = serde_json::Map::new();
    let present: Vec<(AgentType, &Metrics)> = AgentType::ALL
        .into_iter()
        .zip(&sh.metrics)
        .filter_map(|(c, m)| m.as_ref().map(|m| (c, m)))
        .collect();
    for &(class, m) in &present {
        let mut v = m.json(&sh.hdr);
        if let Some(slot) = slots.iter().find(|s| s.classes.contains(&class)) {
            v["model"] = json!({"name": slot.model.name(), "hash": slot.model.hash()});
        }
        by_type.insert(class.name().into(), v);
    }
    let pooled = match present.first() {
        None => json!({"scored": 0, "not_observed": 0}),
        Some((_, first)) if present.iter().all(|(_, m)| m.horizons == first.horizons) => {
            let mut all = Metrics::new(first.horizons.clone());
            for (_, m) in &present {
                all.merge(m);
            }
            all.json(&sh.hdr)
        }
        Some(_) => json!({
            "pooled": false,
            "scored": present.iter().map(|(_, m)| m.scored()).sum::<u64>(),
            "note": "the classes' models differ in dt, fut_steps or modes: see metrics_by_type",
        }),
    };
    (pooled, Value::Object(by_type))
}
