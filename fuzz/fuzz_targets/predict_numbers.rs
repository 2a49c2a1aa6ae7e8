//! `predict`, `log_likelihood` and hypothetical rollouts on arbitrary numbers (NaN, ±inf, huge,
//! subnormal, raw bit patterns), arbitrary neighbour lists and plans, under tiny models with
//! every point-of-view / sigma / kernel variant: `Ok` or `Err`, never a panic; an `Ok` holds
//! finite mode probabilities.
#![no_main]

#[path = "../src/predict_numbers.rs"]
mod predict_numbers;
#[path = "../src/tiny.rs"]
mod tiny;

libfuzzer_sys::fuzz_target!(|data: &[u8]| predict_numbers::run(data));
