//! What a rollout returns: per agent a mixture over K modes of per-step Gaussians, in the world
//! frame on the outside and kept in each agent's local frame inside, plus the exact probability
//! computations over it (f64, log-space).

use std::sync::Arc;

use nalgebra::{Matrix2, Vector2};
#[cfg(feature = "sampling")]
use rand::{Rng, SeedableRng};
#[cfg(feature = "sampling")]
use rand_chacha::ChaCha8Rng;
#[cfg(feature = "sampling")]
use rand_distr::StandardNormal;

use crate::error::{MfpError, Result};
use crate::gaussian::{log_sum_exp, LocalGaussian};
use crate::pov::Frame;
use crate::time_correlation::TimeCorrelation;

/// A mixture of K Gaussian paths per agent.
#[derive(Debug, Clone, Default)]
pub struct Prediction {
    pub(crate) n_agents: usize,
    pub(crate) modes: usize,
    pub(crate) fut_steps: usize,
    /// `[N, K]` natural logs of the mode probabilities.
    pub(crate) log_mode_probs: Vec<f64>,
    /// `[N, K, T]`.
    pub(crate) gaussians: Vec<LocalGaussian>,
    pub(crate) frames: Vec<Frame>,
    /// Agents whose future was fixed to a plan (hypothetical rollout): world-frame plan.
    pub(crate) plans: Vec<Option<Vec<Vector2<f64>>>>,
    /// `[K, T, N, 5]` raw output-layer values, for parity checks against the reference.
    pub(crate) raw: Vec<f32>,
    /// `[K, T, N, dec_nbr_enc_size]` position features of step-wise rollouts.
    pub(crate) pos_enc: Option<Vec<f32>>,
    /// The model's correlation across the horizon (None: independent steps).
    pub(crate) time_corr: Option<Arc<TimeCorrelation>>,
}

/// Likelihoods of given futures under a prediction, in nats.
#[derive(Debug, Clone, PartialEq)]
pub struct Likelihood {
    /// `[N]`: log Σ_k π_k Π_t N(y_t | μ_kt, Σ_kt), the exact trajectory log-likelihood (with a
    /// `time_correlation`, the correlated path density in place of the product).
    pub trajectory: Vec<f64>,
    /// `[N, T]`: log Σ_k π_k N(y_t | μ_kt, Σ_kt), the marginal density at each horizon
    /// (the reference's per-step test metric).
    pub marginal: Vec<f64>,
    /// `[N, K]`: posterior over modes given the whole future.
    pub posterior: Vec<f64>,
    /// `[N]`: false for agents whose future was fixed (their entries are NaN).
    pub evaluated: Vec<bool>,
}

impl Likelihood {
    /// [`MfpError::NonFiniteResult`] for the first evaluated agent with a non-finite
    /// trajectory log-likelihood, marginal log-density or mode posterior.
    pub fn check_finite(&self) -> Result<()> {
        let n_a = self.trajectory.len().max(1);
        let (t_n, k_n) = (self.marginal.len() / n_a, self.posterior.len() / n_a);
        let bad = |v: &[f64]| v.iter().position(|x| !x.is_finite());
        for (n, _) in self.evaluated.iter().enumerate().filter(|(_, e)| **e) {
            let what = if !self.trajectory[n].is_finite() {
                Some("trajectory log-likelihood".to_string())
            } else if let Some(t) = bad(&self.marginal[n * t_n..(n + 1) * t_n]) {
                Some(format!("marginal log-density at step {t}"))
            } else {
                bad(&self.posterior[n * k_n..(n + 1) * k_n]).map(|_| "mode posterior".to_string())
            };
            if let Some(what) = what {
                return Err(MfpError::NonFiniteResult { agent: n, what });
            }
        }
        Ok(())
    }
}

