//! End-to-end tests of the `mfp-cli` binary: import a reference-layout state dict, then check
//! `predict` / `loglik` against `mfp_core` in process, and that every bad input fails with one
//! clear line.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mfp_core::weights::{tensor_layout, TensorStore, Y_MEAN};
use mfp_core::{Agent, Model, ModelConfig, Path2, Rollout, Scene};
use safetensors::tensor::TensorView;
use safetensors::Dtype;
use serde_json::{json, Value};

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");
const SUBSAMPLING: usize = 2;

mod common;
use common::{s, tmp_dir};

fn config() -> ModelConfig {
    common::small_config("cli-test", 3, 4, 5, 0.2)
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    s(&p)
}

fn write_json(dir: &Path, name: &str, v: &Value) -> String {
    write(dir, name, &v.to_string())
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn stdout_json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Non-zero exit, exactly one line on stderr, naming every needle.
fn assert_fails(out: &Output, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "unexpected success; stderr: {err}");
    assert_eq!(err.lines().count(), 1, "not one line: {err:?}");
    assert!(err.starts_with("mfp-cli: error: "), "{err}");
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
    for n in needles {
        assert!(err.contains(n), "{err:?} does not name {n:?}");
    }
    err
}

/// Everything a test needs: a random model file, its reference-layout f64 state dict and params.
struct Fixture {
    dir: PathBuf,
    model_bytes: Vec<u8>,
    model: String,
    tensors: Vec<(String, Vec<usize>, Vec<f32>)>,
    y_mean: Vec<[f64; 2]>,
}

impl Fixture {
    fn new(tag: &str) -> Self {
        let dir = tmp_dir(tag);
        let model_bytes = mfp_core::model::random_model_bytes(&config(), 11).unwrap();
        let model = s(&dir.join("model.safetensors"));
        std::fs::write(&model, &model_bytes).unwrap();
        let store = TensorStore::new(&model_bytes).unwrap();
        let mut tensors = Vec::new();
        let mut y_mean = Vec::new();
        for (name, shape) in tensor_layout(&config()) {
            let v = store.take(&name, &shape).unwrap();
            if name == Y_MEAN {
                y_mean = v.chunks(2).map(|p| [p[0] as f64, p[1] as f64]).collect();
            } else {
                tensors.push((name, shape, v));
            }
        }
        Fixture {
            dir,
            model_bytes,
            model,
            tensors,
            y_mean,
        }
    }

    fn model(&self) -> Model {
        Model::from_bytes(&self.model_bytes).unwrap()
    }

