//! `Model::from_bytes` on arbitrary bytes (seeded with small valid model files): an error or a
//! model, never a panic; a model that loads must also predict.
#![no_main]

#[path = "../src/model_file.rs"]
mod model_file;

libfuzzer_sys::fuzz_target!(|data: &[u8]| model_file::run(data));
