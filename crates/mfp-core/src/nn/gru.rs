//! PyTorch-exact GRU: gate order (r, z, n) in the stacked weights,
//! `n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))`, `h' = (1 − z) ⊙ n + z ⊙ h`.
//!
//! [`Gru`] is multi-layer and optionally bidirectional. It runs either a whole sequence (the
//! reverse direction really walks the sequence backwards) or one step with carried hidden state
//! (what an interactive rollout needs). Hidden state is laid out like PyTorch's `h_n`:
//! `[layer0 fwd, layer0 rev, layer1 fwd, …]`, each block `rows × hidden`.

use super::activation::sigmoid;
use super::Linear;

/// One direction of one layer.
#[derive(Debug, Clone)]
pub struct GruCell {
    ih: Linear,
    hh: Linear,
    hidden: usize,
}

impl GruCell {
    /// `ih`: `[3H, in]`, `hh`: `[3H, H]`, both with their `[3H]` biases.
    pub fn new(ih: Linear, hh: Linear) -> Self {
        let hidden = hh.in_dim();
        GruCell { ih, hh, hidden }
    }
    pub fn input_size(&self) -> usize {
        self.ih.in_dim()
    }
    pub fn hidden_size(&self) -> usize {
        self.hidden
    }
    pub fn ih(&self) -> &Linear {
        &self.ih
    }
    pub fn hh(&self) -> &Linear {
        &self.hh
    }

    /// Advance `rows` hidden states `h` by one input row each. `gi` and `gh` are scratch of
    /// `rows × 3H`.
    pub fn step(&self, x: &[f32], h: &mut [f32], rows: usize, gi: &mut [f32], gh: &mut [f32]) {
        self.ih.forward(x, rows, gi);
        self.step_with_input_gates(gi, h, rows, gh);
    }

    /// Like [`step`](Self::step) with the input gates `x W_ihᵀ + b_ih` already computed.
    pub fn step_with_input_gates(&self, gi: &[f32], h: &mut [f32], rows: usize, gh: &mut [f32]) {
        let hs = self.hidden;
        self.hh.forward(h, rows, gh);
        for ((hr, gir), ghr) in h
            .chunks_exact_mut(hs)
            .zip(gi.chunks_exact(3 * hs))
            .zip(gh.chunks_exact(3 * hs))
        {
            for j in 0..hs {
                let r = sigmoid(gir[j] + ghr[j]);
                let z = sigmoid(gir[hs + j] + ghr[hs + j]);
                let n = (gir[2 * hs + j] + r * ghr[2 * hs + j]).tanh();
                hr[j] = (1.0 - z) * n + z * hr[j];
            }
        }
    }
}

/// A multi-layer, optionally bidirectional GRU (`torch.nn.GRU`, `batch_first = False`).
#[derive(Debug, Clone)]
pub struct Gru {
    /// `cells[layer * directions + direction]`.
    cells: Vec<GruCell>,
    layers: usize,
    directions: usize,
    hidden: usize,
}

impl Gru {
    pub fn new(cells: Vec<GruCell>, layers: usize, bidirectional: bool) -> Self {
        let directions = if bidirectional { 2 } else { 1 };
        let hidden = cells.first().map_or(0, GruCell::hidden_size);
        debug_assert_eq!(cells.len(), layers * directions);
        Gru {
            cells,
            layers,
            directions,
            hidden,
        }
    }
    pub fn layers(&self) -> usize {
        self.layers
    }
    pub fn directions(&self) -> usize {
        self.directions
    }
    pub fn hidden_size(&self) -> usize {
        self.hidden
    }
    pub fn input_size(&self) -> usize {
        self.cells.first().map_or(0, GruCell::input_size)
    }
    pub fn output_size(&self) -> usize {
        self.directions * self.hidden
    }
    pub fn cell(&self, layer: usize, direction: usize) -> &GruCell {
        &self.cells[layer * self.directions + direction]
    }
    /// Length of the hidden-state buffer for `rows` sequences.
    pub fn state_len(&self, rows: usize) -> usize {
        self.layers * self.directions * rows * self.hidden
    }

    /// One time step (sequence length 1) for `rows` sequences: `x` is `rows × input`,
    /// `state` is carried across calls, `out` receives `rows × output_size`.
    pub fn step(&self, x: &[f32], state: &mut [f32], rows: usize, out: &mut [f32]) {
        let hs = self.hidden;
        let block = rows * hs;
        let mut gi = vec![0.0; rows * 3 * hs];
        let mut gh = vec![0.0; rows * 3 * hs];
        let mut input = x.to_vec();
        let mut layer_out = vec![0.0; rows * self.output_size()];
        for l in 0..self.layers {
            for d in 0..self.directions {
                let cell = self.cell(l, d);
                let s = (l * self.directions + d) * block;
                let h = &mut state[s..s + block];
                cell.step(&input, h, rows, &mut gi, &mut gh);
                scatter_direction(h, &mut layer_out, rows, hs, self.directions, d);
            }
            input.clone_from(&layer_out);
        }
        out.copy_from_slice(&layer_out);
    }

