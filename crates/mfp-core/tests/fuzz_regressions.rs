//! The fuzz targets of `fuzz/` (their bodies are shared with this test through `#[path]`) on
//! every committed seed and on every input that once crashed them (`fuzz/regressions/<target>/`):
//! CI runs these even where cargo-fuzz is not installed.

#[path = "../../../fuzz/src/corpus.rs"]
mod corpus;
#[path = "../../../fuzz/src/model_file.rs"]
mod model_file;
#[path = "../../../fuzz/src/predict_numbers.rs"]
mod predict_numbers;
#[path = "../../../fuzz/src/tiny.rs"]
mod tiny;

#[test]
fn model_file_regressions_and_seeds() {
    let all = corpus::inputs("model_file");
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
    corpus::run_all("predict_numbers", predict_numbers::run);
}

/// The model_file corpus's smallest seeds: a tiny valid model, without and with a time
/// correlation (a few kB mutate much faster than the fixtures). Regenerate with `cargo test -p mfp-core --test fuzz_regressions -- --ignored`.
#[test]
#[ignore]
fn write_tiny_model_seed() {
    let mut c = tiny::config(2, 3, 2);
    (
        c.num_slots,
        c.key_dim,
        c.key_hidden_size,
        c.slot_hidden_size,
    ) = (2, 2, 4, 4);
    (c.encoder_layers, c.decoder_layers) = (1, 1);
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/model_file");
    let bytes = mfp_core::model::random_model_bytes(&c, 1).unwrap();
    std::fs::write(dir.join("seed_tiny.safetensors"), bytes).unwrap();
    // The same with a time correlation of its two steps.
    c.time_correlation = Some(vec![vec![1.0, 0.8], vec![0.8, 1.0]]);
    let bytes = mfp_core::model::random_model_bytes(&c, 1).unwrap();
    std::fs::write(dir.join("seed_tiny_tcorr.safetensors"), bytes).unwrap();
}
