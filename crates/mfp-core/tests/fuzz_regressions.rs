//! The fuzz targets of `fuzz/` (their bodies are shared with this test through `#[path]`) on
//! every committed seed and on every input that once crashed them (`fuzz/regressions/<target>/`):
//! CI runs these even where cargo-fuzz is not installed.

#[path = "../../../fuzz/src/model_file.rs"]
mod model_file;
#[path = "../../../fuzz/src/predict_numbers.rs"]
mod predict_numbers;

use std::path::Path;

/// Every regression input and committed seed of `target`, by path.
fn inputs(target: &str) -> Vec<(String, Vec<u8>)> {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    let mut out = Vec::new();
    for (dir, seeds_only) in [("regressions", false), ("corpus", true)] {
        let Ok(entries) = std::fs::read_dir(fuzz.join(dir).join(target)) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if (seeds_only && !name.starts_with("seed_")) || name.starts_with('.') {
                continue;
            }
            out.push((
                format!("{dir}/{target}/{name}"),
                std::fs::read(e.path()).unwrap(),
            ));
        }
    }
    out.sort();
    out
}

#[test]
fn model_file_regressions_and_seeds() {
    let all = inputs("model_file");
    assert!(
        all.iter().any(|(n, _)| n.contains("seed_")),
        "no seeds found"
    );
    for (name, data) in all {
        eprintln!("{name}");
        model_file::run(&data);
    }
}

#[test]
fn predict_numbers_regressions_and_seeds() {
    let all = inputs("predict_numbers");
    assert!(!all.is_empty());
    for (name, data) in all {
        eprintln!("{name}");
        predict_numbers::run(&data);
    }
}

/// The model_file corpus's smallest seed: a tiny valid model (a few kB mutate much faster than
/// the fixtures). Regenerate with `cargo test -p mfp-core --test fuzz_regressions -- --ignored`.
#[test]
#[ignore]
fn write_tiny_model_seed() {
    let mut c = mfp_core::ModelConfig::reference(2);
    (c.hist_steps, c.fut_steps) = (3, 2);
    (c.encoder_size, c.decoder_size, c.input_embedding_size) = (4, 4, 2);
    (
        c.dyn_embedding_size,
        c.nbr_atten_embedding_size,
        c.dec_nbr_enc_size,
    ) = (2, 3, 2);
    (
        c.num_slots,
        c.key_dim,
        c.key_hidden_size,
        c.slot_hidden_size,
    ) = (2, 2, 4, 4);
    (c.encoder_layers, c.decoder_layers) = (1, 1);
    let bytes = mfp_core::model::random_model_bytes(&c, 1).unwrap();
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus/model_file/seed_tiny.safetensors");
    std::fs::write(p, bytes).unwrap();
}
