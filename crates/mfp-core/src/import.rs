//! Importing a reference checkpoint, the model logic of `mfp-cli import` (which only reads the
//! files and words the errors): PARAMS.json (the hyper-parameters the reference trains with,
//! plus our extras) → a validated [`ModelConfig`] and `y_mean`; the `state_dict` → the model
//! file's tensors, in [`tensor_layout`] order.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use serde::de::DeserializeOwned;
use serde_json::{Map, Value};

use crate::config::{ModelConfig, FORMAT_VERSION};
use crate::error::{MfpError, Result};
use crate::json::{number, path};
use crate::store::TensorStore;
use crate::variants::{HistoryInput, NeighborPolicy, Prior, DEFAULT_PRIOR_TURN_DECAY};
use crate::weights::{tensor_layout, Y_MEAN};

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
    "prior_turn_steps",
    "prior_turn_decay",
    "history_input",
    "displacement_mean",
    "displacement_std",
    "time_correlation",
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

/// A reference PARAMS.json object.
struct Params<'a> {
    map: &'a Map<String, Value>,
}

impl Params<'_> {
    fn get(&self, key: &str) -> Option<&Value> {
        self.map.get(key).filter(|v| !v.is_null())
    }
    fn size(&self, key: &str) -> Result<usize> {
        match self.get(key) {
            None => Err(bad(key, format!("missing hyper-parameter `{key}`"))),
            Some(v) => match v.as_u64() {
                Some(n) if n > 0 => Ok(n as usize),
                _ => Err(bad(
                    key,
                    format!("`{key}` must be a positive integer, got {v}"),
                )),
            },
        }
    }
    fn flag(&self, key: &str, default: Option<bool>) -> Result<bool> {
        match (self.get(key), default) {
            (None, Some(d)) => Ok(d),
            (None, None) => Err(bad(key, format!("missing hyper-parameter `{key}`"))),
            (Some(Value::Bool(b)), _) => Ok(*b),
            // The reference gin configs write flags as 0 / 1.
            (Some(Value::Number(n)), _) if n.as_u64() == Some(0) || n.as_u64() == Some(1) => {
                Ok(n.as_u64() == Some(1))
            }
            (Some(v), _) => Err(bad(key, format!("`{key}` must be true or false, got {v}"))),
        }
    }
    fn float(&self, key: &str, default: f64) -> Result<f64> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => number(v, &format!("`{key}`")).map_err(|e| bad(key, e)),
        }
    }
    fn typed<T: DeserializeOwned>(&self, key: &str, default: T, expected: &str) -> Result<T> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => serde_json::from_value(v.clone()).map_err(|_| {
                bad(
                    key,
                    format!("`{key}` = {v} is not valid (expected {expected})"),
                )
            }),
        }
    }
}

