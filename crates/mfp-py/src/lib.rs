//! Python bindings of `mfp-core`: the native module `mfp._mfp`, re-exported by the pure-Python
//! package `mfp` (`python/mfp/__init__.py`).
//!
//! Every computation runs with the GIL released; every input is validated (and copied into
//! Rust values) before it starts, so bad input is a `ValueError` naming the argument and no
//! Python object is touched off the GIL. `predict_many` spreads scenes over rayon's pool.

#![forbid(unsafe_code)]

use std::path::PathBuf;
use std::sync::Arc;
#[cfg(mfp_default_model)]
use std::sync::OnceLock;

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{Element, IntoPyArray, PyArrayDyn};
use pyo3::exceptions::{
    PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyPermissionError, PyRuntimeError,
    PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyDict, PyList};
use rand::RngCore;
use rayon::prelude::*;

use mfp_core::{HistoryInput, Likelihood, MfpError, Model, ModelConfig, Prediction, Prior};

mod input;
mod planning;
// `mfp.replay`: the command line's replay (issue 16).
mod named;
mod replay;

use input::{
    build_scene, input_error, parse_context, parse_futures, parse_given, parse_headings,
    parse_histories, parse_neighbors, parse_rollout, parse_threads, prefixed, value_error, Job,
    Kind,
};

pyo3::create_exception!(
    mfp,
    ModelError,
    PyValueError,
    "A model file or model bytes that cannot be used: not safetensors, no or invalid \
     `mfp.config`, missing or mis-shaped tensors. A subclass of ValueError."
);

/// Largest number of positions `Prediction.sample` returns in one call (2**27 points, 2 GiB).
const MAX_SAMPLE_POINTS: usize = 1 << 27;

fn model_error(context: &str, e: MfpError) -> PyErr {
    // A file error from `Model::load` already names the file.
    match e {
        MfpError::InFile { .. } => ModelError::new_err(e.to_string()),
        _ => ModelError::new_err(format!("{context}: {e}")),
    }
}

fn io_error(path: &std::path::Path, e: std::io::Error) -> PyErr {
    let msg = format!("cannot read model file {}: {e}", path.display());
    match e.kind() {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
        std::io::ErrorKind::IsADirectory => PyIsADirectoryError::new_err(msg),
        _ => PyOSError::new_err(msg),
    }
}

fn array<'py, T: Element>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<T>,
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), data)
        .map_err(|e| PyRuntimeError::new_err(format!("mfp internal error (array shape): {e}")))?;
    Ok(a.into_pyarray(py))
}

/// A result array that is shared by every access, so it is made read-only.
fn frozen_array<T: Element>(
    py: Python<'_>,
    shape: &[usize],
    data: Vec<T>,
) -> PyResult<Py<PyArrayDyn<T>>> {
    let a = array(py, shape, data)?;
    a.getattr("flags")?.setattr("writeable", false)?;
    Ok(a.unbind())
}

