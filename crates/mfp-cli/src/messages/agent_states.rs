//! `mfp.AgentStates`: one message per observation time, every agent's position (and optional
//! heading and class label) in the world frame.
//!
//! Reading is as tolerant as replay has always been: bare `NaN` / `Infinity` tokens read as
//! missing values, a missing or null position or heading is `None`, an id that breaks the
//! [`agent_id`] rule is `None` (the agent is skipped, the message kept); a
//! message without `agents`, an agent without `id`, or a field of the wrong type (a string `x`,
//! a numeric `type`) makes the whole message unreadable.

use mfp_core::AgentId;
use serde::{Deserialize, Serialize};

use super::agent_id;
use super::json::Message;

/// One `mfp.AgentStates` message.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct AgentStates {
    pub agents: Vec<AgentState>,
}

/// One agent's state. Fields in the order the messages have always been written (sorted).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    /// Radians, world frame; optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading: Option<f64>,
    #[serde(with = "agent_id::lenient")]
    pub id: Option<AgentId>,
    /// The source's class label (`car`, `pedestrian`, ...); optional.
    #[serde(rename = "type", default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    #[serde(default)]
    pub x: Option<f64>,
    #[serde(default)]
    pub y: Option<f64>,
}

impl AgentState {
    /// A state with a position and nothing else.
    pub fn at(id: AgentId, x: f64, y: f64) -> Self {
        AgentState {
            heading: None,
            id: Some(id),
            kind: None,
            x: Some(x),
            y: Some(y),
        }
    }

    /// The position, when both coordinates are there (and were not `NaN` tokens).
    pub fn position(&self) -> Option<(f64, f64)> {
        Some((self.x?, self.y?))
    }
}

impl Message for AgentStates {}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{json, Value};

    #[test]
    fn written_as_convert_always_wrote_them() {
        let mut a = AgentState::at(AgentId::Int(7), 1.5, -2.0);
        a.heading = Some(0.25);
        a.kind = Some("car".into());
        let b = AgentState::at(AgentId::from("p"), 3.0, 4.0);
        let m = AgentStates { agents: vec![a, b] };
        // serde_json::Map without `preserve_order` sorts keys: the old `json!` output.
        let old = json!({"agents": [
            {"id": 7, "x": 1.5, "y": -2.0, "heading": 0.25, "type": "car"},
            {"id": "p", "x": 3.0, "y": 4.0},
        ]});
        assert_eq!(m.to_json(), old.to_string());
    }

    #[test]
    fn reading_accepts_what_replay_accepts() {
        let m = AgentStates::from_json(
            br#"{"agents": [
                {"id": 1, "x": NaN, "y": 2, "extra": [1]},
                {"id": 2.0, "x": 1, "y": null, "heading": -Infinity},
                {"id": 2.5, "x": 1, "y": 1},
                {"id": "", "x": 1, "y": 1, "type": "car"},
                {"id": "a", "x": 1e3, "y": -1}
            ], "header": {}}"#,
        )
        .unwrap();
        let ids: Vec<Option<AgentId>> = m.agents.iter().map(|a| a.id.clone()).collect();
        assert_eq!(
            ids,
            vec![
                Some(AgentId::Int(1)),
                Some(AgentId::Int(2)),
                None,
                None,
                Some(AgentId::from("a"))
            ]
        );
        assert_eq!(m.agents[0].position(), None);
        assert_eq!(m.agents[1].heading, None);
        assert_eq!(m.agents[3].kind.as_deref(), Some("car"));
        assert_eq!(m.agents[4].position(), Some((1000.0, -1.0)));
    }

    #[test]
    fn reading_refuses_what_replay_refuses() {
        for bad in [
            r#"{"agents": [{"x": 1, "y": 2}]}"#,
            r#"{"agents": [{"id": 1, "x": "1", "y": 2}]}"#,
            r#"{"agents": [{"id": 1, "x": 1, "y": 2, "type": 3}]}"#,
            r#"{"agents": {}}"#,
            r#"{"states": []}"#,
            r#"{"agents": [NaN]}"#,
        ] {
            assert!(AgentStates::from_json(bad.as_bytes()).is_err(), "{bad}");
        }
        let e = AgentStates::from_json(br#"{"agents": [}"#).unwrap_err();
        assert_eq!(e.classify(), serde_json::error::Category::Syntax);
        let v: Value = serde_json::from_str(r#"{"agents": []}"#).unwrap();
        assert_eq!(
            serde_json::from_value::<AgentStates>(v).unwrap(),
            AgentStates::default()
        );
    }
}
