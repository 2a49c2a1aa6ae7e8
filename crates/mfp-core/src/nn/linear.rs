//! `Linear`: y = x Wᵀ + b with PyTorch's `[out, in]` weight layout.
//!
//! ```
//! use mfp_core::nn::Linear;
//! let lin = Linear::new(vec![1.0, 2.0, 3.0, 4.0], vec![0.5, -0.5], 2, 2).unwrap();
//! let mut y = [0.0; 2];
//! lin.forward(&[1.0, 1.0], 1, &mut y);
//! assert_eq!(y, [3.5, 6.5]);
//! ```

use crate::error::{MfpError, Result};

#[derive(Debug, Clone)]
pub struct Linear {
    /// `[out, in]`, row-major, as in a PyTorch `state_dict`.
    weight: Vec<f32>,
    bias: Vec<f32>,
    in_dim: usize,
    out_dim: usize,
}

impl Linear {
    pub fn new(weight: Vec<f32>, bias: Vec<f32>, in_dim: usize, out_dim: usize) -> Result<Self> {
        if weight.len() != in_dim * out_dim || bias.len() != out_dim {
            return Err(MfpError::Shape {
                name: "linear".into(),
                expected: vec![out_dim, in_dim],
                found: vec![bias.len(), weight.len() / out_dim.max(1)],
            });
        }
        Ok(Linear {
            weight,
            bias,
            in_dim,
            out_dim,
        })
    }

    pub fn in_dim(&self) -> usize {
        self.in_dim
    }
    pub fn out_dim(&self) -> usize {
        self.out_dim
    }
    pub fn weight(&self) -> &[f32] {
        &self.weight
    }
    pub fn bias(&self) -> &[f32] {
        &self.bias
    }

    /// `rows` input rows of `in_dim` → `rows` output rows of `out_dim`.
    pub fn forward(&self, x: &[f32], rows: usize, y: &mut [f32]) {
        debug_assert_eq!(x.len(), rows * self.in_dim);
        debug_assert_eq!(y.len(), rows * self.out_dim);
        for (xr, yr) in x
            .chunks_exact(self.in_dim)
            .zip(y.chunks_exact_mut(self.out_dim))
        {
            for ((yo, wo), bo) in yr
                .iter_mut()
                .zip(self.weight.chunks_exact(self.in_dim))
                .zip(&self.bias)
            {
                *yo = bo + dot(wo, xr);
            }
        }
    }

    /// Like [`forward`](Self::forward) but only over the first `in_cols` input columns
    /// (the rest of the input is known to be zero), without the bias.
    pub fn forward_prefix_no_bias(&self, x: &[f32], in_cols: usize, rows: usize, y: &mut [f32]) {
        debug_assert!(in_cols <= self.in_dim);
        for (xr, yr) in x
            .chunks_exact(in_cols)
            .zip(y.chunks_exact_mut(self.out_dim))
            .take(rows)
        {
            for (yo, wo) in yr.iter_mut().zip(self.weight.chunks_exact(self.in_dim)) {
                *yo = dot(&wo[..in_cols], xr);
            }
        }
    }
}

/// Dot product with eight independent accumulators, so the compiler can vectorise it.
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = (acc[0] + acc[4]) + (acc[1] + acc[5]) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_matches_naive_sum_for_all_lengths() {
        for n in 0..40 {
            let a: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin()).collect();
            let b: Vec<f32> = (0..n).map(|i| (i as f32 * 0.11).cos()).collect();
            let naive: f64 = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (*x as f64) * (*y as f64))
                .sum();
            assert!((dot(&a, &b) as f64 - naive).abs() < 1e-5, "n = {n}");
        }
    }

    #[test]
    fn batched_rows_are_independent() {
        let lin = Linear::new(vec![1.0, -1.0, 0.5, 2.0, 0.0, 1.0], vec![0.0, 1.0], 3, 2).unwrap();
        let mut y = [0.0; 4];
        lin.forward(&[1.0, 2.0, 3.0, 0.0, 0.0, 1.0], 2, &mut y);
        assert_eq!(y, [0.5, 6.0, 0.5, 2.0]);
    }

    #[test]
    fn wrong_sizes_are_refused() {
        assert!(Linear::new(vec![0.0; 5], vec![0.0; 2], 3, 2).is_err());
    }
}