/// Config as a Python dict (via the JSON format of `docs/model-format.md`), with `prior`,
/// `prior_fit_steps`, `history_input`, `displacement_mean` and `displacement_std` always present (the file omits them without a prior; passing the dict back
/// to `Model.random` still writes the same file, since a fit without a prior is dropped).
fn config_dict<'py>(py: Python<'py>, config: &ModelConfig) -> PyResult<Bound<'py, PyAny>> {
    let d = py
        .import("json")?
        .call_method1("loads", (config.to_json(),))?;
    let prior = match config.prior {
        Prior::None => "none",
        Prior::ConstantVelocity => "constant_velocity",
    };
    d.call_method1("setdefault", ("prior", prior))?;
    d.call_method1("setdefault", ("prior_fit_steps", config.prior_fit_steps()))?;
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
fn config_from_py(config: Option<&Bound<'_, PyAny>>) -> PyResult<ModelConfig> {
    let Some(obj) = config else {
        return Ok(ModelConfig::reference(3));
    };
    let dict = obj.cast::<PyDict>().map_err(|_| {
        value_error(
            "config: expected None or a dict in the model config JSON format \
             (docs/model-format.md)",
        )
    })?;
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

/// Most weights `Model.random` and `random_model_bytes` generate: 2**25 (128 MiB of f32, some
/// 600 MB while the model is built), 20 times the reference architecture. The config bounds
/// each size, not their products: without this limit a valid config of 64 modes of 8-layer
/// 4096-wide decoders asks for 1.4e11 weights, and the failed allocation aborts the process.
const MAX_RANDOM_WEIGHTS: usize = 1 << 25;

/// Refuse random models over [`MAX_RANDOM_WEIGHTS`] (`config` is validated, so every tensor
/// size fits a usize; the sum saturates).
fn check_random_size(config: &ModelConfig) -> PyResult<()> {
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

fn seed_from(obj: Option<&Bound<'_, PyAny>>) -> PyResult<u64> {
    match obj {
        Some(s) if !s.is_none() => {
            if s.is_instance_of::<pyo3::types::PyBool>() {
                return Err(value_error(
                    "seed: expected None or an integer in [0, 2**64)",
                ));
            }
            s.extract::<u64>()
                .map_err(|_| value_error("seed: expected None or an integer in [0, 2**64)"))
        }
        _ => {
            let mut b = [0u8; 8];
            rand::rngs::OsRng.try_fill_bytes(&mut b).map_err(|e| {
                PyRuntimeError::new_err(format!("no entropy from the OS for a random seed: {e}"))
            })?;
            Ok(u64::from_le_bytes(b))
        }
    }
}

/// The ModelError of a non-finite result (see `Prediction::check_finite` in the core).
fn non_finite_error(model: &Model, e: MfpError) -> PyErr {
    ModelError::new_err(format!("model {:?}: {e}", model.name()))
}

/// Everything a prediction returns, computed off the GIL.
struct Computed {
    pred: Prediction,
    mode_probs: Vec<f64>,
    means: Vec<f64>,
    covs: Vec<f64>,
    fixed: Vec<bool>,
}

impl Computed {
    fn new(pred: Prediction) -> Self {
        let (n_a, k_n, t_n) = (pred.n_agents(), pred.modes(), pred.fut_steps());
        let mut mode_probs = Vec::with_capacity(n_a * k_n);
        let mut means = Vec::with_capacity(n_a * k_n * t_n * 2);
        let mut covs = Vec::with_capacity(n_a * k_n * t_n * 4);
        for n in 0..n_a {
            for k in 0..k_n {
                mode_probs.push(pred.mode_prob(n, k));
                for t in 0..t_n {
                    let m = pred.mean(n, k, t);
                    means.extend([m.x, m.y]);
                    let c = pred.cov(n, k, t);
                    covs.extend([c[(0, 0)], c[(0, 1)], c[(1, 0)], c[(1, 1)]]);
                }
            }
        }
        let fixed = (0..n_a).map(|n| pred.is_fixed(n)).collect();
        Computed {
            pred,
            mode_probs,
            means,
            covs,
            fixed,
        }
    }

    /// A ModelError if any probability, mean or covariance is not finite: the maths is finite
    /// for every input the parsing accepts, so that is f32 overflow in the network (a model
    /// file with huge weights), never a result to hand out.
    fn check_finite(&self, model: &Model) -> PyResult<()> {
        self.pred
            .check_finite()
            .map_err(|e| non_finite_error(model, e))
    }

    fn into_py(self, py: Python<'_>, kind: Kind) -> PyResult<PyPrediction> {
        let (n, k, t) = (
            self.pred.n_agents(),
            self.pred.modes(),
            self.pred.fut_steps(),
        );
        Ok(PyPrediction {
            mode_probs: frozen_array(py, &[n, k], self.mode_probs)?,
            means: frozen_array(py, &[n, k, t, 2], self.means)?,
            covs: frozen_array(py, &[n, k, t, 2, 2], self.covs)?,
            fixed: frozen_array(py, &[n], self.fixed)?,
            rollout: kind.name(),
            pred: self.pred,
        })
    }
}

/// A mixture of K Gaussian futures per agent, in the world frame.
///
/// Attributes (read-only float64 numpy arrays, N agents, K modes, T future steps):
///   mode_probs  [N, K]        probability of each latent mode (rows sum to 1)
///   means       [N, K, T, 2]  mean position of each mode at each step
///   covs        [N, K, T, 2, 2] position covariance of each mode at each step
///   fixed       [N] bool      agents whose future was fixed to a `given` plan (their means are
///                             the plan, their covariances zero)
#[pyclass(module = "mfp", name = "Prediction", frozen)]
struct PyPrediction {
    pred: Prediction,
    mode_probs: Py<PyArrayDyn<f64>>,
    means: Py<PyArrayDyn<f64>>,
    covs: Py<PyArrayDyn<f64>>,
    fixed: Py<PyArrayDyn<bool>>,
    rollout: &'static str,
}

#[pymethods]
impl PyPrediction {
    /// `[N, K]` float64: probability of each latent mode per agent (each row sums to 1).
    #[getter]
    fn mode_probs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        self.mode_probs.bind(py).clone()
    }
    /// `[N, K, T, 2]` float64: world-frame mean position per agent, mode and future step.
    #[getter]
    fn means<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        self.means.bind(py).clone()
    }
    /// `[N, K, T, 2, 2]` float64: world-frame position covariance per agent, mode and step.
    #[getter]
    fn covs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        self.covs.bind(py).clone()
    }
    /// `[N]` bool: True for agents that followed a `given` plan.
    #[getter]
    fn fixed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<bool>> {
        self.fixed.bind(py).clone()
    }
    /// Number of agents N.
    #[getter]
    fn n_agents(&self) -> usize {
        self.pred.n_agents()
    }
    /// Number of modes K.
    #[getter]
    fn modes(&self) -> usize {
        self.pred.modes()
    }
    /// Number of future steps T.
    #[getter]
    fn fut_steps(&self) -> usize {
        self.pred.fut_steps()
    }
    /// The rollout that produced this prediction: "interactive" or "independent".
    #[getter]
    fn rollout(&self) -> &'static str {
        self.rollout
    }

    /// Draw `num` joint samples of the scene's futures, `[num, N, T, 2]` float64 (world frame).
    ///
    /// Per draw and agent a mode is drawn from `mode_probs`, then independent Gaussian noise at
    /// every step; fixed agents always follow their plan. `seed=None` draws a seed from the
    /// OS's entropy; an integer seed in [0, 2**64) makes the result deterministic.
    #[pyo3(signature = (num, seed=None))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        num: &Bound<'py, PyAny>,
        seed: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let num = if num.is_instance_of::<pyo3::types::PyBool>() {
            None
        } else {
            num.extract::<i64>().ok()
        };
        let num = match num {
            Some(v) if v >= 0 => v as u64,
            _ => return Err(value_error("num: expected a non-negative integer")),
        };
        let (n, t) = (self.pred.n_agents(), self.pred.fut_steps());
        let points = usize::try_from(num)
            .ok()
            .and_then(|s| s.checked_mul(n))
            .and_then(|s| s.checked_mul(t))
            .filter(|&p| p <= MAX_SAMPLE_POINTS);
        if points.is_none() {
            return Err(value_error(format!(
                "num: {num} samples of {n} agents x {t} steps exceed the limit of \
                 {MAX_SAMPLE_POINTS} positions per call; draw in smaller batches"
            )));
        }
        let num = num as usize;
        let seed = seed_from(seed)?;
        let pred = &self.pred;
        let flat: Vec<f64> = py.detach(|| {
            pred.sample(num, seed)
                .into_iter()
                .flat_map(|p| [p.x, p.y])
                .collect()
        });
        array(py, &[num, n, t, 2], flat)
    }

    /// Highest-density-region levels of true positions: per agent the probability mass of the
    /// predicted marginal (the K-mode Gaussian mixture at that step) that is denser than the
    /// true point, `P(p(X) > p(y))`. The point lies inside the q-region iff its level < q, so
    /// calibrated predictions give levels uniform on [0, 1].
    ///
    /// `truth` is `[N, 2]` world positions at the 0-based `step` (returns `[N]`), or, with
    /// `step=None`, `[N, T, 2]` whole futures (returns `[N, T]`). Seeded Monte Carlo with
    /// `samples` draws per level (default 1000; standard error ≤ 0.5/sqrt(samples));
    /// deterministic: `seed` None uses a fixed default. NaN for fixed agents and non-finite truths.
    #[pyo3(signature = (truth, step=None, samples=None, seed=None))]
    fn hdr_level<'py>(
        &self,
        py: Python<'py>,
        truth: &Bound<'py, PyAny>,
        step: Option<&Bound<'py, PyAny>>,
        samples: Option<&Bound<'py, PyAny>>,
        seed: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (n, t_n) = (self.pred.n_agents(), self.pred.fut_steps());
        let int_arg = |obj: &Bound<'py, PyAny>| {
            if obj.is_instance_of::<pyo3::types::PyBool>() {
                None
            } else {
                obj.extract::<i64>().ok()
            }
        };
        let samples = match samples.filter(|s| !s.is_none()) {
            None => mfp_core::calibration::DEFAULT_SAMPLES as u64,
            Some(s) => match int_arg(s) {
                Some(v) if v >= 1 => v as u64,
                _ => return Err(value_error("samples: expected a positive integer")),
            },
        };
        let step = match step.filter(|s| !s.is_none()) {
            None => None,
            Some(s) => match int_arg(s) {
                Some(v) if v >= 0 && (v as u64) < t_n as u64 => Some(v as usize),
                _ => {
                    return Err(value_error(format!(
                        "step: expected None or an integer in [0, {t_n})"
                    )))
                }
            },
        };
        let seed = match seed.filter(|s| !s.is_none()) {
            None => mfp_core::calibration::DEFAULT_SEED,
            Some(s) => seed_from(Some(s))?,
        };
        let (steps, expected): (Vec<usize>, String) = match step {
            Some(t) => (vec![t], format!("[{n}, 2]")),
            None => ((0..t_n).collect(), format!("[{n}, {t_n}, 2]")),
        };
        let a = input::float_array(truth, "truth", &expected)?;
        let want: Vec<usize> = match step {
            Some(_) => vec![n, 2],
            None => vec![n, t_n, 2],
        };
        if a.shape() != want.as_slice() {
            return Err(value_error(format!(
                "truth: expected shape {expected}, got {}",
                input::shape_str(a.shape())
            )));
        }
        let work = (samples as u128) * (n as u128) * (steps.len() as u128);
        if work > MAX_SAMPLE_POINTS as u128 {
            return Err(value_error(format!(
                "samples: {samples} draws for {n} agents x {} steps exceed the limit of \
                 {MAX_SAMPLE_POINTS} draws per call; use fewer samples or steps",
                steps.len()
            )));
        }
        let flat: Vec<f64> = a.iter().copied().collect();
        let pred = &self.pred;
        let levels: Vec<f64> = py.detach(|| {
            let mut hdr = mfp_core::HdrSampler::new(samples as usize, seed);
            let mut out = Vec::with_capacity(n * steps.len());
            for agent in 0..n {
                for (j, &t) in steps.iter().enumerate() {
                    let i = (agent * steps.len() + j) * 2;
                    out.push(hdr.level(pred, agent, t, [flat[i], flat[i + 1]]));
                }
            }
            out
        });
        let shape: Vec<usize> = match step {
            Some(_) => vec![n],
            None => vec![n, t_n],
        };
        array(py, &shape, levels)
    }

    fn __repr__(&self) -> String {
        format!(
            "Prediction(rollout='{}', n_agents={}, modes={}, fut_steps={})",
            self.rollout,
            self.pred.n_agents(),
            self.pred.modes(),
            self.pred.fut_steps()
        )
    }
}

