//! A log whose `mfp.AgentStates` messages hold Python's bare `NaN` tokens replays (those
//! positions are skipped), and `plot` draws its true future too: the same log with `null` in
//! place of each `NaN` must give the same picture.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::{s, tmp_dir};
use mfp_cli::mcap_out::AtomicMcap;
use mfp_cli::messages::{AGENT_STATES, AGENT_STATES_SCHEMA};

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// Two walkers and a ghost whose x is `non_finite` (`NaN` or `null`) in every message, 4 s at
/// 10 Hz.
fn write_log(path: &Path, non_finite: &str) {
    let mut out = AtomicMcap::create(path).unwrap();
    let ch = out
        .add_json_channel("/agents", AGENT_STATES, AGENT_STATES_SCHEMA)
        .unwrap();
    for f in 0..40u64 {
        let t = f as f64 * 0.1;
        let msg = format!(
            r#"{{"agents":[{{"id":1,"x":{},"y":0.5}},{{"id":"b","x":3.0,"y":{}}},{{"id":9,"x":{non_finite},"y":1.0}}]}}"#,
            1.2 * t,
            -0.8 * t
        );
        out.write(ch, 1_000_000_000 + f * 100_000_000, msg.as_bytes())
            .unwrap();
    }
    out.commit().unwrap();
}

#[test]
fn nan_tokens_in_agent_states_do_not_hide_the_true_future() {
    let dir = tmp_dir("plot-nan");
    let model = dir.join("m.safetensors");
    let c = common::small_config("plot-nan", 2, 4, 6, 0.1);
    std::fs::write(&model, mfp_core::model::random_model_bytes(&c, 5).unwrap()).unwrap();
    let mut pictures = Vec::new();
    for token in ["NaN", "null"] {
        let log = dir.join(format!("{token}.mcap"));
        write_log(&log, token);
        let out = dir.join(format!("{token}.mfp.mcap"));
        let replay = ["replay", &s(&log), "--out", &s(&out), "--model", &s(&model)];
        ok(&Command::new(BIN)
            .args(replay)
            .args(["--threads", "1"])
            .output()
            .unwrap());
        // The drawn tick's true future, read through the library as plot reads it.
        let chosen = mfp_cli::plot::tick::choose(&s(&out), Some(1.0), None).unwrap();
        let truth = mfp_cli::plot::tick::true_futures(
            &s(&out),
            chosen.tick.time_ns,
            u64::MAX,
            &chosen.tick.agents,
        )
        .unwrap();
        assert_eq!(truth.len(), 2, "walkers 1 and b are predicted");
        assert!(
            truth.iter().all(|t| t.len() >= 6),
            "{token}: true futures {truth:?}"
        );
        let png = dir.join(format!("{token}.png"));
        let line = ok(&Command::new(BIN)
            .args(["plot", &s(&out), "--out", &s(&png), "--time", "1.0"])
            .output()
            .unwrap());
        let line = line.replace(&s(&png), "PNG");
        pictures.push((line, std::fs::read(&png).unwrap()));
    }
    assert_eq!(pictures[0].0, pictures[1].0);
    assert!(
        pictures[0].1 == pictures[1].1,
        "the NaN log's picture differs from the null log's"
    );
    std::fs::remove_dir_all(&dir).ok();
}
