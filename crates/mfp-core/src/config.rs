//! `ModelConfig`: the single truth about a model's sizes and variants, stored as JSON in the
//! model file's `mfp.config` metadata. Validation refuses absurd sizes before anything is allocated.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use serde::{Deserialize, Serialize};

use crate::crop::{ContextShape, CONTEXT_FEATURES};
use crate::error::{MfpError, Result};
use crate::limits::{
    MAX_CONTEXT_PIXELS, MAX_CONTEXT_SIDE, MAX_LAYERS, MAX_MODES, MAX_STEPS, MAX_WIDTH,
};
use crate::scene_flow::FlowParams;

pub use crate::variants::{
    HistoryInput, NeighborPolicy, PointOfView, Prior, RbfKernel, SigmaConvention,
    DEFAULT_DISPLACEMENT_MEAN, DEFAULT_DISPLACEMENT_STD, DEFAULT_PRIOR_FIT_STEPS,
    DEFAULT_PRIOR_TURN_DECAY, DEFAULT_PRIOR_TURN_STEPS,
};

/// Current version of the on-disk config.
pub const FORMAT_VERSION: u32 = 1;

fn default_slope() -> f32 {
    0.1
}
fn default_one() -> f32 {
    1.0
}
fn default_units() -> String {
    "m".to_string()
}
fn default_policy() -> NeighborPolicy {
    NeighborPolicy::All
}
fn default_layers() -> usize {
    2
}
fn default_slots() -> usize {
    8
}
fn default_key_dim() -> usize {
    8
}
fn default_hidden32() -> usize {
    32
}
fn default_context_height() -> usize {
    660
}
fn default_context_width() -> usize {
    60
}
// Defaults are not written, so configs of models without context stay as they were.
fn is_default_context_height(v: &usize) -> bool {
    *v == default_context_height()
}
fn is_default_context_width(v: &usize) -> bool {
    *v == default_context_width()
}
// A decay of 1 is the constant rate of the files written before it existed: never written.
fn is_constant_turn(v: &Option<f64>) -> bool {
    crate::variants::stored_turn_decay(*v).is_none()
}

