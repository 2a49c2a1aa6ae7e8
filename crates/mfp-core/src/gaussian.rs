//! The per-step bivariate normal of the output head, kept in its local parameterisation
//! (log standard deviations and the pre-tanh correlation) so that log-densities stay finite and
//! accurate as |ρ| → 1 or σ under/overflows. All probability math is f64.

use nalgebra::{Matrix2, Vector2};
#[cfg(feature = "sampling")]
use rand::Rng;
#[cfg(feature = "sampling")]
use rand_distr::StandardNormal;

use crate::config::SigmaConvention;

const LN_2PI: f64 = 1.837_877_066_409_345_5;
const LN_2: f64 = std::f64::consts::LN_2;

/// One step's Gaussian in the agent's point-of-view frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalGaussian {
    /// Mean in the local frame (network mean plus `y_mean`, plus the prior path with one).
    pub mean: Vector2<f64>,
    pub log_sigma_x: f64,
    pub log_sigma_y: f64,
    /// Correlation before `tanh`, so `1 − ρ²` can be formed without cancellation.
    pub rho_raw: f64,
}

/// `ln cosh(x)` without overflow.
fn ln_cosh(x: f64) -> f64 {
    let a = x.abs();
    a + (-2.0 * a).exp().ln_1p() - LN_2
}

/// A [`LocalGaussian`]'s log-density with its per-Gaussian constants computed once; the
/// same arithmetic in the same order as before, so the same bits.
#[derive(Debug, Clone, Copy)]
pub struct Density {
    mean: Vector2<f64>,
    inv_sigma_x: f64,
    inv_sigma_y: f64,
    positive: bool,
    /// cosh²(raw) = 1/(1 − ρ²).
    cosh2: f64,
    /// 1 + e^{−2|raw|}.
    one_plus_e: f64,
    /// −ln 2π − ln σx − ln σy − ½ ln(1 − ρ²).
    base: f64,
}

impl Density {
    pub fn log_density(&self, local: Vector2<f64>) -> f64 {
        let u = (local.x - self.mean.x) * self.inv_sigma_x;
        let v = (local.y - self.mean.y) * self.inv_sigma_y;
        // q/(1 − ρ²) with q = u² + v² − 2ρuv, without the cancellation of `1 − ρ` once tanh
        // rounds to ±1: q = (u ∓ v)² ± 2(1 ∓ ρ)uv and (1 ∓ ρ)cosh²(raw) = (1 + e^{−2|raw|})/2.
        let (d, s) = if self.positive {
            (u - v, 1.0)
        } else {
            (u + v, -1.0)
        };
        // On the ridge (d = 0) cosh² may overflow: 0 · inf must not turn into NaN.
        let ridge = if d == 0.0 { 0.0 } else { d * d * self.cosh2 };
        let q_over = ridge + s * u * v * self.one_plus_e;
        self.base - 0.5 * q_over
    }
}

impl LocalGaussian {
    /// From the output layer's raw 5-vector (before exp/tanh) and the step's `y_mean`.
    pub fn from_raw(raw: &[f32], y_mean: [f32; 2], sigma: SigmaConvention) -> Self {
        let sign = match sigma {
            SigmaConvention::InverseStd => -1.0,
            SigmaConvention::Std => 1.0,
        };
        LocalGaussian {
            mean: Vector2::new(
                raw[0] as f64 + y_mean[0] as f64,
                raw[1] as f64 + y_mean[1] as f64,
            ),
            log_sigma_x: sign * raw[2] as f64,
            log_sigma_y: sign * raw[3] as f64,
            rho_raw: raw[4] as f64,
        }
    }

    /// From the raw 5-vector and what a zero network mean stands for at this step, `base`
    /// (`y_mean` plus the prior path, see [`crate::prior`]).
    pub fn from_raw_base(raw: &[f32], base: [f64; 2], sigma: SigmaConvention) -> Self {
        let mut g = LocalGaussian::from_raw(raw, [0.0; 2], sigma);
        g.mean = Vector2::new(raw[0] as f64 + base[0], raw[1] as f64 + base[1]);
        g
    }

    pub fn sigma(&self) -> (f64, f64) {
        (self.log_sigma_x.exp(), self.log_sigma_y.exp())
    }
    pub fn rho(&self) -> f64 {
        self.rho_raw.tanh()
    }

