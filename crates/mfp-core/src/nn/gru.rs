//! PyTorch-exact GRU: gate order (r, z, n) in the stacked weights,
//! `n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))`, `h' = (1 − z) ⊙ n + z ⊙ h`.
//!
//! [`Gru`] is multi-layer and optionally bidirectional, kept in the shape the rollouts need:
//! - both directions' input weights of a layer stacked into one packed matrix, so one product
//!   gives all input gates;
//! - the first layer's input weights split at a column (`split`): the decoder's input is
//!   `[enc; pos_enc; ego]` and `enc` is constant over the horizon, so its gates are computed
//!   once per rollout and only the few dynamic columns are multiplied at every step.
//!
//! A layer's hidden state for `rows` sequences is `rows × (directions · hidden)`, direction d in
//! columns `d·hidden..`, which is also exactly the layer's output row.

use mfp_kernels::{gemm, gru_gates, PackedMatrix};

use crate::error::Result;
use crate::vars::VarBuilder;

/// Raw PyTorch tensors of one direction of one layer.
#[derive(Debug, Clone)]
pub struct CellWeights {
    /// `[3H, in]`.
    pub w_ih: Vec<f32>,
    /// `[3H, H]`.
    pub w_hh: Vec<f32>,
    pub b_ih: Vec<f32>,
    pub b_hh: Vec<f32>,
}

#[derive(Debug, Clone)]
struct Layer {
    input: usize,
    split: usize,
    /// Columns `0..split` of the stacked `[D·3H, in]` input weights.
    ih_const: PackedMatrix,
    /// Columns `split..in`.
    ih_dyn: PackedMatrix,
    ih_bias: Vec<f32>,
    hh: Vec<PackedMatrix>,
    hh_bias: Vec<Vec<f32>>,
}

#[derive(Debug, Clone)]
pub struct Gru {
    layers: Vec<Layer>,
    directions: usize,
    hidden: usize,
}

impl Gru {
    /// `cells[layer * directions + direction]`; the first layer's input is split at `split`.
    pub fn from_weights(
        cells: &[CellWeights],
        input: usize,
        hidden: usize,
        layers: usize,
        bidirectional: bool,
        split: usize,
    ) -> Self {
        let dirs = if bidirectional { 2 } else { 1 };
        let layers = (0..layers)
            .map(|l| {
                let cs = &cells[l * dirs..(l + 1) * dirs];
                let in_dim = if l == 0 { input } else { hidden * dirs };
                let split = if l == 0 { split.min(in_dim) } else { in_dim };
                let parts: Vec<&[f32]> = cs.iter().map(|c| c.w_ih.as_slice()).collect();
                Layer {
                    input: in_dim,
                    split,
                    ih_const: PackedMatrix::pack_stacked(&parts, in_dim, 0..split),
                    ih_dyn: PackedMatrix::pack_stacked(&parts, in_dim, split..in_dim),
                    ih_bias: cs.iter().flat_map(|c| c.b_ih.iter().copied()).collect(),
                    hh: cs
                        .iter()
                        .map(|c| PackedMatrix::pack(&c.w_hh, 3 * hidden, hidden, 0..hidden))
                        .collect(),
                    hh_bias: cs.iter().map(|c| c.b_hh.clone()).collect(),
                }
            })
            .collect();
        Gru {
            layers,
            directions: dirs,
            hidden,
        }
    }