#[cfg(mfp_default_model)]
static DEFAULT_MODEL_BYTES: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../weights/default.safetensors"
));

#[cfg(mfp_default_model)]
fn default_model() -> PyResult<Arc<Model>> {
    static DEFAULT: OnceLock<Result<Arc<Model>, MfpError>> = OnceLock::new();
    DEFAULT
        .get_or_init(|| Model::from_bytes(DEFAULT_MODEL_BYTES).map(Arc::new))
        .clone()
        .map_err(|e| model_error("bundled default model (weights/default.safetensors)", e))
}

#[cfg(not(mfp_default_model))]
fn default_model() -> PyResult<Arc<Model>> {
    Err(PyRuntimeError::new_err(
        "no default model is bundled in this build of mfp: weights/default.safetensors did not \
         exist when the package was built. Load a model file with mfp.Model.load(path), or \
         rebuild the package after placing the trained weights at weights/default.safetensors.",
    ))
}

/// A loaded MFP network (Multiple Futures Prediction, Tang & Salakhutdinov 2019).
///
/// Immutable and thread-safe: one model can serve many Python threads at once; every
/// computation releases the GIL. Create one with `Model.load(path)`, `Model.from_bytes(data)`,
/// `Model.default()` or, for tests and examples, `Model.random(config, seed)`.
#[pyclass(module = "mfp", name = "Model", frozen)]
struct PyModel {
    inner: Arc<Model>,
}