/// A model's configuration. Field names follow `docs/model-format.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    pub format_version: u32,
    pub name: String,
    /// Number of history positions (oldest first, the last one is "now").
    pub hist_steps: usize,
    /// Number of predicted future steps.
    pub fut_steps: usize,
    /// Seconds between steps.
    pub dt: f64,
    /// K, the number of latent modes.
    pub modes: usize,
    pub input_embedding_size: usize,
    pub encoder_size: usize,
    #[serde(default = "default_layers")]
    pub encoder_layers: usize,
    pub dyn_embedding_size: usize,
    pub nbr_atten_embedding_size: usize,
    pub dec_nbr_enc_size: usize,
    pub decoder_size: usize,
    #[serde(default = "default_layers")]
    pub decoder_layers: usize,
    pub bidirectional: bool,
    #[serde(default = "default_slots")]
    pub num_slots: usize,
    #[serde(default = "default_key_dim")]
    pub key_dim: usize,
    #[serde(default = "default_hidden32")]
    pub key_hidden_size: usize,
    #[serde(default = "default_hidden32")]
    pub slot_hidden_size: usize,
    #[serde(default = "default_slope")]
    pub leaky_relu_slope: f32,
    pub rbf_kernel: RbfKernel,
    #[serde(default = "default_one")]
    pub rbf_scale: f32,
    #[serde(default = "default_one")]
    pub rbf_temperature: f32,
    pub point_of_view: PointOfView,
    pub sigma: SigmaConvention,
    pub remove_y_mean: bool,
    #[serde(default)]
    pub use_context: bool,
    /// Context crop height (rows) in pixels; only used with `use_context` (reference: 660).
    #[serde(
        default = "default_context_height",
        skip_serializing_if = "is_default_context_height"
    )]
    pub context_height: usize,
    /// Context crop width (columns) in pixels; only used with `use_context` (reference: 60).
    #[serde(
        default = "default_context_width",
        skip_serializing_if = "is_default_context_width"
    )]
    pub context_width: usize,
    #[serde(default = "default_units")]
    pub units: String,
    #[serde(default = "default_policy")]
    pub neighbors: NeighborPolicy,
    /// Written only when not `none`, so configs of prior-free models stay as they were.
    #[serde(default, skip_serializing_if = "Prior::is_none")]
    pub prior: Prior,
    /// History points of the prior's velocity fit, 2..=hist_steps; `None` means
    /// [`DEFAULT_PRIOR_FIT_STEPS`]. Ignored without a prior: [`from_json`](Self::from_json) drops
    /// it then and fills it in with a prior, so a parsed config writes it exactly with a prior.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior_fit_steps: Option<usize>,
    /// Steps k between the two displacements of the turn rate (the last one and the one k
    /// steps earlier), 1..=hist_steps−2; `None` means [`DEFAULT_PRIOR_TURN_STEPS`]. Like
    /// `prior_fit_steps`, but kept only with `constant_turn_rate`, so the files of the other
    /// priors are unchanged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior_turn_steps: Option<usize>,
    /// Per-step factor γ (0..=1) of the turn rate over the future, so a turn can end instead of
    /// circling; `None` means [`DEFAULT_PRIOR_TURN_DECAY`] (1, a constant rate). Kept only with
    /// `constant_turn_rate` and written only when not 1 (as training/export.py), so the files
    /// of constant turn rates are unchanged.
    #[serde(default, skip_serializing_if = "is_constant_turn")]
    pub prior_turn_decay: Option<f64>,
    /// The `scene_flow` prior's parameters, required by it and kept only with it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_flow: Option<FlowParams>,
    /// Written only when not `position`, so configs of position-input models stay as they were.
    #[serde(default, skip_serializing_if = "HistoryInput::is_position")]
    pub history_input: HistoryInput,
    /// Per-component mean of the displacement inputs (model units per step, in the point of
    /// view); `None` means [`DEFAULT_DISPLACEMENT_MEAN`]. Like `prior_fit_steps`:
    /// [`from_json`](Self::from_json) drops it for position inputs and fills it in otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacement_mean: Option<[f64; 2]>,
    /// Per-component standard deviation of the displacement inputs, both positive; `None`
    /// means [`DEFAULT_DISPLACEMENT_STD`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacement_std: Option<[f64; 2]>,
    /// Correlation `[fut_steps][fut_steps]` of a mode's whitened errors across the horizon
    /// ([`crate::time_correlation`]); `None`: independent steps, the reference model. Written
    /// only when present, so the files without it are unchanged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_correlation: Option<Vec<Vec<f64>>>,
}

impl ModelConfig {
    /// The reference NGSIM architecture (REFERENCE.md) with `modes` latent modes.
    pub fn reference(modes: usize) -> Self {
        ModelConfig {
            format_version: FORMAT_VERSION,
            name: format!("reference-k{modes}"),
            hist_steps: 16,
            fut_steps: 25,
            dt: 0.2,
            modes,
            input_embedding_size: 32,
            encoder_size: 64,
            encoder_layers: 2,
            dyn_embedding_size: 32,
            nbr_atten_embedding_size: 80,
            dec_nbr_enc_size: 8,
            decoder_size: 128,
            decoder_layers: 2,
            bidirectional: true,
            num_slots: 8,
            key_dim: 8,
            key_hidden_size: 32,
            slot_hidden_size: 32,
            leaky_relu_slope: 0.1,
            rbf_kernel: RbfKernel::L2,
            rbf_scale: 1.0,
            rbf_temperature: 1.0,
            point_of_view: PointOfView::Translate,
            sigma: SigmaConvention::InverseStd,
            remove_y_mean: true,
            use_context: false,
            context_height: default_context_height(),
            context_width: default_context_width(),
            units: default_units(),
            neighbors: NeighborPolicy::All,
            prior: Prior::None,
            prior_fit_steps: None,
            prior_turn_steps: None,
            prior_turn_decay: None,
            scene_flow: None,
            history_input: HistoryInput::Position,
            displacement_mean: None,
            displacement_std: None,
            time_correlation: None,
        }
    }

