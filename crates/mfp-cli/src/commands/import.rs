//! `mfp-cli import`: a reference state_dict plus PARAMS.json → one model file (the conversion
//! is in `crate::import`).

use clap::Args as ClapArgs;

use crate::error::CliResult;
use crate::import::{self, ImportArgs};

#[derive(ClapArgs)]
pub struct Args {
    #[arg(long, value_name = "SD.safetensors")]
    pub state_dict: String,
    #[arg(long, value_name = "PARAMS.json")]
    pub params: String,
    #[arg(long, value_name = "MODEL.safetensors")]
    pub out: String,
    /// Model name (default: `name` in PARAMS.json, else the output file stem).
    #[arg(long)]
    pub name: Option<String>,
}

pub fn run(a: &Args) -> CliResult<()> {
    import::run(&ImportArgs {
        state_dict: &a.state_dict,
        params: &a.params,
        out: &a.out,
        name: a.name.as_deref(),
    })
}