impl PyModel {
    fn likelihood(
        &self,
        py: Python<'_>,
        histories: &Bound<'_, PyAny>,
        futures: &Bound<'_, PyAny>,
        neighbors: Option<&Bound<'_, PyAny>>,
        headings: Option<&Bound<'_, PyAny>>,
        context: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Likelihood> {
        let model = &*self.inner;
        let job = Job::parse(
            model,
            histories,
            neighbors,
            headings,
            None,
            Kind::Interactive,
        )?
        .with_context(model, context)?;
        let fut = parse_futures(futures, job.scene.len(), model.fut_steps(), &[])?;
        let l = py
            .detach(|| model.log_likelihood(&job.scene, &fut))
            .map_err(input_error)?;
        check_likelihood(model, &l)?;
        Ok(l)
    }
}

/// As [`Computed::check_finite`] for the likelihoods of the evaluated agents.
fn check_likelihood(model: &Model, l: &Likelihood) -> PyResult<()> {
    l.check_finite().map_err(|e| non_finite_error(model, e))
}

#[pymethods]
impl PyModel {
    /// Load a model file (safetensors with `mfp.config` metadata, see docs/model-format.md).
    ///
    /// Raises FileNotFoundError (or another OSError) if the file cannot be read, and
    /// mfp.ModelError (a ValueError) naming the file if it is not a valid model.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyModel> {
        let bytes = py
            .detach(|| std::fs::read(&path))
            .map_err(|e| io_error(&path, e))?;
        let model = py
            .detach(|| Model::from_bytes(&bytes))
            .map_err(|e| model_error(&format!("model file {}", path.display()), e))?;
        Ok(PyModel {
            inner: Arc::new(model),
        })
    }

