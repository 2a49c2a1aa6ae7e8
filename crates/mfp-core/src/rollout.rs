//! Decoding loops, one decoder per mode, all agents of a mode batched together.
//!
//! - independent: `[enc; 0]` repeated over the horizon, run as one sequence (the reverse
//!   direction of a bidirectional decoder really runs backwards over it);
//! - interactive family (interactive, forced, hypothetical): one step at a time with carried
//!   hidden state; at step t each agent's input is `[enc; pos_enc_t; ego_t]` where `pos_enc_t`
//!   re-encodes the neighbours' latest positions through the same attention weights.
//!
//! What is fed back as positions is set per agent by [`Feeds`]; by default an agent's own raw
//! network mean of the previous step (the reference feeds the residual after `y_mean` was
//! removed back as if it were a position; reproduced because trained weights expect it).

use crate::attention::{position_feature, EdgeGeometry};
use crate::config::ModelConfig;
use crate::scene::Neighbors;
use crate::weights::ModelParams;

/// Per-agent overrides of what the interactive rollout feeds back, each `[fut_steps]` of local
/// residual vectors already aligned to the step they are fed at.
#[derive(Debug, Clone, Default)]
pub struct Feeds {
    /// What the others see of agent m at step t (`q_m,t`), instead of m's previous mean.
    pub neighbor: Vec<Option<Vec<[f32; 2]>>>,
    /// What agent n sees of itself at step t (`ego_n,t`), instead of its previous mean.
    pub ego: Vec<Option<Vec<[f32; 2]>>>,
}

impl Feeds {
    pub fn none(n: usize) -> Self {
        Feeds {
            neighbor: vec![None; n],
            ego: vec![None; n],
        }
    }
}

/// Everything the encoder stage hands the decoders.
pub struct DecoderInput<'a> {
    pub enc: &'a [f32],
    pub atten: &'a [f32],
    pub neighbors: &'a Neighbors,
    pub geometry: &'a [EdgeGeometry],
    pub rows: usize,
}

/// Raw output-layer values `[K, T, N, 5]` (before exp/tanh) and, for step-wise rollouts, the
/// position features `[K, T, N, dec_nbr_enc_size]`.
pub struct RolloutOutput {
    pub raw: Vec<f32>,
    pub pos_enc: Option<Vec<f32>>,
}

pub fn independent(p: &ModelParams, cfg: &ModelConfig, inp: &DecoderInput<'_>) -> RolloutOutput {
    let (rows, steps) = (inp.rows, cfg.fut_steps);
    let (e, di) = (cfg.enc_size(), cfg.dec_input_size());
    let mut x = vec![0.0f32; steps * rows * di];
    for t in 0..steps {
        for r in 0..rows {
            let base = (t * rows + r) * di;
            x[base..base + e].copy_from_slice(&inp.enc[r * e..(r + 1) * e]);
        }
    }
    let w = cfg.dec_output_size();
    let mut h = vec![0.0f32; steps * rows * w];
    let mut raw = vec![0.0f32; cfg.modes * steps * rows * 5];
    for (k, dec) in p.decoders.iter().enumerate() {
        dec.gru.sequence(&x, steps, rows, &mut h);
        dec.op.forward(
            &h,
            steps * rows,
            &mut raw[k * steps * rows * 5..(k + 1) * steps * rows * 5],
        );
    }
    RolloutOutput { raw, pos_enc: None }
}

pub fn stepwise(
    p: &ModelParams,
    cfg: &ModelConfig,
    inp: &DecoderInput<'_>,
    feeds: &Feeds,
) -> RolloutOutput {
    let (rows, steps) = (inp.rows, cfg.fut_steps);
    let (e, di, pe) = (cfg.enc_size(), cfg.dec_input_size(), cfg.dec_nbr_enc_size);
    let w = cfg.dec_output_size();
    let mut raw = vec![0.0f32; cfg.modes * steps * rows * 5];
    let mut pos_all = vec![0.0f32; cfg.modes * steps * rows * pe];
    let mut x = vec![0.0f32; rows * di];
    for r in 0..rows {
        x[r * di..r * di + e].copy_from_slice(&inp.enc[r * e..(r + 1) * e]);
    }
    let mut out = vec![0.0f32; rows * w];
    let mut q = vec![[0.0f32; 2]; rows];
    let mut pos = vec![0.0f32; rows * pe];
    for (k, dec) in p.decoders.iter().enumerate() {
        let mut state = vec![0.0f32; dec.gru.state_len(rows)];
        let mut prev = vec![[0.0f32; 2]; rows];
        for t in 0..steps {
            for (m, qm) in q.iter_mut().enumerate() {
                *qm = feeds.neighbor[m].as_ref().map_or(prev[m], |f| f[t]);
            }
            position_feature(
                &p.attention,
                cfg,
                inp.atten,
                inp.neighbors,
                inp.geometry,
                &q,
                &mut pos,
            );
            for r in 0..rows {
                let ego = feeds.ego[r].as_ref().map_or(prev[r], |f| f[t]);
                let row = &mut x[r * di..(r + 1) * di];
                row[e..e + pe].copy_from_slice(&pos[r * pe..(r + 1) * pe]);
                row[e + pe..].copy_from_slice(&ego);
            }
            dec.gru.step(&x, &mut state, rows, &mut out);
            let base = (k * steps + t) * rows;
            let raw_t = &mut raw[base * 5..(base + rows) * 5];
            dec.op.forward(&out, rows, raw_t);
            pos_all[base * pe..(base + rows) * pe].copy_from_slice(&pos);
            for (r, pr) in prev.iter_mut().enumerate() {
                *pr = [raw_t[r * 5], raw_t[r * 5 + 1]];
            }
        }
    }
    RolloutOutput {
        raw,
        pos_enc: Some(pos_all),
    }
}