    /// A `torch.nn.GRU` (`weight_ih_l0`, `weight_hh_l0_reverse`, … of `vb`); the first layer's
    /// input columns `0..split` are the constant part (`None`: only recorded).
    pub fn build(
        vb: &mut VarBuilder<'_>,
        input: usize,
        hidden: usize,
        layers: usize,
        bidirectional: bool,
        split: usize,
    ) -> Result<Option<Self>> {
        let dirs = if bidirectional { 2 } else { 1 };
        let g = 3 * hidden;
        let mut cells = Some(Vec::with_capacity(layers * dirs));
        for l in 0..layers {
            let in_dim = if l == 0 { input } else { hidden * dirs };
            for d in 0..dirs {
                let sfx = if d == 0 { "" } else { "_reverse" };
                let w_ih = vb.tensor(&format!("weight_ih_l{l}{sfx}"), &[g, in_dim])?;
                let w_hh = vb.tensor(&format!("weight_hh_l{l}{sfx}"), &[g, hidden])?;
                let b_ih = vb.tensor(&format!("bias_ih_l{l}{sfx}"), &[g])?;
                let b_hh = vb.tensor(&format!("bias_hh_l{l}{sfx}"), &[g])?;
                let cell =
                    w_ih.zip(w_hh)
                        .zip(b_ih.zip(b_hh))
                        .map(|((w_ih, w_hh), (b_ih, b_hh))| CellWeights {
                            w_ih,
                            w_hh,
                            b_ih,
                            b_hh,
                        });
                cells = cells.zip(cell).map(|(mut v, c)| {
                    v.push(c);
                    v
                });
            }
        }
        Ok(cells
            .map(|cells| Gru::from_weights(&cells, input, hidden, layers, bidirectional, split)))
    }

    pub fn layers(&self) -> usize {
        self.layers.len()
    }
    /// Every packed weight matrix, for [`Model::with_weight_precision`](crate::Model::with_weight_precision).
    pub(crate) fn packed_mut(&mut self) -> impl Iterator<Item = &mut PackedMatrix> {
        self.layers.iter_mut().flat_map(|l| {
            [&mut l.ih_const, &mut l.ih_dyn]
                .into_iter()
                .chain(l.hh.iter_mut())
        })
    }
    pub fn directions(&self) -> usize {
        self.directions
    }
    pub fn hidden_size(&self) -> usize {
        self.hidden
    }
    pub fn input_size(&self) -> usize {
        self.layers.first().map_or(0, |l| l.input)
    }
    /// Columns of the first layer's input that [`const_gates`](Self::const_gates) covers.
    pub fn split(&self) -> usize {
        self.layers.first().map_or(0, |l| l.split)
    }
    pub fn output_size(&self) -> usize {
        self.directions * self.hidden
    }
    /// Width of a row of input gates (`directions · 3 · hidden`).
    pub fn gates_width(&self) -> usize {
        self.directions * 3 * self.hidden
    }

    /// Input gates of layer `l` for full input rows `x` (stride `xs`) into `gi`
    /// (`rows × gates_width`), bias included.
    pub fn input_gates(&self, l: usize, x: &[f32], xs: usize, rows: usize, gi: &mut [f32]) {
        self.layer_const_gates(l, x, xs, rows, gi);
        let layer = &self.layers[l];
        if layer.split < layer.input {
            let gw = self.gates_width();
            gemm(
                &x[layer.split..],
                xs,
                rows,
                &layer.ih_dyn,
                None,
                gi,
                gw,
                true,
            );
        }
    }

    /// First-layer gates of the constant columns only (bias included).
    pub fn const_gates(&self, x: &[f32], xs: usize, rows: usize, gi: &mut [f32]) {
        self.layer_const_gates(0, x, xs, rows, gi);
    }

    /// Layer `l`'s gates of its constant columns, bias included (overwrites `gi`).
    fn layer_const_gates(&self, l: usize, x: &[f32], xs: usize, rows: usize, gi: &mut [f32]) {
        let (layer, gw) = (&self.layers[l], self.gates_width());
        gemm(
            x,
            xs,
            rows,
            &layer.ih_const,
            Some(&layer.ih_bias),
            gi,
            gw,
            false,
        );
    }

    /// Add the first layer's dynamic columns' contribution (`x` holds only those columns).
    pub fn add_dyn_gates(&self, x: &[f32], xs: usize, rows: usize, gi: &mut [f32]) {
        let layer = &self.layers[0];
        if layer.split < layer.input {
            gemm(
                x,
                xs,
                rows,
                &layer.ih_dyn,
                None,
                gi,
                self.gates_width(),
                true,
            );
        }
    }

