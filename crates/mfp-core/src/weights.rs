//! safetensors → typed, shape-checked parameters. This is the only place where the reference
//! `state_dict` names live; everything else sees [`ModelParams`].
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::collections::BTreeSet;
use std::sync::Mutex;

use safetensors::{Dtype, SafeTensors};

use crate::attention::KeyNet;
use crate::config::ModelConfig;
use crate::context::{ContextParams, CONTEXT_CHANNELS, CONTEXT_CONV_CHANNELS, CONTEXT_FEATURES};
use crate::error::{MfpError, Result};
use crate::nn::gru::CellWeights;
use crate::nn::{Gru, Linear, Mlp};

/// Metadata key holding the model configuration JSON.
pub const CONFIG_KEY: &str = "mfp.config";
/// Tensor holding the future mean removed during training (`[fut_steps, 2]`).
pub const Y_MEAN: &str = "y_mean";

/// The history encoder: `leaky_relu(ip_emb(p))` → GRU → `[h_l0; h_l1]` → `leaky_relu(dyn_emb)`.
#[derive(Debug, Clone)]
pub struct EncoderParams {
    pub ip_emb: Linear,
    pub gru: Gru,
    pub dyn_emb: Linear,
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

/// One mode's decoder GRU and Gaussian output layer.
#[derive(Debug, Clone)]
pub struct DecoderParams {
    pub gru: Gru,
    pub op: Linear,
}

#[derive(Debug, Clone)]
pub struct ModelParams {
    pub encoder: EncoderParams,
    pub attention: AttentionParams,
    pub decoders: Vec<DecoderParams>,
    pub op_modes: Linear,
    /// `[fut_steps]` of (x, y); zeros when the model does not remove the future mean.
    pub y_mean: Vec<[f32; 2]>,
    /// The raster-context network, with `use_context`.
    pub context: Option<ContextParams>,
}

/// Reference names of the context convolutions, in order, and their input channels.
const CONTEXT_CONVS: [(&str, usize); 3] = [
    ("context_conv", CONTEXT_CHANNELS),
    ("context_conv2", CONTEXT_CONV_CHANNELS),
    ("context_conv3", CONTEXT_CONV_CHANNELS),
];
const CONTEXT_FC: &str = "context_fc";

/// Reads named tensors out of a safetensors buffer, converting to f32 and checking shapes and
/// finiteness, and remembers which names were used so leftovers can be reported.
pub struct TensorStore<'a> {
    st: SafeTensors<'a>,
    used: Mutex<BTreeSet<String>>,
}

impl<'a> TensorStore<'a> {
    pub fn new(bytes: &'a [u8]) -> Result<Self> {
        let st = SafeTensors::deserialize(bytes).map_err(|e| MfpError::Format(e.to_string()))?;
        Ok(TensorStore {
            st,
            used: Mutex::new(BTreeSet::new()),
        })
    }

