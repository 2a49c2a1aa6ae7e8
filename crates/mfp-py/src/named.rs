//! Conveniences a new user reaches for first: shipped models by name (`Model.from_name`,
//! `mfp.list_models`), model cards (`Model.card`), and the `dt=` / `pad=` checks of
//! `Model.predict`.

use pyo3::prelude::*;
use pyo3::types::PyBytes;

use mfp_core::{catalog, Model};

use crate::errors::value_error;

/// The name under which `Model.default()` is also reachable by `Model.from_name`.
pub const DEFAULT_NAME: &str = "default";

include!(concat!(env!("OUT_DIR"), "/shipped.rs"));

/// Where a shipped name's model comes from.
pub enum Found {
    /// A file on disk (`$MFP_WEIGHTS`, `./weights`, the repository's `weights/`): a copy there
    /// overrides the one compiled in.
    File(std::path::PathBuf),
    /// Compiled into this build (a wheel installed without the repository still has it).
    Bytes(&'static [u8]),
    /// `default`, compiled in: `Model.default()`.
    Default,
}

/// The names this build embeds, with their files (`default` is served by `Model.default()`).
fn embedded() -> Vec<(&'static str, Option<&'static [u8]>)> {
    let mut out: Vec<(&'static str, Option<&'static [u8]>)> = Vec::new();
    if cfg!(mfp_default_model) {
        out.push((DEFAULT_NAME, None));
    }
    #[cfg(mfp_pedestrian_model)]
    out.push(("pedestrian", Some(crate::bundled::PEDESTRIAN_MODEL_BYTES)));
    out.extend(SHIPPED.iter().map(|(n, b)| (*n, Some(*b))));
    out
}

/// The model a shipped name stands for: a file on disk first, else the copy compiled in; a
/// ValueError listing the known names otherwise.
pub fn resolve(name: &str) -> PyResult<Found> {
    let embedded = embedded();
    let names: Vec<&str> = embedded.iter().map(|(n, _)| *n).collect();
    if !catalog::is_name(name) {
        return Err(value_error(format!(
            "name: `{name}` is not a model name (letters, digits, `_`, `-`: e.g. \
             \"eth_ucy_hotel\"); load a file with mfp.Model.load(path)"
        )));
    }
    match catalog::resolve(name, &names) {
        Ok(path) => Ok(Found::File(path)),
        Err(e) => match embedded.iter().find(|(n, _)| *n == name) {
            Some((_, Some(bytes))) => Ok(Found::Bytes(bytes)),
            Some((_, None)) => Ok(Found::Default),
            None => Err(value_error(format!("name: {e}"))),
        },
    }
}

/// The file compiled in under `name`, if any (`default` included): what `from_name` falls
/// back to without the repository; tests compare it with `weights/`.
pub fn embedded_bytes(name: &str) -> Option<&'static [u8]> {
    #[cfg(mfp_default_model)]
    if name == DEFAULT_NAME {
        return Some(crate::bundled::DEFAULT_MODEL_BYTES);
    }
    embedded()
        .into_iter()
        .find(|(n, _)| *n == name)
        .and_then(|(_, b)| b)
}

/// Every name `Model.from_name` accepts, sorted.
pub fn list_models() -> Vec<String> {
    let mut names: Vec<String> = catalog::list_models().into_iter().map(|(n, _)| n).collect();
    for (n, _) in embedded() {
        if !names.iter().any(|k| k == n) {
            names.push(n.to_string());
        }
    }
    names.sort();
    names
}

/// The model card of a model, by its hash.
pub fn card(model: &Model) -> Option<String> {
    catalog::card_for_hash(model.hash())
}

/// `dt=`: the caller's time step must be the model's (within 1e-6 relative), else a
/// ValueError saying both and what to do.
pub fn check_dt(model: &Model, dt: Option<f64>) -> PyResult<()> {
    let Some(dt) = dt else {
        return Ok(());
    };
    let want = model.config().dt;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(value_error(format!(
            "dt: expected the histories' time step in seconds (> 0), got {dt}"
        )));
    }
    if (dt - want).abs() > 1e-6 * want.abs().max(dt) {
        return Err(value_error(format!(
            "dt: the histories are sampled every {dt} s but model {:?} expects every {want} s \
             (model.dt): resample them onto its grid first (e.g. every {} frames of a {dt} s \
             log when that is a whole number) — a history at the wrong rate looks like another \
             speed to the network",
            model.name(),
            fmt_ratio(want / dt)
        )));
    }
    Ok(())
}

fn fmt_ratio(r: f64) -> String {
    if (r - r.round()).abs() < 1e-6 {
        format!("{}", r.round())
    } else {
        format!("{r:.3}")
    }
}

/// `pad=True`: every agent's history (an [h, 2] array-like, 1 <= h <= hist_steps; the agents
/// may have different h) gets its oldest position repeated in front up to hist_steps, as the
/// CLI's `replay --pad` does. Returns a float64 [N, hist_steps, 2] numpy array.
pub fn pad_histories<'py>(
    py: Python<'py>,
    model: &Model,
    histories: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let np = py.import("numpy")?;
    let want = model.hist_steps();
    let mut rows: Vec<Bound<'py, PyAny>> = Vec::new();
    let iter = histories.try_iter().map_err(|_| {
        value_error(format!(
            "histories: expected a sequence of [h, 2] histories (pad=True), got {}",
            type_name(histories)
        ))
    })?;
    for (n, item) in iter.enumerate() {
        let item = item?;
        let a = np
            .call_method1("asarray", (item, "float64"))
            .map_err(|e| value_error(format!("histories[{n}]: not numbers: {e}")))?;
        let shape: Vec<usize> = a.getattr("shape")?.extract()?;
        let h = match shape.as_slice() {
            [h, 2] if (1..=want).contains(h) => *h,
            [h, 2] if *h > want => {
                return Err(value_error(format!(
                    "histories[{n}]: {h} positions, more than the model's hist_steps = {want} \
                     (pad=True only lengthens short histories; pass the last {want})"
                )))
            }
            _ => {
                return Err(value_error(format!(
                    "histories[{n}]: expected shape [h, 2] with 1 <= h <= {want} (pad=True), \
                     got shape {shape:?}"
                )))
            }
        };
        let row = if h < want {
            let oldest = a.get_item(pyo3::types::PySlice::new(py, 0, 1, 1))?;
            let front = np.call_method1("repeat", (oldest, want - h, 0))?;
            np.call_method1("concatenate", ((front, a),))?
        } else {
            a
        };
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(value_error("histories: no agents (pad=True)"));
    }
    np.call_method1("stack", (rows,))
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

// --- the Python functions of this module ---

/// The names `Model.from_name` accepts (shipped models found on disk or compiled into this
/// build), sorted.
#[pyfunction(name = "list_models")]
pub fn py_list_models() -> Vec<String> {
    list_models()
}

/// The model file compiled into this build under a shipped name, else None (for tests: a
/// wheel without the repository serves `Model.from_name` from these).
#[pyfunction]
pub fn _embedded_model<'py>(py: Python<'py>, name: &str) -> Option<Bound<'py, PyBytes>> {
    embedded_bytes(name).map(|b| PyBytes::new(py, b))
}
