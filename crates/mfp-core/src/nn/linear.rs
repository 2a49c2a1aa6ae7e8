//! `Linear`: y = x Wᵀ + b with PyTorch's `[out, in]` weight layout, packed at construction for
//! the matrix kernel.
//!
//! ```
//! use mfp_core::nn::Linear;
//! let lin = Linear::new(vec![1.0, 2.0, 3.0, 4.0], vec![0.5, -0.5], 2, 2).unwrap();
//! let mut y = [0.0; 2];
//! lin.forward(&[1.0, 1.0], 1, &mut y);
//! assert_eq!(y, [3.5, 6.5]);
//! ```

use mfp_kernels::{gemm, PackedMatrix};

use crate::error::{MfpError, Result};
use crate::vars::VarBuilder;

#[derive(Debug, Clone)]
pub struct Linear {
    weight: PackedMatrix,
    bias: Vec<f32>,
}

impl Linear {
    /// `weight` is `[out_dim, in_dim]` row-major, as in a PyTorch `state_dict`.
    pub fn new(weight: Vec<f32>, bias: Vec<f32>, in_dim: usize, out_dim: usize) -> Result<Self> {
        if weight.len() != in_dim * out_dim || bias.len() != out_dim {
            return Err(MfpError::Shape {
                name: "linear".into(),
                expected: vec![out_dim, in_dim],
                found: vec![bias.len(), weight.len() / out_dim.max(1)],
            });
        }
        Ok(Linear {
            weight: PackedMatrix::pack(&weight, out_dim, in_dim, 0..in_dim),
            bias,
        })
    }

    /// `weight` `[out_dim, in_dim]` and `bias` `[out_dim]` of `vb` (`None`: only recorded).
    pub fn build(vb: &mut VarBuilder<'_>, in_dim: usize, out_dim: usize) -> Result<Option<Self>> {
        let w = vb.tensor("weight", &[out_dim, in_dim])?;
        let b = vb.tensor("bias", &[out_dim])?;
        w.zip(b)
            .map(|(w, b)| Linear::new(w, b, in_dim, out_dim))
            .transpose()
    }

    pub fn in_dim(&self) -> usize {
        self.weight.cols()
    }
    pub fn out_dim(&self) -> usize {
        self.weight.rows()
    }
    pub fn packed(&self) -> &PackedMatrix {
        &self.weight
    }
    /// For [`Model::with_weight_precision`](crate::Model::with_weight_precision).
    pub(crate) fn packed_mut(&mut self) -> &mut PackedMatrix {
        &mut self.weight
    }
    pub fn bias(&self) -> &[f32] {
        &self.bias
    }

    /// `rows` contiguous input rows → `rows` contiguous output rows.
    pub fn forward(&self, x: &[f32], rows: usize, y: &mut [f32]) {
        let (i, o) = (self.in_dim(), self.out_dim());
        gemm(x, i, rows, &self.weight, Some(&self.bias), y, o, false);
    }

    /// Rows at arbitrary strides (e.g. one slice of a wider buffer).
    pub fn forward_strided(&self, x: &[f32], xs: usize, rows: usize, y: &mut [f32], ys: usize) {
        gemm(x, xs, rows, &self.weight, Some(&self.bias), y, ys, false);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
