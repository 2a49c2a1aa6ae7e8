//! What a replay is asked to do: its models, its input and output, its options.

use std::path::{Path, PathBuf};

use mfp_core::Model;

use crate::agent_type::AgentType;

pub use crate::messages::{PREDICTIONS_TOPIC as PRED_TOPIC, SCENE_TOPIC};

/// One model of a replay and the agent classes it predicts.
pub struct ReplayModel {
    pub model: Model,
    pub classes: Vec<AgentType>,
    /// Where it came from (a path, or the embedded default), for the summary.
    pub source: String,
}

impl ReplayModel {
    /// One model for every agent.
    pub fn every_agent(model: Model, source: impl Into<String>) -> Self {
        ReplayModel {
            model,
            classes: AgentType::ALL.to_vec(),
            source: source.into(),
        }
    }
}

pub struct ReplayArgs<'a> {
    pub input: &'a str,
    pub out: Option<&'a str>,
    /// Every class in exactly one model's `classes`.
    pub models: Vec<ReplayModel>,
    pub topic: Option<&'a str>,
    pub every: u64,
    pub pad: bool,
    pub independent: bool,
    pub metrics_json: Option<&'a str>,
    pub threads: Option<usize>,
    pub timeout: f64,
    pub frame_id: &'a str,
    /// Monte-Carlo draws per HDR level (calibration).
    pub hdr_samples: usize,
    /// Keep a scene memory for `scene_flow` models (false: they predict from constant velocity).
    pub scene_memory: bool,
}

impl<'a> ReplayArgs<'a> {
    /// A replay of `input` with the command line's defaults for everything else (output beside
    /// the input, every tick, interactive rollout, all cores, 1 s timeout, frame `map`).
    pub fn new(input: &'a str, models: Vec<ReplayModel>) -> Self {
        ReplayArgs {
            input,
            out: None,
            models,
            topic: None,
            every: 1,
            pad: false,
            independent: false,
            metrics_json: None,
            threads: None,
            timeout: 1.0,
            frame_id: "map",
            hdr_samples: mfp_core::calibration::DEFAULT_SAMPLES,
            scene_memory: true,
        }
    }
}

/// `<stem>.mfp.mcap` beside the input.
pub fn default_output(input: &str) -> PathBuf {
    let p = Path::new(input);
    let stem = p
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "replay".into());
    p.with_file_name(format!("{stem}.mfp.mcap"))
}

/// Prediction threads of a run: `--threads`, all cores when not given or 0.
pub fn threads(args: &ReplayArgs<'_>) -> usize {
    match args.threads {
        Some(n) if n > 0 => n,
        _ => std::thread::available_parallelism().map_or(1, |n| n.get()),
    }
}