    /// The tensor `name` as f32, checked to have exactly `shape`.
    pub fn take(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let view = self.st.tensor(name).map_err(|_| MfpError::MissingTensor {
            name: name.to_string(),
        })?;
        if view.shape() != shape {
            return Err(MfpError::Shape {
                name: name.to_string(),
                expected: shape.to_vec(),
                found: view.shape().to_vec(),
            });
        }
        let values = to_f32(name, view.dtype(), view.data())?;
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(MfpError::NonFiniteWeight {
                name: name.to_string(),
                index,
            });
        }
        if let Ok(mut used) = self.used.lock() {
            used.insert(name.to_string());
        }
        Ok(values)
    }

    pub fn linear(&self, prefix: &str, in_dim: usize, out_dim: usize) -> Result<Linear> {
        let w = self.take(&format!("{prefix}.weight"), &[out_dim, in_dim])?;
        let b = self.take(&format!("{prefix}.bias"), &[out_dim])?;
        Linear::new(w, b, in_dim, out_dim)
    }

    /// An `nn.Sequential(Linear, ReLU, Linear, …)`: linears at indices 0, 2, 4, …
    pub fn sequential(&self, prefix: &str, dims: &[usize]) -> Result<Mlp> {
        let layers = dims
            .iter()
            .zip(dims.iter().skip(1))
            .enumerate()
            .map(|(i, (&d_in, &d_out))| self.linear(&format!("{prefix}.{}", 2 * i), d_in, d_out))
            .collect::<Result<Vec<_>>>()?;
        Ok(Mlp::new(layers))
    }

    /// A `torch.nn.GRU` named `prefix` (`weight_ih_l0`, `weight_hh_l0_reverse`, …); the first
    /// layer's input columns `0..split` are the constant part (see [`Gru`]).
    #[allow(clippy::too_many_arguments)]
    pub fn gru(
        &self,
        prefix: &str,
        input: usize,
        hidden: usize,
        layers: usize,
        bidirectional: bool,
        split: usize,
    ) -> Result<Gru> {
        let dirs = if bidirectional { 2 } else { 1 };
        let mut cells = Vec::with_capacity(layers * dirs);
        for l in 0..layers {
            let in_dim = if l == 0 { input } else { hidden * dirs };
            for d in 0..dirs {
                let sfx = if d == 0 { "" } else { "_reverse" };
                let g = 3 * hidden;
                cells.push(CellWeights {
                    w_ih: self.take(&format!("{prefix}.weight_ih_l{l}{sfx}"), &[g, in_dim])?,
                    w_hh: self.take(&format!("{prefix}.weight_hh_l{l}{sfx}"), &[g, hidden])?,
                    b_ih: self.take(&format!("{prefix}.bias_ih_l{l}{sfx}"), &[g])?,
                    b_hh: self.take(&format!("{prefix}.bias_hh_l{l}{sfx}"), &[g])?,
                });
            }
        }
        Ok(Gru::from_weights(
            &cells,
            input,
            hidden,
            layers,
            bidirectional,
            split,
        ))
    }

    /// Names present in the file that no `take` asked for, sorted.
    pub fn unused(&self) -> Vec<String> {
        let used = self.used.lock().map(|u| u.clone()).unwrap_or_default();
        let mut names: Vec<String> = self
            .st
            .names()
            .into_iter()
            .filter(|n| !used.contains(*n))
            .map(str::to_string)
            .collect();
        names.sort();
        names
    }
}

/// The first `N` bytes of a `chunks_exact(N)` chunk as an array (zero-filled if short, which
/// `chunks_exact` rules out) — without an indexing panic path.
fn le_bytes<const N: usize>(chunk: &[u8]) -> [u8; N] {
    let mut out = [0u8; N];
    for (o, b) in out.iter_mut().zip(chunk) {
        *o = *b;
    }
    out
}

fn to_f32(name: &str, dtype: Dtype, data: &[u8]) -> Result<Vec<f32>> {
    let out = match dtype {
        Dtype::F32 => data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(le_bytes(c)))
            .collect(),
        Dtype::F64 => data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(le_bytes(c)) as f32)
            .collect(),
        Dtype::F16 => data
            .chunks_exact(2)
            .map(|c| half::f16::from_le_bytes(le_bytes(c)).to_f32())
            .collect(),
        Dtype::BF16 => data
            .chunks_exact(2)
            .map(|c| half::bf16::from_le_bytes(le_bytes(c)).to_f32())
            .collect(),
        other => {
            return Err(MfpError::Dtype {
                name: name.to_string(),
                dtype: format!("{other:?}"),
            })
        }
    };
    Ok(out)
}

/// Read the `mfp.config` metadata of a safetensors buffer.
pub fn read_config(bytes: &[u8]) -> Result<ModelConfig> {
    let (_, meta) =
        SafeTensors::read_metadata(bytes).map_err(|e| MfpError::Format(e.to_string()))?;
    let json = meta
        .metadata()
        .as_ref()
        .and_then(|m| m.get(CONFIG_KEY))
        .ok_or(MfpError::MissingConfig)?;
    ModelConfig::from_json(json)
}

