//! `mfp-cli replay` on arbitrary bytes as the input MCAP (seeded with the test logs): the whole
//! path — MCAP reading (indexed and streamed), agent-state JSON, tracker, prediction, output
//! writing — must end in `Ok` or an error, never a panic, and never leave a temporary file.
#![no_main]

#[path = "../src/replay_input.rs"]
mod replay_input;
#[path = "../src/scratch.rs"]
mod scratch;
#[path = "../src/tiny.rs"]
mod tiny;

libfuzzer_sys::fuzz_target!(|data: &[u8]| replay_input::run(data));
