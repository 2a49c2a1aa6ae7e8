//! Dynamic attention with radial-basis slots (paper Sec. 3.1): each neighbour's key is matched
//! against learned slot keys; the match scores route neighbours' history encodings (once, at
//! encoding time) and their predicted positions (at every interactive step) into a fixed number
//! of slots, which the slot networks turn into features of the agent's point of view.

use nalgebra::{Matrix2, Vector2};

use crate::config::{ModelConfig, RbfKernel};
use crate::pov::Frame;
use crate::scene::Neighbors;
use crate::weights::AttentionParams;

/// Geometry of one attention edge (agent n sees neighbour m), in n's point of view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeGeometry {
    /// `R_nᵀ (ref_m − ref_n)`, formed in f64 then rounded.
    pub offset: [f32; 2],
    /// `R_nᵀ R_m`: takes m's local vectors into n's frame (identity when translating only).
    pub rotation: [f32; 4],
}

impl EdgeGeometry {
    pub fn between(n: &Frame, m: &Frame) -> Self {
        let off: Vector2<f64> = n.to_local(m.origin);
        let r: Matrix2<f64> = (n.rotation.inverse() * m.rotation).into_inner();
        EdgeGeometry {
            offset: [off.x as f32, off.y as f32],
            rotation: [
                r[(0, 0)] as f32,
                r[(0, 1)] as f32,
                r[(1, 0)] as f32,
                r[(1, 1)] as f32,
            ],
        }
    }
    /// A neighbour's local vector `q` (its own frame) seen from n: `R_nm q + offset`.
    #[inline]
    pub fn apply(&self, q: [f32; 2]) -> [f32; 2] {
        let r = &self.rotation;
        [
            r[0] * q[0] + r[1] * q[1] + self.offset[0],
            r[2] * q[0] + r[3] * q[1] + self.offset[1],
        ]
    }
}

/// Match score of every edge against every slot, `[num_slots, edges]` (slot-major, as the
/// reference's `Atten` matrix).
pub fn attention_weights(
    params: &AttentionParams,
    cfg: &ModelConfig,
    raw_enc: &[f32],
    neighbors: &Neighbors,
    geometry: &[EdgeGeometry],
) -> Vec<f32> {
    let raw = cfg.raw_enc_size();
    let edges = neighbors.edges();
    let (slots, kd) = (cfg.num_slots, cfg.key_dim);
    let mut key_in = vec![0.0f32; edges * (raw + 2)];
    for (e, (&m, g)) in neighbors.index.iter().zip(geometry).enumerate() {
        let row = &mut key_in[e * (raw + 2)..(e + 1) * (raw + 2)];
        row[..raw].copy_from_slice(&raw_enc[m * raw..(m + 1) * raw]);
        row[raw..].copy_from_slice(&g.offset);
    }
    let mut keys = vec![0.0f32; edges * kd];
    params.key_net.forward(&key_in, edges, &mut keys);
    let mut atten = vec![0.0f32; slots * edges];
    for s in 0..slots {
        let slot = &params.slot_keys[s * kd..(s + 1) * kd];
        for e in 0..edges {
            let key = &keys[e * kd..(e + 1) * kd];
            let d2: f32 = key.iter().zip(slot).map(|(a, b)| (a - b) * (a - b)).sum();
            atten[s * edges + e] = match cfg.rbf_kernel {
                RbfKernel::L2 => (-cfg.rbf_scale * d2.sqrt()).exp(),
                RbfKernel::Squared => (-d2 / cfg.rbf_temperature).exp(),
            };
        }
    }
    atten
}

/// `sec_hist_net(flatten(Σ_m a[:, m] raw_m))` per agent, `[N, nbr_atten_embedding_size]`.
/// With no edge in the whole scene the reference uses exact zeros (not `sec_hist_net(0)`).
pub fn history_feature(
    params: &AttentionParams,
    cfg: &ModelConfig,
    atten: &[f32],
    raw_enc: &[f32],
    neighbors: &Neighbors,
) -> Vec<f32> {
    let n_agents = neighbors.offsets.len() - 1;
    let out_dim = cfg.nbr_atten_embedding_size;
    let mut out = vec![0.0f32; n_agents * out_dim];
    if neighbors.edges() == 0 {
        return out;
    }
    let raw = cfg.raw_enc_size();
    let (slots, edges) = (cfg.num_slots, neighbors.edges());
    let mut agg = vec![0.0f32; n_agents * slots * raw];
    for n in 0..n_agents {
        for e in neighbors.offsets[n]..neighbors.offsets[n + 1] {
            let m = neighbors.index[e];
            let src = &raw_enc[m * raw..(m + 1) * raw];
            for s in 0..slots {
                let w = atten[s * edges + e];
                let dst = &mut agg[(n * slots + s) * raw..(n * slots + s + 1) * raw];
                for (d, v) in dst.iter_mut().zip(src) {
                    *d += w * v;
                }
            }
        }
    }
    params.hist_net.forward(&agg, n_agents, &mut out);
    out
}

/// `sec_pos_net(flatten(Σ_m a[:, m] (R_nm q_m + offset_nm)))` per agent into `out`
/// (`[N, dec_nbr_enc_size]`); `q` holds every agent's current local vector. Exact zeros when
/// the scene has no edge (reference quirk).
pub fn position_feature(
    params: &AttentionParams,
    cfg: &ModelConfig,
    atten: &[f32],
    neighbors: &Neighbors,
    geometry: &[EdgeGeometry],
    q: &[[f32; 2]],
    out: &mut [f32],
) {
    if neighbors.edges() == 0 {
        out.fill(0.0);
        return;
    }
    let n_agents = neighbors.offsets.len() - 1;
    let (slots, edges) = (cfg.num_slots, neighbors.edges());
    let mut agg = vec![0.0f32; n_agents * slots * 2];
    for n in 0..n_agents {
        for e in neighbors.offsets[n]..neighbors.offsets[n + 1] {
            let v = geometry[e].apply(q[neighbors.index[e]]);
            for s in 0..slots {
                let w = atten[s * edges + e];
                agg[(n * slots + s) * 2] += w * v[0];
                agg[(n * slots + s) * 2 + 1] += w * v[1];
            }
        }
    }
    params.pos_net.forward(&agg, n_agents, out);
}
