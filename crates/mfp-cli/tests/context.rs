//! `use_context` through the binary: importing a state dict with the context network, `context`
//! PNGs in SCENE.json against the in-process prediction, one-line refusals, and `rasterize`.

use std::path::Path;
use std::process::{Command, Output};

use mfp_core::weights::{tensor_layout, TensorStore};
use mfp_core::{Agent, ContextImage, Model, ModelConfig, Rollout, Scene};
use safetensors::tensor::TensorView;
use safetensors::Dtype;
use serde_json::{json, Value};

const BIN: &str = env!("CARGO_BIN_EXE_mfp-cli");
const H: usize = 100;
const W: usize = 30;

mod common;
use common::{s, tmp_dir};

fn config() -> ModelConfig {
    let mut c = common::small_config("ctx-test", 2, 4, 5, 0.2);
    c.use_context = true;
    c.context_height = H;
    c.context_width = W;
    c
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn fails_with(o: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "unexpected success: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in {err}");
    }
}

fn rgb(seed: usize, h: usize, w: usize) -> Vec<u8> {
    (0..h * w * 3)
        .map(|i| ((i * 7 + seed * 131) % 256) as u8)
        .collect()
}

fn write_png(path: &Path, h: usize, w: usize, data: &[u8]) {
    let f = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(f), w as u32, h as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(data).unwrap();
}

fn history(y: f64) -> Vec<[f64; 2]> {
    (0..4).map(|t| [t as f64 * 2.0, y]).collect()
}

