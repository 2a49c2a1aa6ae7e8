//! `mfp.Model`: loading, configuration, prediction, planning and likelihoods. Each method
//! converts its arguments (`input`), runs the core with the GIL released, checks the result
//! is finite (`finite`) and converts it back (`prediction`, `output`).

use std::path::PathBuf;
use std::sync::Arc;

use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyList};
use rayon::prelude::*;

use mfp_core::{Likelihood, MfpError, Model, WeightPrecision};

use crate::bundled::default_model;
use crate::config::config_dict;
use crate::errors::{input_error, io_error, model_error, prefixed, value_error};
use crate::finite::{check_likelihood, check_prediction};
use crate::input::{
    build_scene, parse_context, parse_futures, parse_given, parse_headings, parse_histories,
    parse_neighbors, parse_rollout, Kind,
};
use crate::job::{parse_scene, Job};
use crate::memory::{with_memory, PySceneMemory};
use crate::output::array;
use crate::prediction::{Computed, PyPrediction};
use crate::random::random_args;
use crate::threads::{parse_threads, Threads};
use crate::{named, planning};

/// A loaded MFP network (Multiple Futures Prediction, Tang & Salakhutdinov 2019).
///
/// Immutable and thread-safe: one model can serve many Python threads at once; every
/// computation releases the GIL. Create one with `Model.load(path)`, `Model.from_bytes(data)`,
/// `Model.default()` or, for tests and examples, `Model.random(config, seed)`.
#[pyclass(module = "mfp", name = "Model", frozen)]
pub struct PyModel {
    pub inner: Arc<Model>,
}