    /// Parse a model file held in memory (bytes, bytearray or memoryview).
    ///
    /// Raises mfp.ModelError (a ValueError) if the bytes are not a valid model.
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: &Bound<'_, PyAny>) -> PyResult<PyModel> {
        let owned: Vec<u8>;
        let bytes: &[u8] = if let Ok(b) = data.cast::<PyBytes>() {
            b.as_bytes()
        } else if let Ok(b) = data.cast::<PyByteArray>() {
            owned = b.to_vec();
            &owned
        } else if data.is_instance(&py.import("builtins")?.getattr("memoryview")?)? {
            owned = data.call_method0("tobytes")?.extract()?;
            &owned
        } else {
            return Err(value_error(format!(
                "data: expected bytes, bytearray or memoryview holding a model file, got {}",
                data.get_type().name()?
            )));
        };
        let model = py
            .detach(|| Model::from_bytes(bytes))
            .map_err(|e| model_error("model bytes", e))?;
        Ok(PyModel {
            inner: Arc::new(model),
        })
    }

    /// A model with seeded random weights, for tests, examples and benchmarks.
    ///
    /// `config` is None (the reference NGSIM architecture with K=3) or a dict in the JSON
    /// config format of docs/model-format.md; keys it leaves out take the reference values, so
    /// `{"hist_steps": 8, "fut_steps": 12, "modes": 2}` is enough. Raises ValueError for an
    /// invalid config or one of more than 2**25 weights. Same config and seed, same weights.
    #[staticmethod]
    #[pyo3(signature = (config=None, seed=None))]
    #[pyo3(text_signature = "(config=None, seed=0)")]
    fn random(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyModel> {
        let config = config_from_py(config)?;
        check_random_size(&config)?;
        let seed = match seed {
            None => 0,
            Some(s) => seed_from(Some(s))?,
        };
        let model = py
            .detach(|| Model::random(&config, seed))
            .map_err(|e| value_error(format!("config: {e}")))?;
        Ok(PyModel {
            inner: Arc::new(model),
        })
    }

    /// The default model shipped inside this build (weights/default.safetensors at build
    /// time). Raises RuntimeError if this build bundles none.
    #[staticmethod]
    fn default(py: Python<'_>) -> PyResult<PyModel> {
        let inner = py.detach(default_model)?;
        Ok(PyModel { inner })
    }

    // --- issue 17: shipped models by name and their cards (logic in named.rs) ---
    /// A shipped model by name, e.g. "eth_ucy_hotel" (`mfp.list_models()` lists them): the file
    /// `<name>.safetensors` in $MFP_WEIGHTS, ./weights or the weights/ of the repository this
    /// package was built from, else the copy compiled into this build (every shipped model is:
    /// a wheel installed without the repository has them all). Raises
    /// ValueError for an unknown name (listing the known ones).
    #[staticmethod]
    fn from_name(py: Python<'_>, name: &str) -> PyResult<PyModel> {
        match named::resolve(name)? {
            named::Found::File(path) => PyModel::load(py, path),
            named::Found::Bytes(bytes) => {
                let model = Model::from_bytes(bytes)
                    .map_err(|e| model_error(&format!("shipped model {name:?}"), e))?;
                Ok(PyModel {
                    inner: Arc::new(model),
                })
            }
            named::Found::Default => PyModel::default(py),
        }
    }

    /// The model card (markdown: data, protocol, config, training, licence, scores) of a
    /// shipped model, found by the model's hash in weights/README.md; None for other models.
    #[getter]
    fn card(&self) -> Option<String> {
        named::card(&self.inner)
    }
    // --- end issue 17 ---

    /// The model's configuration as a dict (the JSON format of docs/model-format.md).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        config_dict(py, self.inner.config())
    }
    /// The model's name (from its config).
    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }
    /// SHA-256 of the model file, hex.
    #[getter]
    fn hash(&self) -> &str {
        self.inner.hash()
    }
    /// K, the number of latent modes.
    #[getter]
    fn modes(&self) -> usize {
        self.inner.modes()
    }
    /// Number of history positions per agent the model needs (oldest first, last is "now").
    #[getter]
    fn hist_steps(&self) -> usize {
        self.inner.hist_steps()
    }
    /// Number of predicted future steps T.
    #[getter]
    fn fut_steps(&self) -> usize {
        self.inner.fut_steps()
    }
    /// Seconds between steps.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.config().dt
    }

    /// Predict every agent's mixture of K futures.
    ///
    /// histories: array-like [N, hist_steps, 2] (world frame, oldest first; float32/float64,
    ///     any layout, or nested lists).
    /// neighbors: None (the model's neighbour policy) or N lists of agent indices.
    /// rollout: "interactive" (agents react to each other's predicted positions, the default)
    ///     or "independent".
    /// given: None or {agent_index: array [fut_steps, 2]}: those agents follow their plans and
    ///     the others react (hypothetical rollout; rollout="interactive" only).
    /// headings: None or [N] radians (world frame). May be omitted: models whose
    ///     config["point_of_view"] is "translate" ignore them, and "rotate" models (every
    ///     shipped one) then use each agent's direction of motion (its last displacement
    ///     longer than 1e-3; +x for an agent that has not moved). Give them when a tracker
    ///     measures them (the vehicle models were trained with tracked headings; the pedestrian
    ///     models with headings from motion).
    /// context: None or [N, 3, H, W] raster crops (uint8 or float, raw 0..255, channels R, G, B;
    ///     H x W = the model's context_height x context_width), required by use_context models
    ///     (see `mfp.rasterize`).
    ///
    /// threads: None or 0 = rayon's pool over all cores (RAYON_NUM_THREADS sets its size),
    ///     1 = everything on the calling thread.
    /// dt: None, or the histories' time step in seconds: ValueError unless it is the model's
    ///     `dt` (histories at another rate look like other speeds to the network).
    /// pad: False, or True to accept short histories (a sequence of [h, 2], 1 <= h <=
    ///     hist_steps, lengths may differ): each is lengthened by repeating its oldest
    ///     position, as `mfp-cli replay --pad` does.
    ///
    /// Returns a Prediction. Raises ValueError for malformed input.
    #[pyo3(signature = (histories, neighbors=None, rollout=None, given=None, headings=None, threads=None, context=None, dt=None, pad=false))]
    #[pyo3(
        text_signature = "(self, histories, neighbors=None, rollout='interactive', given=None, headings=None, threads=None, context=None, dt=None, pad=False)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn predict(
        &self,
        py: Python<'_>,
        histories: &Bound<'_, PyAny>,
        neighbors: Option<&Bound<'_, PyAny>>,
        rollout: Option<&Bound<'_, PyAny>>,
        given: Option<&Bound<'_, PyAny>>,
        headings: Option<&Bound<'_, PyAny>>,
        threads: Option<&Bound<'_, PyAny>>,
        context: Option<&Bound<'_, PyAny>>,
        dt: Option<f64>,
        pad: bool,
    ) -> PyResult<PyPrediction> {
        let model = &*self.inner;
        // issue 17: dt= and pad= (named.rs)
        named::check_dt(model, dt)?;
        let padded = pad
            .then(|| named::pad_histories(py, model, histories))
            .transpose()?;
        let histories = padded.as_ref().unwrap_or(histories);
        let kind = parse_rollout(rollout)?;
        let sequential = parse_threads(threads)?;
        let job = Job::parse_prediction(model, histories, neighbors, headings, given, kind)?
            .with_context(model, context)?;
        let computed = py
            .detach(|| job.run(model, sequential).map(Computed::new))
            .map_err(input_error)?;
        computed.check_finite(model)?;
        computed.into_py(py, kind)
    }

    // --- planning (issue 16; the body is in planning.rs) ---
    /// Score candidate plans of agent `ego` by hypothetical rollouts (paper Sec. 3.2): per plan
    /// the ego follows it and everyone else reacts (one interactive rollout per plan, all plans
    /// in parallel, GIL released).
    ///
    /// histories, neighbors, headings, context: the scene, as in `predict`.
    /// ego: index of the planning agent. plans: array-like [P, fut_steps, 2] (world frame).
    /// radius: safety radius (model units, centre to centre). samples, seed: Monte-Carlo draws
    ///     for the expected minimum distance.
    ///
    /// Returns a list (input order) of dicts: `plan`, `rank` (1 = best: lowest `p_within`,
    /// then highest `log_likelihood`), `log_likelihood` (nats: the plan as the ego's own
    /// future), `p_within` (P(some other agent within `radius` at some step) under the model's
    /// joint: a mode per agent, independent steps), `p_within_lower` / `p_within_upper`
    /// (bounds for any joint with the same per-step marginals), `p_within_agent` [N],
    /// `riskiest_agent`, `expected_min_distance` and its `_se`, `mode_posterior` [K] (the
    /// ego's), `prediction` (a Prediction: the others' reactions, the ego fixed). Raises
    /// ValueError naming the argument or the plan at fault.
    #[pyo3(signature = (histories, ego, plans, neighbors=None, headings=None, radius=mfp_core::planning::DEFAULT_RADIUS, samples=mfp_core::planning::DEFAULT_DISTANCE_SAMPLES, seed=0, context=None))]
    #[allow(clippy::too_many_arguments)]
    fn score_plans<'py>(
        &self,
        py: Python<'py>,
        histories: &Bound<'py, PyAny>,
        ego: i64,
        plans: &Bound<'py, PyAny>,
        neighbors: Option<&Bound<'py, PyAny>>,
        headings: Option<&Bound<'py, PyAny>>,
        radius: f64,
        samples: usize,
        seed: u64,
        context: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyList>> {
        let options = mfp_core::planning::PlanOptions {
            radius,
            distance_samples: samples,
            seed,
        };
        planning::score_plans(
            &self.inner,
            py,
            histories,
            ego,
            plans,
            neighbors,
            headings,
            context,
            options,
        )
    }
    // --- end planning ---

    /// Predict many scenes in parallel (rayon, GIL released); returns a list of Prediction.
    ///
    /// Each scene is a dict {"histories": ..., "neighbors": ..., "headings": ..., "given": ...,
    /// "context": ...}
    /// (only "histories" required; same meaning as in `predict`) or just a histories array.
    /// All scenes use `rollout`. Errors name the scene: "scenes[3]: histories: ...".
    #[pyo3(signature = (scenes, rollout=None))]
    #[pyo3(text_signature = "(self, scenes, rollout='interactive')")]
    fn predict_many<'py>(
        &self,
        py: Python<'py>,
        scenes: &Bound<'py, PyAny>,
        rollout: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyList>> {
        let model = &*self.inner;
        let kind = parse_rollout(rollout)?;
        let iter = scenes.try_iter().map_err(|_| {
            value_error("scenes: expected a list of scenes (dicts or histories arrays)")
        })?;
        let mut jobs = Vec::new();
        for (i, scene) in iter.enumerate() {
            let scene = scene?;
            let job = parse_scene(model, &scene, kind)
                .map_err(|e| prefixed(py, e, &format!("scenes[{i}]")))?;
            jobs.push(job);
        }
        let results: Vec<Result<Computed, MfpError>> = py.detach(|| {
            jobs.par_iter()
                .map(|j| j.run(model, false).map(Computed::new))
                .collect()
        });
        let out = PyList::empty(py);
        for (i, r) in results.into_iter().enumerate() {
            let c = r.map_err(|e| prefixed(py, input_error(e), &format!("scenes[{i}]")))?;
            c.check_finite(model)
                .map_err(|e| prefixed(py, e, &format!("scenes[{i}]")))?;
            out.append(c.into_py(py, kind)?)?;
        }
        Ok(out)
    }

    /// Exact trajectory log-likelihood of each agent's true future, [N] float64 (nats):
    /// log sum_k pi_k prod_t N(y_t | mu_kt, Sigma_kt), under the causal teacher-forced rollout.
    ///
    /// futures: array-like [N, fut_steps, 2] (world frame).
    #[pyo3(signature = (histories, futures, neighbors=None, headings=None, context=None))]
    fn log_likelihood<'py>(
        &self,
        py: Python<'py>,
        histories: &Bound<'py, PyAny>,
        futures: &Bound<'py, PyAny>,
        neighbors: Option<&Bound<'py, PyAny>>,
        headings: Option<&Bound<'py, PyAny>>,
        context: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let l = self.likelihood(py, histories, futures, neighbors, headings, context)?;
        let n = l.trajectory.len();
        array(py, &[n], l.trajectory)
    }

    /// Marginal log-density of each agent's future position at each horizon, [N, T] float64
    /// (nats): log sum_k pi_k N(y_t | mu_kt, Sigma_kt). Arguments as in `log_likelihood`.
    #[pyo3(signature = (histories, futures, neighbors=None, headings=None, context=None))]
    fn marginal_log_density<'py>(
        &self,
        py: Python<'py>,
        histories: &Bound<'py, PyAny>,
        futures: &Bound<'py, PyAny>,
        neighbors: Option<&Bound<'py, PyAny>>,
        headings: Option<&Bound<'py, PyAny>>,
        context: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let l = self.likelihood(py, histories, futures, neighbors, headings, context)?;
        let n = l.trajectory.len();
        array(py, &[n, self.inner.fut_steps()], l.marginal)
    }

    /// Posterior over modes given each agent's whole future, [N, K] float64 (rows sum to 1).
    /// Arguments as in `log_likelihood`.
    #[pyo3(signature = (histories, futures, neighbors=None, headings=None, context=None))]
    fn mode_posterior<'py>(
        &self,
        py: Python<'py>,
        histories: &Bound<'py, PyAny>,
        futures: &Bound<'py, PyAny>,
        neighbors: Option<&Bound<'py, PyAny>>,
        headings: Option<&Bound<'py, PyAny>>,
        context: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let l = self.likelihood(py, histories, futures, neighbors, headings, context)?;
        let n = l.trajectory.len();
        array(py, &[n, self.inner.modes()], l.posterior)
    }

    /// Paper Eq. 6: trajectory log-likelihood of the other agents' futures given that the
    /// `given` agents follow their plans, [N] float64 (nats); NaN for the given agents.
    ///
    /// futures: [N, fut_steps, 2]; the rows of given agents are ignored (may be NaN).
    /// given: {agent_index: plan [fut_steps, 2]}.
    #[pyo3(signature = (histories, futures, given, neighbors=None, headings=None, context=None))]
    #[allow(clippy::too_many_arguments)]
    fn conditional_log_likelihood<'py>(
        &self,
        py: Python<'py>,
        histories: &Bound<'py, PyAny>,
        futures: &Bound<'py, PyAny>,
        given: Option<&Bound<'py, PyAny>>,
        neighbors: Option<&Bound<'py, PyAny>>,
        headings: Option<&Bound<'py, PyAny>>,
        context: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let model = &*self.inner;
        let hist = parse_histories(histories, model.hist_steps())?;
        let rows = hist.len();
        let neighbors = parse_neighbors(neighbors, rows)?;
        let headings = parse_headings(headings, rows)?;
        let given = parse_given(given, rows, model.fut_steps(), Kind::Interactive)?;
        let fixed: Vec<usize> = given.iter().map(|(n, _)| *n).collect();
        let mut fut = parse_futures(futures, rows, model.fut_steps(), &fixed)?;
        for (n, plan) in &given {
            fut[*n] = plan.clone();
        }
        let mut scene = build_scene(model, &hist, neighbors, headings)?;
        if let Some(c) = parse_context(context, model, rows)? {
            scene = scene.with_contexts(c);
        }
        let l = py
            .detach(|| model.conditional_log_likelihood(&scene, &given, &fut))
            .map_err(input_error)?;
        check_likelihood(model, &l)?;
        array(py, &[rows], l.trajectory)
    }

    // ---- travel (issue 16): pickled as its model file, copied as itself ----

    /// Pickle support: the model is rebuilt from its model file (`Model.from_bytes`), so it
    /// travels to multiprocessing, DataLoader and Ray workers with the same hash.
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let from_bytes = py.get_type::<PyModel>().getattr("from_bytes")?;
        Ok((from_bytes, (PyBytes::new(py, self.inner.to_bytes()),)))
    }
    /// Models are immutable: a copy is the model itself.
    fn __copy__(slf: Py<Self>) -> Py<Self> {
        slf
    }
    fn __deepcopy__(slf: Py<Self>, _memo: &Bound<'_, PyAny>) -> Py<Self> {
        slf
    }

    fn __repr__(&self) -> String {
        let m = &self.inner;
        format!(
            "Model(name={:?}, modes={}, hist_steps={}, fut_steps={}, dt={}, hash='{}…')",
            m.name(),
            m.modes(),
            m.hist_steps(),
            m.fut_steps(),
            m.config().dt,
            &m.hash()[..m.hash().len().min(12)]
        )
    }
}

