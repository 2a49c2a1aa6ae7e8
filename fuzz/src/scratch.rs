//! The per-process scratch directory of the file-based fuzz targets: every execution writes
//! an input and an output file, so it lives in `/dev/shm` (memory) when there is one.

use std::path::{Path, PathBuf};

/// `mfp-fuzz-<tag>-<pid>` under `/dev/shm` or the temp dir, created on first use.
pub fn dir(tag: &str) -> PathBuf {
    let base = if Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let d = base.join(format!("mfp-fuzz-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}