impl Prediction {
    pub fn n_agents(&self) -> usize {
        self.n_agents
    }
    pub fn modes(&self) -> usize {
        self.modes
    }
    pub fn fut_steps(&self) -> usize {
        self.fut_steps
    }
    /// [`MfpError::NonFiniteResult`] if any mode probability, then any mean, then any
    /// covariance is not finite (the first in agent, mode, step order): never a result to
    /// hand out.
    pub fn check_finite(&self) -> Result<()> {
        let fail = |n: usize, what: &str, k: usize, t: Option<usize>| {
            let step = t.map(|t| format!(", step {t}")).unwrap_or_default();
            Err(MfpError::NonFiniteResult {
                agent: n,
                what: format!("{what} of mode {k}{step}"),
            })
        };
        let (n_a, k_n, t_n) = (self.n_agents, self.modes, self.fut_steps);
        let cells = || (0..n_a).flat_map(move |n| (0..k_n).map(move |k| (n, k)));
        if let Some((n, k)) = cells().find(|&(n, k)| !self.mode_prob(n, k).is_finite()) {
            return fail(n, "mode probability", k, None);
        }
        let steps = || cells().flat_map(move |(n, k)| (0..t_n).map(move |t| (n, k, t)));
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if let Some((n, k, t)) = steps().find(|&(n, k, t)| !finite(self.mean(n, k, t).as_slice())) {
            return fail(n, "mean", k, Some(t));
        }
        if let Some((n, k, t)) = steps().find(|&(n, k, t)| !finite(self.cov(n, k, t).as_slice())) {
            return fail(n, "covariance", k, Some(t));
        }
        Ok(())
    }

    /// Probability of mode k for agent n.
    pub fn mode_prob(&self, n: usize, k: usize) -> f64 {
        self.log_mode_probs[n * self.modes + k].exp()
    }
    pub fn log_mode_probs(&self, n: usize) -> &[f64] {
        &self.log_mode_probs[n * self.modes..(n + 1) * self.modes]
    }
    /// Whether agent n's future was fixed to a plan.
    pub fn is_fixed(&self, n: usize) -> bool {
        self.plans[n].is_some()
    }
    pub fn frame(&self, n: usize) -> &Frame {
        &self.frames[n]
    }
    /// The step-t Gaussian of agent n in mode k, in n's point of view.
    pub fn local(&self, n: usize, k: usize, t: usize) -> &LocalGaussian {
        &self.gaussians[(n * self.modes + k) * self.fut_steps + t]
    }
    /// World-frame mean; a fixed agent's plan.
    pub fn mean(&self, n: usize, k: usize, t: usize) -> Vector2<f64> {
        match &self.plans[n] {
            Some(plan) => plan[t],
            None => self.frames[n].to_world(self.local(n, k, t).mean),
        }
    }
    /// World-frame covariance; zero for a fixed agent.
    pub fn cov(&self, n: usize, k: usize, t: usize) -> Matrix2<f64> {
        match &self.plans[n] {
            Some(_) => Matrix2::zeros(),
            None => self.frames[n].cov_to_world(&self.local(n, k, t).covariance()),
        }
    }
    /// Raw output values `[K, T, N, 5]` before exp/tanh.
    pub fn raw(&self) -> &[f32] {
        &self.raw
    }
    /// Position features `[K, T, N, dec_nbr_enc_size]` of a step-wise rollout.
    pub fn pos_enc(&self) -> Option<&[f32]> {
        self.pos_enc.as_deref()
    }

    /// The model's correlation across the horizon, if it has one.
    pub fn time_correlation(&self) -> Option<&TimeCorrelation> {
        self.time_corr.as_deref()
    }

    /// Per mode the path log-density of agent n's world-frame future `[T]`, and `[K, T]` the
    /// per-step marginal log-densities. With a time correlation the path density is
    /// `Σ_t ln N(μ_t, Σ_t)` at the mean `− ½ Σ_axis eᵀ R⁻¹ e − ln|R|` over the whitened errors e,
    /// which is the plain sum of the per-step densities when R = I.
    fn mode_log_liks(&self, n: usize, future: &[[f64; 2]]) -> (Vec<f64>, Vec<f64>) {
        let (k_n, t_n) = (self.modes, self.fut_steps);
        let frame = &self.frames[n];
        let local: Vec<Vector2<f64>> = future
            .iter()
            .take(t_n)
            .map(|y| frame.to_local(Vector2::new(y[0], y[1])))
            .collect();
        let mut per_step = vec![0.0; k_n * t_n];
        for k in 0..k_n {
            for (t, y) in local.iter().enumerate() {
                per_step[k * t_n + t] = self.local(n, k, t).log_density(*y);
            }
        }
        let sums = match &self.time_corr {
            None => (0..k_n)
                .map(|k| per_step[k * t_n..(k + 1) * t_n].iter().sum())
                .collect(),
            Some(tc) => {
                let (mut e, mut buf) = (Vec::with_capacity(t_n), Vec::with_capacity(t_n));
                (0..k_n)
                    .map(|k| {
                        e.clear();
                        let mut norm = 0.0;
                        for (t, y) in local.iter().enumerate() {
                            let g = self.local(n, k, t);
                            e.push(g.whiten(*y));
                            norm += g.log_norm();
                        }
                        norm - 0.5 * tc.quad_form(&e, &mut buf) - tc.log_det()
                    })
                    .collect()
            }
        };
        (sums, per_step)
    }