    /// Steps the history encoder runs over: `hist_steps` positions, or `hist_steps − 1`
    /// displacements.
    pub fn encoder_steps(&self) -> usize {
        match self.history_input {
            HistoryInput::Position => self.hist_steps,
            HistoryInput::Displacement => self.hist_steps.saturating_sub(1),
        }
    }

    /// `(mean, std)` of the displacement inputs' standardisation.
    pub fn displacement_stats(&self) -> ([f64; 2], [f64; 2]) {
        (
            self.displacement_mean.unwrap_or(DEFAULT_DISPLACEMENT_MEAN),
            self.displacement_std.unwrap_or(DEFAULT_DISPLACEMENT_STD),
        )
    }

    /// This config with displacement inputs standardised by `mean` and `std`.
    pub fn with_displacement_inputs(mut self, mean: [f64; 2], std: [f64; 2]) -> Self {
        self.history_input = HistoryInput::Displacement;
        self.displacement_mean = Some(mean);
        self.displacement_std = Some(std);
        self
    }

    /// History points the prior's velocity is fitted to.
    pub fn prior_fit_steps(&self) -> usize {
        self.prior_fit_steps.unwrap_or(DEFAULT_PRIOR_FIT_STEPS)
    }

    /// Steps between the two displacements the prior's turn rate is measured from.
    pub fn prior_turn_steps(&self) -> usize {
        self.prior_turn_steps.unwrap_or(DEFAULT_PRIOR_TURN_STEPS)
    }

    /// Factor the prior's turn rate shrinks by every future step (1: a constant rate).
    pub fn prior_turn_decay(&self) -> f64 {
        self.prior_turn_decay.unwrap_or(DEFAULT_PRIOR_TURN_DECAY)
    }

    /// This config with the constant-velocity prior fitted to `fit_steps` history points.
    pub fn with_constant_velocity(mut self, fit_steps: usize) -> Self {
        self.prior = Prior::ConstantVelocity;
        self.prior_fit_steps = Some(fit_steps);
        self.prior_turn_steps = None;
        self.prior_turn_decay = None;
        self.scene_flow = None;
        self
    }

    /// This config with the scene-flow prior: the velocity fitted to `fit_steps` history
    /// points, turned toward the scene memory's flow as `params` say.
    pub fn with_scene_flow(mut self, fit_steps: usize, params: FlowParams) -> Self {
        self = self.with_constant_velocity(fit_steps);
        self.prior = Prior::SceneFlow;
        self.scene_flow = Some(params);
        self
    }

    /// This config with the constant-turn-rate prior: the velocity fitted to `fit_steps`
    /// history points, turning at the rate measured over `turn_steps` steps.
    pub fn with_constant_turn_rate(mut self, fit_steps: usize, turn_steps: usize) -> Self {
        self.prior = Prior::ConstantTurnRate;
        self.prior_fit_steps = Some(fit_steps);
        self.prior_turn_steps = Some(turn_steps);
        self.scene_flow = None;
        self
    }

    /// This config with the turn rate shrinking by `decay` every future step (meaningful with
    /// `constant_turn_rate` only). 1 is stored as `None`, as [`from_json`](Self::from_json)
    /// reads it, so the config round-trips equal.
    pub fn with_turn_decay(mut self, decay: f64) -> Self {
        self.prior_turn_decay = crate::variants::stored_turn_decay(Some(decay));
        self
    }

    /// Parse and validate the JSON stored under `mfp.config`.
    pub fn from_json(json: &str) -> Result<Self> {
        let mut config: ModelConfig = serde_json::from_str(json)
            .map_err(|e| MfpError::config(format!("`mfp.config` is not a valid config: {e}")))?;
        config.validate()?;
        config.prior_fit_steps = match config.prior {
            Prior::None => None,
            Prior::ConstantVelocity | Prior::ConstantTurnRate | Prior::SceneFlow => {
                Some(config.prior_fit_steps())
            }
        };
        config.prior_turn_steps = match config.prior {
            Prior::None | Prior::ConstantVelocity | Prior::SceneFlow => None,
            Prior::ConstantTurnRate => Some(config.prior_turn_steps()),
        };
        // 1 is never written, so a file that spells it out reads as one that does not.
        config.prior_turn_decay = match config.prior {
            Prior::None | Prior::ConstantVelocity | Prior::SceneFlow => None,
            Prior::ConstantTurnRate => crate::variants::stored_turn_decay(config.prior_turn_decay),
        };
        if config.prior != Prior::SceneFlow {
            config.scene_flow = None;
        }
        (config.displacement_mean, config.displacement_std) = match config.history_input {
            HistoryInput::Position => (None, None),
            HistoryInput::Displacement => {
                let (m, s) = config.displacement_stats();
                (Some(m), Some(s))
            }
        };
        Ok(config)
    }

