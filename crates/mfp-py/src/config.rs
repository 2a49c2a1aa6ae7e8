//! The model config between Python and the core: a dict in the JSON format of
//! docs/model-format.md, partial dicts completed from the reference architecture.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use mfp_core::{HistoryInput, ModelConfig, Prior};

use crate::errors::value_error;

/// Config as a Python dict (via the JSON format of `docs/model-format.md`), with `prior`,
/// `prior_fit_steps`, `prior_turn_steps`, `prior_turn_decay`, `scene_flow` (None without that prior), `history_input`, `displacement_mean` and `displacement_std` always present (the file omits them without a prior; passing the dict back
/// to `Model.random` still writes the same file, since a fit without a prior is dropped, and
/// so is a decay of 1).
pub fn config_dict<'py>(py: Python<'py>, config: &ModelConfig) -> PyResult<Bound<'py, PyAny>> {
    let d = py
        .import("json")?
        .call_method1("loads", (config.to_json(),))?;
    let prior = match config.prior {
        Prior::None => "none",
        Prior::ConstantVelocity => "constant_velocity",
        Prior::ConstantTurnRate => "constant_turn_rate",
        Prior::SceneFlow => "scene_flow",
    };
    d.call_method1("setdefault", ("prior", prior))?;
    d.call_method1("setdefault", ("scene_flow", py.None()))?;
    d.call_method1("setdefault", ("prior_fit_steps", config.prior_fit_steps()))?;
    d.call_method1(
        "setdefault",
        ("prior_turn_steps", config.prior_turn_steps()),
    )?;
    d.call_method1(
        "setdefault",
        ("prior_turn_decay", config.prior_turn_decay()),
    )?;
    // Likewise `history_input` and its standardisation (dropped again for position inputs).
    let input = match config.history_input {
        HistoryInput::Position => "position",
        HistoryInput::Displacement => "displacement",
    };
    let (mean, std) = config.displacement_stats();
    d.call_method1("setdefault", ("history_input", input))?;
    d.call_method1("setdefault", ("displacement_mean", mean.to_vec()))?;
    d.call_method1("setdefault", ("displacement_std", std.to_vec()))?;
    Ok(d)
}

/// A config dict (full, or partial over the reference architecture) or None.
pub fn config_from_py(config: Option<&Bound<'_, PyAny>>) -> PyResult<ModelConfig> {
    let Some(obj) = config else {
        return Ok(ModelConfig::reference(3));
    };
    let dict = obj.cast::<PyDict>().map_err(|_| {
        value_error(
            "config: expected None or a dict in the model config JSON format \
             (docs/model-format.md)",
        )
    })?;
    reject_non_finite(dict)?;
    let py = obj.py();
    let json: String = py
        .import("json")?
        .call_method1("dumps", (dict,))
        .and_then(|s| s.extract())
        .map_err(|e| value_error(format!("config: not JSON-serialisable: {}", e.value(py))))?;
    let user: serde_json::Value = serde_json::from_str(&json)
        .map_err(|e| value_error(format!("config: not valid JSON: {e}")))?;
    let serde_json::Value::Object(user) = user else {
        return Err(value_error("config: expected a dict"));
    };
    let modes = user
        .get("modes")
        .and_then(|m| m.as_u64())
        .and_then(|m| usize::try_from(m).ok())
        .unwrap_or(3);
    let mut merged: serde_json::Value =
        serde_json::from_str(&ModelConfig::reference(modes).to_json())
            .map_err(|e| PyRuntimeError::new_err(format!("mfp internal error (config): {e}")))?;
    if let serde_json::Value::Object(base) = &mut merged {
        for (k, v) in user {
            base.insert(k, v);
        }
    }
    ModelConfig::from_json(&merged.to_string()).map_err(|e| value_error(format!("config: {e}")))
}

/// A NaN or infinite number, at the top level or in a list value, named by its key: JSON has no
/// such numbers, so `json.dumps` would write a token the parser then rejects without a name.
fn reject_non_finite(dict: &Bound<'_, PyDict>) -> PyResult<()> {
    let bad = |v: &Bound<'_, PyAny>| v.extract::<f64>().is_ok_and(|x| !x.is_finite());
    for (key, value) in dict.iter() {
        let non_finite = bad(&value)
            || value
                .cast::<PyList>()
                .is_ok_and(|list| list.iter().any(|v| bad(&v)));
        if non_finite {
            return Err(value_error(format!(
                "config: {key} must be finite, got {value}"
            )));
        }
    }
    Ok(())
}
