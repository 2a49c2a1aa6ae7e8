//! The ROS 2 CDR decoder and schema-layout check on arbitrary bytes (byte 0 picks
//! `TrackedObjects`, `PredictedObjects` or a schema text): an error or a message that
//! round-trips, never a panic or a claimed-size allocation.
#![no_main]

#[path = "../src/cdr_decode.rs"]
mod cdr_decode;

libfuzzer_sys::fuzz_target!(|data: &[u8]| cdr_decode::run(data));
