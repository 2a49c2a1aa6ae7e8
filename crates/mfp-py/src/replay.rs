//! `mfp.replay`: the command line's `mfp-cli replay` from Python. The same Rust code (the
//! library target of crates/mfp-cli) reads the log, predicts, writes the output MCAP and
//! scores; this module only turns Python arguments into its [`ReplayArgs`] and its summary
//! into a dict, with the GIL released while it runs.

use std::path::PathBuf;
use std::sync::Arc;

use pyo3::exceptions::{
    PyFileExistsError, PyFileNotFoundError, PyIsADirectoryError, PyNotADirectoryError, PyOSError,
    PyPermissionError, PyRuntimeError, PyTypeError,
};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyInt, PyString};

use mfp_cli::agent_type::AgentType;
use mfp_cli::error::{model_error, CliError, CliResult};
use mfp_cli::replay::{self as cli_replay, ReplayArgs};
use mfp_cli::replay_models;
use mfp_core::Model;

use crate::errors::value_error;
use crate::model::PyModel;

/// Where one class's model comes from.
#[derive(Clone)]
enum Source {
    Path(String),
    Embedded(&'static str, &'static [u8]),
    Given(Arc<Model>),
}

impl PartialEq for Source {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Source::Path(a), Source::Path(b)) => a == b,
            (Source::Embedded(a, _), Source::Embedded(b, _)) => a == b,
            (Source::Given(a), Source::Given(b)) => Arc::ptr_eq(a, b),
            _ => false,
        }
    }
}

impl Source {
    /// As the command line labels its sources; an `mfp.Model` by its name and hash.
    fn label(&self) -> String {
        match self {
            Source::Path(p) => p.clone(),
            Source::Embedded(name, _) => format!("embedded weights/{name}"),
            Source::Given(m) => format!("mfp.Model {} {}", m.name(), &m.hash()[..12]),
        }
    }
    fn load(&self) -> CliResult<Model> {
        match self {
            Source::Path(p) => Model::load(p).map_err(model_error),
            Source::Embedded(name, bytes) => Model::from_bytes(bytes)
                .map_err(|e| CliError(format!("the bundled model weights/{name} is invalid: {e}"))),
            Source::Given(m) => Ok(Model::clone(m)),
        }
    }
}

fn default_sources() -> (Option<Source>, Option<Source>) {
    #[cfg(mfp_default_model)]
    let vehicle = Some(Source::Embedded(
        "default.safetensors",
        crate::bundled::DEFAULT_MODEL_BYTES,
    ));
    #[cfg(not(mfp_default_model))]
    let vehicle = None;
    #[cfg(mfp_pedestrian_model)]
    let pedestrian = Some(Source::Embedded(
        "pedestrian.safetensors",
        crate::bundled::PEDESTRIAN_MODEL_BYTES,
    ));
    #[cfg(not(mfp_pedestrian_model))]
    let pedestrian = None;
    (vehicle, pedestrian)
}

/// A path argument (str or os.PathLike) as the UTF-8 string the command line takes.
fn path_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<String> {
    let p: PathBuf = obj.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name}: expected a path (str or os.PathLike), got {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })?;
    p.to_str()
        .map(str::to_string)
        .ok_or_else(|| value_error(format!("{name}: the path {} is not UTF-8", p.display())))
}

/// One model choice: an `mfp.Model` or a model file's path.
fn source_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Source> {
    if let Ok(m) = obj.cast::<PyModel>() {
        return Ok(Source::Given(m.get().inner.clone()));
    }
    if obj.is_instance_of::<PyString>() || obj.hasattr("__fspath__")? {
        return path_arg(obj, name).map(Source::Path);
    }
    Err(PyTypeError::new_err(format!(
        "{name}: expected an mfp.Model or a model file's path, got {}",
        obj.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default()
    )))
}

