//! `replay --threads N` predicts several ticks at once; the output must not depend on N: the
//! output MCAP is compared byte for byte, the summary and the printed report line for line
//! (timings and the output path aside), for 1, 2 and 3 threads.

mod common;

use std::path::Path;
use std::process::Command;

use common::{s, tmp_dir};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");

fn repo(p: &str) -> String {
    s(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p))
}

/// The summary without what depends on the clock or on the output's name.
fn timeless(mut v: Value) -> Value {
    for key in ["seconds", "predict_seconds", "ticks_per_second", "output"] {
        v.as_object_mut().unwrap().remove(key);
    }
    for m in v["models"].as_array_mut().unwrap() {
        m.as_object_mut().unwrap().remove("predict_seconds");
    }
    v
}

/// The printed report without the lines naming the output and the timings.
fn timeless_text(t: &str) -> String {
    t.lines()
        .filter(|l| !l.starts_with("replay: ") && !l.contains(" s total, "))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Replay `input` with 1, 2 and 3 threads; everything but the timings must be identical.
fn same_for_any_thread_count(input: &str, extra: &[&str]) {
    let dir = tmp_dir("threads");
    let mut runs = Vec::new();
    for threads in ["1", "2", "3"] {
        let out = dir.join(format!("out{threads}.mcap"));
        let json = dir.join(format!("m{threads}.json"));
        let o = Command::new(BIN)
            .args(["replay", input, "--out", &s(&out), "--threads", threads])
            .args(["--metrics-json", &s(&json)])
            .args(extra)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "--threads {threads}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let summary: Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let text = String::from_utf8_lossy(&o.stdout).to_string();
        runs.push((
            threads,
            std::fs::read(&out).unwrap(),
            timeless(summary),
            timeless_text(&text),
        ));
    }
    let (_, bytes, summary, text) = &runs[0];
    assert!(summary["predictions"].as_u64().unwrap() > 0, "{summary}");
    for (threads, b, m, t) in &runs[1..] {
        assert!(
            b == bytes,
            "--threads {threads}: the output MCAP differs from --threads 1"
        );
        assert_eq!(m, summary, "--threads {threads}: the summary differs");
        assert_eq!(t, text, "--threads {threads}: the report differs");
    }
}

#[test]
fn the_sample_logs_replay_the_same_with_any_thread_count() {
    // Two models (vehicles+cyclists, pedestrians) on different tick grids.
    same_for_any_thread_count(&repo("samples/highway_sample.mcap"), &[]);
    // A ROS 2 bag: the Autoware output is written as well.
    same_for_any_thread_count(
        &repo("samples/highway_sample_ros2.mcap"),
        &["--model", "default"],
    );
}

#[test]
fn a_converted_eth_ucy_scene_replays_the_same_with_any_thread_count() {
    let src = repo("../shared/data/eth_ucy/all_data/biwi_hotel.txt");
    let Ok(text) = std::fs::read_to_string(&src) else {
        println!("SKIPPED: ETH/UCY data not found in ../shared/data/eth_ucy");
        eprintln!("SKIPPED: ETH/UCY data not found in ../shared/data/eth_ucy");
        return;
    };
    // The first 2000 frames (80 s) of BIWI HOTEL (the file is in frame order).
    let frame = |l: &str| l.split_whitespace().next()?.parse::<f64>().ok();
    let mut slice = String::new();
    for l in text
        .lines()
        .take_while(|l| frame(l).is_some_and(|f| f < 2000.0))
    {
        slice.push_str(l);
        slice.push('\n');
    }
    let dir = tmp_dir("threads-eth");
    let txt = dir.join("hotel.txt");
    std::fs::write(&txt, slice).unwrap();
    let log = dir.join("hotel.mcap");
    let o = Command::new(BIN)
        .args([
            "convert",
            "--format",
            "eth-ucy",
            &s(&txt),
            "--out",
            &s(&log),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    same_for_any_thread_count(
        &s(&log),
        &["--model", &repo("weights/eth_ucy_hotel.safetensors")],
    );
}
