//! Replay's scores of predictions against the future the log holds: ADE/FDE, minADE/minFDE,
//! exact NLL, per-horizon NLL and HDR calibration, each beside a constant-velocity baseline.
//! One [`Metrics`] per agent class (one model's horizons); classes pool by [`Metrics::merge`].

use std::collections::HashSet;

use mfp_core::online::Tracker;
use mfp_core::{gaussian_hdr_level, AgentId, HdrSampler, Likelihood, Prediction};
use serde_json::{json, Value};

use crate::agent_type::AgentType;

/// HDR levels whose coverage is reported: the fraction of true positions inside the
/// q-region should be q.
pub const COVERAGE_LEVELS: [f64; 2] = [0.5, 0.9];

/// One output agent of a prediction waiting for its future to be observed.
pub struct PendingAgent {
    /// Row of the agent in the prediction (its scene also holds the other classes).
    pub row: usize,
    pub id: AgentId,
    pub class: AgentType,
    /// Current position and last step's velocity (per tick), for the CV baseline.
    pub cv: ([f64; 2], [f64; 2]),
}

/// A prediction waiting for its future to be observed.
pub struct Pending {
    pub tick: u64,
    pub pred: Prediction,
    pub agents: Vec<PendingAgent>,
}

/// Horizons reported separately: the step nearest to each whole second.
pub fn horizon_steps(dt: f64, fut_steps: usize) -> Vec<usize> {
    let mut out = Vec::new();
    for s in 1.. {
        let step = (s as f64 / dt).round() as usize;
        if step == 0 {
            continue;
        }
        if step > fut_steps {
            break;
        }
        if !out.contains(&(step - 1)) {
            out.push(step - 1);
        }
        if s > 10_000 {
            break;
        }
    }
    out
}

/// Calibration horizons (0-based steps): the steps nearest to 1, 3 and 5 s, each capped at
/// the model's horizon, without repeats.
pub fn calibration_steps(dt: f64, fut_steps: usize) -> Vec<usize> {
    let mut out = Vec::new();
    if fut_steps == 0 {
        return out;
    }
    for s in [1.0, 3.0, 5.0] {
        let step = ((s / dt).round() as usize).clamp(1, fut_steps) - 1;
        if !out.contains(&step) {
            out.push(step);
        }
    }
    out
}

/// A model's horizons: what pooling across classes must agree on.
#[derive(Debug, Clone, PartialEq)]
pub struct Horizons {
    pub dt: f64,
    pub fut_steps: usize,
    pub modes: usize,
}

/// Sums over the scored predictions of one class (or pooled classes).
pub struct Metrics {
    pub horizons: Horizons,
    n: u64,
    agents: HashSet<AgentId>,
    ade: f64,
    fde: f64,
    min_ade: f64,
    min_fde: f64,
    nll: f64,
    nll_n: u64,
    nll_non_finite: u64,
    /// Per step: sum of -log marginal density.
    nll_step: Vec<f64>,
    cv_ade: f64,
    cv_fde: f64,
    /// Per step: sum of squared CV errors (m²).
    cv_e2: Vec<f64>,
    not_observed: u64,
    /// 0-based steps of the calibration horizons.
    cal_steps: Vec<usize>,
    /// Per calibration step: MFP predictions with a finite level, and how many of them lie
    /// inside each of the `COVERAGE_LEVELS` regions.
    cal_n: Vec<u64>,
    cal_inside: Vec<[u64; 2]>,
    /// Per calibration step: each scored prediction's squared CV error, for its levels under
    /// the variance fitted at the end.
    cv_e2_at: Vec<Vec<f64>>,
}

impl Metrics {
    pub fn new(horizons: Horizons) -> Self {
        let t_n = horizons.fut_steps;
        let cal_steps = calibration_steps(horizons.dt, t_n);
        let c = cal_steps.len();
        Metrics {
            horizons,
            n: 0,
            agents: HashSet::new(),
            ade: 0.0,
            fde: 0.0,
            min_ade: 0.0,
            min_fde: 0.0,
            nll: 0.0,
            nll_n: 0,
            nll_non_finite: 0,
            nll_step: vec![0.0; t_n],
            cv_ade: 0.0,
            cv_fde: 0.0,
            cv_e2: vec![0.0; t_n],
            not_observed: 0,
            cal_steps,
            cal_n: vec![0; c],
            cal_inside: vec![[0; 2]; c],
            cv_e2_at: vec![Vec::new(); c],
        }
    }

    pub fn scored(&self) -> u64 {
        self.n
    }

