//! How a mode's errors at different steps of the horizon move together (config
//! `time_correlation`, docs/model-format.md).
//!
//! MFP's per-step Gaussians are independent across time given the mode, but real paths are
//! not: an agent ahead of the mean at one step is ahead at the next as well. With a correlation
//! matrix R `[T, T]` the mode's path is `y_t = μ_t + Σ_t^{1/2} e_t`, `e = (e_1 … e_T)` Gaussian
//! with `Cov(e_t, e_s) = R_ts · I₂` (Σ^{1/2} the symmetric square root, so the model does not
//! depend on the frame it is written in). Every per-step marginal stays `N(μ_t, Σ_t)`; the
//! trajectory density and the samples become those of the correlated path, and R = I is the
//! independent model exactly.

use nalgebra::Vector2;

use crate::error::{MfpError, Result};

/// Tolerance on symmetry and the unit diagonal: JSON written from float64 round-trips exactly,
/// so this only forgives matrices assembled with rounding.
const TOL: f64 = 1e-9;
/// Smallest Cholesky pivot accepted: below it R is (numerically) singular and its inverse,
/// which the density uses, is meaningless.
const MIN_PIVOT: f64 = 1e-12;

/// A validated correlation matrix with its Cholesky factor and log-determinant.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeCorrelation {
    steps: usize,
    /// Lower-triangular L with R = L Lᵀ, row-major `[T, T]`.
    chol: Vec<f64>,
    /// ln |R|.
    log_det: f64,
}

impl TimeCorrelation {
    /// Check `rows` (the config field) against `steps` = `fut_steps` and factor it.
    pub fn new(rows: &[Vec<f64>], steps: usize) -> Result<Self> {
        let bad = |why: String| Err(MfpError::config(format!("time_correlation: {why}")));
        if rows.len() != steps || rows.iter().any(|r| r.len() != steps) {
            let widths: Vec<usize> = rows.iter().map(Vec::len).collect();
            return bad(format!(
                "must be {steps} x {steps} (fut_steps), got {} rows of lengths {widths:?}",
                rows.len()
            ));
        }
        for (i, row) in rows.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                if !v.is_finite() || v.abs() > 1.0 + TOL {
                    return bad(format!("entry [{i}][{j}] = {v} is not a correlation"));
                }
                if (v - rows[j][i]).abs() > TOL {
                    return bad(format!(
                        "not symmetric at [{i}][{j}] ({v} vs {})",
                        rows[j][i]
                    ));
                }
            }
            if (row[i] - 1.0).abs() > TOL {
                return bad(format!("diagonal entry [{i}][{i}] = {} is not 1", row[i]));
            }
        }
        let mut chol = vec![0.0; steps * steps];
        let mut log_det = 0.0;
        for i in 0..steps {
            for j in 0..=i {
                let dot: f64 = (0..j)
                    .map(|m| chol[i * steps + m] * chol[j * steps + m])
                    .sum();
                let v = rows[i][j] - dot;
                if i == j {
                    if v <= MIN_PIVOT {
                        return bad(format!("not positive definite (pivot {v:e} at step {i})"));
                    }
                    chol[i * steps + i] = v.sqrt();
                    log_det += v.ln();
                } else {
                    chol[i * steps + j] = v / chol[j * steps + j];
                }
            }
        }
        Ok(TimeCorrelation {
            steps,
            chol,
            log_det,
        })
    }

    pub fn steps(&self) -> usize {
        self.steps
    }

    /// ln |R| (per axis; the path density subtracts it once per axis, ½ each).
    pub fn log_det(&self) -> f64 {
        self.log_det
    }

    /// `Σ_axis e_axisᵀ R⁻¹ e_axis` of the whitened errors `e` `[T]`, by forward substitution
    /// into `buf`.
    pub fn quad_form(&self, e: &[Vector2<f64>], buf: &mut Vec<Vector2<f64>>) -> f64 {
        buf.clear();
        let t_n = self.steps;
        for (i, ei) in e.iter().enumerate().take(t_n) {
            let row = &self.chol[i * t_n..(i + 1) * t_n];
            let acc = buf.iter().zip(row).fold(*ei, |acc, (w, l)| acc - w * *l);
            buf.push(acc / row[i]);
        }
        buf.iter().map(|w| w.norm_squared()).sum()
    }

    /// Turn independent standard normals `z` `[T]` into the correlated `e = L z`, in place.
    pub fn correlate(&self, z: &mut [Vector2<f64>]) {
        let t_n = self.steps.min(z.len());
        // Row i needs z_0..z_i unchanged: go from the last row up.
        for i in (0..t_n).rev() {
            let row = &self.chol[i * self.steps..i * self.steps + i + 1];
            z[i] = row
                .iter()
                .zip(z.iter())
                .fold(Vector2::zeros(), |acc, (l, v)| acc + v * *l);
        }
    }
}
