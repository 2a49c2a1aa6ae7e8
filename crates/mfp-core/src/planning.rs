//! Planning by hypothetical rollouts (paper Sec. 3.2): for each candidate plan of the ego, roll
//! the scene out with the ego fixed to the plan and everyone else reacting, then read off how
//! normal the plan looks to the model and how close the others' predicted futures come to it.
//!
//! Per plan, from one [`Rollout::Hypothetical`] rollout:
//! - **reactions**: every other agent's mixture under that plan ([`PlanScore::prediction`]);
//! - **log-likelihood** of the plan as the ego's own future: log Σ_k π_k Π_t N(plan_t | μ_kt,
//!   Σ_kt) with the ego's own Gaussians from the same rollout, which at step t have seen the
//!   plan up to t−1 (fed back one step late, like the causal factorisation of
//!   [`Model::log_likelihood`]) and the others' reactions — so a plan equal to the ego's own
//!   most likely future scores that mode's peak density;
//! - **risk**: `p_within` = P(some other agent comes within `radius` of the ego at some step),
//!   and the expected minimum distance (see [`PlanScore`] for how each is computed).
//!
//! Plans are scored in parallel on rayon's pool, each on its own single-threaded workspace, so
//! results do not depend on the pool size.

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
#[cfg(feature = "parallel")]
use rayon::prelude::*;

use crate::disc::disc_probability;
use crate::error::{MfpError, Result};
use crate::gaussian::log_sum_exp;
use crate::limits::MAX_LOCAL_OFFSET;
use crate::model::{Model, Path2, Rollout};
use crate::prediction::Prediction;
use crate::scene::Scene;
use crate::workspace::Workspace;

/// Default safety radius (model units, metres for the shipped vehicle models): centre to
/// centre, about one car length.
pub const DEFAULT_RADIUS: f64 = 3.0;
/// Default Monte-Carlo draws for the expected minimum distance.
pub const DEFAULT_DISTANCE_SAMPLES: usize = 2000;
/// Most Monte-Carlo draws per plan.
pub use crate::limits::MAX_DISTANCE_SAMPLES;

/// How plans are scored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOptions {
    /// Safety radius around the ego's planned position (model units), in (0, 1e5].
    pub radius: f64,
    /// Monte-Carlo draws for the expected minimum distance (1 ..= [`MAX_DISTANCE_SAMPLES`]).
    pub distance_samples: usize,
    /// Seed of those draws; plan i uses `seed + i`, so a plan's figures do not depend on which
    /// other plans are scored with it.
    pub seed: u64,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            radius: DEFAULT_RADIUS,
            distance_samples: DEFAULT_DISTANCE_SAMPLES,
            seed: 0,
        }
    }
}

/// What one candidate plan leads to.
///
/// Risk method. Per other agent j, mode k and step t, `p_jkt` = P(|X_jkt − plan_t| < radius)
/// for the step's Gaussian, computed numerically ([`crate::disc::disc_probability`], error
/// < 1e-10). These are combined as if the steps were independent given the mode (MFP's own
/// joint without a `time_correlation`), each agent's mode drawn independently from its mode
/// probabilities. Then exactly
/// `P_j = Σ_k π_jk (1 − Π_t (1 − p_jkt))` and `p_within = 1 − Π_j (1 − P_j)`.
/// Independence across steps is not the world's: real paths are correlated over time (a
/// model's `time_correlation` says how, and its samples, `expected_min_distance` and
/// `log_likelihood` follow it), so `p_within` tends to overstate a long near-miss. Two
/// bounds that hold for *any* joint with the same per-step marginals bracket it:
/// `p_within_lower` = max over j, t of the marginal Σ_k π_jk p_jkt, and `p_within_upper` =
/// min(1, Σ over j, t of the marginals) (the union bound).
#[derive(Debug, Clone)]
pub struct PlanScore {
    /// Index of the plan in the input.
    pub plan: usize,
    /// The hypothetical rollout: the ego (fixed, its mean is the plan) and every other agent's
    /// mixture reacting to it.
    pub prediction: Prediction,
    /// Exact log-likelihood (nats) of the plan as the ego's future (module docs).
    pub log_likelihood: f64,
    /// `[K]`: posterior over the ego's modes given the plan.
    pub mode_posterior: Vec<f64>,
    /// P(some other agent within `radius` of the ego at some step), exact with the steps
    /// independent given the mode (module docs).
    pub p_within: f64,
    /// Lower bound on that probability for any joint with these marginals.
    pub p_within_lower: f64,
    /// Union bound: an upper bound for any joint with these marginals.
    pub p_within_upper: f64,
    /// `[N]`: per agent P_j (0 for the ego).
    pub p_within_agent: Vec<f64>,
    /// The agent with the largest P_j (None in a scene of the ego alone).
    pub riskiest_agent: Option<usize>,
    /// E[min over other agents and steps of the distance to the ego's planned position], by
    /// seeded Monte Carlo under the model's joint (None in a scene of the ego alone).
    pub expected_min_distance: Option<f64>,
    /// Standard error of that estimate.
    pub expected_min_distance_se: Option<f64>,
    /// The probability of `p_within` under the model's own joint — a mode per agent, its path
    /// drawn whole, the steps correlated as the model's `time_correlation` says — from the
    /// same draws as `expected_min_distance` (None in a scene of the ego alone). Without a
    /// time correlation it estimates `p_within` itself.
    pub p_within_sampled: Option<f64>,
    /// Standard error of that estimate.
    pub p_within_sampled_se: Option<f64>,
}

