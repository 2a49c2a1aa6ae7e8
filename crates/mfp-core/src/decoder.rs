//! The per-mode decoders that [`crate::rollout`] runs: mode k's GRU `dec_lstm.{k}` and its
//! Gaussian output layer `op.{k}` (5 outputs: μx, μy, two scales, ρ), declared here once for
//! loading, the layout and random models.

use crate::config::ModelConfig;
use crate::error::Result;
use crate::nn::{Gru, Linear};
use crate::vars::VarBuilder;

/// One mode's decoder GRU and Gaussian output layer.
#[derive(Debug, Clone)]
pub struct DecoderParams {
    pub gru: Gru,
    pub op: Linear,
}

/// Outputs of a decoder's Gaussian layer per step: μx, μy, σx, σy, ρ (raw).
pub const GAUSSIAN_OUTPUTS: usize = 5;

impl DecoderParams {
    /// The `modes` decoders: the `dec_lstm` list, then the `op` list, as the reference
    /// registers them (`None`: only recorded).
    pub fn build_all(vb: &mut VarBuilder<'_>, c: &ModelConfig) -> Result<Option<Vec<Self>>> {
        let mut grus = Some(Vec::with_capacity(c.modes));
        for k in 0..c.modes {
            let gru = Gru::build(
                &mut vb.pp("dec_lstm").pp(k),
                c.dec_input_size(),
                c.decoder_size,
                c.decoder_layers,
                c.bidirectional,
                c.enc_size(),
            )?;
            grus = grus.zip(gru).map(|(mut v, g)| {
                v.push(g);
                v
            });
        }
        let mut ops = Some(Vec::with_capacity(c.modes));
        for k in 0..c.modes {
            let op = Linear::build(
                &mut vb.pp("op").pp(k),
                c.dec_output_size(),
                GAUSSIAN_OUTPUTS,
            )?;
            ops = ops.zip(op).map(|(mut v, o)| {
                v.push(o);
                v
            });
        }
        Ok(grus.zip(ops).map(|(grus, ops)| {
            grus.into_iter()
                .zip(ops)
                .map(|(gru, op)| DecoderParams { gru, op })
                .collect()
        }))
    }
}
