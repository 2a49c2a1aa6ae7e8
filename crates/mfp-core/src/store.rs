//! The file [`Source`]: named tensors out of a safetensors buffer, converted to f32 and checked
//! for shape and finiteness, with a record of the names used so that leftovers can be refused.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::collections::BTreeSet;
use std::sync::Mutex;

use safetensors::{Dtype, SafeTensors};

use crate::config::ModelConfig;
use crate::error::{MfpError, Result};
use crate::vars::{Source, TensorSpec};

/// Metadata key holding the model configuration JSON.
pub const CONFIG_KEY: &str = "mfp.config";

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

impl Source for &TensorStore<'_> {
    fn tensor(&mut self, spec: &TensorSpec<'_>) -> Result<Option<Vec<f32>>> {
        self.take(spec.name, spec.shape).map(Some)
    }
}
