//! Embed `weights/default.safetensors` when it exists: sets `cfg(mfp_default_model)`.

use std::path::Path;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(mfp_default_model)");
    let weights = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights");
    // The directory's mtime changes when the file appears or disappears.
    println!("cargo::rerun-if-changed={}", weights.display());
    let model = weights.join("default.safetensors");
    println!("cargo::rerun-if-changed={}", model.display());
    if model.is_file() {
        println!("cargo::rustc-cfg=mfp_default_model");
    }
}
