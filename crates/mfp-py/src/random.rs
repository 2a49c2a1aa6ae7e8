//! Models with seeded random weights (`Model.random`, `mfp.random_model_bytes`), for tests
//! and examples.

use pyo3::prelude::*;
use pyo3::types::PyBytes;

use mfp_core::ModelConfig;

use crate::config::config_from_py;
use crate::errors::value_error;
use crate::input::seed_from;
use crate::params::check_random_size;

/// Bytes of a model file with seeded random weights (see `Model.random` for `config`), e.g.
/// to write a model file for `Model.load` in tests.
#[pyfunction]
#[pyo3(signature = (config=None, seed=None))]
#[pyo3(text_signature = "(config=None, seed=0)")]
pub fn random_model_bytes<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
    seed: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyBytes>> {
    let (config, seed) = random_args(config, seed)?;
    let bytes = py
        .detach(|| mfp_core::model::random_model_bytes(&config, seed))
        .map_err(|e| value_error(format!("config: {e}")))?;
    Ok(PyBytes::new(py, &bytes))
}

/// The `config` and `seed` arguments of `Model.random` and `random_model_bytes`: a config
/// within the random-model size limit, and seed 0 when none is given.
pub fn random_args(
    config: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
) -> PyResult<(ModelConfig, u64)> {
    let config = config_from_py(config)?;
    check_random_size(&config)?;
    let seed = match seed {
        None => 0,
        Some(s) => seed_from(Some(s))?,
    };
    Ok((config, seed))
}
