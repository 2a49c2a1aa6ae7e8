//! The messages replay reads and writes, as typed serde structs: `mfp.AgentStates` (the input
//! log's agent states, `schemas/mfp.AgentStates.json`) and `mfp.Predictions` (one model tick's
//! predictions, `schemas/mfp.Predictions.json`), the one rule for agent ids in JSON, and the
//! one tolerance for Python's bare `NaN` / `Infinity` tokens.
//!
//! ```
//! use mfp_cli::messages::{AgentStates, Message};
//! let m = AgentStates::from_json(br#"{"agents": [{"id": 3.0, "x": NaN, "y": 1}]}"#).unwrap();
//! assert_eq!(m.agents[0].id, Some(mfp_core::AgentId::Int(3)));
//! assert_eq!((m.agents[0].x, m.agents[0].y), (None, Some(1.0)));
//! ```

pub mod agent_id;
pub mod agent_states;
pub mod json;
pub mod non_finite;
pub mod predictions;

pub use agent_states::{AgentState, AgentStates};
pub use json::Message;
pub use predictions::{Mode, ModelRef, PredictedAgent, Predictions};

/// Schema name of the agent-state messages.
pub const AGENT_STATES: &str = "mfp.AgentStates";
/// Schema name of the prediction messages.
pub const PREDICTIONS: &str = "mfp.Predictions";
/// Where replay publishes its predictions.
pub const PREDICTIONS_TOPIC: &str = "/mfp/predictions";
/// Where replay publishes its Foxglove scene.
pub const SCENE_TOPIC: &str = "/mfp/scene";

pub const AGENT_STATES_SCHEMA: &str = include_str!("../../../../schemas/mfp.AgentStates.json");
pub const PREDICTIONS_SCHEMA: &str = include_str!("../../../../schemas/mfp.Predictions.json");
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("../../../../schemas/foxglove.SceneUpdate.json");