impl PyModel {
    #[allow(clippy::too_many_arguments)]
    fn likelihood(
        &self,
        py: Python<'_>,
        histories: &Bound<'_, PyAny>,
        futures: &Bound<'_, PyAny>,
        neighbors: Option<&Bound<'_, PyAny>>,
        headings: Option<&Bound<'_, PyAny>>,
        context: Option<&Bound<'_, PyAny>>,
        memory: Option<PyRef<'_, PySceneMemory>>,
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
        .with_context(model, context)?
        .with_memory(memory);
        let fut = parse_futures(futures, job.scene.len(), model.fut_steps(), &[])?;
        let l = py
            .detach(|| model.log_likelihood(&job.scene, &fut))
            .map_err(input_error)?;
        check_likelihood(model, &l)?;
        Ok(l)
    }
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
        let (config, seed) = random_args(config, seed)?;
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
    ///     1 = everything on the calling thread, N >= 2 (at most 1024) = a pool of N threads
    ///     (started on first use, shared by every call asking for N). The numbers are the same
    ///     for every count.
    /// dt: None, or the histories' time step in seconds: ValueError unless it is the model's
    ///     `dt` (histories at another rate look like other speeds to the network).
    /// pad: False, or True to accept short histories (a sequence of [h, 2], 1 <= h <=
    ///     hist_steps, lengths may differ): each is lengthened by repeating its oldest
    ///     position, as `mfp-cli replay --pad` does.
    /// memory: None, or the `mfp.SceneMemory` of the place, read by models with the scene_flow
    ///     prior (each agent's path turns toward what the memory saw move there; without one
    ///     such a model predicts from constant velocity). ValueError for other models.
    ///
    /// Returns a Prediction. Raises ValueError for malformed input.
    #[pyo3(signature = (histories, neighbors=None, rollout=None, given=None, headings=None, threads=None, context=None, dt=None, pad=false, memory=None))]
    #[pyo3(
        text_signature = "(self, histories, neighbors=None, rollout='interactive', given=None, headings=None, threads=None, context=None, dt=None, pad=False, memory=None)"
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
        memory: Option<PyRef<'_, PySceneMemory>>,
    ) -> PyResult<PyPrediction> {
        let model = &*self.inner;
        // issue 17: dt= and pad= (named.rs)
        named::check_dt(model, dt)?;
        let padded = pad
            .then(|| named::pad_histories(py, model, histories))
            .transpose()?;
        let histories = padded.as_ref().unwrap_or(histories);
        let kind = parse_rollout(rollout)?;
        let threads = parse_threads(threads)?;
        let job = Job::parse_prediction(model, histories, neighbors, headings, given, kind)?
            .with_context(model, context)?
            .with_memory(memory);
        let computed = py
            .detach(|| job.run(model, &threads).map(Computed::new))
            .map_err(input_error)?;
        check_prediction(&computed, model)?;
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
    /// joint with independent steps: a mode per agent), `p_within_lower` / `p_within_upper`
    /// (bounds for any joint with the same per-step marginals), `p_within_agent` [N],
    /// `riskiest_agent`, `expected_min_distance` and its `_se`, `p_within_sampled` and its `_se`
    /// (the same probability from those draws, whole paths as the model's joint has them, steps
    /// correlated by its time correlation), `mode_posterior` [K] (the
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
    /// "context": ..., "memory": ...}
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
                .map(|j| j.run(model, &Threads::Global).map(Computed::new))
                .collect()
        });
        let out = PyList::empty(py);
        for (i, r) in results.into_iter().enumerate() {
            let c = r.map_err(|e| prefixed(py, input_error(e), &format!("scenes[{i}]")))?;
            check_prediction(&c, model).map_err(|e| prefixed(py, e, &format!("scenes[{i}]")))?;
            out.append(c.into_py(py, kind)?)?;
        }
        Ok(out)
    }

    /// Exact trajectory log-likelihood of each agent's true future, [N] float64 (nats):
    /// log sum_k pi_k prod_t N(y_t | mu_kt, Sigma_kt), under the causal teacher-forced rollout.
    ///
    /// futures: array-like [N, fut_steps, 2] (world frame).
    #[pyo3(signature = (histories, futures, neighbors=None, headings=None, context=None, memory=None))]
    #[allow(clippy::too_many_arguments)]
    fn log_likelihood<'py>(
        &self,
        py: Python<'py>,
        histories: &Bound<'py, PyAny>,
        futures: &Bound<'py, PyAny>,
        neighbors: Option<&Bound<'py, PyAny>>,
        headings: Option<&Bound<'py, PyAny>>,
        context: Option<&Bound<'py, PyAny>>,
        memory: Option<PyRef<'py, PySceneMemory>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let l = self.likelihood(py, histories, futures, neighbors, headings, context, memory)?;
        let n = l.trajectory.len();
        array(py, &[n], l.trajectory)
    }

    /// Marginal log-density of each agent's future position at each horizon, [N, T] float64
    /// (nats): log sum_k pi_k N(y_t | mu_kt, Sigma_kt). Arguments as in `log_likelihood`.
    #[pyo3(signature = (histories, futures, neighbors=None, headings=None, context=None, memory=None))]
    #[allow(clippy::too_many_arguments)]
    fn marginal_log_density<'py>(
        &self,
        py: Python<'py>,
        histories: &Bound<'py, PyAny>,
        futures: &Bound<'py, PyAny>,
        neighbors: Option<&Bound<'py, PyAny>>,
        headings: Option<&Bound<'py, PyAny>>,
        context: Option<&Bound<'py, PyAny>>,
        memory: Option<PyRef<'py, PySceneMemory>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let l = self.likelihood(py, histories, futures, neighbors, headings, context, memory)?;
        let n = l.trajectory.len();
        array(py, &[n, self.inner.fut_steps()], l.marginal)
    }

    /// Posterior over modes given each agent's whole future, [N, K] float64 (rows sum to 1).
    /// Arguments as in `log_likelihood`.
    #[pyo3(signature = (histories, futures, neighbors=None, headings=None, context=None, memory=None))]
    #[allow(clippy::too_many_arguments)]
    fn mode_posterior<'py>(
        &self,
        py: Python<'py>,
        histories: &Bound<'py, PyAny>,
        futures: &Bound<'py, PyAny>,
        neighbors: Option<&Bound<'py, PyAny>>,
        headings: Option<&Bound<'py, PyAny>>,
        context: Option<&Bound<'py, PyAny>>,
        memory: Option<PyRef<'py, PySceneMemory>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let l = self.likelihood(py, histories, futures, neighbors, headings, context, memory)?;
        let n = l.trajectory.len();
        array(py, &[n, self.inner.modes()], l.posterior)
    }

    /// Paper Eq. 6: trajectory log-likelihood of the other agents' futures given that the
    /// `given` agents follow their plans, [N] float64 (nats); NaN for the given agents.
    ///
    /// futures: [N, fut_steps, 2]; the rows of given agents are ignored (may be NaN).
    /// given: {agent_index: plan [fut_steps, 2]}.
    #[pyo3(signature = (histories, futures, given, neighbors=None, headings=None, context=None, memory=None))]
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
        memory: Option<PyRef<'py, PySceneMemory>>,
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
        let scene = with_memory(scene, memory);
        let l = py
            .detach(|| model.conditional_log_likelihood(&scene, &given, &fut))
            .map_err(input_error)?;
        check_likelihood(model, &l)?;
        array(py, &[rows], l.trajectory)
    }

    // ---- travel (issue 16): pickled as its model file, copied as itself ----

    /// Pickle support: the model is rebuilt from its model file (`Model.from_bytes`), so it
    /// travels to multiprocessing, DataLoader and Ray workers with the same hash; a model with
    /// 16-bit weights is rebuilt from the file and converted again (`Model._restore`).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let file = PyBytes::new(py, self.inner.to_bytes());
        let ty = py.get_type::<PyModel>();
        Ok(match self.inner.weight_precision() {
            WeightPrecision::F32 => (
                ty.getattr("from_bytes")?,
                (file,).into_pyobject(py)?.into_any(),
            ),
            p => (
                ty.getattr("_restore")?,
                (file, precision_name(p)).into_pyobject(py)?.into_any(),
            ),
        })
    }

    /// `Model.from_bytes(data).with_weight_precision(precision)`, for unpickling.
    #[staticmethod]
    fn _restore(py: Python<'_>, data: &Bound<'_, PyAny>, precision: &str) -> PyResult<PyModel> {
        Self::from_bytes(py, data)?.with_weight_precision(py, precision)
    }

    // ---- opt-in 16-bit weight storage (issue 15) ----

    /// This model with its weight matrices stored as `"f16"` or `"bf16"` (f32 arithmetic;
    /// about half the weight bytes each product reads) or `"f32"`. A new model; this one is
    /// unchanged. f16 moves the shipped models' means by under 1e-3 m (docs/model-format.md).
    fn with_weight_precision(&self, py: Python<'_>, precision: &str) -> PyResult<PyModel> {
        let p: WeightPrecision = precision
            .parse()
            .map_err(|e: String| value_error(format!("precision: {e}")))?;
        let model = (*self.inner).clone();
        let converted = py
            .detach(|| model.with_weight_precision(p))
            .map_err(|e| model_error(&format!("model {:?}", self.inner.name()), e))?;
        Ok(PyModel {
            inner: Arc::new(converted),
        })
    }

    /// How the weight matrices are stored: `"f32"` (as loaded), `"f16"` or `"bf16"`.
    #[getter]
    fn weight_precision(&self) -> &'static str {
        precision_name(self.inner.weight_precision())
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

/// The name `with_weight_precision` takes for a precision.
fn precision_name(p: WeightPrecision) -> &'static str {
    match p {
        WeightPrecision::F32 => "f32",
        WeightPrecision::F16 => "f16",
        WeightPrecision::Bf16 => "bf16",
    }
}
