//! `mfp-cli models`: the shipped models that `--model NAME` finds, with their files.

use std::io::Write as _;

use crate::error::CliResult;
use crate::models;

pub fn run() -> CliResult<()> {
    let mut stdout = std::io::stdout().lock();
    let listed = mfp_core::catalog::list_models();
    for (name, path) in &listed {
        let _ = writeln!(stdout, "{name}\t{}", path.display());
    }
    for (name, _) in models::embedded() {
        if listed.iter().any(|(n, _)| n == name) {
            continue;
        }
        let _ = writeln!(stdout, "{name}\tembedded weights/{name}.safetensors");
    }
    Ok(())
}
