//! `context`: per-agent raster crops `[N, 3, H, W]` for models with `use_context`.

use pyo3::prelude::*;

use mfp_core::{ContextImage, Model};

use super::arrays::{float_array, readable_in_place, shape_str};
use crate::errors::value_error;

/// `context` `[N, 3, H, W]` (uint8 or float, raw 0..255 values as the reference feeds) as
/// per-agent images; required by models with `use_context`, refused by the others.
pub fn parse_context(
    obj: Option<&Bound<'_, PyAny>>,
    model: &Model,
    rows: usize,
) -> PyResult<Option<Vec<ContextImage>>> {
    let c = model.config();
    let (h, w) = (c.context_height, c.context_width);
    let expected = format!("[N={rows}, 3, {h}, {w}] (uint8 or float, channels R, G, B)");
    let Some(obj) = obj else {
        // A scene without agents needs no crops (and `rasterize` makes none).
        if c.use_context && rows > 0 {
            return Err(value_error(format!(
                "context: model {:?} uses raster context (use_context): pass context=array of shape {expected}",
                model.name()
            )));
        }
        return Ok(None);
    };
    if !c.use_context {
        return Err(value_error(format!(
            "context: model {:?} has no raster context (use_context = false); pass context=None",
            model.name()
        )));
    }
    let (shape, data): (Vec<usize>, Vec<f32>) = if let Some(a) = readable_in_place::<u8>(obj) {
        let a = a.as_array();
        (
            a.shape().to_vec(),
            a.iter().map(|&v| f32::from(v)).collect(),
        )
    } else if let Some(a) = readable_in_place::<f32>(obj) {
        let a = a.as_array();
        (a.shape().to_vec(), a.iter().copied().collect())
    } else {
        let a = float_array(obj, "context", &expected)?;
        (a.shape().to_vec(), a.iter().map(|&v| v as f32).collect())
    };
    if shape != [rows, 3, h, w] {
        return Err(value_error(format!(
            "context: expected an array of shape {expected}, got shape {}",
            shape_str(&shape)
        )));
    }
    let per = 3 * h * w;
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(value_error(format!(
            "context: agent {} holds a non-finite value; NaN and inf are refused",
            i / per
        )));
    }
    // Rows of a C-order iteration are the agents' [3, H, W] blocks.
    data.chunks_exact(per)
        .map(|d| ContextImage::new(h, w, d.to_vec()).map_err(|e| value_error(e.to_string())))
        .collect::<PyResult<Vec<_>>>()
        .map(Some)
}
