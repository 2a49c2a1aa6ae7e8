//! Calibration of predicted uncertainty: the highest-density-region (HDR) level of a true
//! position under a predicted mixture.
//!
//! At step t an agent's prediction is a 2-D Gaussian mixture, mode k with weight π_k and the
//! step-t Gaussian N(μ_kt, Σ_kt). Its q-HDR is the smallest region holding probability q,
//! `{x : p(x) > c_q}`. The HDR level of a true point y is
//! `L(y) = P_{X∼p}(p(X) > p(y))`: y lies inside the q-region iff `L(y) < q`, so a calibrated
//! model puts a fraction q of true positions inside its q-regions, for every q.
//!
//! A single Gaussian has the closed form `L = 1 − exp(−d²/2)` (d the Mahalanobis distance of y:
//! d² is χ²₂, whose CDF that is) — [`gaussian_hdr_level`]. A mixture has none: [`HdrSampler`]
//! estimates L by Monte Carlo, `L̂ = (1/S) Σ_s 1[p(X_s) > p(y)]` over S draws of the mixture.
//! L̂ is unbiased with standard error `√(L(1−L)/S)` ≤ `0.5/√S` (0.016 for S = 1000); a coverage
//! fraction averaged over many predictions has a much smaller error, except for the points whose
//! L lies within a few standard errors of q. Draws are seeded afresh for every call, so a level
//! depends only on the mixture, the point, S and the seed (not on call order or threads).

#[cfg(feature = "sampling")]
use nalgebra::Vector2;
#[cfg(feature = "sampling")]
use rand::{Rng, SeedableRng};
#[cfg(feature = "sampling")]
use rand_chacha::ChaCha8Rng;

#[cfg(feature = "sampling")]
use crate::gaussian::{log_sum_exp, Density, LocalGaussian};
#[cfg(feature = "sampling")]
use crate::prediction::Prediction;

/// Default number of Monte-Carlo draws per level (standard error ≤ 0.016).
pub const DEFAULT_SAMPLES: usize = 1000;
/// Default seed of the draws.
pub const DEFAULT_SEED: u64 = 0x4d46_5048_4452;

/// Closed-form HDR level of a point at squared Mahalanobis distance `d2` from a single
/// bivariate Gaussian: `1 − exp(−d²/2)`. NaN for a negative or NaN `d2`.
pub fn gaussian_hdr_level(d2: f64) -> f64 {
    if d2.is_nan() || d2 < 0.0 {
        return f64::NAN;
    }
    -(-0.5 * d2).exp_m1()
}

/// Monte-Carlo HDR levels of 2-D Gaussian mixtures, with reusable buffers: after the first call
/// with a given number of modes, a level allocates nothing.
#[cfg(feature = "sampling")]
#[derive(Debug, Clone)]
pub struct HdrSampler {
    samples: usize,
    seed: u64,
    /// Components: ln weight and Gaussian (one frame for all of them).
    comps: Vec<(f64, LocalGaussian)>,
    /// Per-component scratch for the mixture log-density.
    scratch: Vec<f64>,
    /// Per component: its weight and its density's constants, computed once per level.
    weights: Vec<f64>,
    densities: Vec<Density>,
}

#[cfg(feature = "sampling")]
impl HdrSampler {
    /// `samples` draws per level (at least 1), seeded with `seed`.
    pub fn new(samples: usize, seed: u64) -> Self {
        HdrSampler {
            samples: samples.max(1),
            seed,
            comps: Vec::new(),
            scratch: Vec::new(),
            weights: Vec::new(),
            densities: Vec::new(),
        }
    }
    pub fn samples(&self) -> usize {
        self.samples
    }
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// HDR level of the world position `truth` under agent n's step-t marginal (its K modes,
    /// weighted by the mode probabilities). NaN for an agent whose future was fixed to a plan,
    /// for a non-finite `truth`, or when the mixture's density at `truth` is not a number.
    /// The caller checks `n < pred.n_agents()` and `t < pred.fut_steps()`.
    pub fn level(&mut self, pred: &Prediction, n: usize, t: usize, truth: [f64; 2]) -> f64 {
        if pred.is_fixed(n) || !(truth[0].is_finite() && truth[1].is_finite()) {
            return f64::NAN;
        }
        // Densities are invariant under the rigid world → local map: work in n's frame.
        let y = pred.frame(n).to_local(Vector2::new(truth[0], truth[1]));
        self.comps.clear();
        let lp = pred.log_mode_probs(n);
        for (k, &w) in lp.iter().enumerate() {
            self.comps.push((w, *pred.local(n, k, t)));
        }
        self.level_of_components(y)
    }

