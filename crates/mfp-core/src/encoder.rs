//! The history encoder, shared by all agents: `leaky_relu(ip_emb(x_t))` through the encoder GRU,
//! `x_t` being the point-of-view position or the standardised displacement of each history step
//! ([`history_input`]);
//! the final hidden state of every layer, concatenated, is the raw encoding that also serves as
//! the agent's contribution to everyone else's attention (each agent is encoded once).
//!
//! The GRU is unidirectional, so it runs layer by layer over the whole history: the input gates
//! of a layer for all steps and agents are one matrix product.

use nalgebra::Vector2;

use crate::config::{HistoryInput, ModelConfig};
use crate::error::Result;
use crate::nn::activation::leaky_relu_inplace;
use crate::nn::{Gru, Linear};
use crate::vars::VarBuilder;
use crate::workspace::{zeroed, HistoryBlock, Workspace};

/// The history encoder: `leaky_relu(ip_emb(p))` → GRU → `[h_l0; h_l1]` → `leaky_relu(dyn_emb)`.
#[derive(Debug, Clone)]
pub struct EncoderParams {
    pub ip_emb: Linear,
    pub gru: Gru,
    pub dyn_emb: Linear,
}

impl EncoderParams {
    /// The reference's `ip_emb`, `enc_lstm` (a GRU whatever its name) and `dyn_emb` (`None`:
    /// only recorded).
    pub fn build(vb: &mut VarBuilder<'_>, c: &ModelConfig) -> Result<Option<Self>> {
        let emb = c.input_embedding_size;
        let ip_emb = Linear::build(&mut vb.pp("ip_emb"), 2, emb)?;
        let gru = Gru::build(
            &mut vb.pp("enc_lstm"),
            emb,
            c.encoder_size,
            c.encoder_layers,
            false,
            emb,
        )?;
        let dyn_emb = Linear::build(
            &mut vb.pp("dyn_emb"),
            c.raw_enc_size(),
            c.dyn_embedding_size,
        )?;
        Ok(match (ip_emb, gru, dyn_emb) {
            (Some(ip_emb), Some(gru), Some(dyn_emb)) => Some(EncoderParams {
                ip_emb,
                gru,
                dyn_emb,
            }),
            _ => None,
        })
    }
}

/// The encoder input of one history step, given the agent's local positions at this step and
/// the one before (`None` at step 0): `Some((slot, x))` with `slot` the encoder step it fills,
/// or `None` when the step feeds nothing (step 0 of displacement inputs, which have
/// `hist_steps − 1` steps). Displacements are taken between f64 local points, then standardised.
pub fn history_input(
    cfg: &ModelConfig,
    t: usize,
    prev: Option<Vector2<f64>>,
    local: Vector2<f64>,
) -> Option<(usize, [f32; 2])> {
    match cfg.history_input {
        HistoryInput::Position => Some((t, [local.x as f32, local.y as f32])),
        HistoryInput::Displacement => {
            let d = local - prev?;
            let (mean, std) = cfg.displacement_stats();
            let x = [(d.x - mean[0]) / std[0], (d.y - mean[1]) / std[1]];
            Some((t - 1, [x[0] as f32, x[1] as f32]))
        }
    }
}

