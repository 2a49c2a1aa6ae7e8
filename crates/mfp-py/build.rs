//! Embeds the shipped models of `weights/` (workspace root) into the module, so that a wheel
//! installed without this repository still has them:
//! - `weights/default.safetensors` behind `cfg(mfp_default_model)` (`mfp.Model.default()`), and
//!   `weights/pedestrian.safetensors` behind `cfg(mfp_pedestrian_model)` (`mfp.replay`'s default
//!   for pedestrians, as in `mfp-cli replay`);
//! - every other `weights/<name>.safetensors` in `$OUT_DIR/shipped.rs` (`Model.from_name`), a
//!   file byte-identical to one of those two pointing at that copy instead of a second one.

use std::fmt::Write as _;
use std::path::Path;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(mfp_default_model)");
    println!("cargo::rustc-check-cfg=cfg(mfp_pedestrian_model)");
    println!("cargo::rerun-if-changed=build.rs");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights");
    let mut embedded: Vec<(Vec<u8>, &str)> = Vec::new();
    for (name, cfg, path) in [
        (
            "default.safetensors",
            "mfp_default_model",
            "crate::bundled::DEFAULT_MODEL_BYTES",
        ),
        (
            "pedestrian.safetensors",
            "mfp_pedestrian_model",
            "crate::bundled::PEDESTRIAN_MODEL_BYTES",
        ),
    ] {
        let file = dir.join(name);
        if file.is_file() {
            println!("cargo::rustc-cfg={cfg}");
            println!("cargo::rerun-if-changed={}", file.display());
            embedded.push((std::fs::read(&file).unwrap_or_default(), path));
        }
    }
    let mut shipped: Vec<(String, String)> = Vec::new();
    if let Ok(entries) = std::fs::read_dir(&dir) {
        for entry in entries.flatten() {
            let path = entry.path();
            let Some(name) = path
                .file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.strip_suffix(".safetensors"))
                .map(str::to_string)
            else {
                continue;
            };
            if name == "default" || name == "pedestrian" || !path.is_file() {
                continue;
            }
            println!("cargo::rerun-if-changed={}", path.display());
            let bytes = std::fs::read(&path).unwrap_or_default();
            let expr = match embedded.iter().find(|(b, _)| *b == bytes) {
                Some((_, existing)) => existing.to_string(),
                None => format!("include_bytes!({:?})", path.display().to_string()),
            };
            shipped.push((name, expr));
        }
    }
    shipped.sort();
    let mut code = String::from(
        "/// Shipped models compiled in besides `default` and `pedestrian`: (name, file).\n\
         pub static SHIPPED: &[(&str, &[u8])] = &[\n",
    );
    for (name, expr) in &shipped {
        let _ = writeln!(code, "    ({name:?}, {expr}),");
    }
    code.push_str("];\n");
    let out = Path::new(&std::env::var("OUT_DIR").unwrap_or_default()).join("shipped.rs");
    if let Err(e) = std::fs::write(&out, code) {
        println!("cargo::warning=cannot write {}: {e}", out.display());
    }
    // The directory's mtime changes when a file appears or goes away.
    if dir.is_dir() {
        println!("cargo::rerun-if-changed={}", dir.display());
    }
}
