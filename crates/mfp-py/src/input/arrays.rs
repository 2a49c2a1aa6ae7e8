//! Reading array-likes: numpy arrays in place when their layout allows it, everything else
//! through one numpy conversion, and the shape checks every array argument shares.

use numpy::ndarray::ArrayD;
use numpy::{Element, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyString};

use mfp_core::Path2;

use crate::errors::value_error;

/// `(3, 8, 2)`, like numpy prints shapes.
pub fn shape_str(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
            format!("({})", parts.join(", "))
        }
    }
}

pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".to_string())
}

/// A numpy array of `T` that can be read in place: its data pointer aligned for `T` and every
/// stride a multiple of the item size. Views such as a field of a structured array (strides of
/// 9 or 12 bytes for 8-byte floats) or arrays over an offset buffer are neither; rust-numpy
/// divides their strides by the item size and would read the wrong elements (and misaligned
/// ones), so those go through a numpy copy instead.
pub fn readable_in_place<'py, T: Element>(
    obj: &Bound<'py, PyAny>,
) -> Option<PyReadonlyArrayDyn<'py, T>> {
    let a = obj.extract::<PyReadonlyArrayDyn<'_, T>>().ok()?;
    let size = std::mem::size_of::<T>() as isize;
    let aligned = (a.data() as usize).is_multiple_of(std::mem::align_of::<T>());
    (aligned && a.strides().iter().all(|s| s % size == 0)).then_some(a)
}

/// Any float array-like (numpy array of any dtype, layout and strides, nested lists) as an
/// owned f64 array. Well-formed f64 and f32 numpy arrays are read in place; everything else
/// goes through a C-order `numpy.array(obj, dtype=float64)` copy.
pub fn float_array(obj: &Bound<'_, PyAny>, name: &str, expected: &str) -> PyResult<ArrayD<f64>> {
    if let Some(a) = readable_in_place::<f64>(obj) {
        return Ok(a.as_array().to_owned());
    }
    if let Some(a) = readable_in_place::<f32>(obj) {
        return Ok(a.as_array().mapv(f64::from));
    }
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() || obj.is_none() {
        return Err(value_error(format!(
            "{name}: expected a float array of shape {expected}, got {}",
            type_name(obj)
        )));
    }
    let py = obj.py();
    let np = py.import("numpy")?;
    let cannot = |e: PyErr| {
        value_error(format!(
            "{name}: expected a float array of shape {expected}; cannot convert {} to one: {}",
            type_name(obj),
            e.value(py)
        ))
    };
    // numpy infers the dtype first, so that lists, memoryviews and `__array__` objects get the
    // same check as arrays: complex values are refused, not cut to their real part, and strings
    // are refused, not parsed.
    let inferred = np.call_method1("asarray", (obj,)).map_err(cannot)?;
    let dtype = inferred.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "b" | "i" | "u" | "f" | "O") {
        return Err(value_error(format!(
            "{name}: expected a real-valued float array of shape {expected}, got dtype {}",
            dtype.str()?
        )));
    }
    if kind == "O" {
        check_real_objects(&inferred, name)?;
    }
    // A fresh C-order copy, aligned by numpy, even when `obj` already is a float64 array.
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    kwargs.set_item("order", "C")?;
    let converted = np
        .call_method("array", (&inferred,), Some(&kwargs))
        .map_err(cannot)?;
    let a = converted
        .extract::<PyReadonlyArrayDyn<'_, f64>>()
        .map_err(|_| {
            value_error(format!(
                "{name}: expected a float array of shape {expected}, got {}",
                type_name(obj)
            ))
        })?;
    Ok(a.as_array().to_owned())
}

/// The elements of an object array must be real numbers: numpy would cut a complex one
/// (`numpy.complex128`) to its real part with only a warning, and parse strings.
fn check_real_objects(a: &Bound<'_, PyAny>, name: &str) -> PyResult<()> {
    let numbers = a.py().import("numbers")?;
    let (complex, real) = (numbers.getattr("Complex")?, numbers.getattr("Real")?);
    for (i, item) in a.call_method0("ravel")?.try_iter()?.enumerate() {
        let item = item?;
        let text = item.is_instance_of::<PyString>() || item.is_instance_of::<PyBytes>();
        if text || (item.is_instance(&complex)? && !item.is_instance(&real)?) {
            return Err(value_error(format!(
                "{name}: expected real numbers, element {i} (flat index) is a {}",
                type_name(&item)
            )));
        }
    }
    Ok(())
}

/// Check an `[N, steps, 2]` array (`rows`: the N it must have, else N >= 1); returns (N, steps).
pub fn check_rank3(
    a: &ArrayD<f64>,
    name: &str,
    expected: &str,
    rows: Option<usize>,
    steps: usize,
    what_steps: &str,
) -> PyResult<(usize, usize)> {
    let shape = a.shape();
    if shape.len() != 3 {
        return Err(value_error(format!(
            "{name}: expected an array of shape {expected}, got rank {} with shape {}",
            shape.len(),
            shape_str(shape)
        )));
    }
    let (n, t, c) = (shape[0], shape[1], shape[2]);
    if let Some(rows) = rows {
        if n != rows {
            return Err(value_error(format!(
                "{name}: expected an array of shape {expected} (one row per agent of the \
                 {rows}-agent scene), got shape {}",
                shape_str(shape)
            )));
        }
    } else if n == 0 {
        return Err(value_error(format!(
            "{name}: expected an array of shape {expected} with at least one agent, got shape {}",
            shape_str(shape)
        )));
    }
    if t != steps {
        return Err(value_error(format!(
            "{name}: expected an array of shape {expected}: the model needs exactly \
             {what_steps}={steps} positions per agent, got shape {}",
            shape_str(shape)
        )));
    }
    if c != 2 {
        return Err(value_error(format!(
            "{name}: expected an array of shape {expected} (last axis: x, y), got shape {}",
            shape_str(shape)
        )));
    }
    Ok((n, t))
}

/// Rows of an `[N, T, 2]` array as paths; `allow_bad(n)` rows may hold non-finite values.
pub fn paths(
    a: &ArrayD<f64>,
    name: &str,
    n: usize,
    t: usize,
    allow_bad: impl Fn(usize) -> bool,
) -> PyResult<Vec<Path2>> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut path = Vec::with_capacity(t);
        for s in 0..t {
            let p = [a[[i, s, 0]], a[[i, s, 1]]];
            let finite = p[0].is_finite() && p[1].is_finite();
            if !finite && !allow_bad(i) {
                return Err(value_error(format!(
                    "{name}: agent {i}, step {s} is not finite ({}, {}); NaN and inf are refused",
                    p[0], p[1]
                )));
            }
            path.push(p);
        }
        out.push(path);
    }
    Ok(out)
}
