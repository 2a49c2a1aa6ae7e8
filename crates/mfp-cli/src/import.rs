//! `mfp-cli import`: a reference `state_dict` (safetensors, any float dtype) plus the reference
//! hyper-parameters → one validated f32 model file.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::path::Path;

use mfp_core::import::{config_from_params, y_mean_from_params};
use mfp_core::weights::{serialize_model, tensor_layout, TensorStore, Y_MEAN};
use mfp_core::{MfpError, Model};
use serde_json::Value;

use crate::error::{CliError, CliResult};
use crate::fail;
use crate::scene_json::read_json;

pub struct ImportArgs<'a> {
    pub state_dict: &'a str,
    pub params: &'a str,
    pub out: &'a str,
    pub name: Option<&'a str>,
}

fn tensor_error(file: &str, prefix: &str, e: MfpError) -> CliError {
    let strip = |n: &str| n.strip_prefix(prefix).unwrap_or(n).to_string();
    CliError(match e {
        MfpError::MissingTensor { name } => format!(
            "{file}: tensor `{}` is missing from the state dict",
            strip(&name)
        ),
        MfpError::Shape {
            name,
            expected,
            found,
        } => format!(
            "{file}: tensor `{}` has shape {found:?}, expected {expected:?} for these params",
            strip(&name)
        ),
        other => format!("{file}: {other}"),
    })
}

pub fn run(args: &ImportArgs<'_>) -> CliResult<()> {
    let pv = read_json(args.params)?;
    let Some(map) = pv.as_object() else {
        fail!(
            "{}: expected a JSON object of hyper-parameters",
            args.params
        );
    };
    let name = match (args.name, map.get("name").filter(|v| !v.is_null())) {
        (Some(n), _) => n.to_string(),
        (None, Some(Value::String(s))) => s.clone(),
        (None, Some(v)) => fail!("{}: `name` must be a string, got {v}", args.params),
        (None, None) => file_stem(args.out),
    };
    let in_params = |e: MfpError| CliError(format!("{}: {e}", args.params));
    // Warnings are printed only on success, so a failure stays one line.
    let (config, warnings) = config_from_params(map, name).map_err(in_params)?;
    let mut warnings: Vec<String> = warnings
        .into_iter()
        .map(|w| format!("{}: {w}", args.params))
        .collect();
    let params_y_mean = if config.remove_y_mean {
        y_mean_from_params(map, config.fut_steps).map_err(in_params)?
    } else {
        if map.get("y_mean").is_some_and(|v| !v.is_null()) {
            warnings.push(format!(
                "{}: remove_y_mean is false, y_mean ignored",
                args.params
            ));
        }
        None
    };

    let sd_file = args.state_dict;
    let bytes =
        std::fs::read(sd_file).map_err(|e| CliError(format!("{sd_file}: cannot read: {e}")))?;
    let store = TensorStore::new(&bytes).map_err(|e| {
        CliError(format!(
            "{sd_file}: not a safetensors state dict ({e}); save it with safetensors.torch.save_file"
        ))
    })?;
    let names = store.unused();
    // nn.DataParallel checkpoints prefix every name with `module.`.
    let prefix = if !names.is_empty() && names.iter().all(|n| n.starts_with("module.")) {
        "module."
    } else {
        ""
    };
    if let Some(c) = names
        .iter()
        .find(|n| n.strip_prefix(prefix).unwrap_or(n).starts_with("context_"))
        .filter(|_| !config.use_context)
    {
        fail!(
            "{sd_file}: tensor `{c}` belongs to the raster context, but {} has use_context = false",
            args.params
        );
    }
    let has_context = names
        .iter()
        .any(|n| n.strip_prefix(prefix).unwrap_or(n).starts_with("context_"));
    if config.use_context && !has_context {
        fail!(
            "{sd_file}: tensor `context_conv.weight` is missing from the state dict ({} has use_context = true, but no context_* tensor is present)",
            args.params
        );
    }
    let mut tensors = Vec::new();
    for (name, shape) in tensor_layout(&config) {
        let values = if name == Y_MEAN {
            let full = format!("{prefix}{Y_MEAN}");
            match &params_y_mean {
                Some(v) => {
                    if names.contains(&full) {
                        // Mark it used; PARAMS.json wins.
                        store
                            .take(&full, &shape)
                            .map_err(|e| tensor_error(sd_file, prefix, e))?;
                        warnings.push(format!(
                            "y_mean given in both {} and {sd_file}; using {}",
                            args.params, args.params
                        ));
                    }
                    v.clone()
                }
                None if names.contains(&full) => store
                    .take(&full, &shape)
                    .map_err(|e| tensor_error(sd_file, prefix, e))?,
                None => fail!(
                    "{}: remove_y_mean is true but no `y_mean` is given (a list of [x, y], one per future step)",
                    args.params
                ),
            }
        } else {
            store
                .take(&format!("{prefix}{name}"), &shape)
                .map_err(|e| tensor_error(sd_file, prefix, e))?
        };
        tensors.push((name, shape, values));
    }
    let leftover: Vec<String> = store
        .unused()
        .into_iter()
        .filter(|n| n.strip_prefix(prefix).unwrap_or(n) != Y_MEAN)
        .collect();
    if let Some(extra) = leftover.first() {
        fail!(
            "{sd_file}: tensor `{extra}` is not part of the reference layout for these params (modes = {}){}",
            config.modes,
            if leftover.len() > 1 {
                format!(" ({} unexpected tensors in all)", leftover.len())
            } else {
                String::new()
            }
        );
    }
    let model_bytes = serialize_model(&config, &tensors)
        .map_err(|e| CliError(format!("{}: cannot serialise the model: {e}", args.out)))?;
    let model = Model::from_bytes(&model_bytes).map_err(|e| {
        CliError(format!(
            "{}: the written model does not load back: {e}",
            args.out
        ))
    })?;
    write_atomic(args.out, &model_bytes)?;
    for w in &warnings {
        eprintln!("mfp-cli: warning: {w}");
    }
    println!(
        "wrote {} (name {}, {} parameters, sha256 {})",
        args.out,
        model.name(),
        model.parameter_count(),
        model.hash()
    );
    Ok(())
}

fn file_stem(path: &str) -> String {
    let base = Path::new(path)
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".to_string());
    base.split('.').next().unwrap_or("model").to_string()
}

/// Write `bytes` to a temporary file beside `path`, then rename it over `path`.
pub fn write_atomic(path: &str, bytes: &[u8]) -> CliResult<()> {
    let target = Path::new(path);
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => Path::new(".").to_path_buf(),
    };
    let base = target
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .ok_or_else(|| CliError(format!("{path}: not a file name")))?;
    let tmp = dir.join(format!(".{base}.tmp-{}", std::process::id()));
    let result = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, target));
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        fail!("{path}: cannot write: {e}");
    }
    Ok(())
}