const SCENE_KEYS: [&str; 5] = ["histories", "neighbors", "headings", "given", "context"];

fn parse_scene(model: &Model, scene: &Bound<'_, PyAny>, kind: Kind) -> PyResult<Job> {
    let Ok(dict) = scene.cast::<PyDict>() else {
        return Job::parse_prediction(model, scene, None, None, None, kind)?
            .with_context(model, None);
    };
    for key in dict.keys() {
        let k: Option<String> = key.extract().ok();
        if !k.as_deref().is_some_and(|k| SCENE_KEYS.contains(&k)) {
            return Err(value_error(format!(
                "unknown scene key {} (expected {})",
                key.repr()?,
                SCENE_KEYS.join(", ")
            )));
        }
    }
    let get = |k: &str| -> PyResult<Option<Bound<'_, PyAny>>> {
        Ok(dict.get_item(k)?.filter(|v| !v.is_none()))
    };
    let histories = get("histories")?
        .ok_or_else(|| value_error("histories: a scene dict needs a \"histories\" entry"))?;
    let neighbors = get("neighbors")?;
    let headings = get("headings")?;
    let given = get("given")?;
    let context = get("context")?;
    Job::parse_prediction(
        model,
        &histories,
        neighbors.as_ref(),
        headings.as_ref(),
        given.as_ref(),
        kind,
    )?
    .with_context(model, context.as_ref())
}

