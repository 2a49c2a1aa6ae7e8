//! Embed the default models when they exist: `weights/default.safetensors` (vehicles, and every
//! agent without a model of its own) sets `cfg(mfp_default_model)`,
//! `weights/pedestrian.safetensors` sets `cfg(mfp_pedestrian_model)`.

use std::path::Path;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(mfp_default_model)");
    println!("cargo::rustc-check-cfg=cfg(mfp_pedestrian_model)");
    let weights = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights");
    // The directory's mtime changes when a file appears or disappears.
    println!("cargo::rerun-if-changed={}", weights.display());
    for (file, cfg) in [
        ("default.safetensors", "mfp_default_model"),
        ("pedestrian.safetensors", "mfp_pedestrian_model"),
    ] {
        let model = weights.join(file);
        println!("cargo::rerun-if-changed={}", model.display());
        if model.is_file() {
            println!("cargo::rustc-cfg={cfg}");
        }
    }
}
