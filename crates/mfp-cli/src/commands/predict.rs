//! `mfp-cli predict`: every agent's mixture of futures (world frame) as PRED.json.

use clap::Args as ClapArgs;
use mfp_core::{Path2, Rollout};

use super::{ModelScene, RolloutArg};
use crate::error::{CliResult, Context};
use crate::{fail, output};

#[derive(ClapArgs)]
pub struct Args {
    #[command(flatten)]
    pub input: ModelScene,
    #[arg(long, value_enum, default_value = "interactive")]
    pub rollout: RolloutArg,
    /// FUT.json fixing some agents' futures (hypothetical rollout; interactive only).
    #[arg(long, value_name = "FUT.json")]
    pub given: Option<String>,
    /// Output file (default: stdout).
    #[arg(long, value_name = "PRED.json")]
    pub out: Option<String>,
}

pub fn run(a: &Args) -> CliResult<()> {
    let (model, sf) = a.input.load()?;
    let given = a.given.as_deref();
    let plans: Vec<(usize, Path2)> = match given {
        Some(g) => {
            if matches!(a.rollout, RolloutArg::Independent) {
                fail!("--given needs --rollout interactive (an independent rollout cannot react to plans)");
            }
            sf.read_futures(g, model.fut_steps())?
        }
        None => Vec::new(),
    };
    let ids = sf.id_names();
    let ctx = Context {
        scene: &a.input.scene,
        futures: None,
        given,
        ids: &ids,
    };
    let (r, name) = match (a.rollout, given) {
        (RolloutArg::Independent, _) => (Rollout::Independent, "independent"),
        (RolloutArg::Interactive, Some(_)) => (Rollout::Hypothetical(&plans), "interactive"),
        (RolloutArg::Interactive, None) => (Rollout::Interactive, "interactive"),
    };
    let pred = model.predict(&sf.scene, r).map_err(|e| ctx.core(e))?;
    let fixed: Vec<usize> = plans.iter().map(|(n, _)| *n).collect();
    let doc = output::prediction(&model, &sf, &pred, name, &fixed);
    output::emit(&doc, a.out.as_deref(), false)
}