    /// Per mode k the path log-density (nats) of agent n's world-frame `future` `[T]` given the
    /// mode: the independent steps' sum, or the correlated path's with a time correlation.
    pub fn mode_path_log_densities(&self, n: usize, future: &[[f64; 2]]) -> Vec<f64> {
        self.mode_log_liks(n, future).0
    }

    /// Exact likelihoods of `futures` (`[N][T]` world positions). The caller checks shapes.
    pub fn likelihood(&self, futures: &[Vec<[f64; 2]>]) -> Likelihood {
        let (n_a, k_n, t_n) = (self.n_agents, self.modes, self.fut_steps);
        let mut out = Likelihood {
            trajectory: vec![f64::NAN; n_a],
            marginal: vec![f64::NAN; n_a * t_n],
            posterior: vec![f64::NAN; n_a * k_n],
            evaluated: vec![false; n_a],
        };
        let mut buf = vec![0.0; k_n];
        for (n, fut) in futures.iter().enumerate().take(n_a) {
            if self.is_fixed(n) {
                continue;
            }
            let (sums, per_step) = self.mode_log_liks(n, fut);
            let lp = self.log_mode_probs(n);
            for k in 0..k_n {
                buf[k] = lp[k] + sums[k];
            }
            let total = log_sum_exp(&buf);
            out.trajectory[n] = total;
            for k in 0..k_n {
                out.posterior[n * k_n + k] = (buf[k] - total).exp();
            }
            for t in 0..t_n {
                for k in 0..k_n {
                    buf[k] = lp[k] + per_step[k * t_n + t];
                }
                out.marginal[n * t_n + t] = log_sum_exp(&buf);
            }
            out.evaluated[n] = true;
        }
        out
    }

    /// `num` joint samples `[num][N][T]` (world frame): per draw and agent a mode from its
    /// mode probabilities, then that mode's path ([`sample_path`](Self::sample_path)).
    /// Deterministic in `seed`.
    #[cfg(feature = "sampling")]
    pub fn sample(&self, num: usize, seed: u64) -> Vec<Vector2<f64>> {
        let (n_a, t_n) = (self.n_agents, self.fut_steps);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::with_capacity(num * n_a * t_n);
        let mut path = Vec::with_capacity(t_n);
        for _ in 0..num {
            for n in 0..n_a {
                let k = self.draw_mode(n, &mut rng);
                match &self.plans[n] {
                    Some(plan) => out.extend_from_slice(&plan[..t_n]),
                    None => {
                        self.sample_path(n, k, &mut rng, &mut path);
                        out.extend(path.iter().map(|p| self.frames[n].to_world(*p)));
                    }
                }
            }
        }
        out
    }

    /// A mode of agent n drawn from its mode probabilities (one uniform from `rng`; the last
    /// mode when rounding leaves the cumulative sum short of it).
    #[cfg(feature = "sampling")]
    pub fn draw_mode<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> usize {
        let u: f64 = rng.gen();
        let mut acc = 0.0;
        for k in 0..self.modes {
            acc += self.mode_prob(n, k);
            if u < acc {
                return k;
            }
        }
        self.modes - 1
    }

    /// One draw of agent n's path in mode k, in its point of view, into `path` `[T]`: every
    /// step from its own Gaussian, the steps independent or, with a time correlation, moving
    /// together (`μ_t + Σ_t^{1/2} (L z)_t`).
    #[cfg(feature = "sampling")]
    pub fn sample_path<R: Rng + ?Sized>(
        &self,
        n: usize,
        k: usize,
        rng: &mut R,
        path: &mut Vec<Vector2<f64>>,
    ) {
        path.clear();
        let t_n = self.fut_steps;
        match &self.time_corr {
            None => path.extend((0..t_n).map(|t| self.local(n, k, t).sample(rng))),
            Some(tc) => {
                path.extend((0..t_n).map(|_| {
                    let z1: f64 = rng.sample(StandardNormal);
                    let z2: f64 = rng.sample(StandardNormal);
                    Vector2::new(z1, z2)
                }));
                tc.correlate(path);
                for (t, p) in path.iter_mut().enumerate() {
                    *p = self.local(n, k, t).colour(*p);
                }
            }
        }
    }
}