#[test]
fn import_predict_with_pngs_and_rasterize() {
    let dir = tmp_dir("all");
    let c = config();
    let bytes = mfp_core::model::random_model_bytes(&c, 11).unwrap();
    let model = Model::from_bytes(&bytes).unwrap();

    // A reference-layout state dict (no mfp.config) with the context tensors, and PARAMS.json.
    let store = TensorStore::new(&bytes).unwrap();
    let mut y_mean = Vec::new();
    let mut raw: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for (name, shape) in tensor_layout(&c) {
        let v = store.take(&name, &shape).unwrap();
        if name == "y_mean" {
            y_mean = v
                .chunks(2)
                .map(|p| [p[0] as f64, p[1] as f64])
                .collect::<Vec<_>>();
        } else {
            raw.push((
                name,
                shape,
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ));
        }
    }
    assert!(raw.iter().any(|t| t.0 == "context_fc.weight"));
    let views: Vec<(String, TensorView<'_>)> = raw
        .iter()
        .map(|(n, sh, b)| {
            (
                n.clone(),
                TensorView::new(Dtype::F32, sh.clone(), b).unwrap(),
            )
        })
        .collect();
    let sd = dir.join("sd.safetensors");
    std::fs::write(&sd, safetensors::serialize(views, None).unwrap()).unwrap();
    let params = json!({
        "modes": 2, "encoder_size": 12, "decoder_size": 16, "hist_len_orig_hz": 6,
        "fut_len_orig_hz": 10, "subsampling": 2, "dyn_embedding_size": 8,
        "input_embedding_size": 8, "nbr_atten_embedding_size": 10, "dec_nbr_enc_size": 4,
        "use_gru": true, "bi_direc": true, "use_context": true,
        "context_height": H, "context_width": W, "y_mean": y_mean,
    });
    let pp = dir.join("params.json");
    std::fs::write(&pp, params.to_string()).unwrap();
    let imported = s(&dir.join("imported.safetensors"));
    let o = run(&[
        "import",
        "--state-dict",
        &s(&sd),
        "--params",
        &s(&pp),
        "--out",
        &imported,
        "--name",
        "ctx-test",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let back = Model::load(&imported).unwrap();
    assert!(back.config().use_context);
    assert_eq!(
        (back.config().context_height, back.config().context_width),
        (H, W)
    );

    // SCENE.json with `context` PNGs (paths relative to the scene file) vs in process.
    std::fs::create_dir_all(dir.join("crops")).unwrap();
    for a in 0..2 {
        write_png(&dir.join(format!("crops/c{a}.png")), H, W, &rgb(a, H, W));
    }
    let scene_json = |ctx1: &str| {
        json!({"agents": [
            {"id": "a", "history": history(0.0), "context": "crops/c0.png"},
            {"id": "b", "history": history(3.5), "context": ctx1},
        ]})
    };
    let sp = dir.join("scene.json");
    std::fs::write(&sp, scene_json("crops/c1.png").to_string()).unwrap();
    let o = run(&["predict", "--model", &imported, "--scene", &s(&sp)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    let scene = Scene::new(vec![Agent::new(&history(0.0)), Agent::new(&history(3.5))])
        .with_contexts(
            (0..2)
                .map(|a| ContextImage::from_rgb8(H, W, &rgb(a, H, W)).unwrap())
                .collect(),
        );
    let pred = model.predict(&scene, Rollout::Interactive).unwrap();
    let want = common::prediction_means(&pred);
    let got = common::json_means(&doc);
    assert_eq!(got.len(), want.len());
    let d = got
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(d < 1e-9, "CLI vs in-process: {d}");

    // Wrong size: one line naming the PNG and both sizes.
    write_png(&dir.join("crops/small.png"), H - 2, W, &rgb(0, H - 2, W));
    std::fs::write(&sp, scene_json("crops/small.png").to_string()).unwrap();
    let o = run(&["predict", "--model", &imported, "--scene", &s(&sp)]);
    fails_with(&o, &["small.png", "id \"b\"", "30 x 98", "30 x 100"]);
    // Missing context for a context model.
    let no_ctx = json!({"agents": [{"id": 1, "history": history(0.0)}]});
    std::fs::write(&sp, no_ctx.to_string()).unwrap();
    let o = run(&["predict", "--model", &imported, "--scene", &s(&sp)]);
    fails_with(&o, &["scene.json", "agent 0 (id 1)", "no `context`"]);
    // A model without context refuses scenes that carry crops.
    let mut plain = config();
    plain.use_context = false;
    let plain_path = dir.join("plain.safetensors");
    std::fs::write(
        &plain_path,
        mfp_core::model::random_model_bytes(&plain, 1).unwrap(),
    )
    .unwrap();
    std::fs::write(&sp, scene_json("crops/c1.png").to_string()).unwrap();
    let o = run(&["predict", "--model", &s(&plain_path), "--scene", &s(&sp)]);
    fails_with(&o, &["agent 0 (id \"a\")", "no raster context"]);

    // rasterize: crops at the model's size and a scene that points at them, ready to predict.
    let lanes = dir.join("lanes.json");
    std::fs::write(
        &lanes,
        json!({"lanes": [[[-1.85, -50.0], [-1.85, 50.0]]]}).to_string(),
    )
    .unwrap();
    let out_dir = dir.join("raster");
    std::fs::write(&sp, scene_json("crops/c1.png").to_string()).unwrap();
    let o = run(&[
        "rasterize",
        "--scene",
        &s(&sp),
        "--model",
        &imported,
        "--lanes",
        &s(&lanes),
        "--out-dir",
        &s(&out_dir),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let written: Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("scene.json")).unwrap())
            .unwrap();
    assert_eq!(written["agents"][1]["context"], "crop_1.png");
    let o = run(&[
        "predict",
        "--model",
        &imported,
        "--scene",
        &s(&out_dir.join("scene.json")),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = run(&[
        "rasterize",
        "--scene",
        &s(&sp),
        "--model",
        &s(&plain_path),
        "--out-dir",
        &s(&out_dir),
    ]);
    fails_with(&o, &["no raster context"]);
    let o = run(&[
        "rasterize",
        "--scene",
        &s(&sp),
        "--occupancy",
        &s(&dir.join("crops/c0.png")),
        "--out-dir",
        &s(&out_dir),
    ]);
    fails_with(&o, &["--map-origin"]);
    let _ = std::fs::remove_dir_all(&dir);
}
