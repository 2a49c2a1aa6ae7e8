//! Results as numpy arrays: vectors computed off the GIL are moved (not copied) into arrays.

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{Element, IntoPyArray, PyArrayDyn};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

pub fn array<'py, T: Element>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<T>,
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), data)
        .map_err(|e| PyRuntimeError::new_err(format!("mfp internal error (array shape): {e}")))?;
    Ok(a.into_pyarray(py))
}

/// A result array that is shared by every access, so it is made read-only.
pub fn frozen_array<T: Element>(
    py: Python<'_>,
    shape: &[usize],
    data: Vec<T>,
) -> PyResult<Py<PyArrayDyn<T>>> {
    let a = array(py, shape, data)?;
    a.getattr("flags")?.setattr("writeable", false)?;
    Ok(a.unbind())
}
