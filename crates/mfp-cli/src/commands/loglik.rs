//! `mfp-cli loglik`: exact log-likelihoods of the agents' true futures (causal, or conditional
//! on given plans, paper Eq. 6).

use clap::Args as ClapArgs;

use super::ModelScene;
use crate::error::{CliResult, Context};
use crate::output;

#[derive(ClapArgs)]
pub struct Args {
    #[command(flatten)]
    pub input: ModelScene,
    /// FUT.json with every agent's true future.
    #[arg(long, value_name = "FUT.json")]
    pub futures: String,
    /// FUT.json of plans: conditional likelihood of the others (paper Eq. 6).
    #[arg(long, value_name = "GIVEN.json")]
    pub given: Option<String>,
    #[arg(long, value_name = "OUT.json")]
    pub out: Option<String>,
}

pub fn run(a: &Args) -> CliResult<()> {
    let (model, sf) = a.input.load()?;
    let given = a.given.as_deref();
    let plans = match given {
        Some(g) => sf.read_futures(g, model.fut_steps())?,
        None => Vec::new(),
    };
    let futs = sf.all_futures(&a.futures, model.fut_steps(), &plans)?;
    let ids = sf.id_names();
    let ctx = Context {
        scene: &a.input.scene,
        futures: Some(&a.futures),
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
    output::emit(&doc, a.out.as_deref(), false)
}