/// The model config of a reference PARAMS.json object, named `name`, and warnings about keys
/// it ignores (unknown ones, and those the chosen variants make moot).
pub fn config_from_params(
    map: &Map<String, Value>,
    name: String,
) -> Result<(ModelConfig, Vec<String>)> {
    let p = Params { map };
    let mut warnings = Vec::new();
    for key in p.map.keys() {
        if !USED.contains(&key.as_str()) && !TRAINING_ONLY.contains(&key.as_str()) {
            warnings.push(format!("unknown key `{key}` ignored"));
        }
    }
    if !p.flag("use_gru", Some(true))? {
        return Err(bad(
            "use_gru",
            "use_gru = false (LSTM encoder/decoders) is not supported: only GRU checkpoints can be imported",
        ));
    }
    let use_context = p.flag("use_context", Some(false))?;
    let subsampling = p.size("subsampling")?;
    let hist_len = match p.get("hist_len_orig_hz").and_then(Value::as_u64) {
        Some(h) => h as usize,
        None => {
            return Err(bad(
                "hist_len_orig_hz",
                "`hist_len_orig_hz` must be a non-negative integer",
            ))
        }
    };
    let fut_len = p.size("fut_len_orig_hz")?;
    let fut_steps = fut_len / subsampling;
    if fut_steps == 0 {
        return Err(bad(
            "fut_len_orig_hz",
            format!(
                "fut_len_orig_hz ({fut_len}) // subsampling ({subsampling}) leaves no future step"
            ),
        ));
    }
    // As training/export.py: dt defaults to 0.1 s per original step, rounded to 1e-9 s.
    let default_dt = (0.1 * subsampling as f64 * 1e9).round() / 1e9;
    let reference = ModelConfig::reference(1);
    let prior = p.typed(
        "prior",
        Prior::None,
        "\"none\", \"constant_velocity\", \"constant_turn_rate\" or \"scene_flow\"",
    )?;
    let fit = match p.get("prior_fit_steps") {
        Some(_) => Some(p.size("prior_fit_steps")?),
        None => None,
    };
    let turn = match p.get("prior_turn_steps") {
        Some(_) => Some(p.size("prior_turn_steps")?),
        None => None,
    };
    let decay = match p.get("prior_turn_decay") {
        Some(_) => Some(p.float("prior_turn_decay", DEFAULT_PRIOR_TURN_DECAY)?),
        None => None,
    };
    // Written exactly when there is a prior, as training/export.py does.
    let prior_fit_steps = match prior {
        Prior::None => {
            if fit.is_some() {
                warnings.push("prior is \"none\", prior_fit_steps ignored".to_string());
            }
            None
        }
        Prior::ConstantVelocity | Prior::ConstantTurnRate | Prior::SceneFlow => {
            Some(fit.unwrap_or(crate::config::DEFAULT_PRIOR_FIT_STEPS))
        }
    };
    // Written exactly with the turn-rate prior (the decay only when not 1, as
    // training/export.py does).
    let (prior_turn_steps, prior_turn_decay) = match prior {
        Prior::None | Prior::ConstantVelocity | Prior::SceneFlow => {
            for (key, given) in [
                ("prior_turn_steps", turn.is_some()),
                ("prior_turn_decay", decay.is_some()),
            ] {
                if given {
                    warnings.push(format!(
                        "prior is {}, {key} ignored",
                        serde_json::to_string(&prior).unwrap_or_default()
                    ));
                }
            }
            (None, None)
        }
        Prior::ConstantTurnRate => (
            Some(turn.unwrap_or(crate::config::DEFAULT_PRIOR_TURN_STEPS)),
            crate::variants::stored_turn_decay(decay),
        ),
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
                warnings.push(
                    "history_input is \"position\", displacement_mean/std ignored".to_string(),
                );
            }
            [None, None]
        }
        HistoryInput::Displacement => [
            Some(stats[0].unwrap_or(crate::config::DEFAULT_DISPLACEMENT_MEAN)),
            Some(stats[1].unwrap_or(crate::config::DEFAULT_DISPLACEMENT_STD)),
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
        prior_turn_steps,
        prior_turn_decay,
        history_input,
        displacement_mean,
        displacement_std,
        time_correlation: p.typed::<Option<Vec<Vec<f64>>>>(
            "time_correlation",
            None,
            "[fut_steps][fut_steps] numbers",
        )?,
        ..reference
    };
    config.validate()?;
    Ok((config, warnings))
}

/// `y_mean` of a reference PARAMS.json object as f32 `[fut_steps * 2]`, if it has one.
pub fn y_mean_from_params(map: &Map<String, Value>, fut_steps: usize) -> Result<Option<Vec<f32>>> {
    let p = Params { map };
    let Some(v) = p.get("y_mean") else {
        return Ok(None);
    };
    let rows = path(v, "y_mean row").map_err(|e| bad("y_mean", e))?;
    if rows.len() != fut_steps {
        return Err(bad(
            "y_mean",
            format!(
                "y_mean has {} rows, expected fut_steps = {fut_steps} (fut_len_orig_hz // subsampling)",
                rows.len()
            ),
        ));
    }
    Ok(Some(
        rows.iter()
            .flat_map(|r| [r[0] as f32, r[1] as f32])
            .collect(),
    ))
}

/// Why a reference `state_dict` does not fit the config imported beside it.
#[derive(Debug, Clone, PartialEq)]
pub enum StateDictError {
    /// A `context_*` tensor (full name) while the config has `use_context = false`.
    ContextTensor { name: String },
    /// `use_context = true` but no `context_*` tensor at all.
    NoContextTensors,
    /// `remove_y_mean = true` and neither PARAMS.json nor the state dict has `y_mean`.
    MissingYMean,
    /// A missing, mis-shaped or unreadable tensor (names without the `module.` prefix).
    Tensor(MfpError),
    /// The first of `count` tensors the layout has no place for (full name).
    Unexpected { name: String, count: usize },
}