/// Bytes of a model file with seeded random weights (see `Model.random` for `config`), e.g.
/// to write a model file for `Model.load` in tests.
#[pyfunction]
#[pyo3(signature = (config=None, seed=None))]
#[pyo3(text_signature = "(config=None, seed=0)")]
fn random_model_bytes<'py>(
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

/// Largest `rasterize` result: 2**31 bytes (2 GiB), e.g. 54,000 reference 660 x 60 crops.
const MAX_RASTER_BYTES: usize = 1 << 31;
/// Largest crop, pixels (the core's limit of `RasterConfig`).
const MAX_CROP_PIXELS: usize = 1 << 24;

/// Agent-centred raster-context crops for `use_context` models, drawn as the reference NGSIM
/// pipeline does (see docs/context.md): [N, 3, height, width] uint8, channels R (neighbours'
/// histories), G (the agent's own history), B (the map).
///
/// histories: [N, T, 2] world-frame histories (any T >= 1), oldest first.
/// lanes: None or a list of polylines [M_i, 2] (world frame), drawn `lane_width` px thick.
/// occupancy: None or a grey image [rows, cols] (uint8, or float 0..255): pixel (r, c) covers
///     the world point map_origin + map_resolution * (c, r); sampled nearest-neighbour.
/// height, width: crop size in pixels (a model's context_height, context_width); at most
///     2**24 pixels per crop and 2**31 bytes in all.
/// resolution: metres per crop pixel (reference: 0.1524, i.e. 0.5 ft).
/// neighbors: None (every other agent) or N lists of agent indices drawn in red.
/// headings: None or [N] radians, used with heading_up.
/// heading_up: turn each crop so the agent's heading points down the rows (reference: world
///     axes, +y down the rows).
/// NaN and inf are refused everywhere.
#[pyfunction]
#[pyo3(signature = (histories, lanes=None, occupancy=None, map_origin=None, map_resolution=None, height=None, width=None, resolution=0.1524, neighbors=None, headings=None, heading_up=false, lane_width=1.0))]
#[pyo3(
    text_signature = "(histories, lanes=None, occupancy=None, map_origin=None, map_resolution=None, height=660, width=60, resolution=0.1524, neighbors=None, headings=None, heading_up=False, lane_width=1.0)"
)]
#[allow(clippy::too_many_arguments)]
fn rasterize<'py>(
    py: Python<'py>,
    histories: &Bound<'py, PyAny>,
    lanes: Option<&Bound<'py, PyAny>>,
    occupancy: Option<&Bound<'py, PyAny>>,
    map_origin: Option<&Bound<'py, PyAny>>,
    map_resolution: Option<f64>,
    height: Option<&Bound<'py, PyAny>>,
    width: Option<&Bound<'py, PyAny>>,
    resolution: f64,
    neighbors: Option<&Bound<'py, PyAny>>,
    headings: Option<&Bound<'py, PyAny>>,
    heading_up: bool,
    lane_width: f64,
) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
    use mfp_core::raster::{rasterize_scene, MapLayer, Orientation, RasterConfig};
    let height = input::parse_size(height, "height", 660)?;
    let width = input::parse_size(width, "width", 60)?;
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(value_error(format!(
            "resolution: expected a positive number of metres per pixel, got {resolution}"
        )));
    }
    if !(lane_width.is_finite() && lane_width >= 0.0) {
        return Err(value_error(format!(
            "lane_width: expected a finite number of pixels >= 0, got {lane_width}"
        )));
    }
    let paths = input::parse_raster_histories(histories)?;
    let n = paths.len();
    let plane = height
        .checked_mul(width)
        .filter(|&p| p <= MAX_CROP_PIXELS)
        .ok_or_else(|| {
            value_error(format!(
                "height, width: a crop of {height} x {width} pixels exceeds the limit of \
                 {MAX_CROP_PIXELS} pixels"
            ))
        })?;
    let total = plane
        .checked_mul(3 * n)
        .filter(|&b| b <= MAX_RASTER_BYTES)
        .ok_or_else(|| {
            value_error(format!(
                "histories: {n} crops of 3 x {height} x {width} exceed the limit of \
                 {MAX_RASTER_BYTES} bytes per call; rasterize fewer agents at a time"
            ))
        })?;
    let agents: Vec<mfp_core::Agent> = paths.iter().map(|p| mfp_core::Agent::new(p)).collect();
    let mut scene = mfp_core::Scene::new(agents);
    if let Some(hs) = parse_headings(headings, n)? {
        for (a, hd) in scene.agents.iter_mut().zip(hs) {
            a.heading = Some(hd);
        }
    }
    match parse_neighbors(neighbors, n)? {
        Some(l) => scene = scene.with_neighbors(l),
        None if n.saturating_mul(n - 1) > input::MAX_EDGES => {
            return Err(value_error(format!(
                "neighbors: {n} agents that all see each other exceed the limit of {} \
                 neighbour edges; pass sparser `neighbors` lists",
                input::MAX_EDGES
            )))
        }
        None => {}
    }
    let polylines: Option<Vec<Vec<[f64; 2]>>> = match lanes {
        None => None,
        Some(obj) => {
            if obj.is_instance_of::<pyo3::types::PyString>() || obj.is_instance_of::<PyBytes>() {
                return Err(value_error(
                    "lanes: expected a list of [M, 2] polylines, got a string",
                ));
            }
            let items: Vec<Bound<'_, PyAny>> = obj
                .try_iter()
                .map_err(|_| value_error("lanes: expected a list of [M, 2] polylines"))?
                .collect::<PyResult<_>>()?;
            let mut out = Vec::with_capacity(items.len());
            for (i, it) in items.iter().enumerate() {
                let name = format!("lanes[{i}]");
                let a = input::float_array(it, &name, "[M, 2]")?;
                if a.ndim() != 2 || a.shape()[1] != 2 {
                    return Err(value_error(format!(
                        "{name}: expected a polyline of shape [M, 2], got shape {}",
                        input::shape_str(a.shape())
                    )));
                }
                if let Some(k) = a.iter().position(|v| !v.is_finite()) {
                    return Err(value_error(format!(
                        "{name}: point {} is not finite; NaN and inf are refused",
                        k / 2
                    )));
                }
                out.push((0..a.shape()[0]).map(|k| [a[[k, 0]], a[[k, 1]]]).collect());
            }
            Some(out)
        }
    };
    let grid: Option<(Vec<u8>, usize, usize)> = match occupancy {
        None => None,
        Some(obj) => {
            let a = input::float_array(obj, "occupancy", "[rows, cols]")?;
            if a.ndim() != 2 {
                return Err(value_error(format!(
                    "occupancy: expected a grey image of shape [rows, cols], got shape {}",
                    input::shape_str(a.shape())
                )));
            }
            let (r, c) = (a.shape()[0], a.shape()[1]);
            if let Some(k) = a.iter().position(|v| !v.is_finite()) {
                return Err(value_error(format!(
                    "occupancy: pixel ({}, {}) is not finite; NaN and inf are refused",
                    k / c,
                    k % c
                )));
            }
            let px = a
                .iter()
                .map(|v| v.clamp(0.0, 255.0).round() as u8)
                .collect();
            Some((px, r, c))
        }
    };
    let map = match (&polylines, &grid) {
        (Some(_), Some(_)) => {
            return Err(value_error(
                "lanes, occupancy: give either lanes or occupancy, not both",
            ))
        }
        (Some(l), None) => MapLayer::Lanes {
            polylines: l,
            width_px: lane_width,
        },
        (None, Some((img, r, c))) => {
            let (Some(origin), Some(res)) = (map_origin, map_resolution) else {
                return Err(value_error(
                    "occupancy: map_origin=(x, y) and map_resolution (metres per pixel) are required",
                ));
            };
            let o = input::float_array(origin, "map_origin", "(x, y)")?;
            let origin = match o.as_slice() {
                Some(&[x, y]) if o.ndim() == 1 && x.is_finite() && y.is_finite() => [x, y],
                _ => {
                    return Err(value_error(format!(
                        "map_origin: expected a finite (x, y) pair, got {}",
                        origin
                            .repr()
                            .map(|r| r.to_string())
                            .unwrap_or_else(|_| "?".to_string())
                    )))
                }
            };
            if !(res.is_finite() && res > 0.0) {
                return Err(value_error(format!(
                    "map_resolution: expected a positive number of metres per pixel, got {res}"
                )));
            }
            MapLayer::Occupancy {
                image: img,
                height: *r,
                width: *c,
                origin,
                resolution: res,
            }
        }
        (None, None) => MapLayer::None,
    };
    let mut cfg = RasterConfig::reference(height, width);
    cfg.resolution = resolution;
    if heading_up {
        cfg.orientation = Orientation::Heading;
    }
    let nbrs = scene
        .neighbor_lists(&mfp_core::NeighborPolicy::All)
        .map_err(input_error)?;
    let mut out = vec![0u8; total];
    let crops = rasterize_scene(&cfg, &map, &scene, &nbrs).map_err(|e| match e {
        MfpError::Agent { reason, .. } => value_error(reason),
        other => value_error(other.to_string()),
    })?;
    for (a, rgb) in crops.iter().enumerate() {
        for (p, px) in rgb.chunks_exact(3).enumerate() {
            for c in 0..3 {
                out[(a * 3 + c) * plane + p] = px[c];
            }
        }
    }
    array(py, &[n, 3, height, width], out)
}

