//! `mfp-cli plan` as a user runs it: the shipped example ranks, errors are one line naming the
//! file and the plan, and `--out` / `--png` write their files.

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn run(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(BIN)
        .args(args)
        .current_dir(ROOT)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

const BASE: [&str; 7] = [
    "plan",
    "--model",
    "weights/default.safetensors",
    "--scene",
    "examples/planning/scene.json",
    "--plans",
    "examples/planning/plans.json",
];

#[test]
fn the_example_ranks_yield_first_and_writes_json_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("plan.json");
    let png = dir.path().join("plan.png");
    let mut args = BASE.to_vec();
    let (j, p) = (json.to_str().unwrap(), png.to_str().unwrap());
    args.extend(["--out", j, "--png", p, "--samples", "300"]);
    let (ok, stdout, stderr) = run(&args);
    assert!(ok, "{stderr}");
    let rows: Vec<&str> = stdout.lines().filter(|l| l.starts_with("   ")).collect();
    assert_eq!(rows.len(), 3, "{stdout}");
    assert!(
        rows[0].contains("yield") && rows[2].contains("go"),
        "{stdout}"
    );
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let plans = doc["plans"].as_array().unwrap();
    assert_eq!(plans[0]["name"], "yield");
    assert_eq!(plans[0]["rank"], 1);
    let p: Vec<f64> = plans
        .iter()
        .map(|x| x["p_within"].as_f64().unwrap())
        .collect();
    assert!(p[0] <= p[1] && p[1] <= p[2]);
    assert_eq!(doc["ego"], "veh63");
    let agents = plans[0]["prediction"]["agents"].as_array().unwrap();
    assert_eq!(agents[0]["fixed"], true);
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
}

#[test]
fn bad_plan_files_are_one_line_errors_naming_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let short = write(
        "short.json",
        r#"{"ego": "veh63", "plans": [{"name": "stop", "path": [[222.4, 23.9]]}]}"#,
    );
    let nan = write(
        "nan.json",
        r#"{"ego": "veh63", "plans": [{"name": "a", "path": [[1, "x"]]}]}"#,
    );
    let ego = write(
        "ego.json",
        r#"{"ego": 12345, "plans": [{"name": "a", "path": [[0, 0]]}]}"#,
    );
    for (file, want) in [
        (
            &short,
            "plan 0 (\"stop\"): 1 positions, the model plans 25 steps",
        ),
        (&nan, "plan 0 (\"a\"): position 0 y is a string"),
        (
            &ego,
            "ego 12345 is not an agent of examples/planning/scene.json",
        ),
    ] {
        let mut args = BASE.to_vec();
        args[6] = file;
        let (ok, _, stderr) = run(&args);
        assert!(!ok);
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(want), "{stderr}");
    }
    let mut args = BASE.to_vec();
    args.push("--radius=-1");
    let (ok, _, stderr) = run(&args);
    assert!(!ok && stderr.contains("--radius"), "{stderr}");
}