impl Model {
    /// Score candidate plans of agent `ego` (each `fut_steps` world positions): one hypothetical
    /// rollout per plan, all plans in parallel; results in input order. Errors name the plan at
    /// fault ([`MfpError::Plan`]) or the scene's agent.
    pub fn score_plans(
        &self,
        scene: &Scene,
        ego: usize,
        plans: &[Path2],
        options: &PlanOptions,
    ) -> Result<Vec<PlanScore>> {
        self.check_plans(scene, ego, plans, options)?;
        // Without the `parallel` feature the plans are scored one after another, same results.
        #[cfg(feature = "parallel")]
        let plans_iter = plans.par_iter();
        #[cfg(not(feature = "parallel"))]
        let plans_iter = plans.iter();
        plans_iter
            .enumerate()
            .map(|(i, plan)| {
                let mut ws = Workspace::with_threads(1);
                let mut pred = Prediction::default();
                let given = [(ego, plan.clone())];
                self.predict_into(&mut ws, scene, Rollout::Hypothetical(&given), &mut pred)
                    .map_err(|e| match e {
                        // About the plan (fed as the ego's given future); anything else is
                        // about the scene and the same for every plan.
                        MfpError::Argument { argument, reason } if argument == "given" => {
                            MfpError::plan(i, reason)
                        }
                        MfpError::AgentArgument {
                            argument,
                            agent,
                            reason,
                        } if argument == "given" => {
                            MfpError::plan(i, format!("agent {agent}: {reason}"))
                        }
                        other => other,
                    })?;
                score(i, pred, ego, plan, options)
            })
            .collect()
    }

