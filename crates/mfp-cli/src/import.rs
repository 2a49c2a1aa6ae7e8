//! `mfp-cli import`: a reference `state_dict` (safetensors, any float dtype) plus the reference
//! hyper-parameters → one validated f32 model file.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::path::Path;

use mfp_core::config::FORMAT_VERSION;
use mfp_core::weights::{serialize_model, tensor_layout, TensorStore, Y_MEAN};
use mfp_core::{HistoryInput, MfpError, Model, ModelConfig, NeighborPolicy, Prior};
use serde::de::DeserializeOwned;
use serde_json::{Map, Value};

use crate::error::{CliError, CliResult};
use crate::fail;
use crate::files::{read_json, write_atomic};
use crate::scene_json::{number, path};

/// Reference hyper-parameters and our extras that shape the model file.
const USED: &[&str] = &[
    "modes",
    "encoder_size",
    "decoder_size",
    "hist_len_orig_hz",
    "fut_len_orig_hz",
    "subsampling",
    "dyn_embedding_size",
    "input_embedding_size",
    "nbr_atten_embedding_size",
    "dec_nbr_enc_size",
    "use_gru",
    "bi_direc",
    "use_context",
    "context_height",
    "context_width",
    "remove_y_mean",
    "y_mean",
    "dt",
    "rbf_kernel",
    "rbf_scale",
    "rbf_temperature",
    "point_of_view",
    "sigma",
    "neighbors",
    "name",
    "units",
    "prior",
    "prior_fit_steps",
    "history_input",
    "displacement_mean",
    "displacement_std",
];

/// Keys of the reference configs that only matter to training.
const TRAINING_ONLY: &[&str] = &[
    "use_forcing",
    "lr_init",
    "min_lr",
    "seed",
    "log",
    "use_cuda",
    "self_norm",
    "data_aug",
    "nll",
    "iter_per_err",
    "iter_per_eval",
    "pre_train_num_updates",
    "updates_div_by_10",
    "nbr_search_depth",
    "iters_per_save",
    "batch_size",
    "num_workers",
    "optim",
    "lr",
    "weight_decay",
    "epochs",
    "num_epochs",
    "max_iters",
    "pre_train",
    "dataset",
    "data_dir",
    "train_dir",
    "val_dir",
    "test_dir",
    "exp_name",
    "model_dir",
    "save_dir",
    "logdir",
    "gpu",
    "device",
    "ckpt",
    "checkpoint",
    "resume",
    "eval_every",
    "print_every",
    "grad_clip",
    "clip_grad",
    "dropout",
];

pub struct ImportArgs<'a> {
    pub state_dict: &'a str,
    pub params: &'a str,
    pub out: &'a str,
    pub name: Option<&'a str>,
}

struct Params<'a> {
    file: &'a str,
    map: &'a Map<String, Value>,
}

impl Params<'_> {
    fn get(&self, key: &str) -> Option<&Value> {
        self.map.get(key).filter(|v| !v.is_null())
    }
    fn size(&self, key: &str) -> CliResult<usize> {
        match self.get(key) {
            None => fail!("{}: missing hyper-parameter `{key}`", self.file),
            Some(v) => match v.as_u64() {
                Some(n) if n > 0 => Ok(n as usize),
                _ => fail!("{}: `{key}` must be a positive integer, got {v}", self.file),
            },
        }
    }
    fn flag(&self, key: &str, default: Option<bool>) -> CliResult<bool> {
        match (self.get(key), default) {
            (None, Some(d)) => Ok(d),
            (None, None) => fail!("{}: missing hyper-parameter `{key}`", self.file),
            (Some(Value::Bool(b)), _) => Ok(*b),
            // The reference gin configs write flags as 0 / 1.
            (Some(Value::Number(n)), _) if n.as_u64() == Some(0) || n.as_u64() == Some(1) => {
                Ok(n.as_u64() == Some(1))
            }
            (Some(v), _) => fail!("{}: `{key}` must be true or false, got {v}", self.file),
        }
    }
    fn float(&self, key: &str, default: f64) -> CliResult<f64> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => {
                number(v, &format!("`{key}`")).map_err(|e| CliError(format!("{}: {e}", self.file)))
            }
        }
    }
    fn typed<T: DeserializeOwned>(&self, key: &str, default: T, expected: &str) -> CliResult<T> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => serde_json::from_value(v.clone()).map_err(|_| {
                CliError(format!(
                    "{}: `{key}` = {v} is not valid (expected {expected})",
                    self.file
                ))
            }),
        }
    }
}

