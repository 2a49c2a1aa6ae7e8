//! A stack of `Linear` layers with ReLU between them: the key, slot-history and slot-position
//! networks of the dynamic attention encoder (`nn.Sequential(Linear, ReLU, Linear, ...)`).

use super::activation::relu_inplace;
use super::Linear;

#[derive(Debug, Clone)]
pub struct Mlp {
    layers: Vec<Linear>,
}

impl Mlp {
    pub fn new(layers: Vec<Linear>) -> Self {
        Mlp { layers }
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

    /// Forward `rows` rows; ReLU after every layer but the last.
    pub fn forward(&self, x: &[f32], rows: usize, y: &mut [f32]) {
        let mut cur = x.to_vec();
        let last = self.layers.len().saturating_sub(1);
        for (i, layer) in self.layers.iter().enumerate() {
            let mut next = vec![0.0; rows * layer.out_dim()];
            layer.forward(&cur, rows, &mut next);
            if i < last {
                relu_inplace(&mut next);
            }
            cur = next;
        }
        y.copy_from_slice(&cur);
    }
}
