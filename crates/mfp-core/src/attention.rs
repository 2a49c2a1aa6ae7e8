//! Dynamic attention with radial-basis slots (paper Sec. 3.1): each neighbour's key is matched
//! against learned slot keys; the match scores route neighbours' history encodings (once, at
//! encoding time) and their predicted positions (at every interactive step) into a fixed number
//! of slots, which the slot networks turn into features of the agent's point of view.

use mfp_kernels::{gemm, PackedMatrix};

use crate::config::{ModelConfig, RbfKernel};
use crate::error::{MfpError, Result};
use crate::nn::activation::relu_inplace;
use crate::nn::mlp::{Mlp, MlpScratch};
use crate::nn::Linear;
use crate::scene::Neighbors;
use crate::vars::{Init, Kind, VarBuilder};
use crate::workspace::{zeroed, Workspace};

pub use crate::pov::EdgeGeometry;

/// The key network `Linear(raw + 2, h) → ReLU → Linear(h, key_dim)`, with its first layer split:
/// the part that multiplies a neighbour's raw encoding depends on the neighbour only, so it is
/// computed once per agent instead of once per edge.
#[derive(Debug, Clone)]
pub struct KeyNet {
    pre: PackedMatrix,
    bias: Vec<f32>,
    rel_x: Vec<f32>,
    rel_y: Vec<f32>,
    out: Linear,
}

impl KeyNet {
    /// From the two-layer `sec_key_net` whose input is `[raw (raw_dim); offset (2)]`.
    pub fn from_mlp(mlp: &Mlp, raw_dim: usize) -> Option<Self> {
        let [first, second] = mlp.layers() else {
            return None;
        };
        let p = first.packed();
        let h = p.rows();
        let dense: Vec<f32> = (0..h)
            .flat_map(|j| (0..raw_dim).map(move |kk| (j, kk)))
            .map(|(j, kk)| p.get(j, kk))
            .collect();
        Some(KeyNet {
            pre: PackedMatrix::pack(&dense, h, raw_dim, 0..raw_dim),
            bias: first.bias().to_vec(),
            rel_x: (0..h).map(|j| p.get(j, raw_dim)).collect(),
            rel_y: (0..h).map(|j| p.get(j, raw_dim + 1)).collect(),
            out: second.clone(),
        })
    }
    pub fn hidden(&self) -> usize {
        self.bias.len()
    }
    /// For [`Model::with_weight_precision`](crate::Model::with_weight_precision).
    pub(crate) fn packed_mut(&mut self) -> [&mut PackedMatrix; 2] {
        [&mut self.pre, self.out.packed_mut()]
    }
}

/// The dynamic attention encoder: key network, slot keys and the two slot networks.
#[derive(Debug, Clone)]
pub struct AttentionParams {
    pub key_net: KeyNet,
    /// `[num_slots, key_dim]`.
    pub slot_keys: Vec<f32>,
    pub hist_net: Mlp,
    pub pos_net: Mlp,
}

impl AttentionParams {
    /// The reference's `sec_key_net`, `slot_keys.{s}` (`[key_dim, 1]` each, initialised in
    /// ±1), `sec_hist_net` and `sec_pos_net` (`None`: only recorded).
    pub fn build(vb: &mut VarBuilder<'_>, c: &ModelConfig) -> Result<Option<Self>> {
        let raw = c.raw_enc_size();
        let key_mlp = Mlp::build(
            &mut vb.pp("sec_key_net"),
            &[raw + 2, c.key_hidden_size, c.key_dim],
        )?;
        let mut slot_keys = Some(Vec::new());
        for s in 0..c.num_slots {
            let key = vb.pp("slot_keys").declare(
                &s.to_string(),
                &[c.key_dim, 1],
                Kind::Parameter,
                Init::Uniform(1.0),
            )?;
            slot_keys = slot_keys.zip(key).map(|(mut v, k)| {
                v.extend(k);
                v
            });
        }
        let slots = [c.slot_hidden_size, c.slot_hidden_size];
        let hist_net = Mlp::build(
            &mut vb.pp("sec_hist_net"),
            &[
                raw * c.num_slots,
                slots[0],
                slots[1],
                c.nbr_atten_embedding_size,
            ],
        )?;
        let pos_net = Mlp::build(
            &mut vb.pp("sec_pos_net"),
            &[2 * c.num_slots, slots[0], slots[1], c.dec_nbr_enc_size],
        )?;
        let (Some(key_mlp), Some(slot_keys), Some(hist_net), Some(pos_net)) =
            (key_mlp, slot_keys, hist_net, pos_net)
        else {
            return Ok(None);
        };
        let key_net = KeyNet::from_mlp(&key_mlp, raw)
            .ok_or_else(|| MfpError::config("sec_key_net must have two linear layers"))?;
        Ok(Some(AttentionParams {
            key_net,
            slot_keys,
            hist_net,
            pos_net,
        }))
    }
}

