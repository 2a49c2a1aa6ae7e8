//! One module per command, each with its flags (a `clap` `Args` struct that the subcommand enum
//! in [`crate::cli`] holds as is) and its `run`. The commands' work lives in the library
//! modules they call (`convert`, `import`, `plot`, `replay`, ...).

pub mod convert;
pub mod import;
pub mod info;
pub mod loglik;
pub mod models;
pub mod plan;
pub mod plot;
pub mod predict;
pub mod rasterize;
pub mod replay;

use clap::{Args, ValueEnum};
use mfp_core::Model;

use crate::error::CliResult;
use crate::scene_json::SceneFile;

/// How the future is decoded (`--rollout`).
#[derive(Clone, Copy, ValueEnum)]
pub enum RolloutArg {
    /// Each step feeds back every agent's predicted position (paper Sec. 3).
    Interactive,
    /// No interaction in the future.
    Independent,
}

/// `--model` and `--scene`, for the commands that predict a scene.
#[derive(Args)]
pub struct ModelScene {
    /// A model file or a shipped model's name (`mfp-cli models` lists them).
    #[arg(long, value_name = "MODEL")]
    pub model: String,
    #[arg(long, value_name = "SCENE.json")]
    pub scene: String,
}

impl ModelScene {
    /// The model, and the scene read for it (context crops loaded when it uses them).
    pub fn load(&self) -> CliResult<(Model, SceneFile)> {
        let model = crate::models::load(&self.model)?;
        let sf = SceneFile::read_for_model(&self.scene, &model)?;
        Ok((model, sf))
    }
}

/// How a command ended when it did not fail: completed, or (a replay) stopped early by a
/// signal with a complete output of what came before it.
pub use crate::replay::Outcome;

/// `println!` that ignores a closed stdout (`mfp-cli … | head` must not panic).
pub fn say(line: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stdout(), "{line}");
}
