//! `mfp-cli convert` on arbitrary bytes as the input file (byte 0 picks the format and `--dt`):
//! `Ok` with an output that reads back, or a one-line error naming the file, never a panic, and
//! never a temporary file left behind.
#![no_main]

#[path = "../src/convert_input.rs"]
mod convert_input;
#[path = "../src/scratch.rs"]
mod scratch;

libfuzzer_sys::fuzz_target!(|data: &[u8]| convert_input::run(data));