/// The model file's tensors out of a reference `state_dict`.
#[derive(Debug, Clone)]
pub struct StateDictTensors {
    /// `(name, shape, values)` in [`tensor_layout`] order, ready for
    /// [`serialize_model`](crate::weights::serialize_model).
    pub tensors: Vec<(String, Vec<usize>, Vec<f32>)>,
    /// Both PARAMS.json and the state dict held `y_mean` (PARAMS.json's was used).
    pub y_mean_in_both: bool,
}

/// Copy every tensor `config` implies out of the `state_dict` in `store` (names may carry
/// `nn.DataParallel`'s `module.` prefix); `params_y_mean` (from [`y_mean_from_params`]) wins
/// over the state dict's.
pub fn tensors_from_state_dict(
    config: &ModelConfig,
    store: &TensorStore<'_>,
    params_y_mean: Option<Vec<f32>>,
) -> std::result::Result<StateDictTensors, StateDictError> {
    let names = store.unused();
    let prefix = if !names.is_empty() && names.iter().all(|n| n.starts_with("module.")) {
        "module."
    } else {
        ""
    };
    let strip = |n: &str| n.strip_prefix(prefix).unwrap_or(n).to_string();
    let is_context = |n: &String| strip(n).starts_with("context_");
    if !config.use_context {
        if let Some(c) = names.iter().find(|n| is_context(n)) {
            return Err(StateDictError::ContextTensor { name: c.clone() });
        }
    } else if !names.iter().any(is_context) {
        return Err(StateDictError::NoContextTensors);
    }
    let take = |name: &str, shape: &[usize]| {
        store
            .take(&format!("{prefix}{name}"), shape)
            .map_err(|e| StateDictError::Tensor(unprefixed(e, strip)))
    };
    let in_file = names.contains(&format!("{prefix}{Y_MEAN}"));
    let given = params_y_mean.is_some();
    let mut params_y_mean = params_y_mean;
    let mut tensors = Vec::new();
    for (name, shape) in tensor_layout(config) {
        let values = if name == Y_MEAN {
            match params_y_mean.take() {
                Some(v) => {
                    if in_file {
                        // Checked and marked used; PARAMS.json wins.
                        take(&name, &shape)?;
                    }
                    v
                }
                None if in_file => take(&name, &shape)?,
                None => return Err(StateDictError::MissingYMean),
            }
        } else {
            take(&name, &shape)?
        };
        tensors.push((name, shape, values));
    }
    let leftover: Vec<String> = store
        .unused()
        .into_iter()
        .filter(|n| strip(n) != Y_MEAN)
        .collect();
    if let Some(name) = leftover.first() {
        return Err(StateDictError::Unexpected {
            name: name.clone(),
            count: leftover.len(),
        });
    }
    Ok(StateDictTensors {
        tensors,
        y_mean_in_both: in_file && given,
    })
}

/// A missing or mis-shaped tensor named as the reference names it (without `module.`).
fn unprefixed(e: MfpError, strip: impl Fn(&str) -> String) -> MfpError {
    match e {
        MfpError::MissingTensor { name } => MfpError::MissingTensor { name: strip(&name) },
        MfpError::Shape {
            name,
            expected,
            found,
        } => MfpError::Shape {
            name: strip(&name),
            expected,
            found,
        },
        other => other,
    }
}

