//! `mfp-cli`: import reference checkpoints, predict futures, evaluate likelihoods.
//!
//! Every failure exits non-zero with one line on stderr: `mfp-cli: error: <what, where>`.

mod error;
mod import;
mod output;
mod scene_json;

use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use mfp_core::{Model, Path2, Rollout};

use crate::error::{model_error, CliError, CliResult, Context};
use crate::scene_json::SceneFile;

#[derive(Parser)]
#[command(
    name = "mfp-cli",
    version,
    about = "Multiple Futures Prediction inference"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum RolloutArg {
    /// Each step feeds back every agent's predicted position (paper Sec. 3).
    Interactive,
    /// No interaction in the future.
    Independent,
}

#[derive(Subcommand)]
enum Command {
    /// Convert a reference state_dict (safetensors) plus PARAMS.json into a model file.
    Import {
        #[arg(long, value_name = "SD.safetensors")]
        state_dict: String,
        #[arg(long, value_name = "PARAMS.json")]
        params: String,
        #[arg(long, value_name = "MODEL.safetensors")]
        out: String,
        /// Model name (default: `name` in PARAMS.json, else the output file stem).
        #[arg(long)]
        name: Option<String>,
    },
    /// Predict every agent's mixture of futures (world frame).
    Predict {
        #[arg(long, value_name = "MODEL")]
        model: String,
        #[arg(long, value_name = "SCENE.json")]
        scene: String,
        #[arg(long, value_enum, default_value = "interactive")]
        rollout: RolloutArg,
        /// FUT.json fixing some agents' futures (hypothetical rollout; interactive only).
        #[arg(long, value_name = "FUT.json")]
        given: Option<String>,
        /// Output file (default: stdout).
        #[arg(long, value_name = "PRED.json")]
        out: Option<String>,
    },
    /// Exact log-likelihoods of the agents' true futures.
    Loglik {
        #[arg(long, value_name = "MODEL")]
        model: String,
        #[arg(long, value_name = "SCENE.json")]
        scene: String,
        /// FUT.json with every agent's true future.
        #[arg(long, value_name = "FUT.json")]
        futures: String,
        /// FUT.json of plans: conditional likelihood of the others (paper Eq. 6).
        #[arg(long, value_name = "GIVEN.json")]
        given: Option<String>,
        #[arg(long, value_name = "OUT.json")]
        out: Option<String>,
    },
    /// Print a model's config, parameter count and hash.
    Info {
        #[arg(long, value_name = "MODEL")]
        model: String,
    },
}

fn load_model(path: &str) -> CliResult<Model> {
    Model::load(path).map_err(model_error)
}

fn predict(
    model: &str,
    scene: &str,
    rollout: RolloutArg,
    given: Option<&str>,
    out: Option<&str>,
) -> CliResult<()> {
    let model = load_model(model)?;
    let sf = SceneFile::read(scene, model.hist_steps())?;
    let plans: Vec<(usize, Path2)> = match given {
        Some(g) => {
            if matches!(rollout, RolloutArg::Independent) {
                crate::fail!("--given needs --rollout interactive (an independent rollout cannot react to plans)");
            }
            sf.read_futures(g, model.fut_steps())?
        }
        None => Vec::new(),
    };
    let ids = sf.id_names();
    let ctx = Context {
        scene,
        futures: None,
        given,
        ids: &ids,
    };
    let (r, name) = match (rollout, given) {
        (RolloutArg::Independent, _) => (Rollout::Independent, "independent"),
        (RolloutArg::Interactive, Some(_)) => (Rollout::Hypothetical(&plans), "interactive"),
        (RolloutArg::Interactive, None) => (Rollout::Interactive, "interactive"),
    };
    let pred = model.predict(&sf.scene, r).map_err(|e| ctx.core(e))?;
    let fixed: Vec<usize> = plans.iter().map(|(n, _)| *n).collect();
    let doc = output::prediction(&model, &sf, &pred, name, &fixed);
    output::emit(&doc, out, false)
}

fn loglik(
    model: &str,
    scene: &str,
    futures: &str,
    given: Option<&str>,
    out: Option<&str>,
) -> CliResult<()> {
    let model = load_model(model)?;
    let sf = SceneFile::read(scene, model.hist_steps())?;
    let plans = match given {
        Some(g) => sf.read_futures(g, model.fut_steps())?,
        None => Vec::new(),
    };
    let futs = sf.all_futures(futures, model.fut_steps(), &plans)?;
    let ids = sf.id_names();
    let ctx = Context {
        scene,
        futures: Some(futures),
        given,
        ids: &ids,
    };
    let (lik, name) = if given.is_some() {
        let lik = model
            .conditional_log_likelihood(&sf.scene, &plans, &futs)
            .map_err(|e| ctx.core(e))?;
        (lik, "hypothetical")
    } else {
        let lik = model
            .log_likelihood(&sf.scene, &futs)
            .map_err(|e| ctx.core(e))?;
        (lik, "causal")
    };
    let fixed: Vec<usize> = plans.iter().map(|(n, _)| *n).collect();
    let doc = output::likelihood(&model, &sf, &lik, name, &fixed);
    output::emit(&doc, out, false)
}

fn run(cli: Cli) -> CliResult<()> {
    match cli.command {
        Command::Import {
            state_dict,
            params,
            out,
            name,
        } => import::run(&import::ImportArgs {
            state_dict: &state_dict,
            params: &params,
            out: &out,
            name: name.as_deref(),
        }),
        Command::Predict {
            model,
            scene,
            rollout,
            given,
            out,
        } => predict(&model, &scene, rollout, given.as_deref(), out.as_deref()),
        Command::Loglik {
            model,
            scene,
            futures,
            given,
            out,
        } => loglik(&model, &scene, &futures, given.as_deref(), out.as_deref()),
        Command::Info { model } => {
            let model = load_model(&model)?;
            output::emit(&output::info(&model), None, true)
        }
    }
}

fn report(e: &CliError) -> ExitCode {
    eprintln!("mfp-cli: error: {e}");
    ExitCode::FAILURE
}

fn main() -> ExitCode {
    // A bug must still end in one line, not a backtrace.
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown".to_string());
        let msg = msg.replace('\n', " ");
        eprintln!("mfp-cli: error: internal error (please report): {msg}");
    }));
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
                    let _ = e.print();
                    return ExitCode::SUCCESS;
                }
                ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                    eprintln!("mfp-cli: error: no command given: import, predict, loglik or info (see mfp-cli --help)");
                    return ExitCode::from(2);
                }
                _ => {}
            }
            // clap's first paragraph (the error and any indented details), on one line.
            let text = e.to_string();
            let first: Vec<&str> = text
                .lines()
                .map(str::trim)
                .skip_while(|l| l.is_empty())
                .take_while(|l| !l.is_empty() && !l.starts_with("Usage:"))
                .collect();
            let first = first.join(" ");
            let first = first.strip_prefix("error: ").unwrap_or(&first);
            eprintln!("mfp-cli: error: {first} (see mfp-cli --help)");
            return ExitCode::from(2);
        }
    };
    match std::panic::catch_unwind(|| run(cli)) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => report(&e),
        Err(_) => ExitCode::from(101),
    }
}