    pub fn covariance(&self) -> Matrix2<f64> {
        let (sx, sy) = self.sigma();
        let c = self.rho() * sx * sy;
        Matrix2::new(sx * sx, c, c, sy * sy)
    }

    /// Exact log-density (nats) of a point given in the same local frame.
    pub fn log_density(&self, local: Vector2<f64>) -> f64 {
        self.density().log_density(local)
    }

    /// The point-independent part of [`log_density`](Self::log_density), for evaluating
    /// many points (Monte-Carlo HDR levels) without its five transcendental calls each time.
    pub fn density(&self) -> Density {
        let lc = ln_cosh(self.rho_raw);
        let a = self.rho_raw.abs();
        Density {
            mean: self.mean,
            inv_sigma_x: (-self.log_sigma_x).exp(),
            inv_sigma_y: (-self.log_sigma_y).exp(),
            positive: self.rho_raw >= 0.0,
            cosh2: (2.0 * lc).exp(),
            one_plus_e: 1.0 + (-2.0 * a).exp(),
            base: -LN_2PI - self.log_sigma_x - self.log_sigma_y + lc,
        }
    }

    /// `−ln 2π − ½ ln|Σ|`: the log-density at the mean.
    pub fn log_norm(&self) -> f64 {
        -LN_2PI - self.log_sigma_x - self.log_sigma_y + ln_cosh(self.rho_raw)
    }

    /// `Σ^{−1/2} (local − μ)` with the symmetric square root, `(Σ⁻¹ + s I) / t` for
    /// `s = √|Σ⁻¹|`, `t = √(tr Σ⁻¹ + 2s)`: it commutes with rotations, so the whitened error is
    /// the same in every frame (crate::time_correlation).
    pub fn whiten(&self, local: Vector2<f64>) -> Vector2<f64> {
        let (ix, iy) = ((-self.log_sigma_x).exp(), (-self.log_sigma_y).exp());
        let ch = ln_cosh(self.rho_raw).exp();
        let ch2 = ch * ch;
        let (a, c, b) = (ch2 * ix * ix, ch2 * iy * iy, -self.rho() * ch2 * ix * iy);
        let s = ch * ix * iy;
        let t = (a + c + 2.0 * s).sqrt();
        let d = local - self.mean;
        Vector2::new((a + s) * d.x + b * d.y, b * d.x + (c + s) * d.y) / t
    }

    /// `μ + Σ^{1/2} z` with the symmetric square root (the inverse of [`whiten`](Self::whiten)).
    pub fn colour(&self, z: Vector2<f64>) -> Vector2<f64> {
        let (sx, sy) = self.sigma();
        let s = sx * sy * (-ln_cosh(self.rho_raw)).exp();
        let b = self.rho() * sx * sy;
        let t = (sx * sx + sy * sy + 2.0 * s).sqrt();
        self.mean + Vector2::new((sx * sx + s) * z.x + b * z.y, b * z.x + (sy * sy + s) * z.y) / t
    }

    /// A draw in the local frame.
    #[cfg(feature = "sampling")]
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Vector2<f64> {
        let z1: f64 = rng.sample(StandardNormal);
        let z2: f64 = rng.sample(StandardNormal);
        let (sx, sy) = self.sigma();
        let rho = self.rho();
        let sech = (-ln_cosh(self.rho_raw)).exp();
        self.mean + Vector2::new(sx * z1, sy * (rho * z1 + sech * z2))
    }
}