    /// Advance direction `d` of layer `l` by one step: `gi` holds the layer's input gates
    /// (`rows × gates_width`), `h` its state (`rows × output_size`), `gh` is scratch
    /// (`rows × 3H`).
    pub fn recur(
        &self,
        l: usize,
        d: usize,
        gi: &[f32],
        h: &mut [f32],
        gh: &mut [f32],
        rows: usize,
    ) {
        let layer = &self.layers[l];
        let (hs, w) = (self.hidden, self.output_size());
        gemm(
            &h[d * hs..],
            w,
            rows,
            &layer.hh[d],
            Some(&layer.hh_bias[d]),
            gh,
            3 * hs,
            false,
        );
        gru_gates(
            &gi[d * 3 * hs..],
            self.gates_width(),
            gh,
            3 * hs,
            &mut h[d * hs..],
            w,
            rows,
            hs,
        );
    }

    /// Length of the state buffer used by [`step`](Self::step): `layers × rows × output_size`.
    pub fn state_len(&self, rows: usize) -> usize {
        self.layers.len() * rows * self.output_size()
    }

    /// One time step (sequence length 1) for `rows` sequences with carried `state`; `out`
    /// receives the last layer's `rows × output_size`. Allocates scratch: for tests and tools.
    pub fn step(&self, x: &[f32], state: &mut [f32], rows: usize, out: &mut [f32]) {
        let w = self.output_size();
        let mut gi = vec![0.0; rows * self.gates_width()];
        let mut gh = vec![0.0; rows * 3 * self.hidden];
        for l in 0..self.layers.len() {
            let (before, rest) = state.split_at_mut(l * rows * w);
            let h = &mut rest[..rows * w];
            if l == 0 {
                self.input_gates(0, x, self.input_size(), rows, &mut gi);
            } else {
                self.input_gates(l, &before[(l - 1) * rows * w..], w, rows, &mut gi);
            }
            for d in 0..self.directions {
                self.recur(l, d, &gi, h, &mut gh, rows);
            }
        }
        out.copy_from_slice(&state[(self.layers.len() - 1) * rows * w..]);
    }

