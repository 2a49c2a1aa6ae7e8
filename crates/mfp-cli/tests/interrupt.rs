//! SIGINT, SIGTERM or SIGHUP during `mfp-cli replay`: the first signal stops reading, and the
//! run still writes a complete, valid output (renamed into place) with everything processed so
//! far, a summary saying where and by which signal it stopped, and exit status 128 + signal.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use mfp_core::model::random_model_bytes;

mod common;

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");

fn s(p: &Path) -> String {
    p.display().to_string()
}

#[test]
fn sigint_leaves_a_complete_output_and_a_summary_of_where_it_stopped() {
    interrupt_with("INT", 130);
}

#[test]
fn sigterm_leaves_a_complete_output_too() {
    interrupt_with("TERM", 143);
}

#[test]
fn sighup_leaves_a_complete_output_too() {
    interrupt_with("HUP", 129);
}

fn interrupt_with(signal: &str, status: i32) {
    let name = format!("SIG{signal}");
    let dir = tempfile::tempdir().unwrap();
    // 40 pedestrians over 6000 frames (40 minutes at 2.5 Hz): far longer than the test waits.
    let mut text = String::new();
    for f in 0..6000u32 {
        for p in 0..40u32 {
            let t = f as f64 * 0.4;
            let (x, y) = (p as f64 * 3.0 + 0.5 * (t * 0.05).sin(), 0.8 * t % 500.0);
            text.push_str(&format!("{} {} {x:.3} {y:.3}\n", f * 10, p + 1));
        }
    }
    let src = dir.path().join("long.txt");
    std::fs::write(&src, text).unwrap();
    let log = dir.path().join("long.mcap");
    let o = Command::new(BIN)
        .args([
            "convert",
            "--format",
            "eth-ucy",
            &s(&src),
            "--out",
            &s(&log),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c = common::reference_config(3, 8, 12, 0.4);
    let model = dir.path().join("model.safetensors");
    std::fs::write(&model, random_model_bytes(&c, 1).unwrap()).unwrap();
    let out = dir.path().join("out.mcap");
    let metrics = dir.path().join("m.json");
    let mut child = Command::new(BIN)
        .args(["replay", &s(&log), "--out", &s(&out), "--model", &s(&model)])
        .args(["--threads", "1", "--metrics-json", &s(&metrics)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the temporary output exists (replay is under way), then a little more.
    let started = Instant::now();
    let tmp_exists = || {
        std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .any(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
    };
    while !tmp_exists() {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "replay never started"
        );
        assert!(child.try_wait().unwrap().is_none(), "replay ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(700));
    assert!(!out.exists(), "the output appears only when complete");
    let k = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    let o = child.wait_with_output().unwrap();
    let (so, se) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert_eq!(o.status.code(), Some(status), "{so}\n{se}");
    assert!(so.contains(&format!("interrupted ({name})")), "{so}");
    // A complete file in place, no temporary left behind.
    assert!(out.exists());
    assert!(!tmp_exists());
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&metrics).unwrap()).unwrap();
    let stop = &m["interrupted"];
    assert_eq!(stop["signal"], name.as_str(), "{m}");
    let after = stop["after_messages"].as_u64().unwrap();
    assert!(after > 0 && after < 6000, "{stop}");
    assert!(m["predictions"].as_u64().unwrap() > 0, "{m}");
    // The output reads back in full and carries the summary as metadata.
    let bytes = std::fs::read(&out).unwrap();
    let n = mcap::MessageStream::new(&bytes)
        .unwrap()
        .filter(|r| r.is_ok())
        .count();
    assert!(mcap::MessageStream::new(&bytes).unwrap().all(|r| r.is_ok()));
    assert!(n as u64 >= after, "{n} messages for {after} read");
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(!summary.metadata_indexes.is_empty());
    assert!(bytes.windows(name.len()).any(|w| w == name.as_bytes()));
}
