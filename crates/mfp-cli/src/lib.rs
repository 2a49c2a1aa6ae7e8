//! The command line's modules as a library, so that the fuzz targets (`fuzz/`) and tests can
//! drive the same scene-JSON parser and MCAP reader the binary uses. Not a stable API.
//!
//! Laid out by command: [`cli`] is the subcommand enum, [`commands`] holds one module per
//! command (its flags and its `run`), which calls the module doing the work (`convert`,
//! `import`, `plot`, `plan`, `raster`, `replay`, ...). Shared by all: [`files`] (atomic writes,
//! JSON and PNG reading), [`messages`] (the typed `mfp.AgentStates` / `mfp.Predictions` and the
//! one agent-id rule), [`error`] (one-line errors).

#![forbid(unsafe_code)]

pub mod agent_type;
pub mod cli;
pub mod commands;
pub mod convert;
pub mod convert_time;
pub mod error;
pub mod files;
pub mod import;
pub mod mcap_check;
pub mod mcap_in;
pub mod mcap_out;
pub mod messages;
pub mod models;
pub mod output;
pub mod plan;
pub mod plan_plot;
pub mod plot;
pub mod raster;
pub mod replay;
pub mod replay_models;
pub mod replay_output;
pub mod ros2;
pub mod scene_json;
pub mod scene_memory;
pub mod score;
pub mod viz;