/// Build the model config from PARAMS.json, warning about unknown keys.
fn config_from_params(
    p: &Params<'_>,
    name: String,
    warnings: &mut Vec<String>,
) -> CliResult<ModelConfig> {
    for key in p.map.keys() {
        if !USED.contains(&key.as_str()) && !TRAINING_ONLY.contains(&key.as_str()) {
            warnings.push(format!("{}: unknown key `{key}` ignored", p.file));
        }
    }
    if !p.flag("use_gru", Some(true))? {
        fail!(
            "{}: use_gru = false (LSTM encoder/decoders) is not supported: only GRU checkpoints can be imported",
            p.file
        );
    }
    let use_context = p.flag("use_context", Some(false))?;
    let subsampling = p.size("subsampling")?;
    let hist_len = match p.get("hist_len_orig_hz").and_then(Value::as_u64) {
        Some(h) => h as usize,
        None => fail!(
            "{}: `hist_len_orig_hz` must be a non-negative integer",
            p.file
        ),
    };
    let fut_len = p.size("fut_len_orig_hz")?;
    let fut_steps = fut_len / subsampling;
    if fut_steps == 0 {
        fail!(
            "{}: fut_len_orig_hz ({fut_len}) // subsampling ({subsampling}) leaves no future step",
            p.file
        );
    }
    // As training/export.py: dt defaults to 0.1 s per original step, rounded to 1e-9 s.
    let default_dt = (0.1 * subsampling as f64 * 1e9).round() / 1e9;
    let reference = ModelConfig::reference(1);
    let prior = p.typed("prior", Prior::None, "\"none\" or \"constant_velocity\"")?;
    let fit = match p.get("prior_fit_steps") {
        Some(_) => Some(p.size("prior_fit_steps")?),
        None => None,
    };
    // Written exactly when there is a prior, as training/export.py does.
    let prior_fit_steps = match prior {
        Prior::None => {
            if fit.is_some() {
                warnings.push(format!(
                    "{}: prior is \"none\", prior_fit_steps ignored",
                    p.file
                ));
            }
            None
        }
        Prior::ConstantVelocity => Some(fit.unwrap_or(mfp_core::config::DEFAULT_PRIOR_FIT_STEPS)),
    };
    let history_input = p.typed(
        "history_input",
        HistoryInput::Position,
        "\"position\" or \"displacement\"",
    )?;
    let stats = [
        p.typed::<Option<[f64; 2]>>("displacement_mean", None, "[x, y]")?,
        p.typed::<Option<[f64; 2]>>("displacement_std", None, "[x, y]")?,
    ];
    // Written exactly with displacement inputs, as training/export.py does.
    let [displacement_mean, displacement_std] = match history_input {
        HistoryInput::Position => {
            if stats.iter().any(Option::is_some) {
                warnings.push(format!(
                    "{}: history_input is \"position\", displacement_mean/std ignored",
                    p.file
                ));
            }
            [None, None]
        }
        HistoryInput::Displacement => [
            Some(stats[0].unwrap_or(mfp_core::config::DEFAULT_DISPLACEMENT_MEAN)),
            Some(stats[1].unwrap_or(mfp_core::config::DEFAULT_DISPLACEMENT_STD)),
        ],
    };
    let config = ModelConfig {
        format_version: FORMAT_VERSION,
        name,
        hist_steps: hist_len / subsampling + 1,
        fut_steps,
        dt: p.float("dt", default_dt)?,
        modes: p.size("modes")?,
        input_embedding_size: p.size("input_embedding_size")?,
        encoder_size: p.size("encoder_size")?,
        dyn_embedding_size: p.size("dyn_embedding_size")?,
        nbr_atten_embedding_size: p.size("nbr_atten_embedding_size")?,
        dec_nbr_enc_size: p.size("dec_nbr_enc_size")?,
        decoder_size: p.size("decoder_size")?,
        bidirectional: p.flag("bi_direc", None)?,
        rbf_kernel: p.typed("rbf_kernel", reference.rbf_kernel, "\"l2\" or \"squared\"")?,
        rbf_scale: p.float("rbf_scale", 1.0)? as f32,
        rbf_temperature: p.float("rbf_temperature", 1.0)? as f32,
        point_of_view: p.typed(
            "point_of_view",
            reference.point_of_view,
            "\"translate\" or \"rotate\"",
        )?,
        sigma: p.typed("sigma", reference.sigma, "\"inverse_std\" or \"std\"")?,
        remove_y_mean: p.flag("remove_y_mean", Some(true))?,
        use_context,
        context_height: match p.get("context_height") {
            Some(_) => p.size("context_height")?,
            None => reference.context_height,
        },
        context_width: match p.get("context_width") {
            Some(_) => p.size("context_width")?,
            None => reference.context_width,
        },
        units: p.typed("units", reference.units.clone(), "a string")?,
        neighbors: p.typed(
            "neighbors",
            NeighborPolicy::All,
            "{\"policy\": \"all\"}, {\"policy\": \"none\"} or {\"policy\": \"radius\", \"radius\": R}",
        )?,
        prior,
        prior_fit_steps,
        history_input,
        displacement_mean,
        displacement_std,
        ..reference
    };
    config
        .validate()
        .map_err(|e| CliError(format!("{}: {e}", p.file)))?;
    Ok(config)
}

/// `y_mean` from PARAMS.json as f32 `[fut_steps * 2]`.
fn y_mean_from_params(p: &Params<'_>, fut_steps: usize) -> CliResult<Option<Vec<f32>>> {
    let Some(v) = p.get("y_mean") else {
        return Ok(None);
    };
    let rows = path(v, "y_mean row").map_err(|e| CliError(format!("{}: {e}", p.file)))?;
    if rows.len() != fut_steps {
        fail!(
            "{}: y_mean has {} rows, expected fut_steps = {fut_steps} (fut_len_orig_hz // subsampling)",
            p.file,
            rows.len()
        );
    }
    Ok(Some(
        rows.iter()
            .flat_map(|r| [r[0] as f32, r[1] as f32])
            .collect(),
    ))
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
    let p = Params {
        file: args.params,
        map,
    };
    let name = match (args.name, p.get("name")) {
        (Some(n), _) => n.to_string(),
        (None, Some(Value::String(s))) => s.clone(),
        (None, Some(v)) => fail!("{}: `name` must be a string, got {v}", args.params),
        (None, None) => file_stem(args.out),
    };
    // Warnings are printed only on success, so a failure stays one line.
    let mut warnings = Vec::new();
    let config = config_from_params(&p, name, &mut warnings)?;
    let params_y_mean = if config.remove_y_mean {
        y_mean_from_params(&p, config.fut_steps)?
    } else {
        if p.get("y_mean").is_some() {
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
        crate::output::parameter_count(&model),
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
