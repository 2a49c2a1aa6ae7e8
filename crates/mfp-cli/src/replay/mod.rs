//! `mfp-cli replay`: drive a [`Tracker`](mfp_core::online::Tracker) with the agent states of
//! an MCAP log, predict at every model tick, write the predictions back next to the input's
//! messages, and score them against the future the log itself holds.
//!
//! [`read`] knows the agent-state messages, [`driver`] the ticks (with [`pipeline`] running
//! the predictions of several ticks at once), [`metrics`] the typed summary, [`report`] what
//! is printed, [`stop`] how a run ends.

mod driver;
mod metrics;
mod pipeline;
pub mod read;
mod report;
mod run;
mod slot;
mod stop;

use std::path::{Path, PathBuf};

use mfp_core::Model;
use serde_json::Value;

use crate::agent_type::AgentType;
use crate::error::CliResult;
use crate::replay_output::OutputProfile;

pub use metrics::{Interrupted, ModelId, ModelSummary, Summary};
pub use read::AGENT_SCHEMA;
pub use report::print_table;
pub use stop::{Outcome, Stop};

pub const PRED_TOPIC: &str = "/mfp/predictions";
pub const SCENE_TOPIC: &str = "/mfp/scene";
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
        }
    }
}

/// A finished replay: its summary and how it ended.
pub struct Replayed {
    pub summary: Summary,
    pub outcome: Outcome,
}

/// `mfp-cli replay` with the default output and no signal handling: [`replay_with`], then the
/// summary and tables on stdout and `--metrics-json`.
pub fn run(args: &ReplayArgs<'_>) -> CliResult<Outcome> {
    run_with(args, OutputProfile::default(), &Stop::never())
}

/// [`run`] writing only the optional output `profile` asks for (`--no-scene`,
/// `--no-covariances`) and stopping early when `stop` is requested.
pub fn run_with(args: &ReplayArgs<'_>, profile: OutputProfile, stop: &Stop) -> CliResult<Outcome> {
    let r = replay_with(args, profile, stop)?;
    report::report(&r.summary.to_json(), r.outcome, args.metrics_json)?;
    Ok(r.outcome)
}

/// The replay itself, printing nothing (a progress bar on a terminal's stderr only): writes
/// the output MCAP and returns the summary with the scores, the document `--metrics-json`
/// writes. The library entry of `mfp.replay` (Python).
pub fn replay(args: &ReplayArgs<'_>) -> CliResult<Value> {
    replay_with(args, OutputProfile::default(), &Stop::never()).map(|r| r.summary.to_json())
}

/// [`replay`] writing only the optional output `profile` asks for, stopping when `stop` is
/// requested.
pub fn replay_with(
    args: &ReplayArgs<'_>,
    profile: OutputProfile,
    stop: &Stop,
) -> CliResult<Replayed> {
    run::replay(args, profile, stop)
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
fn threads(args: &ReplayArgs<'_>) -> usize {
    match args.threads {
        Some(n) if n > 0 => n,
        _ => std::thread::available_parallelism().map_or(1, |n| n.get()),
    }
}