    /// Write tensors as a state dict of `dtype` (F64, F32, F16).
    fn state_dict(
        &self,
        name: &str,
        tensors: &[(String, Vec<usize>, Vec<f32>)],
        dtype: Dtype,
    ) -> String {
        let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
            .iter()
            .map(|(n, sh, v)| {
                let b: Vec<u8> = match dtype {
                    Dtype::F64 => v.iter().flat_map(|x| (*x as f64).to_le_bytes()).collect(),
                    Dtype::F32 => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
                    Dtype::F16 => v
                        .iter()
                        .flat_map(|x| f32_to_f16_bits(*x).to_le_bytes())
                        .collect(),
                    _ => unreachable!(),
                };
                (n.clone(), sh.clone(), b)
            })
            .collect();
        let views: Vec<(String, TensorView<'_>)> = bytes
            .iter()
            .map(|(n, sh, b)| (n.clone(), TensorView::new(dtype, sh.clone(), b).unwrap()))
            .collect();
        let out = safetensors::serialize(views, None).unwrap();
        let p = self.dir.join(name);
        std::fs::write(&p, out).unwrap();
        s(&p)
    }

    fn params(&self) -> Value {
        let c = config();
        json!({
            "modes": c.modes,
            "encoder_size": c.encoder_size,
            "decoder_size": c.decoder_size,
            "hist_len_orig_hz": (c.hist_steps - 1) * SUBSAMPLING,
            "fut_len_orig_hz": c.fut_steps * SUBSAMPLING,
            "subsampling": SUBSAMPLING,
            "dyn_embedding_size": c.dyn_embedding_size,
            "input_embedding_size": c.input_embedding_size,
            "nbr_atten_embedding_size": c.nbr_atten_embedding_size,
            "dec_nbr_enc_size": c.dec_nbr_enc_size,
            "use_gru": true,
            "bi_direc": true,
            "use_context": false,
            "remove_y_mean": true,
            "y_mean": self.y_mean,
            "use_forcing": 0,
            "lr_init": 0.001,
            "seed": 1234,
            "nbr_search_depth": 3,
        })
    }

    /// Import `sd` with `params`; returns the output path and the process output.
    fn import(&self, sd: &str, params: &Value, extra: &[&str]) -> (String, Output) {
        let pp = write_json(&self.dir, "params.json", params);
        let out = s(&self.dir.join("imported.safetensors"));
        let mut args = vec!["import", "--state-dict", sd, "--params", &pp, "--out", &out];
        args.extend_from_slice(extra);
        let o = run(&args);
        (out, o)
    }

    /// The f64 state dict imported into a model file.
    fn imported(&self) -> String {
        let sd = self.state_dict("sd.safetensors", &self.tensors, Dtype::F64);
        let (out, o) = self.import(&sd, &self.params(), &["--name", "cli-test"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        out
    }
}

impl Drop for Fixture {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn f32_to_f16_bits(x: f32) -> u16 {
    // Round-toward-zero conversion, good enough for small weights.
    let b = x.to_bits();
    let sign = ((b >> 16) & 0x8000) as u16;
    let exp = ((b >> 23) & 0xff) as i32 - 127 + 15;
    let mant = ((b >> 13) & 0x3ff) as u16;
    if exp <= 0 {
        sign
    } else if exp >= 31 {
        sign | 0x7bff
    } else {
        sign | ((exp as u16) << 10) | mant
    }
}

fn walk(y: f64, v: f64) -> Vec<[f64; 2]> {
    (0..4).map(|t| [t as f64 * v, y + 0.1 * t as f64]).collect()
}

fn future(y: f64, v: f64) -> Path2 {
    (4..9)
        .map(|t| [t as f64 * v, y + 0.05 * t as f64])
        .collect()
}

/// Three agents with mixed integer / string ids.
fn scene_json() -> Value {
    json!({"agents": [
        {"id": 7, "history": walk(0.0, 1.0)},
        {"id": "car", "history": walk(3.0, 1.2), "heading": 0.1},
        {"id": 12, "history": walk(-4.0, 0.8)},
    ]})
}

fn scene() -> Scene {
    Scene::new(vec![
        Agent::new(&walk(0.0, 1.0)),
        Agent::new(&walk(3.0, 1.2)).with_heading(0.1),
        Agent::new(&walk(-4.0, 0.8)),
    ])
}

fn futures() -> Vec<Path2> {
    vec![future(0.0, 1.0), future(3.0, 1.2), future(-4.0, 0.8)]
}

fn futures_json() -> Value {
    let f = futures();
    json!({"futures": {"7": f[0], "car": f[1], "12": f[2]}})
}

fn nums(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(nums).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap()],
        other => panic!("not numeric: {other}"),
    }
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Compare a PRED.json document against an in-process prediction.
fn check_prediction(doc: &Value, model: &Model, pred: &mfp_core::Prediction) {
    let agents = doc["agents"].as_array().unwrap();
    assert_eq!(agents.len(), pred.n_agents());
    assert_eq!(doc["model"]["hash"], model.hash());
    for (n, a) in agents.iter().enumerate() {
        let probs: Vec<f64> = (0..model.modes()).map(|k| pred.mode_prob(n, k)).collect();
        assert!(max_diff(&nums(&a["mode_probs"]), &probs) <= 1e-12);
        let modes = a["modes"].as_array().unwrap();
        assert_eq!(modes.len(), model.modes());
        for (k, m) in modes.iter().enumerate() {
            let mut mean = Vec::new();
            let mut cov = Vec::new();
            for t in 0..model.fut_steps() {
                let mu = pred.mean(n, k, t);
                let c = pred.cov(n, k, t);
                mean.extend([mu.x, mu.y]);
                cov.extend([c[(0, 0)], c[(0, 1)], c[(1, 1)]]);
            }
            assert!(max_diff(&nums(&m["mean"]), &mean) <= 1e-9);
            assert!(max_diff(&nums(&m["cov"]), &cov) <= 1e-9);
        }
    }
}

#[test]
fn import_f64_state_dict_then_predict_matches_in_process() {
    let fx = Fixture::new("predict");
    let imported = fx.imported();
    let model = fx.model();
    // Same tensors, same config: the import reproduces the model file byte for byte.
    let reloaded = Model::load(&imported).unwrap();
    assert_eq!(reloaded.hash(), model.hash());
    assert_eq!(reloaded.config(), model.config());

    let sp = write_json(&fx.dir, "scene.json", &scene_json());
    for (flag, rollout) in [
        ("interactive", Rollout::Interactive),
        ("independent", Rollout::Independent),
    ] {
        let out = run(&[
            "predict",
            "--model",
            &imported,
            "--scene",
            &sp,
            "--rollout",
            flag,
        ]);
        let doc = stdout_json(&out);
        assert_eq!(doc["rollout"], flag);
        assert_eq!(doc["model"]["name"], "cli-test");
        let ids: Vec<&Value> = doc["agents"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| &a["id"])
            .collect();
        assert_eq!(ids, [&json!(7), &json!("car"), &json!(12)]);
        let pred = model.predict(&scene(), rollout).unwrap();
        check_prediction(&doc, &model, &pred);
    }
}

#[test]
fn predict_writes_out_file_and_honours_neighbor_map() {
    let fx = Fixture::new("neighbors");
    let model = fx.model();
    let mut sj = scene_json();
    sj["neighbors"] = json!({"7": ["car"], "car": [7, 12]});
    let sp = write_json(&fx.dir, "scene.json", &sj);
    let op = s(&fx.dir.join("pred.json"));
    let out = run(&[
        "predict", "--model", &fx.model, "--scene", &sp, "--out", &op,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.stdout.is_empty());
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&op).unwrap()).unwrap();
    // Agent 12 is absent from the map: no neighbours.
    let sc = scene().with_neighbors(vec![vec![1], vec![0, 2], vec![]]);
    let pred = model.predict(&sc, Rollout::Interactive).unwrap();
    check_prediction(&doc, &model, &pred);
}

#[test]
fn predict_given_is_the_hypothetical_rollout() {
    let fx = Fixture::new("given");
    let model = fx.model();
    let sp = write_json(&fx.dir, "scene.json", &scene_json());
    let plan = future(3.0, 2.0);
    let gp = write_json(&fx.dir, "given.json", &json!({"futures": {"car": plan}}));
    let doc = stdout_json(&run(&[
        "predict", "--model", &fx.model, "--scene", &sp, "--given", &gp,
    ]));
    let pred = model
        .predict(&scene(), Rollout::Hypothetical(&[(1, plan.clone())]))
        .unwrap();
    check_prediction(&doc, &model, &pred);
    assert_eq!(doc["given"], json!(["car"]));
    assert_eq!(doc["agents"][1]["fixed"], true);
    assert_eq!(nums(&doc["agents"][1]["modes"][0]["mean"]), plan.concat());

    let out = run(&[
        "predict",
        "--model",
        &fx.model,
        "--scene",
        &sp,
        "--given",
        &gp,
        "--rollout",
        "independent",
    ]);
    assert_fails(&out, &["--given", "interactive"]);
}

#[test]
fn loglik_matches_in_process() {
    let fx = Fixture::new("loglik");
    let imported = fx.imported();
    let model = fx.model();
    let sp = write_json(&fx.dir, "scene.json", &scene_json());
    let fp = write_json(&fx.dir, "fut.json", &futures_json());
    let doc = stdout_json(&run(&[
        "loglik",
        "--model",
        &imported,
        "--scene",
        &sp,
        "--futures",
        &fp,
    ]));
    let lik = model.log_likelihood(&scene(), &futures()).unwrap();
    let (t_n, k_n) = (model.fut_steps(), model.modes());
    for (n, a) in doc["agents"].as_array().unwrap().iter().enumerate() {
        assert!((a["trajectory_loglik"].as_f64().unwrap() - lik.trajectory[n]).abs() <= 1e-9);
        let m = nums(&a["marginal_log_density"]);
        assert!(max_diff(&m, &lik.marginal[n * t_n..(n + 1) * t_n]) <= 1e-9);
        let p = nums(&a["mode_posterior"]);
        assert!(max_diff(&p, &lik.posterior[n * k_n..(n + 1) * k_n]) <= 1e-12);
    }

    // Conditional (paper Eq. 6): agent 12's plan given, its entries null; the futures file may
    // omit the given agent.
    let plan = future(-4.0, 1.5);
    let gp = write_json(&fx.dir, "given.json", &json!({"futures": {"12": plan}}));
    let f = futures();
    let fp2 = write_json(
        &fx.dir,
        "fut2.json",
        &json!({"futures": {"7": f[0], "car": f[1]}}),
    );
    let doc = stdout_json(&run(&[
        "loglik",
        "--model",
        &imported,
        "--scene",
        &sp,
        "--futures",
        &fp2,
        "--given",
        &gp,
    ]));
    let mut all = f.clone();
    all[2] = plan.clone();
    let lik = model
        .conditional_log_likelihood(&scene(), &[(2, plan)], &all)
        .unwrap();
    let agents = doc["agents"].as_array().unwrap();
    for (a, want) in agents.iter().zip(&lik.trajectory).take(2) {
        assert!((a["trajectory_loglik"].as_f64().unwrap() - want).abs() <= 1e-9);
    }
    assert!(agents[2]["trajectory_loglik"].is_null());
    assert!(agents[2]["marginal_log_density"].is_null());
    assert!(agents[2]["mode_posterior"].is_null());
}

#[test]
fn info_prints_config_parameters_and_hash() {
    let fx = Fixture::new("info");
    let model = fx.model();
    let doc = stdout_json(&run(&["info", "--model", &fx.model]));
    assert_eq!(doc["hash"], model.hash());
    assert_eq!(doc["config"]["hist_steps"], 4);
    let count: usize = fx
        .tensors
        .iter()
        .map(|(_, sh, _)| sh.iter().product::<usize>())
        .sum();
    assert_eq!(doc["parameters"], count);
}

#[test]
fn import_accepts_f16_and_warns_on_unknown_keys() {
    let fx = Fixture::new("f16");
    let sd = fx.state_dict("sd16.safetensors", &fx.tensors, Dtype::F16);
    let mut params = fx.params();
    params["frobnicate"] = json!(3);
    params["name"] = json!("from-params");
    let (out, o) = fx.import(&sd, &params, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning") && err.contains("frobnicate"),
        "{err}"
    );
    assert!(
        !err.contains("lr_init") && !err.contains("use_forcing"),
        "{err}"
    );
    let m = Model::load(&out).unwrap();
    assert_eq!(m.name(), "from-params");
}

#[test]
fn import_refuses_lstm_and_context() {
    let fx = Fixture::new("refuse");
    let sd = fx.state_dict("sd.safetensors", &fx.tensors, Dtype::F64);
    let mut p = fx.params();
    p["use_gru"] = json!(false);
    p["frobnicate"] = json!(1); // a warning must not add a second line to a failure
    let (out, o) = fx.import(&sd, &p, &[]);
    assert_fails(&o, &["params.json", "use_gru", "LSTM"]);
    assert!(!Path::new(&out).exists());
    // use_context is accepted, and then the context network's tensors are required.
    let mut p = fx.params();
    p["use_context"] = json!(true);
    assert_fails(
        &fx.import(&sd, &p, &[]).1,
        &["sd.safetensors", "`context_conv.weight`", "missing"],
    );
}

#[test]
fn import_names_missing_and_misshapen_tensors() {
    let fx = Fixture::new("tensors");
    let missing: Vec<_> = fx
        .tensors
        .iter()
        .filter(|t| t.0 != "op.1.bias")
        .cloned()
        .collect();
    let sd = fx.state_dict("missing.safetensors", &missing, Dtype::F64);
    let (out, o) = fx.import(&sd, &fx.params(), &[]);
    assert_fails(&o, &["missing.safetensors", "`op.1.bias`", "missing"]);
    assert!(!Path::new(&out).exists());

    let mut bad = fx.tensors.clone();
    let t = bad.iter_mut().find(|t| t.0 == "dyn_emb.weight").unwrap();
    let (o0, i0) = (t.1[0], t.1[1]);
    t.1 = vec![o0, i0 - 1];
    t.2.truncate(o0 * (i0 - 1));
    let sd = fx.state_dict("shape.safetensors", &bad, Dtype::F64);
    let expected = format!("[{o0}, {i0}]");
    let found = format!("[{o0}, {}]", i0 - 1);
    assert_fails(
        &fx.import(&sd, &fx.params(), &[]).1,
        &["`dyn_emb.weight`", &expected, &found],
    );

    let mut extra = fx.tensors.clone();
    extra.push(("op.3.weight".into(), vec![1], vec![0.0]));
    let sd = fx.state_dict("extra.safetensors", &extra, Dtype::F64);
    assert_fails(
        &fx.import(&sd, &fx.params(), &[]).1,
        &["`op.3.weight`", "not part"],
    );

    let good = fx.state_dict("sd.safetensors", &fx.tensors, Dtype::F64);
    let mut p = fx.params();
    p.as_object_mut().unwrap().remove("y_mean");
    assert_fails(&fx.import(&good, &p, &[]).1, &["y_mean", "remove_y_mean"]);
    let mut p = fx.params();
    p["y_mean"] = json!([[0.0, 0.0]]);
    assert_fails(
        &fx.import(&good, &p, &[]).1,
        &["y_mean", "1 rows", "fut_steps = 5"],
    );
    let mut p = fx.params();
    p.as_object_mut().unwrap().remove("modes");
    assert_fails(&fx.import(&good, &p, &[]).1, &["`modes`", "missing"]);
    let notsd = write(&fx.dir, "x.pth", "PK\u{3}\u{4}garbage");
    assert_fails(
        &fx.import(&notsd, &fx.params(), &[]).1,
        &["x.pth", "safetensors"],
    );
}

/// Run `predict` on a scene given as raw text.
fn predict_text(fx: &Fixture, text: &str) -> Output {
    let sp = write(&fx.dir, "scene.json", text);
    run(&["predict", "--model", &fx.model, "--scene", &sp])
}

fn hist_text() -> String {
    serde_json::to_string(&walk(0.0, 1.0)).unwrap()
}

#[test]
fn bad_scene_numbers_are_named() {
    let fx = Fixture::new("numbers");
    let h = hist_text();
    let with = |bad: &str| {
        format!(
            r#"{{"agents": [{{"id": 7, "history": {h}}}, {{"id": 17, "history": [[0, 1], [1, 1], [2, {bad}], [3, 1]]}}]}}"#
        )
    };
    let e = assert_fails(
        &predict_text(&fx, &with("\"NaN\"")),
        &["scene.json", "agent 1 (id 17)", "string", "NaN"],
    );
    assert!(e.contains("history position 2"), "{e}");
    assert_fails(
        &predict_text(&fx, &with("1e400")),
        &["scene.json", "out of range", "finite"],
    );
    assert_fails(&predict_text(&fx, &with("NaN")), &["scene.json", "NaN"]);
    assert_fails(
        &predict_text(&fx, &with("-Infinity")),
        &["scene.json", "Infinity"],
    );
    assert_fails(
        &predict_text(&fx, &with("null")),
        &["agent 1 (id 17)", "null"],
    );
    let heading = format!(r#"{{"agents": [{{"id": 7, "history": {h}, "heading": "north"}}]}}"#);
    assert_fails(
        &predict_text(&fx, &heading),
        &["agent 0 (id 7)", "heading", "string"],
    );
}

#[test]
fn wrong_history_length_names_agent_and_id() {
    let fx = Fixture::new("histlen");
    let h = hist_text();
    let text = format!(
        r#"{{"agents": [{{"id": 7, "history": {h}}}, {{"id": 1, "history": {h}}}, {{"id": 2, "history": {h}}}, {{"id": 17, "history": [[0, 0], [1, 1]]}}]}}"#
    );
    let e = assert_fails(&predict_text(&fx, &text), &[]);
    assert!(
        e.ends_with(
            "scene.json: agent 3 (id 17): history has 2 positions, the model needs exactly 4\n"
        ),
        "{e}"
    );
}

#[test]
fn bad_ids_are_named() {
    let fx = Fixture::new("ids");
    let h = hist_text();
    let dup =
        format!(r#"{{"agents": [{{"id": 7, "history": {h}}}, {{"id": "7", "history": {h}}}]}}"#);
    assert_fails(
        &predict_text(&fx, &dup),
        &["agent 1", "7", "already used by agent 0"],
    );
    let nbr = format!(r#"{{"agents": [{{"id": 7, "history": {h}}}], "neighbors": {{"8": []}}}}"#);
    assert_fails(
        &predict_text(&fx, &nbr),
        &["neighbors", "unknown agent id", "8"],
    );
    let nbr2 = format!(
        r#"{{"agents": [{{"id": 7, "history": {h}}}, {{"id": 9, "history": {h}}}], "neighbors": {{"7": [9, 99]}}}}"#
    );
    assert_fails(
        &predict_text(&fx, &nbr2),
        &["neighbors of agent 0 (id 7)", "unknown agent id 99"],
    );
    let selfn =
        format!(r#"{{"agents": [{{"id": 7, "history": {h}}}], "neighbors": {{"7": [7]}}}}"#);
    assert_fails(&predict_text(&fx, &selfn), &["id 7", "own neighbour"]);
    let noid = format!(r#"{{"agents": [{{"history": {h}}}]}}"#);
    assert_fails(&predict_text(&fx, &noid), &["agent 0", "no `id`"]);
    let floatid = format!(r#"{{"agents": [{{"id": 1.5, "history": {h}}}]}}"#);
    assert_fails(&predict_text(&fx, &floatid), &["agent 0", "not an integer"]);
    let typo = format!(r#"{{"agents": [{{"id": 7, "history": {h}}}], "neighbours": {{}}}}"#);
    assert_fails(&predict_text(&fx, &typo), &["unknown key `neighbours`"]);
}

#[test]
fn empty_missing_and_invalid_inputs() {
    let fx = Fixture::new("files");
    assert_fails(
        &predict_text(&fx, r#"{"agents": []}"#),
        &["scene.json", "no agents"],
    );
    assert_fails(
        &predict_text(&fx, r#"{"agents": [ {"id": 1,"#),
        &["scene.json", "invalid JSON"],
    );
    let sp = write_json(&fx.dir, "ok.json", &scene_json());
    let nofile = s(&fx.dir.join("nope.json"));
    assert_fails(
        &run(&["predict", "--model", &fx.model, "--scene", &nofile]),
        &["nope.json", "cannot read"],
    );
    let nomodel = s(&fx.dir.join("nope.safetensors"));
    assert_fails(
        &run(&["predict", "--model", &nomodel, "--scene", &sp]),
        &["nope.safetensors", "cannot read"],
    );
    let junk = write(&fx.dir, "junk.safetensors", "not a model");
    assert_fails(
        &run(&["info", "--model", &junk]),
        &["junk.safetensors", "safetensors"],
    );
    // Usage errors are one line too.
    assert_fails(&run(&["predict", "--model", &fx.model]), &["--scene"]);
    assert_fails(
        &run(&[
            "predict",
            "--model",
            &fx.model,
            "--scene",
            &sp,
            "--rollout",
            "teacher",
        ]),
        &["teacher"],
    );
}

#[test]
fn bad_futures_are_named() {
    let fx = Fixture::new("futures");
    let sp = write_json(&fx.dir, "scene.json", &scene_json());
    let loglik = |fut: &Value| {
        let fp = write_json(&fx.dir, "fut.json", fut);
        run(&[
            "loglik",
            "--model",
            &fx.model,
            "--scene",
            &sp,
            "--futures",
            &fp,
        ])
    };
    let f = futures();
    let short = json!({"futures": {"7": f[0], "car": &f[1][..3], "12": f[2]}});
    assert_fails(
        &loglik(&short),
        &[
            "fut.json",
            "agent 1 (id \"car\")",
            "3 positions",
            "exactly 5",
        ],
    );
    let missing = json!({"futures": {"7": f[0], "car": f[1]}});
    assert_fails(
        &loglik(&missing),
        &["fut.json", "agent 2 (id 12)", "no future"],
    );
    let unknown = json!({"futures": {"7": f[0], "car": f[1], "12": f[2], "99": f[2]}});
    assert_fails(&loglik(&unknown), &["fut.json", "unknown agent id", "99"]);
    let mut bad = futures_json();
    bad["futures"]["12"][4][1] = json!("inf");
    assert_fails(
        &loglik(&bad),
        &["agent 2 (id 12)", "future position 4 y", "string"],
    );
    let text = write(&fx.dir, "fut.json", r#"{"futures": {"7": [[1e999, 0]]}}"#);
    assert_fails(
        &run(&[
            "loglik",
            "--model",
            &fx.model,
            "--scene",
            &sp,
            "--futures",
            &text,
        ]),
        &["fut.json", "out of range"],
    );
    // A plan of the wrong length in --given.
    let gp = write_json(
        &fx.dir,
        "given.json",
        &json!({"futures": {"car": &f[1][..2]}}),
    );
    assert_fails(
        &run(&[
            "predict", "--model", &fx.model, "--scene", &sp, "--given", &gp,
        ]),
        &["given.json", "agent 1 (id \"car\")", "2 positions"],
    );
}

#[test]
fn import_strips_dataparallel_prefix() {
    let fx = Fixture::new("module");
    let prefixed: Vec<_> = fx
        .tensors
        .iter()
        .map(|(n, sh, v)| (format!("module.{n}"), sh.clone(), v.clone()))
        .collect();
    let sd = fx.state_dict("dp.safetensors", &prefixed, Dtype::F32);
    let (out, o) = fx.import(&sd, &fx.params(), &["--name", "cli-test"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(Model::load(&out).unwrap().hash(), fx.model().hash());
}

#[test]
fn import_takes_the_prior_and_info_shows_it() {
    let fx = Fixture::new("prior");
    let sd = fx.state_dict("sd.safetensors", &fx.tensors, Dtype::F32);
    // Without a prior: info says so, the file's config does not mention it.
    let (out, o) = fx.import(&sd, &fx.params(), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = stdout_json(&run(&["info", "--model", &out]));
    assert_eq!(doc["prior"], "none");
    assert!(doc.get("prior_fit_steps").is_none() && doc["config"].get("prior").is_none());
    // With one: both fields in the file, and in info.
    let mut p = fx.params();
    p["prior"] = json!("constant_velocity");
    p["prior_fit_steps"] = json!(3);
    let (out, o) = fx.import(&sd, &p, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = stdout_json(&run(&["info", "--model", &out]));
    assert_eq!(
        (&doc["prior"], &doc["prior_fit_steps"]),
        (&json!("constant_velocity"), &json!(3))
    );
    assert_eq!(doc["config"]["prior_fit_steps"], 3);
    assert!(doc.get("prior_turn_steps").is_none() && doc.get("prior_turn_decay").is_none());
    let model = Model::load(&out).unwrap();
    assert_eq!(model.config().prior_fit_steps(), 3);
    // The turn-rate prior adds its steps (1..=hist_steps - 2), in the file and in info.
    let mut ctr = p.clone();
    ctr["prior"] = json!("constant_turn_rate");
    ctr["prior_turn_steps"] = json!(2);
    let (out, o) = fx.import(&sd, &ctr, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = stdout_json(&run(&["info", "--model", &out]));
    assert_eq!(
        (
            &doc["prior"],
            &doc["prior_fit_steps"],
            &doc["prior_turn_steps"]
        ),
        (&json!("constant_turn_rate"), &json!(3), &json!(2))
    );
    assert_eq!(doc["config"]["prior_turn_steps"], 2);
    // Its decay: 1 in info, not in the file; a decaying rate in both; outside 0..=1 refused.
    assert!(doc["prior_turn_decay"] == 1.0 && doc["config"].get("prior_turn_decay").is_none());
    ctr["prior_turn_decay"] = json!(0.9);
    let (out, o) = fx.import(&sd, &ctr, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = stdout_json(&run(&["info", "--model", &out]));
    assert!(doc["prior_turn_decay"] == 0.9 && doc["config"]["prior_turn_decay"] == 0.9);
    ctr["prior_turn_decay"] = json!(1.5);
    assert_fails(
        &fx.import(&sd, &ctr, &[]).1,
        &["prior_turn_decay = 1.5 is outside 0..=1"],
    );
    ctr["prior_turn_decay"] = json!(1.0);
    ctr["prior_turn_steps"] = json!(3);
    assert_fails(
        &fx.import(&sd, &ctr, &[]).1,
        &["prior_turn_steps = 3", "hist_steps - 2 (= 2)"],
    );
    // The fit must lie in 2..=hist_steps (4 here); an unknown prior is named.
    p["prior_fit_steps"] = json!(5);
    assert_fails(
        &fx.import(&sd, &p, &[]).1,
        &["prior_fit_steps = 5", "hist_steps (= 4)"],
    );
    p["prior"] = json!("constant_acceleration");
    assert_fails(
        &fx.import(&sd, &p, &[]).1,
        &["`prior`", "constant_velocity"],
    );
}

#[test]
fn import_takes_displacement_inputs_and_info_shows_them() {
    let fx = Fixture::new("disp");
    let sd = fx.state_dict("sd.safetensors", &fx.tensors, Dtype::F32);
    // Position inputs (default): info says so, the file's config does not mention them.
    let (out, o) = fx.import(&sd, &fx.params(), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = stdout_json(&run(&["info", "--model", &out]));
    assert_eq!(doc["history_input"], "position");
    assert!(doc.get("displacement_mean").is_none() && doc["config"].get("history_input").is_none());
    // Displacement inputs: the three fields in the file and in info.
    let mut p = fx.params();
    p["history_input"] = json!("displacement");
    p["displacement_mean"] = json!([0.25, -0.5]);
    p["displacement_std"] = json!([0.125, 2.0]);
    let (out, o) = fx.import(&sd, &p, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = stdout_json(&run(&["info", "--model", &out]));
    assert_eq!(doc["history_input"], "displacement");
    assert_eq!(
        (&doc["displacement_mean"], &doc["displacement_std"]),
        (&json!([0.25, -0.5]), &json!([0.125, 2.0]))
    );
    assert_eq!(doc["config"]["displacement_std"], json!([0.125, 2.0]));
    let model = Model::load(&out).unwrap();
    assert_eq!(
        model.config().encoder_steps(),
        model.config().hist_steps - 1
    );
    // A non-positive std and an unknown input kind are named.
    p["displacement_std"] = json!([0.0, 1.0]);
    assert_fails(&fx.import(&sd, &p, &[]).1, &["displacement_std"]);
    p["history_input"] = json!("velocity");
    assert_fails(
        &fx.import(&sd, &p, &[]).1,
        &["`history_input`", "displacement"],
    );
}

#[test]
fn import_takes_a_time_correlation_and_info_shows_it() {
    let fx = Fixture::new("tcorr");
    let sd = fx.state_dict("sd.safetensors", &fx.tensors, Dtype::F32);
    let (out, o) = fx.import(&sd, &fx.params(), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = stdout_json(&run(&["info", "--model", &out]));
    assert_eq!(doc["correlated_steps"], false);
    assert!(doc["config"].get("time_correlation").is_none());
    let t = Model::load(&out).unwrap().fut_steps();
    let r: Vec<Vec<f64>> = (0..t)
        .map(|i| {
            (0..t)
                .map(|j| 0.9f64.powi((i as i32 - j as i32).abs()))
                .collect()
        })
        .collect();
    let mut p = fx.params();
    p["time_correlation"] = json!(r);
    let (out, o) = fx.import(&sd, &p, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = stdout_json(&run(&["info", "--model", &out]));
    assert_eq!(doc["correlated_steps"], true);
    assert_eq!(doc["config"]["time_correlation"], json!(r));
    // The wrong size is named.
    p["time_correlation"] = json!([[1.0]]);
    assert_fails(&fx.import(&sd, &p, &[]).1, &["time_correlation", "must be"]);
}