    /// HDR level of `y` under the mixture `Σ_k exp(ln_w_k) N(g_k)`, all in one frame; the
    /// log-weights must be normalised. NaN for a non-finite `y`, no components, or when the
    /// density at `y` is not a number.
    pub fn level_of_mixture(&mut self, comps: &[(f64, LocalGaussian)], y: Vector2<f64>) -> f64 {
        self.comps.clear();
        self.comps.extend_from_slice(comps);
        self.level_of_components(y)
    }

    fn level_of_components(&mut self, y: Vector2<f64>) -> f64 {
        if self.comps.is_empty() || !(y.x.is_finite() && y.y.is_finite()) {
            return f64::NAN;
        }
        self.weights.clear();
        self.weights.extend(self.comps.iter().map(|c| c.0.exp()));
        self.densities.clear();
        self.densities
            .extend(self.comps.iter().map(|c| c.1.density()));
        let at_truth = self.log_density(y);
        if at_truth.is_nan() {
            return f64::NAN;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut above = 0usize;
        for _ in 0..self.samples {
            let u: f64 = rng.gen();
            let mut k = self.comps.len() - 1;
            let mut acc = 0.0;
            for (i, w) in self.weights.iter().enumerate() {
                acc += w;
                if u < acc {
                    k = i;
                    break;
                }
            }
            let x = self.comps[k].1.sample(&mut rng);
            if self.log_density(x) > at_truth {
                above += 1;
            }
        }
        above as f64 / self.samples as f64
    }

    /// The mixture's log-density at `x` (after `level_of_components` prepared the components).
    fn log_density(&mut self, x: Vector2<f64>) -> f64 {
        self.scratch.clear();
        for (w, g) in self.comps.iter().zip(&self.densities) {
            self.scratch.push(w.0 + g.log_density(x));
        }
        log_sum_exp(&self.scratch)
    }
}

#[cfg(feature = "sampling")]
impl Default for HdrSampler {
    fn default() -> Self {
        HdrSampler::new(DEFAULT_SAMPLES, DEFAULT_SEED)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn g(mx: f64, my: f64, sx: f64, sy: f64, rho_raw: f64) -> LocalGaussian {
        LocalGaussian {
            mean: Vector2::new(mx, my),
            log_sigma_x: sx.ln(),
            log_sigma_y: sy.ln(),
            rho_raw,
        }
    }

    fn mahalanobis2(g: &LocalGaussian, y: Vector2<f64>) -> f64 {
        let d = y - g.mean;
        let inv = g.covariance().try_inverse().unwrap();
        (d.transpose() * inv * d)[0]
    }

    /// The sampler against the closed form on single, correlated Gaussians, over the whole
    /// range of levels: within 4 standard errors of the binomial estimator.
    #[test]
    fn sampler_matches_the_closed_form_for_one_gaussian() {
        let mut s = HdrSampler::new(4000, 11);
        for (gg, y) in [
            (g(1.0, -2.0, 0.3, 2.0, 0.7), Vector2::new(1.1, -1.0)),
            (g(1.0, -2.0, 0.3, 2.0, 0.7), Vector2::new(1.5, -2.5)),
            (g(0.0, 0.0, 1.0, 1.0, 0.0), Vector2::new(0.2, 0.1)),
            (g(0.0, 0.0, 1.0, 1.0, 0.0), Vector2::new(2.5, -1.0)),
            (g(5.0, 5.0, 4.0, 0.5, -1.2), Vector2::new(9.0, 5.2)),
        ] {
            let want = gaussian_hdr_level(mahalanobis2(&gg, y));
            let got = s.level_of_mixture(&[(0.0, gg)], y);
            let se = (want * (1.0 - want) / 4000.0).sqrt();
            assert!(
                (got - want).abs() <= 4.0 * se + 1e-3,
                "{got} vs {want} (se {se})"
            );
        }
        assert_eq!(gaussian_hdr_level(0.0), 0.0);
        assert!((gaussian_hdr_level(2.0 * 20f64.ln()) - 0.95).abs() < 1e-12);
        assert!(gaussian_hdr_level(-1.0).is_nan());
    }

    /// Two far-apart equal modes: a point at Mahalanobis d from one of them has level
    /// ≈ 1 − exp(−d²/2) again (the other mode's mass sits at the same densities as this one's).
    #[test]
    fn separated_symmetric_modes_keep_the_single_gaussian_level() {
        let half = 0.5f64.ln();
        let comps = [
            (half, g(0.0, 0.0, 1.0, 1.0, 0.0)),
            (half, g(100.0, 0.0, 1.0, 1.0, 0.0)),
        ];
        let mut s = HdrSampler::new(4000, 3);
        for d in [0.5, 1.0, 1.5, 2.5] {
            let want = gaussian_hdr_level(d * d);
            let got = s.level_of_mixture(&comps, Vector2::new(0.0, d));
            assert!((got - want).abs() < 0.04, "d {d}: {got} vs {want}");
        }
        // Far out in the tails: nothing is less dense.
        assert_eq!(s.level_of_mixture(&comps, Vector2::new(50.0, 0.0)), 1.0);
    }

    #[test]
    fn levels_are_deterministic_and_nan_for_bad_input() {
        let comps = [(0.0, g(0.0, 0.0, 1.0, 2.0, 0.3))];
        let mut a = HdrSampler::new(500, 9);
        let y = Vector2::new(0.7, -0.4);
        let first = a.level_of_mixture(&comps, y);
        let _ = a.level_of_mixture(&comps, Vector2::new(3.0, 3.0));
        assert_eq!(a.level_of_mixture(&comps, y), first);
        assert_eq!(HdrSampler::new(500, 9).level_of_mixture(&comps, y), first);
        assert!(a
            .level_of_mixture(&comps, Vector2::new(f64::NAN, 0.0))
            .is_nan());
        assert!(a.level_of_mixture(&[], y).is_nan());
    }

    /// On a real prediction (one mode, so the closed form applies, world frame, rotated point
    /// of view): the level of a world point agrees with 1 − exp(−d²/2) of the world covariance.
    #[test]
    fn prediction_levels_use_the_world_frame_marginal() {
        use crate::{Agent, Model, ModelConfig, PointOfView, Rollout, Scene};
        let mut config = ModelConfig::reference(1);
        (config.hist_steps, config.fut_steps, config.dt) = (4, 5, 0.1);
        config.point_of_view = PointOfView::Rotate;
        let model = Model::random(&config, 5).unwrap();
        let scene = Scene::new(vec![
            Agent::new(&[[0.0, 0.0], [0.3, 0.1], [0.6, 0.2], [0.9, 0.3]]).with_heading(0.3),
            Agent::new(&[[5.0, 1.0], [5.0, 1.4], [5.0, 1.8], [5.0, 2.2]]).with_heading(1.5),
        ]);
        let pred = model.predict(&scene, Rollout::Interactive).unwrap();
        let mut s = HdrSampler::new(4000, 1);
        for n in 0..2 {
            for t in [0, 4] {
                let m = pred.mean(n, 0, t);
                let c = pred.cov(n, 0, t);
                let y = m + Vector2::new(0.6 * c[(0, 0)].sqrt(), -0.4 * c[(1, 1)].sqrt());
                let d = y - m;
                let want = gaussian_hdr_level((d.transpose() * c.try_inverse().unwrap() * d)[0]);
                let got = s.level(&pred, n, t, [y.x, y.y]);
                let se = (want * (1.0 - want) / 4000.0).sqrt();
                assert!(
                    (got - want).abs() <= 4.0 * se + 1e-3,
                    "{n} {t}: {got} vs {want}"
                );
            }
        }
    }
}