/// Keys of every edge and their match `ws.atten` against every slot, `[num_slots, edges]`
/// (slot-major, as the reference's `Atten` matrix).
pub fn attention_weights(p: &AttentionParams, cfg: &ModelConfig, ws: &mut Workspace, rows: usize) {
    let raw = cfg.raw_enc_size();
    let edges = ws.neighbors.edges();
    let (slots, kd, kh) = (cfg.num_slots, cfg.key_dim, p.key_net.hidden());
    zeroed(&mut ws.atten, slots * edges);
    if edges == 0 {
        return;
    }
    let kn = &p.key_net;
    zeroed(&mut ws.key_pre, rows * kh);
    gemm(
        &ws.raw_enc,
        raw,
        rows,
        &kn.pre,
        Some(&kn.bias),
        &mut ws.key_pre,
        kh,
        false,
    );
    zeroed(&mut ws.key_hid, edges * kh);
    for (e, (&m, g)) in ws.neighbors.index.iter().zip(&ws.geometry).enumerate() {
        let hid = &mut ws.key_hid[e * kh..(e + 1) * kh];
        let pre = &ws.key_pre[m * kh..(m + 1) * kh];
        for j in 0..kh {
            hid[j] = pre[j] + kn.rel_x[j] * g.offset[0] + kn.rel_y[j] * g.offset[1];
        }
    }
    relu_inplace(&mut ws.key_hid);
    zeroed(&mut ws.keys, edges * kd);
    kn.out.forward(&ws.key_hid, edges, &mut ws.keys);
    for s in 0..slots {
        let slot = &p.slot_keys[s * kd..(s + 1) * kd];
        for e in 0..edges {
            let key = &ws.keys[e * kd..(e + 1) * kd];
            let d2: f32 = key.iter().zip(slot).map(|(a, b)| (a - b) * (a - b)).sum();
            ws.atten[s * edges + e] = match cfg.rbf_kernel {
                RbfKernel::L2 => (-cfg.rbf_scale * d2.sqrt()).exp(),
                RbfKernel::Squared => (-d2 / cfg.rbf_temperature).exp(),
            };
        }
    }
}

/// `ws.nbr_atten_enc = sec_hist_net(flatten(Σ_m a[:, m] raw_m))`, `[N, nbr_atten_embedding_size]`.
/// With no edge in the whole scene the reference uses exact zeros (not `sec_hist_net(0)`).
pub fn history_feature(p: &AttentionParams, cfg: &ModelConfig, ws: &mut Workspace, rows: usize) {
    zeroed(&mut ws.nbr_atten_enc, rows * cfg.nbr_atten_embedding_size);
    let edges = ws.neighbors.edges();
    if edges == 0 {
        return;
    }
    let (raw, slots) = (cfg.raw_enc_size(), cfg.num_slots);
    zeroed(&mut ws.agg, rows * slots * raw);
    for n in 0..rows {
        for e in ws.neighbors.offsets[n]..ws.neighbors.offsets[n + 1] {
            let m = ws.neighbors.index[e];
            let src = &ws.raw_enc[m * raw..(m + 1) * raw];
            for s in 0..slots {
                let w = ws.atten[s * edges + e];
                let dst = &mut ws.agg[(n * slots + s) * raw..(n * slots + s + 1) * raw];
                for (d, v) in dst.iter_mut().zip(src) {
                    *d += w * v;
                }
            }
        }
    }
    p.hist_net
        .forward_with(&ws.agg, rows, &mut ws.nbr_atten_enc, &mut ws.mlp);
}

/// Shared, read-only inputs of the position feature at one step.
pub struct PositionInputs<'a> {
    pub atten: &'a [f32],
    pub neighbors: &'a Neighbors,
    pub geometry: &'a [EdgeGeometry],
}

/// `sec_pos_net(flatten(Σ_m a[:, m] (R_nm q_m + offset_nm)))` for agents `row0..row0 + rows`
/// into `out` (`rows × dec_nbr_enc_size`); `q(m)` gives agent m's current local vector. Exact
/// zeros when the scene has no edge (reference quirk).
#[allow(clippy::too_many_arguments)]
pub fn position_feature(
    p: &AttentionParams,
    cfg: &ModelConfig,
    inp: &PositionInputs<'_>,
    q: impl Fn(usize) -> [f32; 2],
    row0: usize,
    rows: usize,
    agg: &mut [f32],
    out: &mut [f32],
    scratch: &mut MlpScratch,
) {
    let edges = inp.neighbors.edges();
    if edges == 0 {
        out.fill(0.0);
        return;
    }
    let slots = cfg.num_slots;
    agg.fill(0.0);
    for i in 0..rows {
        let n = row0 + i;
        let a = &mut agg[i * slots * 2..(i + 1) * slots * 2];
        for e in inp.neighbors.offsets[n]..inp.neighbors.offsets[n + 1] {
            let v = inp.geometry[e].apply(q(inp.neighbors.index[e]));
            for s in 0..slots {
                let w = inp.atten[s * edges + e];
                a[2 * s] += w * v[0];
                a[2 * s + 1] += w * v[1];
            }
        }
    }
    p.pos_net.forward_with(agg, rows, out, scratch);
}
