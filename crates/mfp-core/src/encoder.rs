//! The history encoder, shared by all agents: `leaky_relu(ip_emb(p_t))` through the encoder GRU;
//! the final hidden state of every layer, concatenated, is the raw encoding that also serves as
//! the agent's contribution to everyone else's attention.

use crate::config::ModelConfig;
use crate::nn::activation::leaky_relu_inplace;
use crate::weights::EncoderParams;

/// Raw encodings `[N, layers·encoder_size]` and `hist_enc = leaky_relu(dyn_emb(raw))` `[N, dyn]`
/// for `rows` local histories given time-major (`[hist_steps, N, 2]`).
pub fn encode_histories(
    p: &EncoderParams,
    cfg: &ModelConfig,
    local: &[f32],
    rows: usize,
) -> (Vec<f32>, Vec<f32>) {
    let emb = cfg.input_embedding_size;
    let hs = cfg.encoder_size;
    let mut x = vec![0.0f32; rows * emb];
    let mut state = vec![0.0f32; p.gru.state_len(rows)];
    let mut out = vec![0.0f32; rows * hs];
    for t in 0..cfg.hist_steps {
        p.ip_emb
            .forward(&local[t * rows * 2..(t + 1) * rows * 2], rows, &mut x);
        leaky_relu_inplace(&mut x, cfg.leaky_relu_slope);
        p.gru.step(&x, &mut state, rows, &mut out);
    }
    // state is [layer][row][hidden]; the raw encoding is per row [layer0; layer1; …].
    let layers = cfg.encoder_layers;
    let mut raw = vec![0.0f32; rows * layers * hs];
    for l in 0..layers {
        for r in 0..rows {
            raw[(r * layers + l) * hs..(r * layers + l + 1) * hs]
                .copy_from_slice(&state[(l * rows + r) * hs..(l * rows + r + 1) * hs]);
        }
    }
    let mut hist_enc = vec![0.0f32; rows * cfg.dyn_embedding_size];
    p.dyn_emb.forward(&raw, rows, &mut hist_enc);
    leaky_relu_inplace(&mut hist_enc, cfg.leaky_relu_slope);
    (raw, hist_enc)
}
