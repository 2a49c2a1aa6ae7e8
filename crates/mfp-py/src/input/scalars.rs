//! Scalar arguments: the rollout's name, pixel counts, agent indices and random seeds. A bool
//! is never taken for an integer.

use pyo3::exceptions::{PyRuntimeError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::PyInt;
use rand::RngCore;

use super::arrays::type_name;
use crate::errors::value_error;

/// The rollouts offered to Python.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Interactive,
    Independent,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Interactive => "interactive",
            Kind::Independent => "independent",
        }
    }
}

pub fn parse_rollout(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Kind> {
    let Some(obj) = obj else {
        return Ok(Kind::Interactive);
    };
    let text: Option<String> = obj.extract().ok();
    match text.as_deref() {
        Some("interactive") => Ok(Kind::Interactive),
        Some("independent") => Ok(Kind::Independent),
        _ => Err(value_error(format!(
            "rollout: expected 'interactive' or 'independent', got {}",
            obj.repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| type_name(obj))
        ))),
    }
}

/// A pixel count (`height`, `width`): None for `default`, else an integer >= 1.
pub fn parse_size(obj: Option<&Bound<'_, PyAny>>, name: &str, default: usize) -> PyResult<usize> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(default);
    };
    if obj.is_instance_of::<pyo3::types::PyBool>()
        || (!obj.is_instance_of::<PyInt>() && obj.getattr("__index__").is_err())
    {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected an integer number of pixels, got {}",
            type_name(obj)
        )));
    }
    match obj
        .extract::<u64>()
        .ok()
        .and_then(|v| usize::try_from(v).ok())
    {
        Some(v) if v >= 1 => Ok(v),
        _ => Err(value_error(format!(
            "{name}: expected an integer number of pixels >= 1, got {}",
            obj.repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| type_name(obj))
        ))),
    }
}

pub fn index(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<i64> {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(value_error(format!(
            "{name}: expected an integer agent index, got a bool"
        )));
    }
    obj.extract::<i64>().map_err(|_| {
        value_error(format!(
            "{name}: expected an integer agent index, got {}",
            obj.repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| type_name(obj))
        ))
    })
}

pub fn seed_from(obj: Option<&Bound<'_, PyAny>>) -> PyResult<u64> {
    match obj {
        Some(s) if !s.is_none() => {
            if s.is_instance_of::<pyo3::types::PyBool>() {
                return Err(value_error(
                    "seed: expected None or an integer in [0, 2**64)",
                ));
            }
            s.extract::<u64>()
                .map_err(|_| value_error("seed: expected None or an integer in [0, 2**64)"))
        }
        _ => {
            let mut b = [0u8; 8];
            rand::rngs::OsRng.try_fill_bytes(&mut b).map_err(|e| {
                PyRuntimeError::new_err(format!("no entropy from the OS for a random seed: {e}"))
            })?;
            Ok(u64::from_le_bytes(b))
        }
    }
}