    /// Add `other` (same horizons) into this one.
    pub fn merge(&mut self, o: &Metrics) {
        self.n += o.n;
        self.agents.extend(o.agents.iter().cloned());
        self.ade += o.ade;
        self.fde += o.fde;
        self.min_ade += o.min_ade;
        self.min_fde += o.min_fde;
        self.nll += o.nll;
        self.nll_n += o.nll_n;
        self.nll_non_finite += o.nll_non_finite;
        self.cv_ade += o.cv_ade;
        self.cv_fde += o.cv_fde;
        self.not_observed += o.not_observed;
        for (a, b) in self.nll_step.iter_mut().zip(&o.nll_step) {
            *a += b;
        }
        for (a, b) in self.cv_e2.iter_mut().zip(&o.cv_e2) {
            *a += b;
        }
        for c in 0..self.cal_steps.len().min(o.cal_steps.len()) {
            self.cal_n[c] += o.cal_n[c];
            for q in 0..2 {
                self.cal_inside[c][q] += o.cal_inside[c][q];
            }
            self.cv_e2_at[c].extend_from_slice(&o.cv_e2_at[c]);
        }
    }

    /// Score one output agent of `p`: `fut` its observed future, `lik_traj` / `marg` its
    /// trajectory and per-step log-likelihoods.
    fn score_agent(
        &mut self,
        p: &Pending,
        a: &PendingAgent,
        fut: &[[f64; 2]],
        lik_traj: f64,
        marg: &[f64],
        levels: &[f64],
    ) {
        let (k_n, t_n) = (p.pred.modes(), p.pred.fut_steps());
        let n = a.row;
        let err = |k: usize, t: usize| {
            let m = p.pred.mean(n, k, t);
            ((m.x - fut[t][0]).powi(2) + (m.y - fut[t][1]).powi(2)).sqrt()
        };
        let best = (0..k_n)
            .max_by(|&x, &y| p.pred.mode_prob(n, x).total_cmp(&p.pred.mode_prob(n, y)))
            .unwrap_or(0);
        let ade_k = |k: usize| (0..t_n).map(|t| err(k, t)).sum::<f64>() / t_n as f64;
        self.ade += ade_k(best);
        self.fde += err(best, t_n - 1);
        self.min_ade += (0..k_n).map(ade_k).fold(f64::INFINITY, f64::min);
        self.min_fde += (0..k_n)
            .map(|k| err(k, t_n - 1))
            .fold(f64::INFINITY, f64::min);
        if lik_traj.is_finite() && marg.iter().all(|m| m.is_finite()) {
            self.nll -= lik_traj;
            for t in 0..t_n {
                self.nll_step[t] -= marg[t];
            }
            self.nll_n += 1;
            for (c, &level) in levels.iter().enumerate().take(self.cal_steps.len()) {
                if level.is_finite() {
                    self.cal_n[c] += 1;
                    for (q, &want) in COVERAGE_LEVELS.iter().enumerate() {
                        if level < want {
                            self.cal_inside[c][q] += 1;
                        }
                    }
                }
            }
        } else {
            self.nll_non_finite += 1;
        }
        let (pos, vel) = a.cv;
        let mut cv_sum = 0.0;
        for t in 0..t_n {
            let s = (t + 1) as f64;
            let e2 = (pos[0] + vel[0] * s - fut[t][0]).powi(2)
                + (pos[1] + vel[1] * s - fut[t][1]).powi(2);
            self.cv_e2[t] += e2;
            cv_sum += e2.sqrt();
            if t == t_n - 1 {
                self.cv_fde += e2.sqrt();
            }
            if let Some(c) = self.cal_steps.iter().position(|&ct| ct == t) {
                self.cv_e2_at[c].push(e2);
            }
        }
        self.cv_ade += cv_sum / t_n as f64;
        self.n += 1;
        self.agents.insert(a.id.clone());
    }

    /// Fitted per-step isotropic variance of the CV baseline (m² per coordinate), floored.
    fn cv_var(&self, t: usize) -> f64 {
        (self.cv_e2[t] / (2.0 * self.n as f64)).max(1e-6)
    }
    /// Mean NLL of the CV Gaussian at step t with its in-sample MLE variance.
    fn cv_nll_step(&self, t: usize) -> f64 {
        let var = self.cv_var(t);
        let mean_e2 = self.cv_e2[t] / self.n as f64;
        (std::f64::consts::TAU * var).ln() + mean_e2 / (2.0 * var)
    }
    /// Fraction of CV errors at calibration horizon `c` inside the q-region of the fitted
    /// isotropic Gaussian: closed-form level `1 − exp(−e²/(2σ²))`.
    fn cv_inside(&self, c: usize, q: f64) -> f64 {
        let var = self.cv_var(self.cal_steps[c]);
        let e2 = &self.cv_e2_at[c];
        let inside = e2
            .iter()
            .filter(|&&e| gaussian_hdr_level(e / var) < q)
            .count();
        inside as f64 / e2.len().max(1) as f64
    }

