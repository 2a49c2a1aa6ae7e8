//! `rasterize`'s map arguments: lane polylines, an occupancy image and its placement in the
//! world, all finite.

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyString};

use super::arrays::{float_array, shape_str};
use crate::errors::value_error;

/// An owned grey image `(pixels, rows, cols)`, row-major.
pub type Grid = (Vec<u8>, usize, usize);

/// `lanes`: None or a list of `[M, 2]` polylines.
pub fn parse_lanes(lanes: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Vec<Vec<[f64; 2]>>>> {
    Ok(match lanes {
        None => None,
        Some(obj) => {
            if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() {
                return Err(value_error(
                    "lanes: expected a list of [M, 2] polylines, got a string",
                ));
            }
            let items: Vec<Bound<'_, PyAny>> = obj
                .try_iter()
                .map_err(|_| value_error("lanes: expected a list of [M, 2] polylines"))?
                .collect::<PyResult<_>>()?;
            let mut out = Vec::with_capacity(items.len());
            for (i, it) in items.iter().enumerate() {
                let name = format!("lanes[{i}]");
                let a = float_array(it, &name, "[M, 2]")?;
                if a.ndim() != 2 || a.shape()[1] != 2 {
                    return Err(value_error(format!(
                        "{name}: expected a polyline of shape [M, 2], got shape {}",
                        shape_str(a.shape())
                    )));
                }
                if let Some(k) = a.iter().position(|v| !v.is_finite()) {
                    return Err(value_error(format!(
                        "{name}: point {} is not finite; NaN and inf are refused",
                        k / 2
                    )));
                }
                out.push((0..a.shape()[0]).map(|k| [a[[k, 0]], a[[k, 1]]]).collect());
            }
            Some(out)
        }
    })
}

/// `occupancy`: None or a grey image `[rows, cols]` (0..255, clamped and rounded).
pub fn parse_occupancy(occupancy: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Grid>> {
    Ok(match occupancy {
        None => None,
        Some(obj) => {
            let a = float_array(obj, "occupancy", "[rows, cols]")?;
            if a.ndim() != 2 {
                return Err(value_error(format!(
                    "occupancy: expected a grey image of shape [rows, cols], got shape {}",
                    shape_str(a.shape())
                )));
            }
            let (r, c) = (a.shape()[0], a.shape()[1]);
            if let Some(k) = a.iter().position(|v| !v.is_finite()) {
                return Err(value_error(format!(
                    "occupancy: pixel ({}, {}) is not finite; NaN and inf are refused",
                    k / c,
                    k % c
                )));
            }
            let px = a
                .iter()
                .map(|v| v.clamp(0.0, 255.0).round() as u8)
                .collect();
            Some((px, r, c))
        }
    })
}

/// Where an occupancy image lies: `map_origin` (x, y) of pixel (0, 0) and `map_resolution`
/// metres per pixel, both required.
pub fn parse_placement(
    map_origin: Option<&Bound<'_, PyAny>>,
    map_resolution: Option<f64>,
) -> PyResult<([f64; 2], f64)> {
    let (Some(origin), Some(res)) = (map_origin, map_resolution) else {
        return Err(value_error(
            "occupancy: map_origin=(x, y) and map_resolution (metres per pixel) are required",
        ));
    };
    let o = float_array(origin, "map_origin", "(x, y)")?;
    let origin = match o.as_slice() {
        Some(&[x, y]) if o.ndim() == 1 && x.is_finite() && y.is_finite() => [x, y],
        _ => {
            return Err(value_error(format!(
                "map_origin: expected a finite (x, y) pair, got {}",
                origin
                    .repr()
                    .map(|r| r.to_string())
                    .unwrap_or_else(|_| "?".to_string())
            )))
        }
    };
    if !(res.is_finite() && res > 0.0) {
        return Err(value_error(format!(
            "map_resolution: expected a positive number of metres per pixel, got {res}"
        )));
    }
    Ok((origin, res))
}
