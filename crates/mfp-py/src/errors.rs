//! Every error the binding raises, in one place: `mfp.ModelError` for unusable models, the
//! `OSError` family for files, and `ValueError` naming the argument for bad input. Messages are
//! one line and say which argument, agent or file is at fault.

use pyo3::exceptions::{
    PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyPermissionError, PyValueError,
};
use pyo3::prelude::*;

use mfp_core::MfpError;

pyo3::create_exception!(
    mfp,
    ModelError,
    PyValueError,
    "A model file or model bytes that cannot be used: not safetensors, no or invalid \
     `mfp.config`, missing or mis-shaped tensors. A subclass of ValueError."
);

pub fn model_error(context: &str, e: MfpError) -> PyErr {
    // A file error from `Model::load` already names the file.
    match e {
        MfpError::InFile { .. } => ModelError::new_err(e.to_string()),
        _ => ModelError::new_err(format!("{context}: {e}")),
    }
}

pub fn io_error(path: &std::path::Path, e: std::io::Error) -> PyErr {
    let msg = format!("cannot read model file {}: {e}", path.display());
    match e.kind() {
        std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
        std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
        std::io::ErrorKind::IsADirectory => PyIsADirectoryError::new_err(msg),
        _ => PyOSError::new_err(msg),
    }
}

pub fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// A core error about the inputs (validation above should have caught it first) as a
/// `ValueError` naming the argument.
pub fn input_error(e: MfpError) -> PyErr {
    let msg = match &e {
        MfpError::EmptyScene => "histories: the scene has no agents".to_string(),
        MfpError::Agent { .. } => format!("histories: {e}"),
        MfpError::Neighbor { .. } => format!("neighbors: {e}"),
        _ => e.to_string(),
    };
    value_error(msg)
}

/// Prefix a `ValueError`'s message (the original becomes its cause); other errors pass.
pub fn prefixed(py: Python<'_>, e: PyErr, prefix: &str) -> PyErr {
    if !e.is_instance_of::<PyValueError>(py) {
        return e;
    }
    let msg = e.value(py).str().map(|s| s.to_string()).unwrap_or_default();
    let out = value_error(format!("{prefix}: {msg}"));
    out.set_cause(py, Some(e));
    out
}
