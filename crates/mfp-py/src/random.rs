//! `mfp.random_model_bytes`: model files with seeded random weights, for tests and examples.

use pyo3::prelude::*;
use pyo3::types::PyBytes;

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
    let config = config_from_py(config)?;
    check_random_size(&config)?;
    let seed = match seed {
        None => 0,
        Some(s) => seed_from(Some(s))?,
    };
    let bytes = py
        .detach(|| mfp_core::model::random_model_bytes(&config, seed))
        .map_err(|e| value_error(format!("config: {e}")))?;
    Ok(PyBytes::new(py, &bytes))
}
