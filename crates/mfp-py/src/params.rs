//! The size limit of random models, from their parameter count (to be `mfp_core`'s own
//! parameter count once the core has one).

use pyo3::prelude::*;

use mfp_core::ModelConfig;

use crate::errors::value_error;

/// Most weights `Model.random` and `random_model_bytes` generate: 2**25 (128 MiB of f32, some
/// 600 MB while the model is built), 20 times the reference architecture. The config bounds
/// each size, not their products: without this limit a valid config of 64 modes of 8-layer
/// 4096-wide decoders asks for 1.4e11 weights, and the failed allocation aborts the process.
const MAX_RANDOM_WEIGHTS: usize = 1 << 25;

/// Refuse random models over [`MAX_RANDOM_WEIGHTS`] (`config` is validated, so every tensor
/// size fits a usize; the sum saturates).
pub fn check_random_size(config: &ModelConfig) -> PyResult<()> {
    let weights = mfp_core::weights::tensor_layout(config)
        .iter()
        .map(|(_, shape)| {
            shape
                .iter()
                .try_fold(1usize, |a, &d| a.checked_mul(d))
                .unwrap_or(usize::MAX)
        })
        .fold(0usize, usize::saturating_add);
    if weights > MAX_RANDOM_WEIGHTS {
        return Err(value_error(format!(
            "config: a model of {weights} weights exceeds the limit of {MAX_RANDOM_WEIGHTS} \
             weights of a random model (the reference architecture has 1.6 million)"
        )));
    }
    Ok(())
}
