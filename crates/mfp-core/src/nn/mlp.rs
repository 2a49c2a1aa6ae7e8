//! A stack of `Linear` layers with ReLU between them: the key, slot-history and slot-position
//! networks of the dynamic attention encoder (`nn.Sequential(Linear, ReLU, Linear, ...)`).

use super::activation::relu_inplace;
use super::linear::Linear;
use crate::error::Result;
use crate::vars::VarBuilder;

#[derive(Debug, Clone)]
pub struct Mlp {
    layers: Vec<Linear>,
}

/// Reusable intermediate buffers for [`Mlp::forward_with`].
#[derive(Debug, Clone, Default)]
pub struct MlpScratch {
    a: Vec<f32>,
    b: Vec<f32>,
}

impl MlpScratch {
    pub fn heap_bytes(&self) -> usize {
        (self.a.capacity() + self.b.capacity()) * 4
    }
}

impl Mlp {
    pub fn new(layers: Vec<Linear>) -> Self {
        Mlp { layers }
    }
    /// An `nn.Sequential(Linear, ReLU, Linear, …)` through `dims`: its linears are the
    /// submodules `0`, `2`, `4`, … of `vb` (`None`: only recorded).
    pub fn build(vb: &mut VarBuilder<'_>, dims: &[usize]) -> Result<Option<Self>> {
        let mut layers = Some(Vec::with_capacity(dims.len().saturating_sub(1)));
        for (i, (&d_in, &d_out)) in dims.iter().zip(dims.iter().skip(1)).enumerate() {
            let layer = Linear::build(&mut vb.pp(2 * i), d_in, d_out)?;
            layers = layers.zip(layer).map(|(mut v, l)| {
                v.push(l);
                v
            });
        }
        Ok(layers.map(Mlp::new))
    }

    pub fn in_dim(&self) -> usize {
        self.layers.first().map_or(0, Linear::in_dim)
    }
    pub fn out_dim(&self) -> usize {
        self.layers.last().map_or(0, Linear::out_dim)
    }
    pub fn layers(&self) -> &[Linear] {
        &self.layers
    }
    pub(crate) fn layers_mut(&mut self) -> &mut [Linear] {
        &mut self.layers
    }

    /// Forward `rows` rows; ReLU after every layer but the last.
    pub fn forward(&self, x: &[f32], rows: usize, y: &mut [f32]) {
        self.forward_with(x, rows, y, &mut MlpScratch::default());
    }

    /// As [`forward`](Self::forward), allocation-free once `scratch` has grown.
    pub fn forward_with(&self, x: &[f32], rows: usize, y: &mut [f32], s: &mut MlpScratch) {
        let last = self.layers.len().saturating_sub(1);
        let mut src_is_x = true;
        for (i, layer) in self.layers.iter().enumerate() {
            let n = rows * layer.out_dim();
            if i == last {
                let src: &[f32] = if src_is_x { x } else { &s.a };
                layer.forward(src, rows, &mut y[..n]);
            } else {
                grow(&mut s.b, n);
                let src: &[f32] = if src_is_x { x } else { &s.a };
                layer.forward(src, rows, &mut s.b[..n]);
                relu_inplace(&mut s.b[..n]);
                std::mem::swap(&mut s.a, &mut s.b);
                src_is_x = false;
            }
        }
    }
}

/// Make `v` at least `n` long (never shrinks, so steady state does not allocate).
pub fn grow(v: &mut Vec<f32>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}
