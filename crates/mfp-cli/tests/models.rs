//! `--model NAME`: shipped models by name, `mfp-cli models`, and model cards in `info`.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::{s, tmp_dir};

/// Run the binary in `dir` (not the repository: names must resolve from anywhere).
fn run_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mfp-cli"))
        .args(args)
        .current_dir(dir)
        .env_remove("MFP_WEIGHTS")
        .output()
        .unwrap()
}

fn stdout(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn repo() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

#[test]
fn a_shipped_name_loads_with_its_card() {
    let dir = tmp_dir("models-name");
    let doc: serde_json::Value = serde_json::from_str(&stdout(&run_in(
        &dir,
        &["info", "--model", "eth_ucy_hotel"],
    )))
    .unwrap();
    let by_path: serde_json::Value = serde_json::from_str(&stdout(&run_in(
        &dir,
        &[
            "info",
            "--model",
            &s(&repo().join("weights/eth_ucy_hotel.safetensors")),
        ],
    )))
    .unwrap();
    assert_eq!(doc, by_path);
    let card = doc["card"].as_str().unwrap();
    let hash = doc["hash"].as_str().unwrap();
    assert!(
        card.starts_with("### `eth_ucy_hotel.safetensors`"),
        "{card}"
    );
    assert!(card.contains(hash) && card.contains("biwi_hotel") && card.contains("| hotel |"));

    let text = stdout(&run_in(
        &dir,
        &["info", "--model", "eth_ucy_hotel", "--card"],
    ));
    assert_eq!(text.trim_end(), card);
}

#[test]
fn the_embedded_defaults_have_names_and_cards() {
    let dir = tmp_dir("models-default");
    for name in ["default", "pedestrian"] {
        let doc: serde_json::Value =
            serde_json::from_str(&stdout(&run_in(&dir, &["info", "--model", name]))).unwrap();
        assert!(
            doc["card"].as_str().unwrap().contains("- data:"),
            "{name}: {doc}"
        );
    }
    let list = stdout(&run_in(&dir, &["models"]));
    for name in [
        "default",
        "pedestrian",
        "eth_ucy_hotel",
        "eth_ucy_zara2",
        "vehicles",
    ] {
        assert!(
            list.lines().any(|l| l.split('\t').next() == Some(name)),
            "{name} not listed:\n{list}"
        );
    }
}

#[test]
fn predict_takes_a_name() {
    let scene = s(&repo().join("examples/scene.json"));
    let dir = tmp_dir("models-predict");
    let by_name = stdout(&run_in(
        &dir,
        &["predict", "--model", "default", "--scene", &scene],
    ));
    let doc: serde_json::Value = serde_json::from_str(&by_name).unwrap();
    assert!(
        doc["agents"].as_array().is_some_and(|a| !a.is_empty()),
        "{doc}"
    );
}

#[test]
fn an_unknown_name_is_one_line_listing_the_known_ones() {
    let dir = tmp_dir("models-unknown");
    let o = run_in(&dir, &["info", "--model", "eth_ucy_hotle"]);
    assert!(!o.status.success());
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("eth_ucy_hotle") && err.contains("eth_ucy_hotel"),
        "{err}"
    );
    // A path that does not exist is still reported as a missing file.
    let o = run_in(&dir, &["info", "--model", "missing/model.safetensors"]);
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(
        err.contains("missing/model.safetensors") && err.contains("cannot read"),
        "{err}"
    );
}

#[test]
fn mfp_weights_is_searched_first() {
    let dir = tmp_dir("models-env");
    std::fs::copy(
        repo().join("weights/eth_ucy_zara1.safetensors"),
        dir.join("my_model.safetensors"),
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_mfp-cli"))
        .args(["info", "--model", "my_model"])
        .env("MFP_WEIGHTS", &dir)
        .output()
        .unwrap();
    let doc: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    // A copied file keeps its card: cards are found by hash.
    assert!(doc["card"]
        .as_str()
        .unwrap()
        .contains("eth_ucy_zara1.safetensors"));
}
