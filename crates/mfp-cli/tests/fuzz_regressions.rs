//! The CLI-side fuzz targets of `fuzz/` (bodies shared through `#[path]`) on every committed seed
//! and every input that once crashed them (`fuzz/regressions/<target>/`).

#[path = "../../../fuzz/src/cdr_decode.rs"]
mod cdr_decode;
#[path = "../../../fuzz/src/convert_input.rs"]
mod convert_input;
#[path = "../../../fuzz/src/corpus.rs"]
mod corpus;
#[path = "../../../fuzz/src/plot_input.rs"]
mod plot_input;
#[path = "../../../fuzz/src/replay_input.rs"]
mod replay_input;
#[path = "../../../fuzz/src/scene_json.rs"]
mod scene_json;
#[path = "../../../fuzz/src/scratch.rs"]
mod scratch;
#[path = "../../../fuzz/src/tiny.rs"]
mod tiny;

/// Every seed and regression of `target` through its body, then the scratch dir removed.
fn replay_all(target: &str, run: fn(&[u8]), scratch: Option<std::path::PathBuf>) {
    corpus::run_all(target, run);
    if let Some(dir) = scratch {
        std::fs::remove_dir_all(dir).ok();
    }
}

#[test]
fn scene_json_regressions_and_seeds() {
    replay_all("scene_json", scene_json::run, None);
}

#[test]
fn replay_input_regressions_and_seeds() {
    replay_all("replay_input", replay_input::run, Some(replay_input::dir()));
}

#[test]
fn convert_input_regressions_and_seeds() {
    replay_all(
        "convert_input",
        convert_input::run,
        Some(convert_input::dir()),
    );
}

#[test]
fn cdr_decode_regressions_and_seeds() {
    replay_all("cdr_decode", cdr_decode::run, None);
}

#[test]
fn plot_input_regressions_and_seeds() {
    replay_all("plot_input", plot_input::run, Some(plot_input::dir()));
}
