//! `MFP_WEIGHT_PRECISION` (opt-in 16-bit weight storage when a command loads its models):
//! `f32` is the default bit for bit, `f16` moves the means by little, anything else is a
//! one-line error naming the variable.

use std::process::{Command, Output};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");

fn predict(precision: Option<&str>, scene: &str) -> Output {
    let mut c = Command::new(BIN);
    c.args(["predict", "--model", "pedestrian", "--scene", scene]);
    c.env_remove("MFP_WEIGHT_PRECISION");
    if let Some(p) = precision {
        c.env("MFP_WEIGHT_PRECISION", p);
    }
    c.output().unwrap()
}

fn means(out: &Output) -> Vec<f64> {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut v = Vec::new();
    for a in doc["agents"].as_array().unwrap() {
        for m in a["modes"].as_array().unwrap() {
            for p in m["mean"].as_array().unwrap() {
                v.extend(p.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()));
            }
        }
    }
    v
}

#[test]
fn env_precision_is_opt_in_and_checked() {
    let dir = std::env::temp_dir().join(format!("mfp-cli-precision-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let walk = |y: f64| (0..8).map(|t| vec![0.4 * t as f64, y]).collect::<Vec<_>>();
    let scene = serde_json::json!({"agents": [
        {"id": "a", "history": walk(0.0)}, {"id": "b", "history": walk(1.5)}
    ]});
    let path = dir.join("scene.json");
    std::fs::write(&path, scene.to_string()).unwrap();
    let sp = path.to_str().unwrap();
    let default = predict(None, sp);
    assert_eq!(predict(Some("f32"), sp).stdout, default.stdout);
    let (a, b) = (means(&default), means(&predict(Some("f16"), sp)));
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        worst > 0.0 && worst < 1e-2,
        "f16 moved the means by {worst}"
    );
    let bad = predict(Some("f8"), sp);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("MFP_WEIGHT_PRECISION") && err.contains("f8"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
