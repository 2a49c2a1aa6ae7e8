//! The model's parameters, declared once: [`ModelParams::build`] asks each layer's constructor
//! (next to its layer: [`crate::encoder`], [`crate::attention`], [`crate::decoder`],
//! [`crate::context`]) for its tensors through a [`VarBuilder`], and loading, the layout list,
//! the parameter count and random models all run that one declaration with a different
//! [`Source`](crate::vars::Source). The reference `state_dict` names live only in those
//! constructors; everything else sees [`ModelParams`].

use safetensors::Dtype;

use crate::config::ModelConfig;
use crate::context::ContextParams;
use crate::error::{MfpError, Result};
use crate::nn::Linear;
use crate::vars::{Init, Kind, Layout, VarBuilder};

pub use crate::attention::AttentionParams;
pub use crate::decoder::DecoderParams;
pub use crate::encoder::EncoderParams;
pub use crate::store::{read_config, TensorStore, CONFIG_KEY};

/// Tensor holding the future mean removed during training (`[fut_steps, 2]`); the reference
/// keeps it beside its `state_dict`, our model file carries it.
pub const Y_MEAN: &str = "y_mean";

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

impl ModelParams {
    /// Every tensor the config implies, from `vb` (`None`: the source only records). The
    /// order is the layout's (and the random models' draw order).
    pub fn build(c: &ModelConfig, vb: &mut VarBuilder<'_>) -> Result<Option<Self>> {
        let attention = AttentionParams::build(vb, c)?;
        let encoder = EncoderParams::build(vb, c)?;
        let decoders = DecoderParams::build_all(vb, c)?;
        let op_modes = Linear::build(&mut vb.pp("op_modes"), c.enc_size(), c.modes)?;
        let context = match c.context_shape() {
            Some(shape) => ContextParams::build(vb, shape)?.map(Some),
            None => Some(None),
        };
        let y_mean = if c.remove_y_mean {
            vb.declare(Y_MEAN, &[c.fut_steps, 2], Kind::Extra, Init::Uniform(0.5))?
                .map(|v| {
                    v.chunks_exact(2)
                        .map(|p| match p {
                            [x, y] => [*x, *y],
                            _ => [0.0; 2],
                        })
                        .collect()
                })
        } else {
            Some(vec![[0.0; 2]; c.fut_steps])
        };
        let (Some(attention), Some(encoder), Some(decoders), Some(op_modes)) =
            (attention, encoder, decoders, op_modes)
        else {
            return Ok(None);
        };
        let (Some(context), Some(y_mean)) = (context, y_mean) else {
            return Ok(None);
        };
        Ok(Some(ModelParams {
            encoder,
            attention,
            decoders,
            op_modes,
            y_mean,
            context,
        }))
    }

    /// Pull every tensor the config implies out of `store`; refuse leftovers.
    pub fn from_store(c: &ModelConfig, store: &TensorStore<'_>) -> Result<Self> {
        let mut source = store;
        let params = ModelParams::build(c, &mut VarBuilder::new(&mut source))?
            .ok_or_else(|| MfpError::config("the model file supplied no tensor values"))?;
        if let Some(name) = store.unused().into_iter().next() {
            return Err(MfpError::UnexpectedTensor { name });
        }
        Ok(params)
    }
}

/// The declaration of a model with config `c`, recorded without building it.
pub fn layout(c: &ModelConfig) -> Layout {
    let mut layout = Layout::default();
    // A recording source supplies no values, so nothing is built and nothing can fail but
    // the layers' own checks, which run only on built values.
    let _ = ModelParams::build(c, &mut VarBuilder::new(&mut layout));
    layout
}

/// Every tensor a model with config `c` carries, with its shape, in a stable order.
pub fn tensor_layout(c: &ModelConfig) -> Vec<(String, Vec<usize>)> {
    layout(c)
        .into_entries()
        .into_iter()
        .map(|(name, shape, _)| (name, shape))
        .collect()
}

/// Trained parameters of a model with config `c`, as the reference counts them
/// (`sum(p.numel() for p in module.parameters())`): every tensor of the file but `y_mean`,
/// which the reference keeps outside its `state_dict`.
pub fn parameter_count(c: &ModelConfig) -> usize {
    layout(c).parameter_count()
}

/// Bytes of a model file with seeded random weights for `config` (uniform in ±1/√fan_in,
/// slot keys in ±1, `y_mean` in ±0.5).
#[cfg(feature = "random-model")]
pub fn random_model_bytes(config: &ModelConfig, seed: u64) -> Result<Vec<u8>> {
    config.validate()?;
    let mut source = crate::vars::RandomSource::new(seed);
    ModelParams::build(config, &mut VarBuilder::new(&mut source))?;
    serialize_model(config, &source.tensors)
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