/// `ln Σ exp(x)`, stable; `-inf` for an empty or all `-inf` input.
pub fn log_sum_exp(xs: &[f64]) -> f64 {
    let m = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if m == f64::NEG_INFINITY || m.is_nan() {
        return m;
    }
    if m == f64::INFINITY {
        return m;
    }
    m + xs.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

/// `ln softmax(logits)` in f64.
pub fn log_softmax(logits: &[f32]) -> Vec<f64> {
    let mut out = Vec::with_capacity(logits.len());
    log_softmax_into(logits, &mut out);
    out
}

/// Append `ln softmax(logits)` (f64) to `out` without allocating.
pub fn log_softmax_into(logits: &[f32], out: &mut Vec<f64>) {
    let m = logits.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b)) as f64;
    let z = m + logits
        .iter()
        .map(|&x| (x as f64 - m).exp())
        .sum::<f64>()
        .ln();
    out.extend(logits.iter().map(|&x| x as f64 - z));
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn g(rho_raw: f64) -> LocalGaussian {
        LocalGaussian {
            mean: Vector2::new(1.0, -2.0),
            log_sigma_x: 0.3f64.ln(),
            log_sigma_y: 2.0f64.ln(),
            rho_raw,
        }
    }

    /// Closed form: log N(y; μ, Σ) = −ln 2π − ½ ln|Σ| − ½ dᵀ Σ⁻¹ d.
    /// whiten is Σ^{−1/2}(y − μ) for the symmetric root: its square is the Mahalanobis
    /// distance, it commutes with rotations, and colour inverts it.
    #[test]
    fn whiten_is_the_symmetric_inverse_root() {
        for rho_raw in [-1.5, 0.0, 0.4, 2.0] {
            let gg = g(rho_raw);
            let s = gg.covariance();
            let y = Vector2::new(1.4, -0.5);
            let d = y - gg.mean;
            let e = gg.whiten(y);
            let maha = (d.transpose() * s.try_inverse().unwrap() * d)[0];
            assert!((e.norm_squared() - maha).abs() < 1e-9 * maha.max(1.0));
            assert!((gg.colour(e) - y).norm() < 1e-12);
            let want = -LN_2PI - 0.5 * s.determinant().ln();
            assert!((gg.log_norm() - want).abs() < 1e-12);
            // The same Gaussian written in a frame rotated by 0.7 rad.
            let rot = nalgebra::Rotation2::new(0.7).into_inner();
            let cov_r = rot * s * rot.transpose();
            let r = rot * e;
            let d_r = rot * d;
            // Σ_r^{1/2} (R e) = R Σ^{1/2} e = R d: the rotated error whitens to the rotated e.
            let (val, vec) = {
                let eig = cov_r.symmetric_eigen();
                (eig.eigenvalues, eig.eigenvectors)
            };
            let root = vec * Matrix2::from_diagonal(&val.map(f64::sqrt)) * vec.transpose();
            assert!((root * r - d_r).norm() < 1e-9, "rho_raw {rho_raw}");
        }
    }

    #[test]
    fn log_density_matches_the_closed_form() {
        for rho_raw in [-1.5, 0.0, 0.4, 2.0] {
            let gg = g(rho_raw);
            let s = gg.covariance();
            let y = Vector2::new(1.4, -0.5);
            let d = y - gg.mean;
            let inv = s.try_inverse().unwrap();
            let want = -LN_2PI - 0.5 * s.determinant().ln() - 0.5 * (d.transpose() * inv * d)[0];
            assert!(
                (gg.log_density(y) - want).abs() < 1e-10,
                "rho_raw {rho_raw}"
            );
        }
    }

    #[test]
    fn near_degenerate_correlation_stays_finite_on_the_line() {
        // ρ = tanh(30) rounds to 1 in f64, yet the density on the correlation line is finite.
        let gg = LocalGaussian {
            mean: Vector2::zeros(),
            log_sigma_x: 0.0,
            log_sigma_y: 0.0,
            rho_raw: 30.0,
        };
        let v = gg.log_density(Vector2::zeros());
        assert!(v.is_finite() && v > 20.0, "{v}");
    }

    #[test]
    fn samples_have_the_model_covariance() {
        let gg = g(0.8);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 200_000;
        let xs: Vec<Vector2<f64>> = (0..n).map(|_| gg.sample(&mut rng)).collect();
        let mean = xs.iter().sum::<Vector2<f64>>() / n as f64;
        let cov = xs
            .iter()
            .map(|x| (x - mean) * (x - mean).transpose())
            .sum::<Matrix2<f64>>()
            / n as f64;
        assert!((mean - gg.mean).norm() < 0.02);
        assert!((cov - gg.covariance()).norm() < 0.03 * gg.covariance().norm());
    }

    #[test]
    fn log_sum_exp_is_stable() {
        assert!((log_sum_exp(&[1000.0, 1000.0]) - (1000.0 + LN_2)).abs() < 1e-12);
        assert_eq!(log_sum_exp(&[]), f64::NEG_INFINITY);
        let p: f64 = log_softmax(&[1.0, 2.0, 3.0]).iter().map(|x| x.exp()).sum();
        assert!((p - 1.0).abs() < 1e-12);
    }
}