    /// A whole sequence, time-major: `x` is `steps × rows × input`, `out` receives
    /// `steps × rows × output_size`; hidden states start at zero.
    pub fn sequence(&self, x: &[f32], steps: usize, rows: usize, out: &mut [f32]) {
        let hs = self.hidden;
        let width = self.output_size();
        let mut gi = vec![0.0; rows * 3 * hs];
        let mut gh = vec![0.0; rows * 3 * hs];
        let mut input = x.to_vec();
        let mut in_width = self.input_size();
        let mut layer_out = vec![0.0; steps * rows * width];
        for l in 0..self.layers {
            for d in 0..self.directions {
                let cell = self.cell(l, d);
                let mut h = vec![0.0; rows * hs];
                for i in 0..steps {
                    let t = if d == 0 { i } else { steps - 1 - i };
                    let xt = &input[t * rows * in_width..(t + 1) * rows * in_width];
                    cell.step(xt, &mut h, rows, &mut gi, &mut gh);
                    let ot = &mut layer_out[t * rows * width..(t + 1) * rows * width];
                    scatter_direction(&h, ot, rows, hs, self.directions, d);
                }
            }
            input.clone_from(&layer_out);
            in_width = width;
        }
        out.copy_from_slice(&layer_out);
    }
}

/// Write direction `d`'s `rows × hs` hidden block into its half of `rows × (dirs·hs)` outputs.
fn scatter_direction(h: &[f32], out: &mut [f32], rows: usize, hs: usize, dirs: usize, d: usize) {
    for r in 0..rows {
        out[r * dirs * hs + d * hs..r * dirs * hs + (d + 1) * hs]
            .copy_from_slice(&h[r * hs..(r + 1) * hs]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lin(out: usize, inp: usize, seed: f32) -> Linear {
        let w = (0..out * inp)
            .map(|i| ((i as f32 + seed) * 0.731).sin() * 0.5)
            .collect();
        let b = (0..out)
            .map(|i| ((i as f32 + seed) * 1.37).cos() * 0.1)
            .collect();
        Linear::new(w, b, inp, out).unwrap()
    }

    fn gru(inp: usize, hs: usize, layers: usize, bi: bool) -> Gru {
        let dirs = if bi { 2 } else { 1 };
        let mut cells = vec![];
        for l in 0..layers {
            for d in 0..dirs {
                let i = if l == 0 { inp } else { hs * dirs };
                let s = (l * 2 + d) as f32;
                cells.push(GruCell::new(lin(3 * hs, i, s), lin(3 * hs, hs, s + 10.0)));
            }
        }
        Gru::new(cells, layers, bi)
    }

    /// A unidirectional GRU run as a sequence equals the same GRU stepped with carried state.
    #[test]
    fn sequence_equals_steps_for_unidirectional() {
        let g = gru(3, 5, 2, false);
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

    /// The reverse direction of a bidirectional layer sees the sequence backwards: reversing
    /// the input swaps the roles of the two halves in the first layer's output.
    #[test]
    fn reverse_direction_walks_backwards() {
        let mut g = gru(2, 4, 1, true);
        // Same weights in both directions, so reversing the input mirrors the halves.
        let c0 = g.cells[0].clone();
        g.cells[1] = c0;
        let steps = 5;
        let x: Vec<f32> = (0..steps * 2).map(|i| (i as f32 * 0.7).cos()).collect();
        let xr: Vec<f32> = x.chunks(2).rev().flatten().copied().collect();
        let mut a = vec![0.0; steps * 8];
        let mut b = vec![0.0; steps * 8];
        g.sequence(&x, steps, 1, &mut a);
        g.sequence(&xr, steps, 1, &mut b);
        for t in 0..steps {
            let at = &a[t * 8..t * 8 + 8];
            let bt = &b[(steps - 1 - t) * 8..(steps - t) * 8];
            for j in 0..4 {
                assert!((at[j] - bt[4 + j]).abs() < 1e-6);
                assert!((at[4 + j] - bt[j]).abs() < 1e-6);
            }
        }
    }

    /// One hand-computed GRU step (hidden size 1) against the equations.
    #[test]
    fn single_step_matches_the_equations() {
        let ih = Linear::new(vec![0.5, -1.0, 2.0], vec![0.1, 0.2, 0.3], 1, 3).unwrap();
        let hh = Linear::new(vec![0.3, 0.7, -0.4], vec![-0.1, 0.0, 0.05], 1, 3).unwrap();
        let cell = GruCell::new(ih, hh);
        let (x, h0) = (0.8f32, -0.6f32);
        let r = sigmoid(0.5 * x + 0.1 + 0.3 * h0 - 0.1);
        let z = sigmoid(-1.0 * x + 0.2 + 0.7 * h0);
        let n = (2.0 * x + 0.3 + r * (-0.4 * h0 + 0.05)).tanh();
        let want = (1.0 - z) * n + z * h0;
        let mut h = [h0];
        cell.step(&[x], &mut h, 1, &mut [0.0; 3], &mut [0.0; 3]);
        assert!((h[0] - want).abs() < 1e-7);
    }
}
