//! `mfp-cli plot` on an arbitrary replay output (an MCAP as is, or message lines the target
//! writes into one; byte 0 picks the image size and `--time`): a PNG or a one-line error with no
//! output, never a panic, and never a temporary file left behind.
#![no_main]

#[path = "../src/plot_input.rs"]
mod plot_input;
#[path = "../src/scratch.rs"]
mod scratch;

libfuzzer_sys::fuzz_target!(|data: &[u8]| plot_input::run(data));