    pub fn json(&self, hdr: &HdrSampler) -> Value {
        if self.n == 0 {
            return json!({"scored": 0, "not_observed": self.not_observed});
        }
        let Horizons { dt, modes, .. } = self.horizons;
        let n = self.n as f64;
        let nn = self.nll_n.max(1) as f64;
        let t_n = self.cv_e2.len();
        let secs = |t: usize| ((t + 1) as f64 * dt * 1e6).round() / 1e6;
        let at: Vec<Value> = horizon_steps(dt, t_n)
            .iter()
            .map(|&t| {
                json!({
                    "horizon_s": secs(t),
                    "step": t + 1,
                    "mfp_nll": self.nll_step[t] / nn,
                    "cv_nll": self.cv_nll_step(t),
                })
            })
            .collect();
        let cal: Vec<Value> = self
            .cal_steps
            .iter()
            .enumerate()
            .map(|(c, &t)| {
                let frac = |q: usize| self.cal_inside[c][q] as f64 / self.cal_n[c].max(1) as f64;
                json!({
                    "horizon_s": secs(t),
                    "step": t + 1,
                    "mfp_scored": self.cal_n[c],
                    "mfp_in_50": frac(0),
                    "mfp_in_90": frac(1),
                    "cv_in_50": self.cv_inside(c, COVERAGE_LEVELS[0]),
                    "cv_in_90": self.cv_inside(c, COVERAGE_LEVELS[1]),
                    "ideal_50": COVERAGE_LEVELS[0],
                    "ideal_90": COVERAGE_LEVELS[1],
                })
            })
            .collect();
        json!({
            "scored": self.n,
            "agents_scored": self.agents.len(),
            "not_observed": self.not_observed,
            "modes": modes,
            "dt": dt,
            "fut_steps": t_n,
            "mfp": {
                "ade": self.ade / n, "fde": self.fde / n,
                "min_ade": self.min_ade / n, "min_fde": self.min_fde / n,
                "nll": self.nll / nn, "nll_scored": self.nll_n, "nll_non_finite": self.nll_non_finite,
            },
            "cv": {
                "ade": self.cv_ade / n, "fde": self.cv_fde / n,
                "nll": (0..t_n).map(|t| self.cv_nll_step(t)).sum::<f64>(),
                "sigma_m": (0..t_n).map(|t| self.cv_var(t).sqrt()).collect::<Vec<_>>(),
            },
            "nll_at": at,
            "calibration": {
                "at": cal,
                "hdr_samples": hdr.samples(),
                "seed": hdr.seed(),
            },
            "notes": {
                "ade_fde": "MFP ADE/FDE use the most likely mode; minADE/minFDE the best of K modes (independently)",
                "nll": "nats per trajectory (sum over steps, 2-D positions); MFP: exact mixture likelihood of the true future under the rollout's prediction",
                "cv": "constant velocity from the last two history positions; its NLL is an isotropic Gaussian per step whose variance is the maximum-likelihood fit on this same log (in-sample, so optimistic for the baseline)",
                "calibration": "fraction of true positions inside the 50 % / 90 % highest-density regions of the predicted marginal at the horizon (ideal: 0.5 / 0.9). MFP: HDR level P(p(X) > p(y)) of the K-mode mixture by seeded Monte Carlo (hdr_samples draws, standard error <= 0.5/sqrt(hdr_samples) per level), over predictions with a finite NLL; CV: closed form 1 - exp(-d^2/2) of its fitted Gaussian",
            }
        })
    }
}

/// A pending prediction's observed futures, read from the tracker (on the reading thread).
pub struct Observed {
    /// Per row of the prediction; rows not scored hold their current position (or zeros).
    futures: Vec<Vec<[f64; 2]>>,
    observed: Vec<bool>,
}

/// What scoring computes from a prediction and its futures alone: the likelihoods and the
/// HDR levels (each level is seeded afresh, so any thread computes the same ones).
pub struct Evaluated {
    lik: Likelihood,
    /// Per agent of the pending prediction: its level at each calibration step (empty when
    /// its NLL is not finite or it was not observed).
    levels: Vec<Vec<f64>>,
}

