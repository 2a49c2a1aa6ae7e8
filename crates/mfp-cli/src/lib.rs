//! The command line's modules as a library, so that the fuzz targets (`fuzz/`) and tests can
//! drive the same scene-JSON parser and MCAP reader the binary uses. Not a stable API.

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
pub mod score;
pub mod viz;
