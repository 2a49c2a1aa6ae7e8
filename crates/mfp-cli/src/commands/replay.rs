//! `mfp-cli replay`: the flags and the models per agent class; the replay itself (and the
//! signals that stop it early) is `crate::replay`.

use clap::Args as ClapArgs;
use mfp_core::Model;

use super::{Outcome, RolloutArg};
use crate::agent_type::AgentType;
use crate::error::{CliError, CliResult};
use crate::models::{self, DEFAULT_MODEL, PEDESTRIAN_MODEL};
use crate::replay::{self, ReplayModel};
use crate::{fail, replay_models, replay_output};

#[derive(ClapArgs)]
pub struct Args {
    #[arg(value_name = "LOG.mcap")]
    pub input: String,
    /// Output (default: `<input stem>.mfp.mcap` beside the input).
    #[arg(long, value_name = "OUT.mcap")]
    pub out: Option<String>,
    /// Model file or shipped model name (`mfp-cli models`) for every agent (`--model
    /// PATH`), or for one class (`--model vehicle=PATH`, `pedestrian=`, `cyclist=`;
    /// repeatable). Defaults: the models compiled into this binary, vehicle (also cyclists)
    /// and pedestrian.
    #[arg(long, value_name = "[TYPE=]MODEL")]
    pub model: Vec<String>,
    /// Monte-Carlo draws per highest-density-region level (calibration).
    #[arg(long, value_name = "N", default_value_t = mfp_core::calibration::DEFAULT_SAMPLES)]
    pub hdr_samples: usize,
    /// Topic with the agent states (default: every `mfp.AgentStates` channel and every
    /// Autoware `TrackedObjects` / `PredictedObjects` (CDR) one).
    #[arg(long, value_name = "NAME")]
    pub topic: Option<String>,
    /// Predict at every N-th model tick.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub every: u64,
    /// Predict agents with a short history too, repeating their oldest position.
    #[arg(long)]
    pub pad: bool,
    #[arg(long, value_enum, default_value = "interactive")]
    pub rollout: RolloutArg,
    /// Write the summary and scoring table as JSON.
    #[arg(long, value_name = "PATH")]
    pub metrics_json: Option<String>,
    /// Threads predicting ticks in parallel, each tick on one (default: all cores; 1: one tick
    /// at a time on the calling thread). The output is the same for any count.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Seconds without an observation after which an agent is dropped.
    #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
    pub timeout: f64,
    /// frame_id of the published scene.
    #[arg(long, value_name = "FRAME", default_value = "map")]
    pub frame_id: String,
    /// Leave the Foxglove scene (/mfp/scene, most of the output's size) out.
    #[arg(long)]
    pub no_scene: bool,
    /// Leave the per-step covariances out of /mfp/predictions.
    #[arg(long)]
    pub no_covariances: bool,
    /// Give `scene_flow` models (the pedestrian default) no scene memory: they then predict from
    /// constant velocity, as on data where the memory does not help (weights/README.md).
    #[arg(long)]
    pub no_scene_memory: bool,
}

pub fn run(a: &Args) -> CliResult<Outcome> {
    if !(a.timeout.is_finite() && a.timeout > 0.0) {
        fail!("--timeout must be a positive number of seconds");
    }
    if a.hdr_samples == 0 {
        fail!("--hdr-samples must be at least 1");
    }
    let models = class_models(&a.model)?;
    let profile = replay_output::OutputProfile {
        scene: !a.no_scene,
        covariances: !a.no_covariances,
    };
    let args = replay::ReplayArgs {
        input: &a.input,
        out: a.out.as_deref(),
        models,
        topic: a.topic.as_deref(),
        every: a.every,
        pad: a.pad,
        independent: matches!(a.rollout, RolloutArg::Independent),
        metrics_json: a.metrics_json.as_deref(),
        threads: a.threads,
        timeout: a.timeout,
        frame_id: &a.frame_id,
        hdr_samples: a.hdr_samples,
        scene_memory: !a.no_scene_memory,
    };
    replay::run_with(&args, profile, &replay::Stop::on_signals())
}

/// Where a class's model comes from.
#[derive(Clone, PartialEq)]
enum ModelSource {
    Path(String),
    Embedded(&'static str, &'static [u8]),
}

impl ModelSource {
    fn label(&self) -> String {
        match self {
            ModelSource::Path(p) => models::resolve(p).map_or_else(|_| p.clone(), |r| r.label()),
            ModelSource::Embedded(name, _) => format!("embedded weights/{name}"),
        }
    }
    fn load(&self) -> CliResult<Model> {
        match self {
            ModelSource::Path(p) => models::load(p),
            ModelSource::Embedded(name, bytes) => Model::from_bytes(bytes)
                .map_err(|e| CliError(format!("the bundled model weights/{name} is invalid: {e}"))),
        }
    }
}

/// `--model` arguments → one model per class: `TYPE=PATH` for that class, a bare `PATH` for
/// every class without its own, else the bundled vehicle model (also for cyclists) and the
/// bundled pedestrian model (the vehicle one when none is bundled). Classes whose models have
/// the same hash share one replay model.
fn class_models(args: &[String]) -> CliResult<Vec<ReplayModel>> {
    let mut every: Option<&str> = None;
    let mut typed: Vec<(AgentType, &str)> = Vec::new();
    for a in args {
        let split = a
            .split_once('=')
            .map(|(t, path)| (t, AgentType::parse_class(t), path));
        match split {
            Some((_, Some(class), path)) => {
                if path.is_empty() {
                    fail!("--model {a}: no model file after `=`");
                }
                if typed.iter().any(|(c, _)| *c == class) {
                    fail!("--model {class}=… given twice");
                }
                typed.push((class, path));
            }
            Some((t, None, _)) if !std::path::Path::new(a).exists() => {
                fail!("--model {a}: `{t}` is not a model class (vehicle, pedestrian or cyclist)")
            }
            _ => {
                if every.is_some() {
                    fail!("--model PATH (for every agent) given twice; name a class with --model TYPE=PATH");
                }
                every = Some(a);
            }
        }
    }
    let typed: Vec<(AgentType, ModelSource)> = typed
        .into_iter()
        .map(|(c, p)| (c, ModelSource::Path(p.to_string())))
        .collect();
    let Some(sources) = replay_models::assign(
        every.map(|p| ModelSource::Path(p.to_string())),
        &typed,
        DEFAULT_MODEL.map(|b| ModelSource::Embedded("default.safetensors", b)),
        PEDESTRIAN_MODEL.map(|b| ModelSource::Embedded("pedestrian.safetensors", b)),
    ) else {
        fail!(
            "no default model is bundled in this build (weights/default.safetensors was absent when it was compiled); pass --model PATH"
        );
    };
    replay_models::load(sources, ModelSource::load, ModelSource::label)
}
