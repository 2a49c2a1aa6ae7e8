//! `--model` arguments: a model file, or a shipped model's name.
//!
//! An argument that names an existing file is that file. Otherwise a plain name (letters,
//! digits, `_`, `-`) stands for `<name>.safetensors` in `$MFP_WEIGHTS`, `./weights` or the
//! `weights/` of the repository the binary was built from (`mfp_core::catalog`), and `default`
//! / `pedestrian` fall back to the models compiled into the binary. Anything else is loaded as
//! a path, so a missing file is reported as one.

use mfp_core::{catalog, Model};

use crate::error::{model_error, CliError, CliResult};

/// The model compiled into the binary (`weights/default.safetensors` at build time).
#[cfg(mfp_default_model)]
pub const DEFAULT_MODEL: Option<&[u8]> = Some(include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../weights/default.safetensors"
)));
#[cfg(not(mfp_default_model))]
pub const DEFAULT_MODEL: Option<&[u8]> = None;

/// The pedestrian model compiled into the binary (`weights/pedestrian.safetensors`).
#[cfg(mfp_pedestrian_model)]
pub const PEDESTRIAN_MODEL: Option<&[u8]> = Some(include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../weights/pedestrian.safetensors"
)));
#[cfg(not(mfp_pedestrian_model))]
pub const PEDESTRIAN_MODEL: Option<&[u8]> = None;

/// The embedded models by name.
pub fn embedded() -> Vec<(&'static str, &'static [u8])> {
    let mut out = Vec::new();
    if let Some(bytes) = DEFAULT_MODEL {
        out.push(("default", bytes));
    }
    if let Some(bytes) = PEDESTRIAN_MODEL {
        out.push(("pedestrian", bytes));
    }
    out
}

/// Where a `--model` argument leads.
#[derive(Debug, Clone, PartialEq)]
pub enum Resolved {
    /// A file (given, or found for a name).
    File(String),
    /// A model compiled into the binary: its name and bytes.
    Embedded(&'static str, &'static [u8]),
}

impl Resolved {
    /// Where it came from, for summaries: the file, or `embedded weights/<name>.safetensors`.
    pub fn label(&self) -> String {
        match self {
            Resolved::File(p) => p.clone(),
            Resolved::Embedded(name, _) => format!("embedded weights/{name}.safetensors"),
        }
    }

    pub fn load(&self) -> CliResult<Model> {
        let model = match self {
            Resolved::File(p) => Model::load(p).map_err(model_error),
            Resolved::Embedded(name, bytes) => Model::from_bytes(bytes).map_err(|e| {
                CliError(format!(
                    "the bundled model weights/{name}.safetensors is invalid: {e}"
                ))
            }),
        }?;
        with_env_precision(model)
    }
}

/// `MFP_WEIGHT_PRECISION=f16|bf16` stores the weight matrices in 16 bits (opt-in, see
/// docs/model-format.md); unset or `f32`: the model as loaded.
fn with_env_precision(model: Model) -> CliResult<Model> {
    let Ok(v) = std::env::var("MFP_WEIGHT_PRECISION") else {
        return Ok(model);
    };
    let p: mfp_core::WeightPrecision = v
        .parse()
        .map_err(|e| CliError(format!("MFP_WEIGHT_PRECISION: {e}")))?;
    model.with_weight_precision(p).map_err(model_error)
}

/// `arg` → a file or an embedded model (see the module doc); an unknown name fails listing the
/// known ones.
pub fn resolve(arg: &str) -> CliResult<Resolved> {
    if std::path::Path::new(arg).exists() || !catalog::is_name(arg) {
        return Ok(Resolved::File(arg.to_string()));
    }
    let embedded = embedded();
    let names: Vec<&str> = embedded.iter().map(|(n, _)| *n).collect();
    match catalog::resolve(arg, &names) {
        Ok(path) => Ok(Resolved::File(path.display().to_string())),
        Err(e) => match embedded.iter().find(|(n, _)| *n == arg) {
            Some(&(name, bytes)) => Ok(Resolved::Embedded(name, bytes)),
            None => Err(CliError(format!("--model {e}"))),
        },
    }
}

/// Load the model a `--model` argument names.
pub fn load(arg: &str) -> CliResult<Model> {
    resolve(arg)?.load()
}

/// The model card of a loaded model (by its hash), if it is a shipped one.
pub fn card(model: &Model) -> Option<String> {
    catalog::card_for_hash(model.hash())
}