    pub fn to_json(&self) -> String {
        // Serialising plain data with string keys cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Check every field for consistency and sane bounds.
    pub fn validate(&self) -> Result<()> {
        if self.format_version != FORMAT_VERSION {
            return Err(MfpError::config(format!(
                "format_version {} is not supported (this build reads {FORMAT_VERSION})",
                self.format_version
            )));
        }
        let widths = [
            ("input_embedding_size", self.input_embedding_size),
            ("encoder_size", self.encoder_size),
            ("dyn_embedding_size", self.dyn_embedding_size),
            ("nbr_atten_embedding_size", self.nbr_atten_embedding_size),
            ("dec_nbr_enc_size", self.dec_nbr_enc_size),
            ("decoder_size", self.decoder_size),
            ("num_slots", self.num_slots),
            ("key_dim", self.key_dim),
            ("key_hidden_size", self.key_hidden_size),
            ("slot_hidden_size", self.slot_hidden_size),
        ];
        for (name, v) in widths {
            if v == 0 || v > MAX_WIDTH {
                return Err(MfpError::config(format!(
                    "{name} = {v} is outside 1..={MAX_WIDTH}"
                )));
            }
        }
        for (name, v) in [
            ("hist_steps", self.hist_steps),
            ("fut_steps", self.fut_steps),
        ] {
            if v == 0 || v > MAX_STEPS {
                return Err(MfpError::config(format!(
                    "{name} = {v} is outside 1..={MAX_STEPS}"
                )));
            }
        }
        if self.hist_steps < 2 && self.point_of_view == PointOfView::Rotate {
            return Err(MfpError::config(
                "point_of_view `rotate` needs hist_steps >= 2 to estimate headings",
            ));
        }
        // Without a prior the fit is meaningless (and dropped by from_json).
        let fit = self.prior_fit_steps();
        if !self.prior.is_none() && (fit < 2 || fit > self.hist_steps) {
            return Err(MfpError::config(format!(
                "prior_fit_steps = {fit} is outside 2..=hist_steps (= {})",
                self.hist_steps
            )));
        }
        // The turn rate compares the last displacement with one k steps earlier: k + 2 points.
        let turn = self.prior_turn_steps();
        if self.prior == Prior::ConstantTurnRate
            && (turn < 1 || turn > self.hist_steps.saturating_sub(2))
        {
            return Err(MfpError::config(format!(
                "prior_turn_steps = {turn} is outside 1..=hist_steps - 2 (= {})",
                self.hist_steps.saturating_sub(2)
            )));
        }
        // Above 1 the turn would grow without bound, below 0 it would swing back and forth.
        let decay = self.prior_turn_decay();
        if self.prior == Prior::ConstantTurnRate && !(0.0..=1.0).contains(&decay) {
            return Err(MfpError::config(format!(
                "prior_turn_decay = {decay} is outside 0..=1 (a finite factor per step)"
            )));
        }
        match (self.prior, &self.scene_flow) {
            (Prior::SceneFlow, None) => {
                return Err(MfpError::config(
                    "prior `scene_flow` needs its parameters (`scene_flow`: radius, relax, \
                     direction_power, confidence, min_speed, memory_seconds)",
                ))
            }
            (Prior::SceneFlow, Some(p)) => {
                p.validate().map_err(|e| MfpError::config(e.to_string()))?;
                if p.plain_modes >= self.modes {
                    return Err(MfpError::config(format!(
                        "scene_flow.plain_modes = {} leaves no mode with the speed trend ({} modes)",
                        p.plain_modes, self.modes
                    )));
                }
            }
            _ => {}
        }
        if self.history_input == HistoryInput::Displacement {
            if self.hist_steps < 2 {
                return Err(MfpError::config(
                    "history_input `displacement` needs hist_steps >= 2",
                ));
            }
            let (mean, std) = self.displacement_stats();
            if !mean.iter().all(|v| v.is_finite()) {
                return Err(MfpError::config(format!(
                    "displacement_mean = {mean:?} must be finite"
                )));
            }
            if !std.iter().all(|v| v.is_finite() && *v > 0.0) {
                return Err(MfpError::config(format!(
                    "displacement_std = {std:?} must be positive and finite"
                )));
            }
        }
        if let Some(rows) = &self.time_correlation {
            crate::time_correlation::TimeCorrelation::new(rows, self.fut_steps)?;
        }
        if self.modes == 0 || self.modes > MAX_MODES {
            return Err(MfpError::config(format!(
                "modes = {} is outside 1..={MAX_MODES}",
                self.modes
            )));
        }
        for (name, v) in [
            ("encoder_layers", self.encoder_layers),
            ("decoder_layers", self.decoder_layers),
        ] {
            if v == 0 || v > MAX_LAYERS {
                return Err(MfpError::config(format!(
                    "{name} = {v} is outside 1..={MAX_LAYERS}"
                )));
            }
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(MfpError::config(format!(
                "dt = {} must be a positive number of seconds",
                self.dt
            )));
        }
        if !(self.leaky_relu_slope.is_finite()) {
            return Err(MfpError::config("leaky_relu_slope must be finite"));
        }
        if !(self.rbf_scale.is_finite() && self.rbf_scale > 0.0) {
            return Err(MfpError::config("rbf_scale must be positive"));
        }
        if !(self.rbf_temperature.is_finite() && self.rbf_temperature > 0.0) {
            return Err(MfpError::config("rbf_temperature must be positive"));
        }
        if self.use_context {
            let (h, w) = (self.context_height, self.context_width);
            if h > MAX_CONTEXT_SIDE || w > MAX_CONTEXT_SIDE || h * w > MAX_CONTEXT_PIXELS {
                return Err(MfpError::config(format!(
                    "context crop {h} x {w} is too large (at most {MAX_CONTEXT_SIDE} per side and {MAX_CONTEXT_PIXELS} pixels)"
                )));
            }
            if ContextShape::of(h, w).is_none() {
                return Err(MfpError::config(format!(
                    "context crop {h} x {w} is too small for the context network (needs at least 51 x 27, height x width)"
                )));
            }
        }
        if let NeighborPolicy::Radius { radius } = self.neighbors {
            if !(radius.is_finite() && radius >= 0.0) {
                return Err(MfpError::config(format!(
                    "neighbor radius {radius} must be a non-negative number"
                )));
            }
        }
        Ok(())
    }

    /// Width of the raw history encoding: final hidden state of every encoder layer.
    pub fn raw_enc_size(&self) -> usize {
        self.encoder_layers * self.encoder_size
    }
    /// Width of the raster-context feature: 64 with `use_context`, else 0.
    pub fn context_size(&self) -> usize {
        if self.use_context {
            CONTEXT_FEATURES
        } else {
            0
        }
    }
    /// Stage sizes of the context network for the configured crop (`None` without context).
    pub fn context_shape(&self) -> Option<ContextShape> {
        if self.use_context {
            ContextShape::of(self.context_height, self.context_width)
        } else {
            None
        }
    }
    /// Width of `enc = [nbr_atten_enc; hist_enc; context]`, the input of the mode head.
    pub fn enc_size(&self) -> usize {
        self.nbr_atten_embedding_size + self.dyn_embedding_size + self.context_size()
    }
    /// Width of the decoder input `[enc; pos_enc; ego]`.
    pub fn dec_input_size(&self) -> usize {
        self.enc_size() + self.dec_nbr_enc_size + 2
    }
    pub fn directions(&self) -> usize {
        if self.bidirectional {
            2
        } else {
            1
        }
    }
    /// Width of a decoder layer's output.
    pub fn dec_output_size(&self) -> usize {
        self.directions() * self.decoder_size
    }
}

#[cfg(test)]
mod tests;
