//! `mfp-cli replay`: drive a [`Tracker`](mfp_core::online::Tracker) with the agent states of
//! an MCAP log, predict at every model tick, write the predictions back next to the input's
//! messages, and score them against the future the log itself holds.
//!
//! `read` knows the agent-state messages, `driver` the ticks (with `pipeline` running
//! the predictions and scores of several ticks at once), `metrics` the typed summary, `report` what
//! is printed, `stop` how a run ends, `writer`
//! where the output is written; `args`, `shared` and `slot` hold their data.

mod args;
mod driver;
mod metrics;
mod pipeline;
pub mod read;
mod report;
mod run;
mod shared;
mod slot;
mod stop;
mod writer;

use serde_json::Value;

use crate::error::CliResult;
use crate::replay_output::OutputProfile;

pub use args::{default_output, ReplayArgs, ReplayModel, PRED_TOPIC, SCENE_TOPIC};
pub use metrics::{Interrupted, ModelId, ModelSummary, Summary};
pub use read::AGENT_SCHEMA;
pub use report::print_table;
pub use run::Replayed;
pub use stop::{Outcome, Stop};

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