impl ModelParams {
    /// Pull every tensor the config implies out of `store`; refuse leftovers.
    pub fn from_store(c: &ModelConfig, store: &TensorStore<'_>) -> Result<Self> {
        let raw = c.raw_enc_size();
        let encoder = EncoderParams {
            ip_emb: store.linear("ip_emb", 2, c.input_embedding_size)?,
            gru: store.gru(
                "enc_lstm",
                c.input_embedding_size,
                c.encoder_size,
                c.encoder_layers,
                false,
                c.input_embedding_size,
            )?,
            dyn_emb: store.linear("dyn_emb", raw, c.dyn_embedding_size)?,
        };
        let mut slot_keys = Vec::with_capacity(c.num_slots * c.key_dim);
        for s in 0..c.num_slots {
            slot_keys.extend(store.take(&format!("slot_keys.{s}"), &[c.key_dim, 1])?);
        }
        let attention = AttentionParams {
            key_net: KeyNet::from_mlp(
                &store.sequential("sec_key_net", &[raw + 2, c.key_hidden_size, c.key_dim])?,
                raw,
            )
            .ok_or_else(|| MfpError::config("sec_key_net must have two linear layers"))?,
            slot_keys,
            hist_net: store.sequential(
                "sec_hist_net",
                &[
                    raw * c.num_slots,
                    c.slot_hidden_size,
                    c.slot_hidden_size,
                    c.nbr_atten_embedding_size,
                ],
            )?,
            pos_net: store.sequential(
                "sec_pos_net",
                &[
                    2 * c.num_slots,
                    c.slot_hidden_size,
                    c.slot_hidden_size,
                    c.dec_nbr_enc_size,
                ],
            )?,
        };
        let decoders = (0..c.modes)
            .map(|k| {
                Ok(DecoderParams {
                    gru: store.gru(
                        &format!("dec_lstm.{k}"),
                        c.dec_input_size(),
                        c.decoder_size,
                        c.decoder_layers,
                        c.bidirectional,
                        c.enc_size(),
                    )?,
                    op: store.linear(&format!("op.{k}"), c.dec_output_size(), 5)?,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let op_modes = store.linear("op_modes", c.enc_size(), c.modes)?;
        let context = match c.context_shape() {
            Some(shape) => {
                let conv = |(name, inc): (&str, usize)| -> Result<(Vec<f32>, Vec<f32>)> {
                    let ch = CONTEXT_CONV_CHANNELS;
                    Ok((
                        store.take(&format!("{name}.weight"), &[ch, inc, 3, 3])?,
                        store.take(&format!("{name}.bias"), &[ch])?,
                    ))
                };
                let flat = shape.flat_size();
                let fc = (
                    store.take(&format!("{CONTEXT_FC}.weight"), &[CONTEXT_FEATURES, flat])?,
                    store.take(&format!("{CONTEXT_FC}.bias"), &[CONTEXT_FEATURES])?,
                );
                let [c0, c1, c2] = CONTEXT_CONVS;
                Some(ContextParams::new(
                    shape,
                    [conv(c0)?, conv(c1)?, conv(c2)?],
                    fc,
                )?)
            }
            None => None,
        };
        let y_mean = if c.remove_y_mean {
            store
                .take(Y_MEAN, &[c.fut_steps, 2])?
                .chunks_exact(2)
                .map(|p| match p {
                    [x, y] => [*x, *y],
                    _ => [0.0; 2],
                })
                .collect()
        } else {
            vec![[0.0; 2]; c.fut_steps]
        };
        if let Some(name) = store.unused().into_iter().next() {
            return Err(MfpError::UnexpectedTensor { name });
        }
        Ok(ModelParams {
            encoder,
            attention,
            decoders,
            op_modes,
            y_mean,
            context,
        })
    }
}

/// Every tensor a model with config `c` carries, with its shape, in a stable order.
pub fn tensor_layout(c: &ModelConfig) -> Vec<(String, Vec<usize>)> {
    let mut out: Vec<(String, Vec<usize>)> = Vec::new();
    let linear = |out: &mut Vec<(String, Vec<usize>)>, p: &str, i: usize, o: usize| {
        out.push((format!("{p}.weight"), vec![o, i]));
        out.push((format!("{p}.bias"), vec![o]));
    };
    let raw = c.raw_enc_size();
    let s = c.slot_hidden_size;
    linear(&mut out, "sec_key_net.0", raw + 2, c.key_hidden_size);
    linear(&mut out, "sec_key_net.2", c.key_hidden_size, c.key_dim);
    for k in 0..c.num_slots {
        out.push((format!("slot_keys.{k}"), vec![c.key_dim, 1]));
    }
    for (p, i, o) in [
        (
            "sec_hist_net",
            raw * c.num_slots,
            c.nbr_atten_embedding_size,
        ),
        ("sec_pos_net", 2 * c.num_slots, c.dec_nbr_enc_size),
    ] {
        linear(&mut out, &format!("{p}.0"), i, s);
        linear(&mut out, &format!("{p}.2"), s, s);
        linear(&mut out, &format!("{p}.4"), s, o);
    }
    linear(&mut out, "ip_emb", 2, c.input_embedding_size);
    let gru =
        |out: &mut Vec<(String, Vec<usize>)>, p: &str, i: usize, h: usize, l: usize, bi: bool| {
            let dirs = if bi { 2 } else { 1 };
            for layer in 0..l {
                let in_dim = if layer == 0 { i } else { h * dirs };
                for d in 0..dirs {
                    let sfx = if d == 0 { "" } else { "_reverse" };
                    out.push((format!("{p}.weight_ih_l{layer}{sfx}"), vec![3 * h, in_dim]));
                    out.push((format!("{p}.weight_hh_l{layer}{sfx}"), vec![3 * h, h]));
                    out.push((format!("{p}.bias_ih_l{layer}{sfx}"), vec![3 * h]));
                    out.push((format!("{p}.bias_hh_l{layer}{sfx}"), vec![3 * h]));
                }
            }
        };
    gru(
        &mut out,
        "enc_lstm",
        c.input_embedding_size,
        c.encoder_size,
        c.encoder_layers,
        false,
    );
    linear(&mut out, "dyn_emb", raw, c.dyn_embedding_size);
    for k in 0..c.modes {
        gru(
            &mut out,
            &format!("dec_lstm.{k}"),
            c.dec_input_size(),
            c.decoder_size,
            c.decoder_layers,
            c.bidirectional,
        );
    }
    for k in 0..c.modes {
        linear(&mut out, &format!("op.{k}"), c.dec_output_size(), 5);
    }
    linear(&mut out, "op_modes", c.enc_size(), c.modes);
    if let Some(shape) = c.context_shape() {
        for (name, inc) in CONTEXT_CONVS {
            let ch = CONTEXT_CONV_CHANNELS;
            out.push((format!("{name}.weight"), vec![ch, inc, 3, 3]));
            out.push((format!("{name}.bias"), vec![ch]));
        }
        linear(&mut out, CONTEXT_FC, shape.flat_size(), CONTEXT_FEATURES);
    }
    if c.remove_y_mean {
        out.push((Y_MEAN.to_string(), vec![c.fut_steps, 2]));
    }
    out
}

/// Write a model file: f32 tensors (name, shape, values) and the config as `mfp.config`.
pub fn serialize_model(
    c: &ModelConfig,
    tensors: &[(String, Vec<usize>, Vec<f32>)],
) -> Result<Vec<u8>> {
    use safetensors::tensor::TensorView;
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .iter()
        .map(|(n, s, v)| {
            (
                n.clone(),
                s.clone(),
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            )
        })
        .collect();
    let views = bytes
        .iter()
        .map(|(n, s, b)| {
            TensorView::new(Dtype::F32, s.clone(), b)
                .map(|v| (n.clone(), v))
                .map_err(|e| MfpError::Format(format!("tensor `{n}`: {e}")))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut meta = std::collections::HashMap::new();
    meta.insert(CONFIG_KEY.to_string(), c.to_json());
    safetensors::serialize(views, Some(meta)).map_err(|e| MfpError::Format(e.to_string()))
}
