//! `mfp-cli plan`: candidate ego plans scored by hypothetical rollouts, printed ranked.

use clap::Args as ClapArgs;
use mfp_core::planning::{PlanOptions, DEFAULT_DISTANCE_SAMPLES, DEFAULT_RADIUS};

use super::say;
use crate::error::CliResult;
use crate::plan::PlanArgs;
use crate::{models, plan};

#[derive(ClapArgs)]
pub struct Args {
    #[arg(long, value_name = "MODEL")]
    pub model: String,
    #[arg(long, value_name = "SCENE.json")]
    pub scene: String,
    /// PLANS.json: `{"ego": ID, "plans": [{"name": "go", "path": [[x, y], ...]}, ...]}`.
    #[arg(long, value_name = "PLANS.json")]
    pub plans: String,
    /// Safety radius around the ego (model units, centre to centre).
    #[arg(long, value_name = "R", default_value_t = DEFAULT_RADIUS)]
    pub radius: f64,
    /// Monte-Carlo draws for the expected minimum distance.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_DISTANCE_SAMPLES)]
    pub samples: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write every plan's figures and the others' reactions as JSON.
    #[arg(long, value_name = "PLAN.json")]
    pub out: Option<String>,
    /// Draw the plans and the reactions, one panel per plan.
    #[arg(long, value_name = "PLANS.png")]
    pub png: Option<String>,
    #[arg(long, default_value_t = 1500)]
    pub width: u32,
    #[arg(long, default_value_t = 560)]
    pub height: u32,
}

pub fn run(a: &Args) -> CliResult<()> {
    let model = models::load(&a.model)?;
    let table = plan::run(
        &model,
        &PlanArgs {
            scene: &a.scene,
            plans: &a.plans,
            options: PlanOptions {
                radius: a.radius,
                distance_samples: a.samples,
                seed: a.seed,
            },
            out: a.out.as_deref(),
            png: a.png.as_deref(),
            size: (a.width, a.height),
        },
    )?;
    say(&table);
    Ok(())
}