/// `models`: None (the bundled defaults, as `mfp-cli replay` without `--model`), one model
/// for every class, or a dict {class: model} with classes "vehicle", "pedestrian", "cyclist"
/// and "all" (every class without its own entry; like a bare `--model PATH`).
fn models_arg(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<cli_replay::ReplayModel>> {
    let mut every: Option<Source> = None;
    let mut typed: Vec<(AgentType, Source)> = Vec::new();
    match obj.filter(|o| !o.is_none()) {
        None => {}
        Some(o) => match o.cast::<PyDict>() {
            Ok(d) => {
                for (k, v) in d.iter() {
                    let key: String = k.extract().map_err(|_| {
                        value_error("models: dict keys must be class names (vehicle, pedestrian, cyclist) or \"all\"")
                    })?;
                    let name = format!("models[{key:?}]");
                    if key == "all" {
                        every = Some(source_arg(&v, &name)?);
                    } else if let Some(class) = AgentType::parse_class(&key) {
                        typed.push((class, source_arg(&v, &name)?));
                    } else {
                        return Err(value_error(format!(
                            "models: {key:?} is not a model class (vehicle, pedestrian, cyclist) or \"all\""
                        )));
                    }
                }
            }
            Err(_) => every = Some(source_arg(o, "models")?),
        },
    }
    let (vehicle, pedestrian) = default_sources();
    let Some(sources) = replay_models::assign(every, &typed, vehicle, pedestrian) else {
        return Err(PyRuntimeError::new_err(
            "no default model is bundled in this build of mfp (weights/default.safetensors was \
             absent when it was built); pass models=PATH or an mfp.Model",
        ));
    };
    replay_models::load(sources, Source::load, Source::label).map_err(cli_error)
}

/// A command-line error as the exception a Python caller expects, with the same message: an
/// OSError (FileNotFoundError, PermissionError, …, chosen by the OS error the message ends
/// with) when a file cannot be read or written, a ValueError for everything else (not an MCAP,
/// no agent channel, a corrupt model, bad arguments).
fn cli_error(e: CliError) -> PyErr {
    let msg = e.to_string();
    if !(msg.contains(": cannot read: ") || msg.contains(": cannot write: ")) {
        return value_error(msg);
    }
    let code = msg
        .rsplit_once("(os error ")
        .and_then(|(_, rest)| rest.strip_suffix(')'))
        .and_then(|c| c.parse::<i32>().ok());
    use std::io::ErrorKind;
    match code.map(|c| std::io::Error::from_raw_os_error(c).kind()) {
        Some(ErrorKind::NotFound) => PyFileNotFoundError::new_err(msg),
        Some(ErrorKind::PermissionDenied) => PyPermissionError::new_err(msg),
        Some(ErrorKind::IsADirectory) => PyIsADirectoryError::new_err(msg),
        Some(ErrorKind::NotADirectory) => PyNotADirectoryError::new_err(msg),
        Some(ErrorKind::AlreadyExists) => PyFileExistsError::new_err(msg),
        _ => PyOSError::new_err(msg),
    }
}

/// A count argument: an int (not a bool) of at least `min`.
fn count_arg(obj: &Bound<'_, PyAny>, name: &str, min: u64) -> PyResult<u64> {
    let v = (obj.is_instance_of::<PyInt>() && !obj.is_instance_of::<PyBool>())
        .then(|| obj.extract::<u64>().ok())
        .flatten()
        .filter(|&v| v >= min);
    v.ok_or_else(|| {
        value_error(format!(
            "{name}: expected an integer >= {min}, got {}",
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    })
}

/// Replay an MCAP log exactly as `mfp-cli replay` does: predict every agent at every model
/// tick, write the predictions (and a Foxglove scene) into `out` (default: `<stem>.mfp.mcap`
/// beside the log), score them against the log's own future, and return the summary with
/// the scores as a dict, the document `--metrics-json` writes (keys "metrics",
/// "metrics_by_type", "models", counts, ...). The GIL is released while it runs.
///
/// models: None (the bundled models: vehicle, and pedestrian when bundled), an mfp.Model or a
///     model file's path for every agent, or a dict {"vehicle"|"pedestrian"|"cyclist"|"all":
///     model or path} (`--model TYPE=PATH`).
/// threads: threads predicting ticks in parallel (1: one tick at a time on the calling thread;
///     None or 0: all cores); the result is the same for any count.
/// every: predict at every N-th model tick. topic: the agent-state topic (default: every
/// `mfp.AgentStates` and Autoware channel). pad: predict agents with a short history too.
/// rollout: "interactive" or "independent". timeout: seconds without an observation before
/// an agent is dropped. frame_id: of the published scene. hdr_samples: Monte-Carlo draws
/// per calibration level. metrics_json: also write the summary there, as the CLI does.
/// scene_memory: False gives scene_flow models no memory of the log's past motion
/// (`--no-scene-memory`: their base is then constant velocity).
///
/// Raises OSError (FileNotFoundError, ...) when a file cannot be read or written and
/// ValueError for a file that is not a usable log or model and for bad arguments, with the
/// command line's messages.
#[pyfunction]
#[pyo3(
    text_signature = "(path, out=None, models=None, threads=1, every=1, topic=None, pad=False, rollout='interactive', timeout=1.0, frame_id='map', hdr_samples=None, metrics_json=None, scene_memory=True)"
)]
#[pyo3(signature = (path, out=None, models=None, threads=Some(1), every=1, topic=None, pad=false, rollout="interactive", timeout=1.0, frame_id="map", hdr_samples=None, metrics_json=None, scene_memory=true))]
#[allow(clippy::too_many_arguments)]
pub fn replay<'py>(
    py: Python<'py>,
    path: &Bound<'py, PyAny>,
    out: Option<&Bound<'py, PyAny>>,
    models: Option<&Bound<'py, PyAny>>,
    threads: Option<i64>,
    every: i64,
    topic: Option<String>,
    pad: bool,
    rollout: &str,
    timeout: f64,
    frame_id: &str,
    hdr_samples: Option<&Bound<'py, PyAny>>,
    metrics_json: Option<&Bound<'py, PyAny>>,
    scene_memory: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let input = path_arg(path, "path")?;
    let out = out
        .filter(|o| !o.is_none())
        .map(|o| path_arg(o, "out"))
        .transpose()?;
    let metrics_json = metrics_json
        .filter(|o| !o.is_none())
        .map(|o| path_arg(o, "metrics_json"))
        .transpose()?;
    let threads = match threads {
        None | Some(0) => None,
        Some(n) if n > 0 => Some(n as usize),
        Some(n) => {
            return Err(value_error(format!(
                "threads: expected None, 0 (all cores) or a positive number of threads, got {n}"
            )))
        }
    };
    if every < 1 {
        return Err(value_error(format!(
            "every: expected an integer >= 1, got {every}"
        )));
    }
    let every = every as u64;
    let independent = match rollout {
        "interactive" => false,
        "independent" => true,
        other => {
            return Err(value_error(format!(
                "rollout: expected 'interactive' or 'independent', got {other:?}"
            )))
        }
    };
    if !(timeout.is_finite() && timeout > 0.0) {
        return Err(value_error(format!(
            "timeout: expected a positive number of seconds, got {timeout}"
        )));
    }
    let hdr_samples = match hdr_samples.filter(|h| !h.is_none()) {
        None => mfp_core::calibration::DEFAULT_SAMPLES,
        Some(h) => count_arg(h, "hdr_samples", 1)? as usize,
    };
    let models = models_arg(models)?;
    let frame_id = frame_id.to_string();
    let summary = py
        .detach(|| {
            let mut args = ReplayArgs::new(&input, models);
            args.out = out.as_deref();
            args.topic = topic.as_deref();
            args.every = every;
            args.pad = pad;
            args.independent = independent;
            args.threads = threads;
            args.timeout = timeout;
            args.frame_id = &frame_id;
            args.hdr_samples = hdr_samples;
            args.scene_memory = scene_memory;
            let summary = cli_replay::replay(&args)?;
            let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
            if let Some(p) = &metrics_json {
                std::fs::write(p, text.clone() + "\n")
                    .map_err(|e| CliError(format!("{p}: cannot write: {e}")))?;
            }
            Ok::<String, CliError>(text)
        })
        .map_err(cli_error)?;
    py.import("json")?.call_method1("loads", (summary,))
}