/// A hyper-parameter error about `key`.
fn bad(key: &str, reason: impl Into<String>) -> MfpError {
    MfpError::Hyperparameter {
        key: key.to_string(),
        reason: reason.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(extra: Value) -> Map<String, Value> {
        let mut base = serde_json::json!({
            "modes": 3, "encoder_size": 16, "decoder_size": 16, "hist_len_orig_hz": 30,
            "fut_len_orig_hz": 50, "subsampling": 2, "dyn_embedding_size": 8,
            "input_embedding_size": 8, "nbr_atten_embedding_size": 8, "dec_nbr_enc_size": 4,
            "bi_direc": true, "lr_init": 0.001
        });
        if let (Some(b), Some(e)) = (base.as_object_mut(), extra.as_object()) {
            b.extend(e.clone());
        }
        base.as_object().cloned().unwrap()
    }

    #[test]
    fn reference_step_counts_and_dt_follow_the_subsampling() {
        let (c, warnings) = config_from_params(&params(Value::Null), "m".into()).unwrap();
        // 30 original steps of history sampled every 2nd, plus the current point; 50 // 2 ahead.
        assert_eq!((c.hist_steps, c.fut_steps, c.modes), (16, 25, 3));
        assert!((c.dt - 0.2).abs() < 1e-12);
        assert!(warnings.is_empty(), "{warnings:?}");
        let (_, warnings) =
            config_from_params(&params(serde_json::json!({"frobnicate": 1})), "m".into()).unwrap();
        assert_eq!(warnings, ["unknown key `frobnicate` ignored"]);
    }

    #[test]
    fn errors_name_the_hyperparameter() {
        let mut p = params(Value::Null);
        p.remove("modes");
        let e = config_from_params(&p, "m".into()).unwrap_err();
        assert!(
            matches!(&e, MfpError::Hyperparameter { key, .. } if key == "modes"),
            "{e}"
        );
        assert_eq!(e.to_string(), "missing hyper-parameter `modes`");
        let e = y_mean_from_params(&params(serde_json::json!({"y_mean": [[0, 1]]})), 25);
        assert!(matches!(e, Err(MfpError::Hyperparameter { key, .. }) if key == "y_mean"));
    }
    #[test]
    fn the_turn_rate_prior_takes_prior_turn_steps_and_the_others_ignore_it() {
        use serde_json::json;
        let p = params(json!({"prior": "constant_turn_rate"}));
        let (c, warnings) = config_from_params(&p, "m".into()).unwrap();
        assert_eq!(
            (c.prior, c.prior_fit_steps, c.prior_turn_steps),
            (Prior::ConstantTurnRate, Some(2), Some(2))
        );
        assert!(warnings.is_empty(), "{warnings:?}");
        let p = params(json!({"prior": "constant_turn_rate", "prior_turn_steps": 5}));
        let (c, _) = config_from_params(&p, "m".into()).unwrap();
        assert_eq!(c.prior_turn_steps, Some(5));
        for (prior, warning) in [
            ("none", "prior is \"none\", prior_turn_steps ignored"),
            (
                "constant_velocity",
                "prior is \"constant_velocity\", prior_turn_steps ignored",
            ),
        ] {
            let p = params(json!({"prior": prior, "prior_turn_steps": 5}));
            let (c, warnings) = config_from_params(&p, "m".into()).unwrap();
            assert_eq!(
                (c.prior_turn_steps, warnings),
                (None, vec![warning.to_string()])
            );
        }
        // 16 history points: k ≤ 14.
        let p = params(json!({"prior": "constant_turn_rate", "prior_turn_steps": 15}));
        let e = config_from_params(&p, "m".into()).unwrap_err().to_string();
        assert!(e.contains("prior_turn_steps = 15"), "{e}");
    }

    #[test]
    fn the_turn_rate_prior_takes_prior_turn_decay_and_the_others_ignore_it() {
        use serde_json::json;
        let ctr = |decay: Value| {
            params(json!({"prior": "constant_turn_rate", "prior_turn_decay": decay}))
        };
        let (c, warnings) = config_from_params(&ctr(json!(0.9)), "m".into()).unwrap();
        assert_eq!((c.prior_turn_decay, c.prior_turn_decay()), (Some(0.9), 0.9));
        assert!(warnings.is_empty(), "{warnings:?}");
        // 1 (or nothing) is the constant rate: not kept, so the file is the one without the key.
        for decay in [json!(1.0), json!(1), Value::Null] {
            let (c, _) = config_from_params(&ctr(decay), "m".into()).unwrap();
            assert_eq!((c.prior_turn_decay, c.prior_turn_decay()), (None, 1.0));
        }
        for prior in ["none", "constant_velocity"] {
            let p = params(json!({"prior": prior, "prior_turn_decay": 0.5}));
            let (c, warnings) = config_from_params(&p, "m".into()).unwrap();
            let warning = format!("prior is \"{prior}\", prior_turn_decay ignored");
            assert_eq!((c.prior_turn_decay, warnings), (None, vec![warning]));
        }
        for (decay, what) in [
            (json!(1.5), "prior_turn_decay = 1.5 is outside 0..=1"),
            (json!(-0.25), "prior_turn_decay = -0.25 is outside 0..=1"),
            (json!("0.9"), "`prior_turn_decay` is a string"),
        ] {
            let e = config_from_params(&ctr(decay), "m".into())
                .unwrap_err()
                .to_string();
            assert!(e.contains(what), "{e}");
        }
    }
}