    fn check_plans(
        &self,
        scene: &Scene,
        ego: usize,
        plans: &[Path2],
        options: &PlanOptions,
    ) -> Result<()> {
        if !(options.radius > 0.0 && options.radius <= MAX_LOCAL_OFFSET) {
            return Err(MfpError::argument(
                "radius",
                format!(
                    "{} is not a positive distance up to {MAX_LOCAL_OFFSET:e}",
                    options.radius
                ),
            ));
        }
        if !(1..=MAX_DISTANCE_SAMPLES).contains(&options.distance_samples) {
            return Err(MfpError::argument(
                "distance_samples",
                format!(
                    "{} draws (1 ..= {MAX_DISTANCE_SAMPLES})",
                    options.distance_samples
                ),
            ));
        }
        if ego >= scene.len() {
            return Err(MfpError::argument(
                "ego",
                format!(
                    "agent index {ego} is out of range (scene has {} agents)",
                    scene.len()
                ),
            ));
        }
        scene.validate(self.hist_steps())?;
        let origin = scene.agents[ego].position();
        let t_n = self.fut_steps();
        for (i, plan) in plans.iter().enumerate() {
            if plan.len() != t_n {
                return Err(MfpError::plan(
                    i,
                    format!("{} positions, the model plans {t_n} steps", plan.len()),
                ));
            }
            for (t, p) in plan.iter().enumerate() {
                if !(p[0].is_finite() && p[1].is_finite()) {
                    return Err(MfpError::plan(i, format!("position {t} is not finite")));
                }
                let d = (p[0] - origin.x).hypot(p[1] - origin.y);
                if d.is_nan() || d > MAX_LOCAL_OFFSET {
                    return Err(MfpError::plan(
                        i,
                        format!(
                            "position {t} lies {d:.3e} from the ego's current position (more \
                             than {MAX_LOCAL_OFFSET:e})"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Indices of `scores` best first: lower `p_within`, then higher log-likelihood, then input
/// order. Risk first because a plan that looks normal is no excuse for a collision.
pub fn ranking(scores: &[PlanScore]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| {
        let (x, y) = (&scores[a], &scores[b]);
        x.p_within
            .total_cmp(&y.p_within)
            .then(y.log_likelihood.total_cmp(&x.log_likelihood))
            .then(a.cmp(&b))
    });
    order
}

/// The figures of one plan from its hypothetical rollout.
fn score(
    i: usize,
    pred: Prediction,
    ego: usize,
    plan: &[[f64; 2]],
    options: &PlanOptions,
) -> Result<PlanScore> {
    let (n_a, k_n, t_n) = (pred.n_agents(), pred.modes(), pred.fut_steps());
    let plan_w: Vec<Vector2<f64>> = plan.iter().map(|p| Vector2::new(p[0], p[1])).collect();
    // The ego's own likelihood of the plan (the correlated path's with a time correlation).
    let joint: Vec<f64> = pred
        .mode_path_log_densities(ego, plan)
        .iter()
        .zip(pred.log_mode_probs(ego))
        .map(|(path, lp)| lp + path)
        .collect();
    let log_likelihood = log_sum_exp(&joint);
    if !log_likelihood.is_finite() {
        return Err(MfpError::plan(
            i,
            "the ego's log-likelihood of the plan is not finite (the network overflows on this \
             input)",
        ));
    }
    let mode_posterior = joint.iter().map(|j| (j - log_likelihood).exp()).collect();

    // Disc probabilities, in each agent's local frame (the disc is rotation-invariant).
    let mut p_agent = vec![0.0; n_a];
    let (mut lower, mut union) = (0.0f64, 0.0f64);
    let mut marginal = vec![0.0; t_n];
    for (j, pj) in p_agent.iter_mut().enumerate() {
        if j == ego {
            continue;
        }
        let f = pred.frame(j);
        let centres: Vec<Vector2<f64>> = plan_w.iter().map(|y| f.to_local(*y)).collect();
        marginal.iter_mut().for_each(|m| *m = 0.0);
        let mut p = 0.0;
        for k in 0..k_n {
            let pi = pred.mode_prob(j, k);
            let mut log_miss = 0.0;
            for (t, c) in centres.iter().enumerate() {
                let g = pred.local(j, k, t);
                let q = disc_probability(g.mean, &g.covariance(), *c, options.radius);
                if !q.is_finite() {
                    return Err(MfpError::plan(
                        i,
                        format!(
                            "agent {j}'s predicted Gaussian at step {t} (mode {k}) is not \
                             finite"
                        ),
                    ));
                }
                marginal[t] += pi * q;
                log_miss += (-q).ln_1p();
            }
            p += pi * -log_miss.exp_m1();
        }
        *pj = p.clamp(0.0, 1.0);
        lower = marginal.iter().copied().fold(lower, f64::max);
        union += marginal.iter().sum::<f64>();
    }
    let log_clear: f64 = p_agent.iter().map(|p| (-p).ln_1p()).sum();
    let p_within = (-log_clear.exp_m1()).clamp(0.0, 1.0);
    let riskiest_agent = (0..n_a)
        .filter(|&j| j != ego)
        .max_by(|&a, &b| p_agent[a].total_cmp(&p_agent[b]));
    // Only with another agent to meet.
    let draws = riskiest_agent.map(|_| min_distance(&pred, ego, &plan_w, options, i));
    Ok(PlanScore {
        plan: i,
        prediction: pred,
        log_likelihood,
        mode_posterior,
        p_within,
        p_within_lower: lower.min(p_within),
        p_within_upper: union.clamp(p_within, 1.0),
        p_within_agent: p_agent,
        riskiest_agent,
        expected_min_distance: draws.as_ref().map(|d| d.distance),
        expected_min_distance_se: draws.as_ref().map(|d| d.distance_se),
        p_within_sampled: draws.as_ref().map(|d| d.within),
        p_within_sampled_se: draws.as_ref().map(|d| d.within_se),
    })
}

/// Monte-Carlo figures of one plan: E[min distance] and P(min distance < radius), each with
/// its standard error.
struct Draws {
    distance: f64,
    distance_se: f64,
    within: f64,
    within_se: f64,
}

/// Min over others and steps of |X_jt − plan_t| by `distance_samples` draws as
/// [`Prediction::sample`] draws (a mode per agent, then its path), in the local frames: its mean,
/// and the fraction of draws closer than the radius.
fn min_distance(
    pred: &Prediction,
    ego: usize,
    plan: &[Vector2<f64>],
    options: &PlanOptions,
    i: usize,
) -> Draws {
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed.wrapping_add(i as u64));
    let n_a = pred.n_agents();
    let centres: Vec<Vec<Vector2<f64>>> = (0..n_a)
        .map(|j| plan.iter().map(|y| pred.frame(j).to_local(*y)).collect())
        .collect();
    let (mut sum, mut sum2, mut hits) = (0.0, 0.0, 0usize);
    let mut path = Vec::with_capacity(pred.fut_steps());
    for _ in 0..options.distance_samples {
        let mut best = f64::INFINITY;
        for (j, cj) in centres.iter().enumerate() {
            if j == ego {
                continue;
            }
            let k = pred.draw_mode(j, &mut rng);
            pred.sample_path(j, k, &mut rng, &mut path);
            for (x, c) in path.iter().zip(cj) {
                best = best.min((x - c).norm());
            }
        }
        sum += best;
        sum2 += best * best;
        hits += usize::from(best < options.radius);
    }
    let n = options.distance_samples as f64;
    let mean = sum / n;
    let var = (sum2 / n - mean * mean).max(0.0);
    let within = hits as f64 / n;
    Draws {
        distance: mean,
        distance_se: (var / n).sqrt(),
        within,
        within_se: (within * (1.0 - within) / n).sqrt(),
    }
}
