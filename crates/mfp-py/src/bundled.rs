//! The models compiled into this build: `weights/default.safetensors` (`Model.default()`)
//! and `weights/pedestrian.safetensors` (replay's pedestrian class), when they existed at
//! build time (build.rs sets `mfp_default_model` / `mfp_pedestrian_model`).

use std::sync::Arc;
#[cfg(mfp_default_model)]
use std::sync::OnceLock;

#[cfg(not(mfp_default_model))]
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

#[cfg(mfp_default_model)]
use mfp_core::MfpError;
use mfp_core::Model;

#[cfg(mfp_default_model)]
use crate::errors::model_error;

#[cfg(mfp_pedestrian_model)]
pub(crate) static PEDESTRIAN_MODEL_BYTES: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../weights/pedestrian.safetensors"
));

#[cfg(mfp_default_model)]
pub(crate) static DEFAULT_MODEL_BYTES: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../weights/default.safetensors"
));

#[cfg(mfp_default_model)]
pub fn default_model() -> PyResult<Arc<Model>> {
    static DEFAULT: OnceLock<Result<Arc<Model>, MfpError>> = OnceLock::new();
    DEFAULT
        .get_or_init(|| Model::from_bytes(DEFAULT_MODEL_BYTES).map(Arc::new))
        .clone()
        .map_err(|e| model_error("bundled default model (weights/default.safetensors)", e))
}

#[cfg(not(mfp_default_model))]
pub fn default_model() -> PyResult<Arc<Model>> {
    Err(PyRuntimeError::new_err(
        "no default model is bundled in this build of mfp: weights/default.safetensors did not \
         exist when the package was built. Load a model file with mfp.Model.load(path), or \
         rebuild the package after placing the trained weights at weights/default.safetensors.",
    ))
}

/// Whether this build bundles a default model (`Model.default()` works).
#[pyfunction]
pub fn has_default_model() -> bool {
    cfg!(mfp_default_model)
}
