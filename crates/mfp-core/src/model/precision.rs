//! Opt-in reduced-precision weight storage: every packed weight matrix of a loaded model
//! re-stored as binary16 or bfloat16, which the kernels widen to f32 as they load it (the
//! arithmetic, biases and activations stay f32). Halves the weight bytes each product streams —
//! what bounds single-agent latency — at the cost of rounding every weight once (relative
//! error ≤ 2⁻¹¹ for f16, 2⁻⁸ for bf16). [`WeightPrecision::F32`] (the default) is the model as
//! loaded, bit for bit.

use mfp_kernels::{PackedMatrix, Precision as WeightPrecision};

use super::Model;
use crate::error::{MfpError, Result};

impl Model {
    /// This model with its weight matrices stored in `precision` (see the module docs).
    /// Converting back to `F32` widens exactly but does not restore the rounded bits: reload
    /// the file for the original weights. Fails, naming the matrix and weight, if a weight does
    /// not fit f16's range (|w| ≤ 65504).
    pub fn with_weight_precision(mut self, precision: WeightPrecision) -> Result<Self> {
        let mut failure = None;
        for_each_matrix(&mut self, &mut |name, m| {
            if failure.is_some() || m.precision() == precision {
                return;
            }
            match m.with_precision(precision) {
                Ok(converted) => *m = converted,
                Err(e) => failure = Some(format!("{name}: {e}")),
            }
        });
        match failure {
            Some(reason) => Err(MfpError::argument("weight_precision", reason)),
            None => Ok(self),
        }
    }

    /// How the weight matrices are stored (the first layer's; [`with_weight_precision`]
    /// converts them all).
    ///
    /// [`with_weight_precision`]: Model::with_weight_precision
    pub fn weight_precision(&self) -> WeightPrecision {
        self.params.encoder.ip_emb.packed().precision()
    }
}

/// Every packed matrix of the model, with a name for error messages.
fn for_each_matrix(model: &mut Model, f: &mut dyn FnMut(&str, &mut PackedMatrix)) {
    let p = &mut model.params;
    f("encoder.ip_emb", p.encoder.ip_emb.packed_mut());
    p.encoder.gru.packed_mut().for_each(|m| f("encoder.gru", m));
    f("encoder.dyn_emb", p.encoder.dyn_emb.packed_mut());
    let a = &mut p.attention;
    a.key_net
        .packed_mut()
        .into_iter()
        .for_each(|m| f("sec_key_net", m));
    for l in a.hist_net.layers_mut() {
        f("sec_hist_net", l.packed_mut());
    }
    for l in a.pos_net.layers_mut() {
        f("sec_pos_net", l.packed_mut());
    }
    for (i, d) in p.decoders.iter_mut().enumerate() {
        let name = format!("decoder {i}");
        d.gru.packed_mut().for_each(|m| f(&name, m));
        f(&name, d.op.packed_mut());
    }
    f("op_modes", p.op_modes.packed_mut());
    if let Some(c) = p.context.as_mut() {
        for conv in [&mut c.conv1, &mut c.conv2, &mut c.conv3] {
            f("context_conv", conv.packed_mut());
        }
        f("context_fc", c.fc.packed_mut());
    }
}
