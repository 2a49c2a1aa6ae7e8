//! PRED.json, loglik and info documents, and writing them to a file or stdout.

use std::io::Write;

use mfp_core::{HistoryInput, Likelihood, Model, ModelConfig, Prediction, Prior};
use serde::Serialize;
use serde_json::Value;

use crate::error::{CliError, CliResult};
use crate::messages::{agent_id, Mode};
use crate::scene_json::SceneFile;

#[derive(Serialize)]
struct ModelHeader<'a> {
    name: &'a str,
    hash: &'a str,
}

impl<'a> ModelHeader<'a> {
    fn of(model: &'a Model) -> Self {
        ModelHeader {
            name: model.name(),
            hash: model.hash(),
        }
    }
}

#[derive(Serialize)]
struct AgentPrediction {
    id: Value,
    mode_probs: Vec<f64>,
    modes: Vec<Mode>,
    /// Present (true) for agents whose future was fixed by `--given`.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    fixed: bool,
}

#[derive(Serialize)]
pub struct PredictionDoc<'a> {
    model: ModelHeader<'a>,
    rollout: &'a str,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    given: Vec<Value>,
    units: &'a str,
    dt: f64,
    agents: Vec<AgentPrediction>,
}

fn ids(scene: &SceneFile, given: &[usize]) -> Vec<Value> {
    given
        .iter()
        .map(|&n| agent_id::to_value(&scene.ids[n]))
        .collect()
}

/// World-frame means and covariances of every agent and mode.
pub fn prediction<'a>(
    model: &'a Model,
    scene: &'a SceneFile,
    pred: &Prediction,
    rollout: &'a str,
    given: &[usize],
) -> PredictionDoc<'a> {
    let (k_n, t_n) = (pred.modes(), pred.fut_steps());
    let agents = (0..pred.n_agents())
        .map(|n| AgentPrediction {
            id: agent_id::to_value(&scene.ids[n]),
            mode_probs: (0..k_n).map(|k| pred.mode_prob(n, k)).collect(),
            modes: (0..k_n)
                .map(|k| Mode {
                    mean: (0..t_n)
                        .map(|t| {
                            let m = pred.mean(n, k, t);
                            [m.x, m.y]
                        })
                        .collect(),
                    cov: (0..t_n)
                        .map(|t| {
                            let c = pred.cov(n, k, t);
                            [c[(0, 0)], c[(0, 1)], c[(1, 1)]]
                        })
                        .collect(),
                })
                .collect(),
            fixed: pred.is_fixed(n),
        })
        .collect();
    PredictionDoc {
        model: ModelHeader::of(model),
        rollout,
        given: ids(scene, given),
        units: &model.config().units,
        dt: model.config().dt,
        agents,
    }
}

#[derive(Serialize)]
struct AgentLikelihood<'a> {
    id: Value,
    trajectory_loglik: Option<f64>,
    marginal_log_density: Option<&'a [f64]>,
    mode_posterior: Option<&'a [f64]>,
}

#[derive(Serialize)]
pub struct LikelihoodDoc<'a> {
    model: ModelHeader<'a>,
    rollout: &'a str,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    given: Vec<Value>,
    units: &'a str,
    agents: Vec<AgentLikelihood<'a>>,
}

/// Likelihoods per agent id; agents not evaluated (given plans) get `null`s.
pub fn likelihood<'a>(
    model: &'a Model,
    scene: &'a SceneFile,
    lik: &'a Likelihood,
    rollout: &'a str,
    given: &[usize],
) -> LikelihoodDoc<'a> {
    let (t_n, k_n) = (model.fut_steps(), model.modes());
    let agents = (0..scene.len())
        .map(|n| {
            let ok = lik.evaluated[n];
            AgentLikelihood {
                id: agent_id::to_value(&scene.ids[n]),
                trajectory_loglik: ok.then(|| lik.trajectory[n]),
                marginal_log_density: ok.then(|| &lik.marginal[n * t_n..(n + 1) * t_n]),
                mode_posterior: ok.then(|| &lik.posterior[n * k_n..(n + 1) * k_n]),
            }
        })
        .collect();
    LikelihoodDoc {
        model: ModelHeader::of(model),
        rollout,
        given: ids(scene, given),
        units: "nats",
        agents,
    }
}

#[derive(Serialize)]
pub struct InfoDoc<'a> {
    name: &'a str,
    hash: &'a str,
    parameters: usize,
    /// The prior, shown even when `none` (the config omits it then).
    prior: Prior,
    /// History points of the prior's velocity fit (only with a prior).
    #[serde(skip_serializing_if = "Option::is_none")]
    prior_fit_steps: Option<usize>,
    /// Steps of the turn-rate measurement (only with `constant_turn_rate`).
    #[serde(skip_serializing_if = "Option::is_none")]
    prior_turn_steps: Option<usize>,
    /// Per-step factor of the turn rate (only with `constant_turn_rate`; 1 when the file has none).
    #[serde(skip_serializing_if = "Option::is_none")]
    prior_turn_decay: Option<f64>,
    /// The encoder's per-step input, shown even when `position` (the config omits it then).
    history_input: HistoryInput,
    /// Standardisation of displacement inputs (only with them).
    #[serde(skip_serializing_if = "Option::is_none")]
    displacement_mean: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    displacement_std: Option<[f64; 2]>,
    /// Whether a mode's steps move together (`time_correlation` in the config) or are independent.
    correlated_steps: bool,
    config: &'a ModelConfig,
    /// The model card from weights/README.md (found by hash; null for other models).
    card: Option<String>,
}

pub fn info(model: &Model) -> InfoDoc<'_> {
    InfoDoc {
        name: model.name(),
        hash: model.hash(),
        parameters: model.parameter_count(),
        prior: model.config().prior,
        prior_fit_steps: (model.config().prior != Prior::None)
            .then(|| model.config().prior_fit_steps()),
        prior_turn_steps: (model.config().prior == Prior::ConstantTurnRate)
            .then(|| model.config().prior_turn_steps()),
        prior_turn_decay: (model.config().prior == Prior::ConstantTurnRate)
            .then(|| model.config().prior_turn_decay()),
        history_input: model.config().history_input,
        displacement_mean: model.config().displacement_mean,
        displacement_std: model.config().displacement_std,
        correlated_steps: model.time_correlation().is_some(),
        config: model.config(),
        card: mfp_core::catalog::card_for_hash(model.hash()),
    }
}

/// Write `doc` as JSON (plus a newline) to `out`, or to stdout when `None`.
pub fn emit(doc: &impl Serialize, out: Option<&str>, pretty: bool) -> CliResult<()> {
    let mut text = if pretty {
        serde_json::to_string_pretty(doc)
    } else {
        serde_json::to_string(doc)
    }
    .map_err(|e| CliError(format!("cannot render JSON: {e}")))?;
    text.push('\n');
    match out {
        Some(path) => crate::files::write_atomic(path, text.as_bytes()),
        None => {
            let mut stdout = std::io::stdout().lock();
            stdout
                .write_all(text.as_bytes())
                .and_then(|()| stdout.flush())
                .map_err(|e| CliError(format!("cannot write to stdout: {e}")))
        }
    }
}
