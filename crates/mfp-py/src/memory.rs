//! `mfp.SceneMemory`: what a place has seen move, for models with the `scene_flow` prior
//! (`mfp_core::scene_flow`). Built for one model's parameters, fed with observations as they
//! arrive, and passed to `predict` / `log_likelihood` as `memory=`.

use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use mfp_core::scene_flow::{FlowParams, FlowSample, SceneMemory};
use mfp_core::Scene;

use crate::errors::value_error;
use crate::input::float_array;

/// What a place has seen move: the memory the `scene_flow` prior turns each agent's path with.
///
/// SceneMemory(model, capacity=65536): an empty memory for `model`'s scene_flow parameters
/// (ValueError for a model with another prior), keeping its `memory_seconds` and at most
/// `capacity` samples (the oldest go first).
#[pyclass(module = "mfp", name = "SceneMemory")]
pub struct PySceneMemory {
    pub inner: Arc<SceneMemory>,
}

#[pymethods]
impl PySceneMemory {
    #[new]
    #[pyo3(signature = (model, capacity=65536))]
    fn new(model: &Bound<'_, PyAny>, capacity: usize) -> PyResult<Self> {
        let params = model_flow_params(model)?;
        let memory = SceneMemory::new(params, capacity).map_err(|e| value_error(e.to_string()))?;
        Ok(PySceneMemory {
            inner: Arc::new(memory),
        })
    }

    /// Remember observations: `positions` [M, 2] (world frame), `velocities` [M, 2] (each
    /// one's displacement over the last model step, so metres per step), `times` a number or
    /// [M] seconds. Samples slower than the model's min_speed are skipped; then what is older
    /// than memory_seconds before the newest sample, or beyond the capacity, is forgotten.
    /// Raises ValueError (and remembers nothing) for mismatched shapes or non-finite values.
    fn observe(
        &mut self,
        positions: &Bound<'_, PyAny>,
        velocities: &Bound<'_, PyAny>,
        times: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let pos = pairs(positions, "positions")?;
        let vel = pairs(velocities, "velocities")?;
        if vel.len() != pos.len() {
            return Err(value_error(format!(
                "velocities: {} rows for {} positions",
                vel.len(),
                pos.len()
            )));
        }
        let t = float_array(times, "times", "() or [M]")?;
        let times: Vec<f64> = match t.ndim() {
            0 => vec![t.iter().copied().next().unwrap_or(0.0); pos.len()],
            1 if t.len() == pos.len() => t.iter().copied().collect(),
            _ => {
                return Err(value_error(format!(
                    "times: expected a number or shape [{}], got shape {:?}",
                    pos.len(),
                    t.shape()
                )))
            }
        };
        let batch: Vec<FlowSample> = pos
            .iter()
            .zip(&vel)
            .zip(&times)
            .map(|((p, v), t)| FlowSample {
                time: *t,
                position: *p,
                velocity: *v,
            })
            .collect();
        Arc::make_mut(&mut self.inner)
            .observe(&batch)
            .map_err(|e| value_error(e.to_string()))
    }

    /// Forget everything.
    fn clear(&mut self) {
        Arc::make_mut(&mut self.inner).clear();
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Samples kept at most.
    #[getter]
    fn capacity(&self) -> usize {
        self.inner.capacity()
    }

    /// The scene_flow parameters it was built for (the model's `config["scene_flow"]`).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.params();
        let d = PyDict::new(py);
        d.set_item("radius", p.radius)?;
        d.set_item("relax", p.relax)?;
        d.set_item("direction_power", p.direction_power)?;
        d.set_item("confidence", p.confidence)?;
        d.set_item("min_speed", p.min_speed)?;
        d.set_item("memory_seconds", p.memory_seconds)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "SceneMemory({} of {} samples, {} s)",
            self.inner.len(),
            self.inner.capacity(),
            self.inner.params().memory_seconds
        )
    }
}

/// The scene_flow parameters of an `mfp.Model` (read through its `config`, so this module needs
/// nothing of `model.rs`), or a ValueError naming the model.
fn model_flow_params(model: &Bound<'_, PyAny>) -> PyResult<FlowParams> {
    let py = model.py();
    let (config, name) = match (model.getattr("config"), model.getattr("name")) {
        (Ok(c), Ok(n)) => (c, n.extract::<String>().unwrap_or_default()),
        _ => {
            return Err(value_error(format!(
                "model: expected an mfp.Model, got {}",
                model.get_type().name()?
            )))
        }
    };
    let flow = config.get_item("scene_flow")?;
    if flow.is_none() {
        return Err(value_error(format!(
            "model: {name} has no scene_flow prior, so it reads no scene memory"
        )));
    }
    let json: String = py
        .import("json")?
        .call_method1("dumps", (flow,))?
        .extract()?;
    serde_json::from_str(&json).map_err(|e| value_error(format!("model: {name}: scene_flow: {e}")))
}

/// `[M, 2]` rows of a float array-like.
fn pairs(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<[f64; 2]>> {
    let a = float_array(obj, name, "[M, 2]")?;
    if a.ndim() != 2 || a.shape()[1] != 2 {
        return Err(value_error(format!(
            "{name}: expected shape [M, 2], got {:?}",
            a.shape()
        )));
    }
    let flat: Vec<f64> = a.iter().copied().collect();
    Ok(flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// `scene` with the `memory` argument attached (None: as it was).
pub fn with_memory(scene: Scene, memory: Option<PyRef<'_, PySceneMemory>>) -> Scene {
    match memory {
        Some(m) => scene.with_memory(Arc::clone(&m.inner)),
        None => scene,
    }
}