    /// A whole sequence, time-major (`steps × rows × input` → `steps × rows × output_size`),
    /// hidden states from zero; the reverse direction walks the sequence backwards.
    /// Allocates scratch: for tests and tools.
    pub fn sequence(&self, x: &[f32], steps: usize, rows: usize, out: &mut [f32]) {
        let w = self.output_size();
        let gw = self.gates_width();
        let mut input = x.to_vec();
        let mut xs = self.input_size();
        let mut gi = vec![0.0; steps * rows * gw];
        let mut gh = vec![0.0; rows * 3 * self.hidden];
        let mut h = vec![0.0; rows * w];
        let mut layer_out = vec![0.0; steps * rows * w];
        for l in 0..self.layers.len() {
            self.input_gates(l, &input, xs, steps * rows, &mut gi);
            for d in 0..self.directions {
                h.fill(0.0);
                for i in 0..steps {
                    let t = if d == 0 { i } else { steps - 1 - i };
                    self.recur(l, d, &gi[t * rows * gw..], &mut h, &mut gh, rows);
                    for r in 0..rows {
                        let o = (t * rows + r) * w + d * self.hidden;
                        layer_out[o..o + self.hidden].copy_from_slice(
                            &h[r * w + d * self.hidden..r * w + (d + 1) * self.hidden],
                        );
                    }
                }
            }
            input.clone_from(&layer_out);
            xs = w;
        }
        out.copy_from_slice(&layer_out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::activation::sigmoid;

    fn cell(inp: usize, hs: usize, seed: f32) -> CellWeights {
        let v = |n: usize, s: f32| {
            (0..n)
                .map(|i| ((i as f32 + s) * 0.731).sin() * 0.5)
                .collect()
        };
        CellWeights {
            w_ih: v(3 * hs * inp, seed),
            w_hh: v(3 * hs * hs, seed + 10.0),
            b_ih: v(3 * hs, seed + 20.0),
            b_hh: v(3 * hs, seed + 30.0),
        }
    }

    fn gru(inp: usize, hs: usize, layers: usize, bi: bool, split: usize) -> Gru {
        let dirs = if bi { 2 } else { 1 };
        let cells: Vec<CellWeights> = (0..layers * dirs)
            .map(|i| cell(if i < dirs { inp } else { hs * dirs }, hs, i as f32))
            .collect();
        Gru::from_weights(&cells, inp, hs, layers, bi, split)
    }

    #[test]
    fn sequence_equals_steps_for_unidirectional() {
        let g = gru(3, 5, 2, false, 3);
        let (steps, rows) = (6, 2);
        let x: Vec<f32> = (0..steps * rows * 3)
            .map(|i| (i as f32 * 0.3).sin())
            .collect();
        let mut seq = vec![0.0; steps * rows * 5];
        g.sequence(&x, steps, rows, &mut seq);
        let mut state = vec![0.0; g.state_len(rows)];
        let mut out = vec![0.0; rows * 5];
        for t in 0..steps {
            g.step(
                &x[t * rows * 3..(t + 1) * rows * 3],
                &mut state,
                rows,
                &mut out,
            );
            for (a, b) in out.iter().zip(&seq[t * rows * 5..(t + 1) * rows * 5]) {
                assert!((a - b).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn splitting_the_input_columns_changes_nothing() {
        let (a, b) = (gru(7, 4, 2, true, 7), gru(7, 4, 2, true, 3));
        let x: Vec<f32> = (0..5 * 7).map(|i| (i as f32 * 0.41).cos()).collect();
        let (mut ya, mut yb) = (vec![0.0; 5 * 8], vec![0.0; 5 * 8]);
        a.sequence(&x, 5, 1, &mut ya);
        b.sequence(&x, 5, 1, &mut yb);
        for (p, q) in ya.iter().zip(&yb) {
            assert!((p - q).abs() < 1e-6);
        }
    }

    #[test]
    fn reverse_direction_walks_backwards() {
        // Same weights in both directions: reversing the input mirrors the output halves.
        let c = cell(2, 4, 0.0);
        let g = Gru::from_weights(&[c.clone(), c], 2, 4, 1, true, 2);
        let steps = 5;
        let x: Vec<f32> = (0..steps * 2).map(|i| (i as f32 * 0.7).cos()).collect();
        let xr: Vec<f32> = x.chunks(2).rev().flatten().copied().collect();
        let (mut a, mut b) = (vec![0.0; steps * 8], vec![0.0; steps * 8]);
        g.sequence(&x, steps, 1, &mut a);
        g.sequence(&xr, steps, 1, &mut b);
        for t in 0..steps {
            let (at, bt) = (
                &a[t * 8..t * 8 + 8],
                &b[(steps - 1 - t) * 8..(steps - t) * 8],
            );
            for j in 0..4 {
                assert!((at[j] - bt[4 + j]).abs() < 1e-6);
                assert!((at[4 + j] - bt[j]).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn single_step_matches_the_equations() {
        let c = CellWeights {
            w_ih: vec![0.5, -1.0, 2.0],
            w_hh: vec![0.3, 0.7, -0.4],
            b_ih: vec![0.1, 0.2, 0.3],
            b_hh: vec![-0.1, 0.0, 0.05],
        };
        let g = Gru::from_weights(&[c], 1, 1, 1, false, 1);
        let (x, h0) = (0.8f32, -0.6f32);
        let r = sigmoid(0.5 * x + 0.1 + 0.3 * h0 - 0.1);
        let z = sigmoid(-x + 0.2 + 0.7 * h0);
        let n = (2.0 * x + 0.3 + r * (-0.4 * h0 + 0.05)).tanh();
        let want = (1.0 - z) * n + z * h0;
        let mut state = [h0];
        let mut out = [0.0];
        g.step(&[x], &mut state, 1, &mut out);
        assert!((out[0] - want).abs() < 1e-6, "{} vs {want}", out[0]);
    }
}
