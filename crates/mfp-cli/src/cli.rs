//! The command line's shape: the subcommand enum, each variant holding its command's flags
//! as is, and the dispatch to each command's `run`.

use clap::{Parser, Subcommand};

use crate::commands::{self, Outcome};
use crate::error::CliResult;

#[derive(Parser)]
#[command(
    name = "mfp-cli",
    version,
    about = "Multiple Futures Prediction inference"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Predict every agent of an MCAP log at every model tick, write the predictions (and a
    /// Foxglove scene) into a new MCAP, and score them against the log's real future.
    Replay(commands::replay::Args),
    /// Convert a trajectory dataset into an `mfp.AgentStates` MCAP log.
    Convert(commands::convert::Args),
    /// Render one tick of a replay output (agents, histories, modes, ellipses) to a PNG.
    Plot(commands::plot::Args),
    /// Convert a reference state_dict (safetensors) plus PARAMS.json into a model file.
    Import(commands::import::Args),
    /// Predict every agent's mixture of futures (world frame).
    Predict(commands::predict::Args),
    /// Exact log-likelihoods of the agents' true futures.
    Loglik(commands::loglik::Args),
    /// Draw every agent's context crop (for use_context models) from lane polylines or a road
    /// image, as the reference pipeline does; writes OUT_DIR/crop_N.png and OUT_DIR/scene.json
    /// (the scene with each agent's `context` set). See docs/context.md.
    Rasterize(commands::rasterize::Args),
    /// Score candidate ego plans by hypothetical rollouts (the others react to each plan) and
    /// print them ranked by risk, then log-likelihood.
    Plan(commands::plan::Args),
    /// Print a model's config, parameter count, hash and model card (JSON).
    Info(commands::info::Args),
    /// List the shipped models that `--model NAME` finds, with their files.
    Models,
}

/// The names `mfp-cli` without a command lists.
pub const COMMANDS: &str =
    "replay, convert, plot, import, predict, loglik, plan, rasterize, info or models";

impl Command {
    /// Run the command.
    pub fn run(&self) -> CliResult<Outcome> {
        let done = |r: CliResult<()>| r.map(|()| Outcome::Completed);
        match self {
            Command::Replay(a) => commands::replay::run(a),
            Command::Convert(a) => done(commands::convert::run(a)),
            Command::Plot(a) => done(commands::plot::run(a)),
            Command::Import(a) => done(commands::import::run(a)),
            Command::Predict(a) => done(commands::predict::run(a)),
            Command::Loglik(a) => done(commands::loglik::run(a)),
            Command::Rasterize(a) => done(commands::rasterize::run(a)),
            Command::Plan(a) => done(commands::plan::run(a)),
            Command::Info(a) => done(commands::info::run(a)),
            Command::Models => done(commands::models::run()),
        }
    }
}