/// Fill `ws.raw_enc` (`[N, layers·encoder_size]`) and `ws.hist_enc`
/// (`leaky_relu(dyn_emb(raw))`, `[N, dyn]`) from the time-major encoder inputs in `ws.local`
/// (`[encoder_steps, N, 2]`). Agents are independent here, so row blocks (multiples of 4 rows,
/// the kernel's row tile, so every row's arithmetic is that of the whole-scene call) run on the
/// workspace's threads.
pub fn encode_histories(p: &EncoderParams, cfg: &ModelConfig, ws: &mut Workspace, rows: usize) {
    let per = ws.row_block(rows);
    let mut n = 0;
    for r0 in (0..rows).step_by(per) {
        if ws.history.len() <= n {
            ws.history.push(HistoryBlock::default());
        }
        (ws.history[n].row0, ws.history[n].rows) = (r0, per.min(rows - r0));
        n += 1;
    }
    // The input products run over all `steps × rows` rows of a block at once, and the
    // kernel's leftover rows (`rows % 4`) sum differently from its tiles. A block of more than
    // one row leaves the same leftover rows (the last step's last agents) as the whole-scene
    // call; a trailing block of one agent would put its earlier steps there, so it joins the
    // block before it.
    if n >= 2 && ws.history[n - 1].rows == 1 {
        n -= 1;
        ws.history[n - 1].rows += 1;
    }
    ws.history.truncate(n);
    let Workspace {
        threads,
        history,
        local,
        ..
    } = ws;
    let local: &[f32] = local;
    let threads: &crate::workspace::Threads = threads;
    threads.install(|| threads.for_each(history, |b| encode_block(p, cfg, local, rows, b)));
    let (lh, dy) = (
        cfg.encoder_layers * cfg.encoder_size,
        cfg.dyn_embedding_size,
    );
    zeroed(&mut ws.raw_enc, rows * lh);
    zeroed(&mut ws.hist_enc, rows * dy);
    for b in &ws.history {
        ws.raw_enc[b.row0 * lh..(b.row0 + b.rows) * lh].copy_from_slice(&b.raw_enc);
        ws.hist_enc[b.row0 * dy..(b.row0 + b.rows) * dy].copy_from_slice(&b.hist_enc);
    }
}

/// The encoder for block `b` of the `all_rows` agents whose inputs are in `local`.
fn encode_block(
    p: &EncoderParams,
    cfg: &ModelConfig,
    local: &[f32],
    all_rows: usize,
    b: &mut HistoryBlock,
) {
    let (steps, emb, hs) = (
        cfg.encoder_steps(),
        cfg.input_embedding_size,
        cfg.encoder_size,
    );
    let (layers, rows) = (cfg.encoder_layers, b.rows);
    let all = steps * rows;
    b.local.clear();
    for t in 0..steps {
        let o = (t * all_rows + b.row0) * 2;
        b.local.extend_from_slice(&local[o..o + rows * 2]);
    }
    zeroed(&mut b.emb, all * emb);
    p.ip_emb.forward(&b.local, all, &mut b.emb);
    leaky_relu_inplace(&mut b.emb, cfg.leaky_relu_slope);
    zeroed(&mut b.gi, all * 3 * hs);
    zeroed(&mut b.gh, rows * 3 * hs);
    zeroed(&mut b.h, rows * hs);
    zeroed(&mut b.seq_a, all * hs);
    zeroed(&mut b.seq_b, all * hs);
    zeroed(&mut b.raw_enc, rows * layers * hs);
    for l in 0..layers {
        if l == 0 {
            p.gru.input_gates(0, &b.emb, emb, all, &mut b.gi);
        } else {
            p.gru.input_gates(l, &b.seq_a, hs, all, &mut b.gi);
        }
        b.h.fill(0.0);
        for t in 0..steps {
            let gi = &b.gi[t * rows * 3 * hs..];
            p.gru.recur(l, 0, gi, &mut b.h, &mut b.gh, rows);
            b.seq_b[t * rows * hs..(t + 1) * rows * hs].copy_from_slice(&b.h);
        }
        for r in 0..rows {
            b.raw_enc[(r * layers + l) * hs..(r * layers + l + 1) * hs]
                .copy_from_slice(&b.h[r * hs..(r + 1) * hs]);
        }
        std::mem::swap(&mut b.seq_a, &mut b.seq_b);
    }
    zeroed(&mut b.hist_enc, rows * cfg.dyn_embedding_size);
    p.dyn_emb.forward(&b.raw_enc, rows, &mut b.hist_enc);
    leaky_relu_inplace(&mut b.hist_enc, cfg.leaky_relu_slope);
}
