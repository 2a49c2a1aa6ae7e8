//! `mfp-cli import`: a reference `state_dict` (safetensors, any float dtype) plus the reference
//! hyper-parameters → one validated f32 model file.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::path::Path;

use mfp_core::import::{
    config_from_params, tensors_from_state_dict, y_mean_from_params, StateDictError,
};
use mfp_core::weights::{serialize_model, TensorStore};
use mfp_core::{MfpError, Model};
use serde_json::Value;

use crate::error::{CliError, CliResult};
use crate::fail;
use crate::files::{read_json, write_atomic};

pub struct ImportArgs<'a> {
    pub state_dict: &'a str,
    pub params: &'a str,
    pub out: &'a str,
    pub name: Option<&'a str>,
}

/// A state-dict error in the user's two files (`sd` the state dict, `params` PARAMS.json).
fn state_dict_error(sd: &str, params: &str, modes: usize, e: StateDictError) -> CliError {
    CliError(match e {
        StateDictError::ContextTensor { name } => format!(
            "{sd}: tensor `{name}` belongs to the raster context, but {params} has use_context = false"
        ),
        StateDictError::NoContextTensors => format!(
            "{sd}: tensor `context_conv.weight` is missing from the state dict ({params} has use_context = true, but no context_* tensor is present)"
        ),
        StateDictError::MissingYMean => format!(
            "{params}: remove_y_mean is true but no `y_mean` is given (a list of [x, y], one per future step)"
        ),
        StateDictError::Tensor(MfpError::MissingTensor { name }) => {
            format!("{sd}: tensor `{name}` is missing from the state dict")
        }
        StateDictError::Tensor(MfpError::Shape {
            name,
            expected,
            found,
        }) => format!(
            "{sd}: tensor `{name}` has shape {found:?}, expected {expected:?} for these params"
        ),
        StateDictError::Tensor(other) => format!("{sd}: {other}"),
        StateDictError::Unexpected { name, count } => format!(
            "{sd}: tensor `{name}` is not part of the reference layout for these params (modes = {modes}){}",
            if count > 1 {
                format!(" ({count} unexpected tensors in all)")
            } else {
                String::new()
            }
        ),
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
    let imported = tensors_from_state_dict(&config, &store, params_y_mean)
        .map_err(|e| state_dict_error(sd_file, args.params, config.modes, e))?;
    if imported.y_mean_in_both {
        warnings.push(format!(
            "y_mean given in both {} and {sd_file}; using {}",
            args.params, args.params
        ));
    }
    let tensors = imported.tensors;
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
