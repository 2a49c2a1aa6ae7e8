//! Embed the default models when they exist: `weights/default.safetensors` (vehicles, and every
//! agent without a model of its own) sets `cfg(mfp_default_model)`,
//! `weights/pedestrian.safetensors` sets `cfg(mfp_pedestrian_model)`. The ETH/UCY data beside
//! the repository (`../shared/data/eth_ucy`) sets `cfg(mfp_shared_eth_ucy)`, so that the tests
//! that need it are reported as ignored, with the reason, instead of passing without it.

use std::path::Path;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(mfp_default_model)");
    println!("cargo::rustc-check-cfg=cfg(mfp_pedestrian_model)");
    println!("cargo::rustc-check-cfg=cfg(mfp_shared_eth_ucy)");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let eth_ucy = root.join("../shared/data/eth_ucy/all_data");
    if eth_ucy.is_dir() {
        println!("cargo::rustc-cfg=mfp_shared_eth_ucy");
        println!("cargo::rerun-if-changed={}", eth_ucy.display());
    } else {
        // The repository's parent changes when `shared/` appears.
        println!("cargo::rerun-if-changed={}", root.join("..").display());
    }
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
