//! For the `fuzz_regressions` tests of mfp-core and mfp-cli: the inputs a target must keep
//! surviving, read from `fuzz/` beside the crates.

use std::path::Path;

/// Every regression input (`fuzz/regressions/<target>/`) and committed seed
/// (`fuzz/corpus/<target>/seed_*`) of `target`, by path, sorted.
pub fn inputs(target: &str) -> Vec<(String, Vec<u8>)> {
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
            let data = std::fs::read(e.path()).expect("read a fuzz input");
            out.push((format!("{dir}/{target}/{name}"), data));
        }
    }
    out.sort();
    out
}

/// `run` on every input of `target` (which must have some), naming each on stderr first so a
/// crash says which input it was.
pub fn run_all(target: &str, run: fn(&[u8])) {
    let all = inputs(target);
    assert!(!all.is_empty(), "no inputs for {target}");
    for (name, data) in all {
        eprintln!("{name}");
        run(&data);
    }
}
