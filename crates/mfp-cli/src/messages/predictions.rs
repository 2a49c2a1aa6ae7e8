//! `mfp.Predictions`: what one model predicted at one tick, per agent its history, mode
//! probabilities and per mode the world-frame means (and `[sxx, sxy, syy]` covariances).
//!
//! Written by replay with every field; read back (by `plot`) with every field optional, so a
//! message cut down by hand still draws what it holds.

use mfp_core::AgentId;
use serde::{Deserialize, Serialize};

use super::agent_id;
use super::json::Message;

/// One `mfp.Predictions` message.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Predictions {
    #[serde(default)]
    pub time_ns: u64,
    #[serde(default)]
    pub tick: u64,
    #[serde(default)]
    pub model: ModelRef,
    #[serde(default)]
    pub rollout: String,
    /// Seconds per future step.
    #[serde(default)]
    pub dt: f64,
    #[serde(default)]
    pub frame_id: String,
    #[serde(default)]
    pub agents: Vec<PredictedAgent>,
}

/// The model that predicted, and the agent classes it predicts in this run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelRef {
    #[serde(default)]
    pub name: String,
    #[serde(default)]
    pub hash: String,
    #[serde(default)]
    pub types: Vec<String>,
}

/// One agent's predicted mixture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictedAgent {
    #[serde(with = "agent_id::lenient")]
    pub id: Option<AgentId>,
    /// The `type` label of the input, if it had one.
    #[serde(rename = "type", default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    /// The class it maps to (which model predicted it).
    #[serde(default)]
    pub class: String,
    #[serde(default)]
    pub history: Vec<[f64; 2]>,
    #[serde(default)]
    pub mode_probs: Vec<f64>,
    #[serde(default)]
    pub modes: Vec<Mode>,
}

/// One mode's path.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Mode {
    pub mean: Vec<[f64; 2]>,
    /// `[sxx, sxy, syy]` per step; empty (left out) with `replay --no-covariances`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cov: Vec<[f64; 3]>,
}

impl Message for Predictions {}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn fields_are_written_in_schema_order_and_read_back() {
        let p = Predictions {
            time_ns: 5,
            tick: 2,
            model: ModelRef {
                name: "m".into(),
                hash: "h".into(),
                types: vec!["vehicle".into()],
            },
            rollout: "interactive".into(),
            dt: 0.1,
            frame_id: "map".into(),
            agents: vec![PredictedAgent {
                id: Some(AgentId::Int(4)),
                kind: None,
                class: "vehicle".into(),
                history: vec![[0.0, 1.0]],
                mode_probs: vec![1.0],
                modes: vec![Mode {
                    mean: vec![[1.0, 2.0]],
                    cov: vec![],
                }],
            }],
        };
        let text = p.to_json();
        assert_eq!(
            text,
            r#"{"time_ns":5,"tick":2,"model":{"name":"m","hash":"h","types":["vehicle"]},"rollout":"interactive","dt":0.1,"frame_id":"map","agents":[{"id":4,"class":"vehicle","history":[[0.0,1.0]],"mode_probs":[1.0],"modes":[{"mean":[[1.0,2.0]]}]}]}"#
        );
        assert_eq!(Predictions::from_json(text.as_bytes()).unwrap(), p);
    }

    #[test]
    fn a_cut_down_message_reads_with_defaults() {
        let v = json!({"agents": [{"id": "a", "modes": [{"mean": [[1, 2]]}]}]});
        let p = Predictions::from_json(v.to_string().as_bytes()).unwrap();
        assert_eq!(p.dt, 0.0);
        assert_eq!(p.agents[0].id, Some(AgentId::from("a")));
        assert_eq!(p.agents[0].modes[0].mean, vec![[1.0, 2.0]]);
        assert!(p.agents[0].history.is_empty());
    }
}
