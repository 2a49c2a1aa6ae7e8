//! `mfp-cli replay` on arbitrary bytes as the input MCAP (seeded with the test logs): the whole
//! path — MCAP reading (indexed and streamed), agent-state JSON, tracker, prediction, output
//! writing — must end in `Ok` or an error, never a panic, and never leave a temporary file.

use std::sync::OnceLock;

use mfp_cli::replay::{self, ReplayArgs, ReplayModel};
use mfp_core::Model;

fn model() -> &'static Model {
    static M: OnceLock<Model> = OnceLock::new();
    M.get_or_init(|| {
        let mut c = crate::tiny::config(2, 3, 4);
        c.dt = 0.1;
        Model::random(&c, 1).expect("tiny model")
    })
}

/// Scratch directory of this process (input and output files).
pub fn dir() -> std::path::PathBuf {
    crate::scratch::dir("replay")
}

/// One fuzz input; panics only on a finding.
pub fn run(data: &[u8]) {
    let input = dir().join("in.mcap");
    let out = dir().join("out.mcap");
    std::fs::write(&input, data).expect("write input");
    let _ = std::fs::remove_file(&out);
    let (i, o) = (input.display().to_string(), out.display().to_string());
    let args = ReplayArgs {
        input: &i,
        out: Some(&o),
        models: vec![ReplayModel::every_agent(model().clone(), "tiny")],
        topic: None,
        every: 1,
        pad: data.first().is_some_and(|b| b & 1 == 1),
        independent: false,
        metrics_json: None,
        threads: Some(1),
        timeout: 1.0,
        frame_id: "map",
        hdr_samples: 64,
        scene_memory: true,
    };
    let _ = replay::run(&args);
    // Nothing half-written: the directory holds the input and at most the finished output.
    for e in std::fs::read_dir(dir()).expect("read dir").flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        assert!(
            name == "in.mcap" || name == "out.mcap",
            "left behind: {name}"
        );
    }
}
