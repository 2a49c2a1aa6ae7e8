//! `mfp-cli info`: a model's config, parameter count, hash and model card (JSON), or the card
//! alone.

use clap::Args as ClapArgs;

use super::say;
use crate::error::CliResult;
use crate::{fail, models, output};

#[derive(ClapArgs)]
pub struct Args {
    /// A model file or a shipped model's name (`mfp-cli models` lists them).
    #[arg(long, value_name = "MODEL")]
    pub model: String,
    /// Print only the model card (markdown: data, protocol, scores, licence).
    #[arg(long)]
    pub card: bool,
}

pub fn run(a: &Args) -> CliResult<()> {
    let model = models::load(&a.model)?;
    if a.card {
        let Some(text) = models::card(&model) else {
            fail!(
                "model {} (sha256 {}) has no model card in weights/README.md",
                model.name(),
                model.hash()
            );
        };
        say(&text);
        return Ok(());
    }
    output::emit(&output::info(&model), None, true)
}