/// The futures of `p`'s agents as the tracker observed them.
pub fn observe(tracker: &Tracker, p: &Pending) -> Observed {
    let t_n = p.pred.fut_steps();
    // Every row needs a future for `likelihood`; rows not scored get their current position.
    let mut futures: Vec<Vec<[f64; 2]>> = vec![Vec::new(); p.pred.n_agents()];
    let mut observed = vec![false; p.pred.n_agents()];
    for a in &p.agents {
        let fut: Option<Vec<[f64; 2]>> = (1..=t_n as u64)
            .map(|s| {
                tracker
                    .observed_at(&a.id, tracker.tick_time(p.tick + s))
                    .map(|v| [v.x, v.y])
            })
            .collect();
        observed[a.row] = fut.is_some();
        futures[a.row] = fut.unwrap_or_else(|| vec![a.cv.0; t_n]);
    }
    for f in futures.iter_mut().filter(|f| f.is_empty()) {
        *f = vec![[0.0, 0.0]; t_n];
    }
    Observed { futures, observed }
}

/// Likelihoods and HDR levels of `p` against its observed futures; `None` when no agent was
/// observed through its whole future.
pub fn evaluate(
    p: &Pending,
    o: &Observed,
    horizons: &Horizons,
    hdr: &mut HdrSampler,
) -> Option<Evaluated> {
    if !p.agents.iter().any(|a| o.observed[a.row]) {
        return None;
    }
    let t_n = p.pred.fut_steps();
    let lik = p.pred.likelihood(&o.futures);
    let cal_steps = calibration_steps(horizons.dt, horizons.fut_steps);
    let levels = p
        .agents
        .iter()
        .map(|a| {
            let n = a.row;
            let marg = &lik.marginal[n * t_n..(n + 1) * t_n];
            if !(o.observed[n]
                && lik.trajectory[n].is_finite()
                && marg.iter().all(|m| m.is_finite()))
            {
                return Vec::new();
            }
            cal_steps
                .iter()
                .map(|&t| hdr.level(&p.pred, n, t, o.futures[n][t]))
                .collect()
        })
        .collect();
    Some(Evaluated { lik, levels })
}

/// Add `p`'s scores (from [`observe`] and [`evaluate`]) to the metrics of its agents'
/// classes (`metrics` indexed like `AgentType::ALL`).
pub fn accumulate(
    p: &Pending,
    o: &Observed,
    ev: Option<&Evaluated>,
    metrics: &mut [Option<Metrics>; 3],
    horizons: &Horizons,
) {
    let t_n = p.pred.fut_steps();
    let class_metrics = |m: &mut [Option<Metrics>; 3], c: AgentType| -> usize {
        let i = AgentType::ALL.iter().position(|&x| x == c).unwrap_or(0);
        if m[i].is_none() {
            m[i] = Some(Metrics::new(horizons.clone()));
        }
        i
    };
    let Some(ev) = ev else {
        for a in &p.agents {
            let i = class_metrics(metrics, a.class);
            if let Some(m) = metrics[i].as_mut() {
                m.not_observed += 1;
            }
        }
        return;
    };
    for (a, levels) in p.agents.iter().zip(&ev.levels) {
        let i = class_metrics(metrics, a.class);
        let Some(m) = metrics[i].as_mut() else {
            continue;
        };
        if !o.observed[a.row] {
            m.not_observed += 1;
            continue;
        }
        let marg = &ev.lik.marginal[a.row * t_n..(a.row + 1) * t_n];
        m.score_agent(
            p,
            a,
            &o.futures[a.row],
            ev.lik.trajectory[a.row],
            marg,
            levels,
        );
    }
}

/// Score a prediction whose future has been observed: each output agent into the metrics of
/// its class (`metrics` indexed like `AgentType::ALL`).
pub fn score(
    tracker: &Tracker,
    p: &Pending,
    metrics: &mut [Option<Metrics>; 3],
    horizons: &Horizons,
    hdr: &mut HdrSampler,
) {
    let o = observe(tracker, p);
    let ev = evaluate(p, &o, horizons, hdr);
    accumulate(p, &o, ev.as_ref(), metrics, horizons);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horizons_are_whole_seconds() {
        assert_eq!(horizon_steps(0.1, 30), vec![9, 19, 29]);
        assert_eq!(horizon_steps(0.4, 12), vec![2, 4, 7, 9]);
        assert_eq!(horizon_steps(0.2, 3), Vec::<usize>::new());
    }

    #[test]
    fn calibration_horizons_are_1_3_5_s_capped_at_the_horizon() {
        assert_eq!(calibration_steps(0.2, 25), vec![4, 14, 24]);
        // 0.4 s steps: 1 s → step 3 (1.2 s), 3 s → 8 (3.2 s), 5 s → the horizon (4.8 s).
        assert_eq!(calibration_steps(0.4, 12), vec![2, 7, 11]);
        assert_eq!(calibration_steps(0.1, 6), vec![5]);
        assert_eq!(calibration_steps(0.1, 0), Vec::<usize>::new());
    }
}
