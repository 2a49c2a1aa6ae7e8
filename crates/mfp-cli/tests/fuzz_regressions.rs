//! The CLI-side fuzz targets of `fuzz/` (bodies shared through `#[path]`) on every committed seed
//! and every input that once crashed them (`fuzz/regressions/<target>/`).

#[path = "../../../fuzz/src/convert_input.rs"]
mod convert_input;
#[path = "../../../fuzz/src/plot_input.rs"]
mod plot_input;
#[path = "../../../fuzz/src/replay_input.rs"]
mod replay_input;
#[path = "../../../fuzz/src/scene_json.rs"]
mod scene_json;
#[path = "../../../fuzz/src/scratch.rs"]
mod scratch;

use std::path::Path;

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

/// Every seed and regression of `target` through its body, then the scratch dir removed.
fn replay_all(target: &str, run: fn(&[u8]), scratch: Option<std::path::PathBuf>) {
    let all = inputs(target);
    assert!(!all.is_empty(), "no inputs for {target}");
    for (name, data) in all {
        eprintln!("{name}");
        run(&data);
    }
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
fn plot_input_regressions_and_seeds() {
    replay_all("plot_input", plot_input::run, Some(plot_input::dir()));
}
