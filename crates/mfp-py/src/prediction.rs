//! `mfp.Prediction`: a mixture of K Gaussian futures per agent, its arrays, sampling and
//! highest-density-region levels.

use numpy::PyArrayDyn;
use pyo3::prelude::*;

use mfp_core::Prediction;

use crate::errors::value_error;
use crate::input::{self, seed_from, Kind};
use crate::output::{array, frozen_array};

/// Largest number of positions `Prediction.sample` returns in one call (2**27 points, 2 GiB).
const MAX_SAMPLE_POINTS: usize = 1 << 27;

/// Everything a prediction returns, computed off the GIL.
pub struct Computed {
    pub pred: Prediction,
    pub mode_probs: Vec<f64>,
    pub means: Vec<f64>,
    pub covs: Vec<f64>,
    pub fixed: Vec<bool>,
}

impl Computed {
    pub fn new(pred: Prediction) -> Self {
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

    pub fn into_py(self, py: Python<'_>, kind: Kind) -> PyResult<PyPrediction> {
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
pub struct PyPrediction {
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
    /// Per draw and agent a mode is drawn from `mode_probs`, then that mode's path: Gaussian
    /// noise at every step, independent across steps or, with the model's `time_correlation`,
    /// correlated as it says; fixed agents always follow their plan. `seed=None` draws a seed from the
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