/// Whether this build bundles a default model (`Model.default()` works).
#[pyfunction]
fn has_default_model() -> bool {
    cfg!(mfp_default_model)
}

/// The names `Model.from_name` accepts (shipped models found on disk or compiled into this
/// build), sorted.
#[pyfunction]
fn list_models() -> Vec<String> {
    named::list_models()
}

/// The model file compiled into this build under a shipped name, else None (for tests: a
/// wheel without the repository serves `Model.from_name` from these).
#[pyfunction]
fn _embedded_model<'py>(py: Python<'py>, name: &str) -> Option<Bound<'py, PyBytes>> {
    named::embedded_bytes(name).map(|b| PyBytes::new(py, b))
}

/// Native part of the `mfp` package (Multiple Futures Prediction inference).
#[pymodule]
fn _mfp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModel>()?;
    m.add_class::<PyPrediction>()?;
    m.add("ModelError", m.py().get_type::<ModelError>())?;
    m.add_function(wrap_pyfunction!(random_model_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(has_default_model, m)?)?;
    m.add_function(wrap_pyfunction!(list_models, m)?)?;
    m.add_function(wrap_pyfunction!(_embedded_model, m)?)?;
    m.add_function(wrap_pyfunction!(rasterize, m)?)?;
    m.add_function(wrap_pyfunction!(replay::replay, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("CORE_VERSION", mfp_core::VERSION)?;
    Ok(())
}
