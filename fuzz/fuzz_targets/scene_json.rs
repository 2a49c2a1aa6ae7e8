//! The CLI's scene JSON parser (`SceneFile::from_value`) on arbitrary text, then `predict` on
//! whatever it accepts, with a tiny random model: a message or a prediction, never a panic.
#![no_main]

#[path = "../src/scene_json.rs"]
mod scene_json;
#[path = "../src/tiny.rs"]
mod tiny;

libfuzzer_sys::fuzz_target!(|data: &[u8]| scene_json::run(data));
