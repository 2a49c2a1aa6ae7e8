//! The variants a [`ModelConfig`](crate::ModelConfig) chooses between — the reference's
//! switches and our extensions (point of view, prior, history input, neighbour policy) — as
//! they are spelled in the model file's JSON (`docs/model-format.md`).

use serde::{Deserialize, Serialize};

/// How a neighbour's key is matched against the learned slot keys.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RbfKernel {
    /// Reference code: `exp(-scale * ||key - slot||)`, the plain L2 norm.
    L2,
    /// Paper: `exp(-||key - slot||^2 / temperature)`.
    Squared,
}

/// The point-of-view transform applied to each agent before encoding.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointOfView {
    /// Reference code: translate so the last history position is the origin.
    Translate,
    /// Paper: translate and rotate so +x is the agent's heading.
    Rotate,
}

/// What `exp(raw)` of the sigma outputs means.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SigmaConvention {
    /// Reference (conv-social-pooling lineage): `exp(raw)` is 1/std.
    InverseStd,
    /// `exp(raw)` is the standard deviation.
    Std,
}

/// What a zero network mean stands for, besides `y_mean` (docs/model-format.md, "prior").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Prior {
    /// Reference: the network predicts the future relative to the current position.
    #[default]
    None,
    /// The network predicts the deviation from constant-velocity extrapolation, the velocity
    /// being the least-squares slope of the last `prior_fit_steps` history points.
    ConstantVelocity,
    /// As `ConstantVelocity`, but the velocity turns by the history's turn rate every future
    /// step (the heading change between the last displacement and the one `prior_turn_steps`
    /// earlier, per step): a curving agent's zero-network path keeps curving, or with
    /// `prior_turn_decay` γ < 1 the rate shrinks by γ every step, so the turn ends.
    ConstantTurnRate,
    /// As `ConstantVelocity`, but the velocity turns every future step toward the flow of what
    /// the scene's memory saw move in the same place the same way, its speed kept
    /// ([`crate::scene_flow`], parameters in the config's `scene_flow`). Without a memory, or
    /// where nothing was seen, it is constant velocity.
    SceneFlow,
}

impl Prior {
    pub(crate) fn is_none(&self) -> bool {
        *self == Prior::None
    }
}

/// History points of the constant-velocity fit when the config gives none (last displacement).
pub const DEFAULT_PRIOR_FIT_STEPS: usize = 2;

/// Steps between the two displacements the turn rate is measured from when the config gives
/// none.
pub const DEFAULT_PRIOR_TURN_STEPS: usize = 2;

/// Per-step factor of the turn rate when the config gives none: 1, a constant rate (the
/// files written before the decay existed).
pub const DEFAULT_PRIOR_TURN_DECAY: f64 = 1.0;

/// How a config holds a turn decay: 1 (the default) as `None`, so a file that spells it out, one
/// without it and one built in code compare, read and write the same.
pub(crate) fn stored_turn_decay(decay: Option<f64>) -> Option<f64> {
    decay.filter(|g| *g != DEFAULT_PRIOR_TURN_DECAY)
}

/// What the history encoder is fed per step (docs/model-format.md, "history_input").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HistoryInput {
    /// Reference: the `hist_steps` positions in the agent's point of view.
    #[default]
    Position,
    /// The `hist_steps − 1` displacements `loc(p_t) − loc(p_{t−1})`, standardised per
    /// component with `displacement_mean` / `displacement_std` (from the training data).
    Displacement,
}

impl HistoryInput {
    pub(crate) fn is_position(&self) -> bool {
        *self == HistoryInput::Position
    }
}

/// Standardisation of displacement inputs when the config gives none (the identity).
pub const DEFAULT_DISPLACEMENT_MEAN: [f64; 2] = [0.0, 0.0];
pub const DEFAULT_DISPLACEMENT_STD: [f64; 2] = [1.0, 1.0];

/// Which agents are each agent's neighbours when the scene gives no lists.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "policy", rename_all = "snake_case")]
pub enum NeighborPolicy {
    /// Every other agent of the scene.
    All,
    /// Nobody.
    None,
    /// Other agents whose current position lies within `radius` (model units).
    Radius { radius: f64 },
}
