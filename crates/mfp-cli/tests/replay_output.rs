//! What a user controls in replay's output (`--no-scene`, `--no-covariances`, the size line
//! and the plain-words summary) and where `convert` puts a log on the clock (`--start-time`).

mod common;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::Path;
use std::process::{Command, Output};

use common::{s, tmp_dir};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");

fn run(args: &[&str]) -> Output {
    let o = Command::new(BIN).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Three vehicles on straight lines at 10 Hz for 6 s, Argoverse-style.
fn argo_csv(dir: &Path) -> String {
    let mut text = String::from("track_id,timestep,position_x,position_y,heading,object_type\n");
    for f in 0..60u64 {
        for v in 1..4u64 {
            let x = (1.0 + v as f64) * f as f64 * 0.1;
            text.push_str(&format!("veh-{v},{f},{x},{},0.0,vehicle\n", 3.5 * v as f64));
        }
    }
    let p = dir.join("argo.csv");
    std::fs::write(&p, text).unwrap();
    s(&p)
}

/// Topic → messages (log time, data).
type Messages = BTreeMap<String, Vec<(u64, Vec<u8>)>>;

/// The messages of an MCAP file.
fn messages(path: &Path) -> Messages {
    let mut out: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    let reader = mcap::io::MessageReader::new(BufReader::new(File::open(path).unwrap()));
    for m in reader {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.to_vec()));
    }
    out
}

fn model(dir: &Path) -> String {
    let c = common::small_config("output-test", 2, 4, 6, 0.1);
    let p = dir.join("model.safetensors");
    std::fs::write(&p, mfp_core::model::random_model_bytes(&c, 5).unwrap()).unwrap();
    s(&p)
}

#[test]
fn converted_logs_start_at_a_documented_time_not_1970() {
    let dir = tmp_dir("start-time");
    let csv = argo_csv(&dir);
    let log = dir.join("a.mcap");
    run(&["convert", "--format", "argoverse", &csv, "--out", &s(&log)]);
    let times: Vec<u64> = messages(&log)["/agents"].iter().map(|(t, _)| *t).collect();
    // 2020-01-01T00:00:00Z (`date -u -d 2020-01-01 +%s` = 1577836800), then 0.1 s apart.
    assert_eq!(times[0], 1_577_836_800_000_000_000);
    assert_eq!(times[1] - times[0], 100_000_000);

    let at = dir.join("b.mcap");
    run(&[
        "convert",
        "--format",
        "argoverse",
        &csv,
        "--out",
        &s(&at),
        "--start-time",
        "2024-05-01T12:00:00Z",
    ]);
    let b: Vec<u64> = messages(&at)["/agents"].iter().map(|(t, _)| *t).collect();
    assert_eq!(b[0], 1_714_564_800_000_000_000);
    assert_eq!(b.len(), times.len());
    assert!(b.iter().zip(&times).all(|(x, y)| x - b[0] == y - times[0]));

    // An MCAP input keeps its log times.
    let again = dir.join("c.mcap");
    run(&["convert", "--format", "mcap", &s(&at), "--out", &s(&again)]);
    let c: Vec<u64> = messages(&again)["/agents"]
        .iter()
        .map(|(t, _)| *t)
        .collect();
    assert_eq!(c, b);

    let o = Command::new(BIN)
        .args([
            "convert",
            "--format",
            "argoverse",
            &csv,
            "--out",
            &s(&dir.join("d.mcap")),
            "--start-time",
            "yesterday",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--start-time yesterday") && err.lines().count() == 1,
        "{err}"
    );
}

#[test]
fn the_scene_and_covariances_can_be_left_out() {
    let dir = tmp_dir("profile");
    let log = dir.join("a.mcap");
    run(&[
        "convert",
        "--format",
        "argoverse",
        &argo_csv(&dir),
        "--out",
        &s(&log),
    ]);
    let m = model(&dir);
    let replay = |out: &str, extra: &[&str]| -> (String, Value, Messages) {
        let out = dir.join(out);
        let metrics = out.with_extension("json");
        let mut args = vec![
            "replay",
            log.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--model",
            &m,
            "--threads",
            "1",
            "--metrics-json",
            metrics.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = run(&args);
        let summary: Value =
            serde_json::from_str(&std::fs::read_to_string(&metrics).unwrap()).unwrap();
        (
            String::from_utf8_lossy(&o.stdout).to_string(),
            summary,
            messages(&out),
        )
    };
    let (full_text, full, full_msgs) = replay("full.mcap", &[]);
    let (lean_text, lean, lean_msgs) = replay("lean.mcap", &["--no-scene", "--no-covariances"]);

    assert!(full_msgs.contains_key("/mfp/scene"));
    assert!(
        !lean_msgs.contains_key("/mfp/scene"),
        "{:?}",
        lean_msgs.keys()
    );
    let preds = |msgs: &Messages| -> Vec<Value> {
        msgs["/mfp/predictions"]
            .iter()
            .map(|(_, d)| serde_json::from_slice(d).unwrap())
            .collect()
    };
    let (pf, pl) = (preds(&full_msgs), preds(&lean_msgs));
    assert_eq!(pf.len(), pl.len());
    assert!(!pf.is_empty());
    for (f, l) in pf.iter().zip(&pl) {
        for (af, al) in f["agents"]
            .as_array()
            .unwrap()
            .iter()
            .zip(l["agents"].as_array().unwrap())
        {
            for (mf, ml) in af["modes"]
                .as_array()
                .unwrap()
                .iter()
                .zip(al["modes"].as_array().unwrap())
            {
                assert_eq!(mf["mean"], ml["mean"]);
                assert!(mf["cov"].is_array() && ml.get("cov").is_none(), "{ml}");
            }
        }
    }
    // Same predictions, same scores.
    assert_eq!(full["metrics"], lean["metrics"]);

    // The size line: the file's size, and what each topic took.
    let file_size = |name: &str| std::fs::metadata(dir.join(name)).unwrap().len();
    assert_eq!(full["output_size"]["file_bytes"], file_size("full.mcap"));
    assert_eq!(lean["output_size"]["file_bytes"], file_size("lean.mcap"));
    assert!(file_size("lean.mcap") < file_size("full.mcap"));
    let scene_bytes: usize = full_msgs["/mfp/scene"].iter().map(|(_, d)| d.len()).sum();
    assert_eq!(full["output_size"]["scene_bytes"], scene_bytes);
    assert_eq!(lean["output_size"]["scene_bytes"], 0);
    assert!(
        full_text.contains("  output: ") && full_text.contains("--no-scene leaves the scene out"),
        "{full_text}"
    );
    assert!(
        lean_text.contains("  output: ") && !lean_text.contains("/mfp/scene"),
        "{lean_text}"
    );

    // Predictions whose future runs past the end of the log, in plain words.
    let n = full["future_past_end_of_log"].as_u64().unwrap();
    assert!(n > 0);
    assert!(
        full_text.contains(&format!(
            "{n} predictions not scored: their future runs past the end of the log"
        )),
        "{full_text}"
    );
    assert!(!full_text.contains("without)"), "{full_text}");
}
