//! Reading the log's agent states: which channels carry them, and their decoding into the
//! typed `mfp.AgentStates` message ([`crate::messages`], which owns the agent-id rule and the
//! tolerance for Python's bare `NaN` tokens).

use crate::messages::{self, agent_id, AgentState, AgentStates, Message};
use crate::ros2;

pub use crate::messages::AGENT_STATES as AGENT_SCHEMA;

/// The agents of one `mfp.AgentStates` JSON message, or the skip reason.
pub fn decode_states(data: &[u8]) -> Result<Vec<AgentState>, &'static str> {
    match AgentStates::from_json(data) {
        Ok(m) => Ok(m.agents),
        Err(e) => Err(match e.classify() {
            serde_json::error::Category::Data => "message: JSON is not an mfp.AgentStates message",
            _ => "message: invalid JSON",
        }),
    }
}

/// A ROS 2 agent's state in the same form (an empty id is no id, as in JSON).
pub fn from_ros2(a: ros2::autoware::AgentRecord) -> AgentState {
    AgentState {
        heading: a.heading,
        id: agent_id::from_value(&serde_json::Value::String(a.id)),
        kind: Some(a.kind.to_string()),
        x: Some(a.x).filter(|x| x.is_finite()),
        y: Some(a.y).filter(|y| y.is_finite()),
    }
}

/// Whether `ch` carries agent states: the `--topic` when given, else by schema.
pub fn is_agent_channel(ch: &mcap::Channel<'_>, topic: Option<&str>) -> bool {
    match topic {
        Some(t) => ch.topic == t,
        None => ch
            .schema
            .as_ref()
            .is_some_and(|s| s.name == messages::AGENT_STATES || ros2::is_agent_schema(&s.name)),
    }
}
