//! Embeds `weights/default.safetensors` (workspace root) into the module when it exists at
//! build time, behind `cfg(mfp_default_model)`; `mfp.Model.default()` loads it. Likewise
//! `weights/pedestrian.safetensors` behind `cfg(mfp_pedestrian_model)`: `mfp.replay`'s default
//! for pedestrians, as in `mfp-cli replay`.

use std::path::Path;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(mfp_default_model)");
    println!("cargo::rustc-check-cfg=cfg(mfp_pedestrian_model)");
    println!("cargo::rerun-if-changed=build.rs");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights");
    for (name, cfg) in [
        ("default.safetensors", "mfp_default_model"),
        ("pedestrian.safetensors", "mfp_pedestrian_model"),
    ] {
        let file = dir.join(name);
        if file.is_file() {
            println!("cargo::rustc-cfg={cfg}");
            println!("cargo::rerun-if-changed={}", file.display());
        }
    }
    // The directory's mtime changes when the file appears or goes away.
    if dir.is_dir() {
        println!("cargo::rerun-if-changed={}", dir.display());
    }
}
