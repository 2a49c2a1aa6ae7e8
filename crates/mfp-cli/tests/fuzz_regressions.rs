//! The CLI-side fuzz targets of `fuzz/` (bodies shared through `#[path]`) on every committed seed
//! and every input that once crashed them (`fuzz/regressions/<target>/`).

#[path = "../../../fuzz/src/replay_input.rs"]
mod replay_input;
#[path = "../../../fuzz/src/scene_json.rs"]
mod scene_json;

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

#[test]
fn scene_json_regressions_and_seeds() {
    let all = inputs("scene_json");
    assert!(!all.is_empty());
    for (name, data) in all {
        eprintln!("{name}");
        scene_json::run(&data);
    }
}

#[test]
fn replay_input_regressions_and_seeds() {
    let all = inputs("replay_input");
    assert!(!all.is_empty());
    for (name, data) in all {
        eprintln!("{name}");
        replay_input::run(&data);
    }
    std::fs::remove_dir_all(replay_input::dir()).ok();
}
