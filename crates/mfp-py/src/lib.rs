//! Python bindings of `mfp-core`: the native module `mfp._mfp`, re-exported by the pure-Python
//! package `mfp` (`python/mfp/__init__.py`).
//!
//! Every computation runs with the GIL released; every input is validated (and copied into
//! Rust values) before it starts, so bad input is a `ValueError` naming the argument and no
//! Python object is touched off the GIL. `predict_many` spreads scenes over rayon's pool.
//!
//! One module per Python class or concern: `model` (`mfp.Model`), `prediction`
//! (`mfp.Prediction`), `errors`, `input` (arguments into core values), `output` (results into
//! numpy arrays), `threads` (`threads=`), `job`, `config`, `raster` (`mfp.rasterize`),
//! `memory` (`mfp.SceneMemory`), `random`, `params`, `finite`, `bundled`, `named`, `planning`, `replay`, `bench`. This file only
//! registers them.

#![forbid(unsafe_code)]

use pyo3::prelude::*;

mod bench;
mod bundled;
mod config;
mod errors;
mod finite;
mod input;
mod job;
mod memory;
mod model;
mod named;
mod output;
mod params;
mod planning;
mod prediction;
mod random;
mod raster;
// `mfp.replay`: the command line's replay (issue 16).
mod replay;
mod threads;

/// Native part of the `mfp` package (Multiple Futures Prediction inference).
#[pymodule]
fn _mfp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<model::PyModel>()?;
    m.add_class::<memory::PySceneMemory>()?;
    m.add_class::<prediction::PyPrediction>()?;
    m.add("ModelError", m.py().get_type::<errors::ModelError>())?;
    m.add_function(wrap_pyfunction!(random::random_model_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(bundled::has_default_model, m)?)?;
    m.add_function(wrap_pyfunction!(named::py_list_models, m)?)?;
    m.add_function(wrap_pyfunction!(named::_embedded_model, m)?)?;
    m.add_function(wrap_pyfunction!(raster::rasterize, m)?)?;
    m.add_function(wrap_pyfunction!(replay::replay, m)?)?;
    m.add_function(wrap_pyfunction!(bench::_bench_core, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("CORE_VERSION", mfp_core::VERSION)?;
    Ok(())
}
