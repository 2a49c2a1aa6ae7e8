//! `mfp-cli plot` options: `--time` outside the log warns, `--agent` zooms (and must exist),
//! `--bbox` sets the view, and a highway-like strip gets a lower image.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{s, tmp_dir};

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// A replayed log of three cars 100 m apart at 25 m/s on a 3-lane road, 6 s at 10 Hz: at any
/// tick a strip of more than 200 m × 7 m.
fn highway(dir: &Path) -> PathBuf {
    let mut text = String::from("track_id,timestep,position_x,position_y,heading,object_type\n");
    for f in 0..60u64 {
        for v in 0..3u64 {
            let x = 100.0 * v as f64 + 2.5 * f as f64;
            text.push_str(&format!("car{v},{f},{x},{},0.0,car\n", 3.5 * v as f64));
        }
    }
    std::fs::write(dir.join("hw.csv"), text).unwrap();
    let log = dir.join("hw.mcap");
    ok(&run(&[
        "convert",
        "--format",
        "argoverse",
        &s(&dir.join("hw.csv")),
        "--out",
        &s(&log),
    ]));
    let c = common::small_config("plot-test", 2, 4, 6, 0.1);
    let model = dir.join("m.safetensors");
    std::fs::write(&model, mfp_core::model::random_model_bytes(&c, 9).unwrap()).unwrap();
    let out = dir.join("hw.mfp.mcap");
    ok(&run(&[
        "replay",
        &s(&log),
        "--out",
        &s(&out),
        "--model",
        &s(&model),
        "--threads",
        "1",
    ]));
    out
}

fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n");
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

/// `view x A..B m, y C..D m` from the summary line.
fn view(line: &str) -> (f64, f64, f64, f64) {
    let v = line.split("view x ").nth(1).unwrap();
    let nums: Vec<f64> = v
        .replace(" m, y ", "..")
        .trim_end()
        .trim_end_matches(" m")
        .split("..")
        .map(|n| n.trim().parse().unwrap())
        .collect();
    (nums[0], nums[1], nums[2], nums[3])
}

#[test]
fn a_time_outside_the_log_warns_and_draws_the_nearest_tick() {
    let dir = tmp_dir("plot-time");
    let out = highway(&dir);
    let png = dir.join("a.png");
    let o = run(&["plot", &s(&out), "--out", &s(&png), "--time", "900"]);
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("mfp-cli: warning: --time 900 is outside the log"),
        "{err}"
    );
    let o = run(&["plot", &s(&out), "--out", &s(&png), "--time", "1.0"]);
    ok(&o);
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn agent_and_bbox_choose_the_view_and_strips_get_a_lower_image() {
    let dir = tmp_dir("plot-view");
    let out = highway(&dir);
    let (all, one, boxed) = (
        dir.join("all.png"),
        dir.join("one.png"),
        dir.join("box.png"),
    );
    let v_all = view(&ok(&run(&["plot", &s(&out), "--out", &s(&all)])));
    // The strip: drawn whole (x over every car), in an image lower than the default 800 px.
    assert!(v_all.0 <= 10.0 && v_all.1 >= 210.0, "{v_all:?}");
    let (w, h) = png_size(&all);
    assert_eq!(w, 1000);
    assert!(h < 800, "{h}");
    // --agent: equal scale around that car only, so a narrower x range.
    let v_one = view(&ok(&run(&[
        "plot",
        &s(&out),
        "--out",
        &s(&one),
        "--agent",
        "car2",
    ])));
    assert!(
        v_one.1 - v_one.0 < v_all.1 - v_all.0,
        "{v_one:?} vs {v_all:?}"
    );
    // --bbox: the view holds the box (widened to the image's aspect only).
    let line = ok(&run(&[
        "plot",
        &s(&out),
        "--out",
        &s(&boxed),
        "--bbox",
        "-5,-10,45,20",
        "--height",
        "600",
    ]));
    let v = view(&line);
    assert!(
        v.0 <= -5.0 && v.1 >= 45.0 && v.2 <= -10.0 && v.3 >= 20.0,
        "{v:?}"
    );
    assert!(v.1 - v.0 < 80.0, "{v:?}");
    assert_eq!(png_size(&boxed), (1000, 600));
    // An agent that is never predicted, or a bad box: one line each.
    for args in [vec!["--agent", "nobody"], vec!["--bbox", "1,2,3"]] {
        let mut a = vec!["plot", out.to_str().unwrap(), "--out", "x.png"];
        a.extend(args.iter().copied());
        let o = run(&a);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
    }
}
