//! Hostile model files and numeric edge cases (issue 7). `model_file.rs` covers truncation,
//! garbage, a u64::MAX header length, missing/bad config, missing/extra/misshaped tensors, NaN
//! weights and integer dtypes; this file adds what it does not, plus the regressions of the
//! fuzz targets in `fuzz/` (inputs under `fuzz/regressions/`).

use mfp_core::gaussian::LocalGaussian;
use mfp_core::model::random_model_bytes;
use mfp_core::weights::CONFIG_KEY;
use mfp_core::{
    Agent, MfpError, Model, ModelConfig, NeighborPolicy, PointOfView, Rollout, Scene,
    SigmaConvention,
};
use nalgebra::Vector2;
use serde_json::{json, Value};

fn tiny(modes: usize, pov: PointOfView) -> ModelConfig {
    let mut c = ModelConfig::reference(modes);
    (c.hist_steps, c.fut_steps) = (4, 3);
    (c.encoder_size, c.decoder_size, c.input_embedding_size) = (4, 4, 2);
    (
        c.dyn_embedding_size,
        c.nbr_atten_embedding_size,
        c.dec_nbr_enc_size,
    ) = (2, 3, 2);
    c.point_of_view = pov;
    c
}

fn tiny_bytes() -> Vec<u8> {
    random_model_bytes(&tiny(2, PointOfView::Translate), 3).unwrap()
}

/// Split a safetensors file into its JSON header and its data buffer.
fn split(bytes: &[u8]) -> (serde_json::Map<String, Value>, Vec<u8>) {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    (header.as_object().unwrap().clone(), bytes[8 + n..].to_vec())
}

fn join(header: &serde_json::Map<String, Value>, data: &[u8]) -> Vec<u8> {
    let mut h = serde_json::to_vec(header).unwrap();
    while !h.len().is_multiple_of(8) {
        h.push(b' ');
    }
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend(h);
    out.extend(data);
    out
}

fn edit_header(bytes: &[u8], f: impl FnOnce(&mut serde_json::Map<String, Value>)) -> Vec<u8> {
    let (mut h, d) = split(bytes);
    f(&mut h);
    join(&h, &d)
}

fn config_json(h: &serde_json::Map<String, Value>) -> Value {
    serde_json::from_str(h["__metadata__"][CONFIG_KEY].as_str().unwrap()).unwrap()
}

fn set_config(h: &mut serde_json::Map<String, Value>, cfg: &Value) {
    h["__metadata__"][CONFIG_KEY] = Value::String(cfg.to_string());
}

fn err(bytes: &[u8]) -> MfpError {
    Model::from_bytes(bytes).expect_err("must be refused")
}

#[test]
fn the_split_and_join_helpers_round_trip() {
    let b = tiny_bytes();
    Model::from_bytes(&edit_header(&b, |_| {})).unwrap();
}

#[test]
fn headers_claiming_huge_sizes_are_refused_without_allocating() {
    let b = tiny_bytes();
    // A tensor whose shape claims 2^62 elements (its data_offsets unchanged).
    let huge_shape = edit_header(&b, |h| {
        h["ip_emb.weight"]["shape"] = json!([1u64 << 31, 1u64 << 31]);
    });
    assert!(matches!(err(&huge_shape), MfpError::Format(_)));
    // Shape and offsets agree but point far beyond the end of the file.
    let past_end = edit_header(&b, |h| {
        h["ip_emb.weight"]["shape"] = json!([1u64 << 20, 1u64 << 20]);
        let start = h["ip_emb.weight"]["data_offsets"][0].as_u64().unwrap();
        h["ip_emb.weight"]["data_offsets"] = json!([start, start + (4u64 << 40)]);
    });
    assert!(matches!(err(&past_end), MfpError::Format(_)));
    // Offsets near u64::MAX (overflow when added).
    let overflow = edit_header(&b, |h| {
        h["ip_emb.weight"]["data_offsets"] = json!([u64::MAX - 3, u64::MAX]);
    });
    assert!(matches!(err(&overflow), MfpError::Format(_)));
    // A header length far beyond the file but below u64::MAX.
    let mut long = b.clone();
    long[..8].copy_from_slice(&(1u64 << 40).to_le_bytes());
    assert!(matches!(err(&long), MfpError::Format(_)));
    // A header length pointing inside the data (the JSON is cut).
    let mut cut = b.clone();
    cut[..8].copy_from_slice(&16u64.to_le_bytes());
    assert!(matches!(err(&cut), MfpError::Format(_)));
}

#[test]
fn overlapping_and_gapped_offsets_are_refused() {
    let b = tiny_bytes();
    let (h, _) = split(&b);
    let (a, z) = ("ip_emb.weight", "ip_emb.bias");
    let (oa, oz) = (h[a]["data_offsets"].clone(), h[z]["data_offsets"].clone());
    // Two tensors on the same bytes (the bias's shape made to fit the weight's bytes).
    let overlap = edit_header(&b, |h| {
        h[z]["data_offsets"] = oa.clone();
        h[z]["shape"] = h[a]["shape"].clone();
    });
    assert!(matches!(err(&overlap), MfpError::Format(_)), "{overlap:?}");
    // Shifting one tensor by 4 bytes leaves a gap and an overlap.
    let shifted = edit_header(&b, |h| {
        let s = oz[0].as_u64().unwrap() + 4;
        let e = oz[1].as_u64().unwrap() + 4;
        h[z]["data_offsets"] = json!([s, e]);
    });
    assert!(matches!(err(&shifted), MfpError::Format(_)));
}

#[test]
fn absurd_configs_are_refused_before_any_tensor_is_read() {
    let b = tiny_bytes();
    let (h, _) = split(&b);
    let base = config_json(&h);
    for (field, v) in [
        ("encoder_size", json!(1u64 << 40)),
        ("decoder_size", json!(0)),
        ("hist_steps", json!(u64::MAX)),
        ("fut_steps", json!(1_000_000)),
        ("modes", json!(100_000)),
        ("num_slots", json!(1u64 << 33)),
        ("decoder_layers", json!(1000)),
        ("dt", json!(-0.1)),
        ("rbf_scale", json!(0.0)),
        ("context_height", json!(1u64 << 30)),
        ("hist_steps", json!(-1)),
        ("modes", json!(2.5)),
    ] {
        let mut cfg = base.clone();
        cfg[field] = v.clone();
        if field == "context_height" {
            cfg["use_context"] = json!(true);
        }
        let file = edit_header(&b, |h| set_config(h, &cfg));
        let e = err(&file);
        assert!(matches!(e, MfpError::Config(_)), "{field} = {v}: {e}");
        // The config alone is refused: random weights are never generated for it.
        if let Ok(c) = serde_json::from_value::<ModelConfig>(cfg) {
            assert!(random_model_bytes(&c, 0).is_err(), "{field}");
        }
    }
    // Every field at its bound is accepted by validation, and the loader then refuses a file
    // that does not carry the implied tensors (no allocation beyond the file's own bytes).
    let mut big = base.clone();
    for f in [
        "encoder_size",
        "decoder_size",
        "input_embedding_size",
        "dyn_embedding_size",
    ] {
        big[f] = json!(4096);
    }
    big["modes"] = json!(64);
    big["decoder_layers"] = json!(8);
    let file = edit_header(&b, |h| set_config(h, &big));
    assert!(
        matches!(err(&file), MfpError::Shape { .. }),
        "{}",
        err(&file)
    );
}

#[test]
fn zero_size_tensors_are_shape_errors() {
    let b = tiny_bytes();
    // ip_emb.bias as shape [0] with empty data: the file is valid safetensors, the model is not.
    let zero = edit_header(&b, |h| {
        let s = h["ip_emb.bias"]["data_offsets"][0].clone();
        h["ip_emb.bias"]["shape"] = json!([0]);
        // Keep the layout contiguous: a zero-length tensor followed by 8 unclaimed bytes is
        // refused by safetensors itself, so also fold the weight's bytes into the next tensor.
        h["ip_emb.bias"]["data_offsets"] = json!([s, s]);
    });
    let e = err(&zero);
    assert!(
        matches!(e, MfpError::Format(_) | MfpError::Shape { .. }),
        "{e}"
    );
    // Rebuilt cleanly with safetensors: zero rows where 2 are expected.
    let st = safetensors::SafeTensors::deserialize(&b).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&b).unwrap();
    let mut views: Vec<(String, safetensors::tensor::TensorView<'_>)> = st
        .tensors()
        .into_iter()
        .filter(|(n, _)| n != "ip_emb.bias")
        .collect();
    views.push((
        "ip_emb.bias".into(),
        safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![0], &[]).unwrap(),
    ));
    let file = safetensors::serialize(views, meta.metadata().clone()).unwrap();
    assert_eq!(
        err(&file),
        MfpError::Shape {
            name: "ip_emb.bias".into(),
            expected: vec![2],
            found: vec![0]
        }
    );
}

#[test]
fn wrong_dtypes_are_named() {
    let b = tiny_bytes();
    for dtype in ["U8", "I64", "BOOL", "F8_E4M3", "U64"] {
        let file = edit_header(&b, |h| {
            // Same byte length for the 8-byte types: shape [2] of F32 is 8 bytes.
            h["ip_emb.bias"]["dtype"] = json!(dtype);
            h["ip_emb.bias"]["shape"] = json!(match dtype {
                "U8" | "BOOL" | "F8_E4M3" => 8,
                "I64" | "U64" => 1,
                _ => 2,
            })
            .as_u64()
            .map(|n| json!([n]))
            .unwrap();
        });
        let e = err(&file);
        assert!(
            matches!(&e, MfpError::Dtype { name, .. } if name == "ip_emb.bias")
                || matches!(&e, MfpError::Shape { name, .. } if name == "ip_emb.bias"),
            "{dtype}: {e}"
        );
        assert!(e.to_string().contains("ip_emb.bias"), "{e}");
    }
    let unknown = edit_header(&b, |h| h["ip_emb.bias"]["dtype"] = json!("F33"));
    assert!(matches!(err(&unknown), MfpError::Format(_)));
}

#[test]
fn config_and_tensors_that_disagree_name_the_tensor() {
    let b = tiny_bytes();
    let (h, _) = split(&b);
    let base = config_json(&h);
    let mut more_modes = base.clone();
    more_modes["modes"] = json!(3);
    let e = err(&edit_header(&b, |h| set_config(h, &more_modes)));
    assert!(
        e.to_string().contains("dec_lstm.2") || e.to_string().contains("op_modes"),
        "{e}"
    );
    let mut fewer_modes = base.clone();
    fewer_modes["modes"] = json!(1);
    let e = err(&edit_header(&b, |h| set_config(h, &fewer_modes)));
    assert!(
        matches!(
            e,
            MfpError::Shape { .. } | MfpError::UnexpectedTensor { .. }
        ),
        "{e}"
    );
    let mut wider = base.clone();
    wider["encoder_size"] = json!(8);
    let e = err(&edit_header(&b, |h| set_config(h, &wider)));
    assert!(matches!(e, MfpError::Shape { .. }), "{e}");
    let mut no_mean = base.clone();
    no_mean["remove_y_mean"] = json!(false);
    assert_eq!(
        err(&edit_header(&b, |h| set_config(h, &no_mean))),
        MfpError::UnexpectedTensor {
            name: "y_mean".into()
        }
    );
    let mut unknown = base;
    unknown["surprise"] = json!(1);
    assert!(matches!(
        err(&edit_header(&b, |h| set_config(h, &unknown))),
        MfpError::Config(_)
    ));
}

#[test]
fn inf_weights_and_f64_overflow_are_refused_naming_the_tensor() {
    let b = tiny_bytes();
    let (h, mut data) = split(&b);
    let s = h["op_modes.bias"]["data_offsets"][0].as_u64().unwrap() as usize;
    data[s + 4..s + 8].copy_from_slice(&f32::NEG_INFINITY.to_le_bytes());
    assert_eq!(
        err(&join(&h, &data)),
        MfpError::NonFiniteWeight {
            name: "op_modes.bias".into(),
            index: 1
        }
    );
    // An f64 tensor that is finite in f64 but overflows f32.
    let st = safetensors::SafeTensors::deserialize(&b).unwrap();
    let (_, meta) = safetensors::SafeTensors::read_metadata(&b).unwrap();
    let big: Vec<u8> = [0.5f64, 1e300]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let mut views: Vec<(String, safetensors::tensor::TensorView<'_>)> = st
        .tensors()
        .into_iter()
        .filter(|(n, _)| n != "op_modes.bias")
        .collect();
    views.push((
        "op_modes.bias".into(),
        safetensors::tensor::TensorView::new(safetensors::Dtype::F64, vec![2], &big).unwrap(),
    ));
    let file = safetensors::serialize(views, meta.metadata().clone()).unwrap();
    assert_eq!(
        err(&file),
        MfpError::NonFiniteWeight {
            name: "op_modes.bias".into(),
            index: 1
        }
    );
}

// ---- numeric edge cases -------------------------------------------------------------------

/// Reference log-density of a bivariate normal, evaluated with the closed form of
/// `(1 − ρ²)⁻¹ q` that has no cancellation: exact enough to judge the library's value.
fn exact_log_density(g: &LocalGaussian, p: Vector2<f64>) -> f64 {
    let u = (p.x - g.mean.x) / g.log_sigma_x.exp();
    let v = (p.y - g.mean.y) / g.log_sigma_y.exp();
    let x = g.rho_raw;
    let a = x.abs();
    let e = (-2.0 * a).exp();
    // cosh²(x) = e^{2a}(1 + e)²/4 and (1 ∓ ρ) cosh²(x) = (1 + e)/2.
    let (d, s) = if x >= 0.0 {
        (u - v, 1.0)
    } else {
        (u + v, -1.0)
    };
    let cosh2 = (2.0 * a).exp() * (1.0 + e) * (1.0 + e) / 4.0;
    let qq = d * d * cosh2 + s * u * v * (1.0 + e);
    let ln_cosh = a + e.ln_1p() - std::f64::consts::LN_2;
    -(2.0 * std::f64::consts::PI).ln() - g.log_sigma_x - g.log_sigma_y + ln_cosh - 0.5 * qq
}

fn gauss(ls: f64, rho_raw: f64) -> LocalGaussian {
    LocalGaussian {
        mean: Vector2::new(0.3, -0.2),
        log_sigma_x: ls,
        log_sigma_y: ls,
        rho_raw,
    }
}

#[test]
fn densities_stay_finite_and_accurate_as_rho_goes_to_one() {
    for rho_raw in [-50.0, -20.0, -5.0, 0.0, 5.0, 20.0, 50.0] {
        let g = gauss(0.0, rho_raw);
        let d: f64 = if rho_raw >= 0.0 { 1.0 } else { -1.0 };
        // On the ridge (u = ±v) the density is large but finite; off it, tiny but finite.
        for p in [
            Vector2::new(1.3, -0.2 + d),
            Vector2::new(0.3, -0.2),
            Vector2::new(1.3, 0.8 - 2.0 * d + 1.0),
        ] {
            let (got, want) = (g.log_density(p), exact_log_density(&g, p));
            assert!(got.is_finite(), "rho_raw {rho_raw}, {p:?}: {got}");
            assert!(
                (got - want).abs() <= 1e-9 * want.abs().max(1.0),
                "rho_raw {rho_raw}, {p:?}: {got} vs {want}"
            );
        }
        assert!(g.covariance().iter().all(|v| v.is_finite()));
        let s = g.sample(&mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1));
        assert!(s.x.is_finite() && s.y.is_finite());
    }
}

#[test]
fn densities_survive_sigma_underflow_and_overflow() {
    for (ls, rho_raw) in [(-80.0, 0.0), (80.0, 0.0), (-80.0, 50.0), (80.0, -50.0)] {
        let g = gauss(ls, rho_raw);
        let at_mean = g.log_density(g.mean);
        assert!(at_mean.is_finite(), "ls {ls}: {at_mean}");
        assert!((at_mean - exact_log_density(&g, g.mean)).abs() < 1e-9 * at_mean.abs());
        let off = g.log_density(g.mean + Vector2::new(1.0, 0.0));
        assert!(!off.is_nan(), "ls {ls}: {off}");
        assert!(g.covariance().iter().all(|v| v.is_finite()), "ls {ls}");
    }
    // Through the output head: raw sigma ±80 under both conventions.
    for sigma in [SigmaConvention::InverseStd, SigmaConvention::Std] {
        for raw_s in [-80.0f32, 80.0] {
            let g = LocalGaussian::from_raw(&[0.1, 0.2, raw_s, raw_s, 50.0], [0.0, 0.0], sigma);
            assert!(g.log_density(g.mean).is_finite(), "{sigma:?} {raw_s}");
        }
    }
}

fn walk(origin: [f64; 2], v: [f64; 2], steps: usize) -> Agent {
    let pts: Vec<[f64; 2]> = (0..steps)
        .map(|t| [origin[0] + v[0] * t as f64, origin[1] + v[1] * t as f64])
        .collect();
    Agent::new(&pts)
}

fn true_futures(scene: &Scene, steps: usize) -> Vec<Vec<[f64; 2]>> {
    scene
        .agents
        .iter()
        .map(|a| {
            let h = &a.history;
            let (p, q) = (h[h.len() - 1], h[h.len() - 2]);
            (1..=steps)
                .map(|t| [p.x + (p.x - q.x) * t as f64, p.y + (p.y - q.y) * t as f64])
                .collect()
        })
        .collect()
}

fn assert_finite(model: &Model, scene: &Scene, what: &str) {
    let pred = model.predict(scene, Rollout::Interactive).unwrap();
    for n in 0..pred.n_agents() {
        for k in 0..pred.modes() {
            assert!(pred.mode_prob(n, k).is_finite(), "{what}");
            for t in 0..pred.fut_steps() {
                let m = pred.mean(n, k, t);
                assert!(m.x.is_finite() && m.y.is_finite(), "{what}: agent {n}");
                assert!(pred.cov(n, k, t).iter().all(|v| v.is_finite()), "{what}");
            }
        }
    }
    let fut = true_futures(scene, model.fut_steps());
    let lik = model.log_likelihood(scene, &fut).unwrap();
    assert!(
        lik.trajectory.iter().all(|v| v.is_finite()),
        "{what}: {lik:?}"
    );
    assert!(lik.marginal.iter().all(|v| v.is_finite()), "{what}");
}

#[test]
fn agents_at_the_same_position_give_finite_results() {
    for pov in [PointOfView::Translate, PointOfView::Rotate] {
        let model = Model::random(&tiny(3, pov), 5).unwrap();
        let a = walk([1.0, 2.0], [0.4, 0.1], 4);
        let scene = Scene::new(vec![a.clone(), a.clone(), a]);
        assert_finite(&model, &scene, &format!("{pov:?} coincident"));
        // Same current position, different pasts.
        let scene = Scene::new(vec![
            walk([0.0, 0.0], [1.0, 0.0], 4),
            walk([3.0, 3.0], [0.0, -1.0], 4),
        ]);
        assert_finite(&model, &scene, &format!("{pov:?} meeting"));
    }
}

#[test]
fn a_stationary_agent_under_the_rotating_point_of_view_is_finite_and_unrotated() {
    let model = Model::random(&tiny(2, PointOfView::Rotate), 6).unwrap();
    let still = walk([5.0, -3.0], [0.0, 0.0], 4);
    let scene = Scene::new(vec![still.clone(), walk([0.0, 0.0], [0.5, 0.5], 4)]);
    assert_finite(&model, &scene, "stationary");
    let enc = model.encode(&scene).unwrap();
    assert!(enc.headings[0].is_finite());
    // Tiny jitter (1e-12 m) must not flip the heading into noise that breaks finiteness.
    let mut jitter = still;
    jitter.history[3].x += 1e-12;
    assert_finite(&model, &Scene::new(vec![jitter]), "jitter");
}

#[test]
fn utm_scale_histories_keep_translation_invariance_to_a_micrometre() {
    for pov in [PointOfView::Translate, PointOfView::Rotate] {
        let model = Model::random(&tiny(2, pov), 7).unwrap();
        let make = |o: [f64; 2]| {
            Scene::new(vec![
                walk([o[0], o[1]], [1.2, 0.3], 4),
                walk([o[0] + 4.0, o[1] - 2.0], [0.0, 1.0], 4),
            ])
        };
        let (near, far) = (make([0.0, 0.0]), make([612_345.678, 4_123_456.789]));
        let a = model.predict(&near, Rollout::Interactive).unwrap();
        let b = model.predict(&far, Rollout::Interactive).unwrap();
        let shift = Vector2::new(612_345.678, 4_123_456.789);
        for n in 0..2 {
            for k in 0..2 {
                for t in 0..3 {
                    let d = (b.mean(n, k, t) - shift - a.mean(n, k, t)).norm();
                    assert!(d < 1e-6, "{pov:?} agent {n} mode {k} step {t}: {d}");
                }
            }
        }
        let la = model
            .log_likelihood(&near, &true_futures(&near, 3))
            .unwrap();
        let lb = model.log_likelihood(&far, &true_futures(&far, 3)).unwrap();
        for n in 0..2 {
            assert!(
                (la.trajectory[n] - lb.trajectory[n]).abs() < 1e-6,
                "{pov:?}"
            );
        }
    }
}

#[test]
fn a_thousand_agents_with_many_neighbours_run() {
    let mut c = tiny(2, PointOfView::Translate);
    c.neighbors = NeighborPolicy::Radius { radius: 12.0 };
    let model = Model::random(&c, 8).unwrap();
    // A 40 x 25 grid, 2 m apart: ~110 neighbours each within 12 m.
    let agents: Vec<Agent> = (0..1000)
        .map(|i| {
            walk(
                [(i % 40) as f64 * 2.0, (i / 40) as f64 * 2.0],
                [0.3, 0.1],
                4,
            )
        })
        .collect();
    let scene = Scene::new(agents);
    let edges = scene.neighbor_lists(&c.neighbors).unwrap().edges();
    assert!(edges > 80_000, "{edges}");
    assert_finite(&model, &scene, "1000 agents");
}

#[test]
fn no_neighbours_at_all_is_finite() {
    let mut c = tiny(3, PointOfView::Rotate);
    c.neighbors = NeighborPolicy::None;
    let model = Model::random(&c, 9).unwrap();
    assert_finite(
        &model,
        &Scene::new(vec![walk([0.0, 0.0], [1.0, 0.0], 4)]),
        "single",
    );
    let scene = Scene::new(vec![
        walk([0.0, 0.0], [1.0, 0.0], 4),
        walk([9.0, 0.0], [0.0, 1.0], 4),
    ]);
    assert_finite(&model, &scene, "policy none");
    let c = tiny(3, PointOfView::Translate);
    let model = Model::random(&c, 9).unwrap();
    assert_finite(
        &model,
        &scene.clone().with_neighbors(vec![vec![], vec![]]),
        "empty lists",
    );
}

#[test]
fn a_crowd_too_dense_for_the_edge_budget_is_refused_early() {
    // 30 000 agents within reach of each other: 9·10⁸ edges (7 GB of indices) if built.
    let model = Model::random(&tiny(2, PointOfView::Translate), 10).unwrap();
    let agents: Vec<Agent> = (0..30_000)
        .map(|i| walk([(i % 200) as f64, (i / 200) as f64], [0.1, 0.0], 4))
        .collect();
    let scene = Scene::new(agents);
    let t0 = std::time::Instant::now();
    let e = model.predict(&scene, Rollout::Interactive).unwrap_err();
    assert!(e.to_string().contains("neighbour edges"), "{e}");
    assert!(t0.elapsed().as_secs_f64() < 5.0, "{:?}", t0.elapsed());
}

#[test]
fn futures_and_plans_far_from_the_agent_are_refused() {
    // Python fuzzing (crates/mfp-py/tests/test_fuzz_arrays.py): a future 1.4e300 from the
    // agent's current position was fed to the network as f32 infinities and its log-likelihood
    // came out -inf, although the maths is finite.
    let model = Model::random(&tiny(2, PointOfView::Translate), 5).unwrap();
    let scene = Scene::new(vec![walk([1e300, 1e300], [0.0, 0.0], 4)]);
    let far = vec![vec![[0.0, 0.0]; 3]];
    for e in [
        model.log_likelihood(&scene, &far).unwrap_err(),
        model
            .conditional_log_likelihood(&scene, &[], &far)
            .unwrap_err(),
    ] {
        let msg = e.to_string();
        assert!(
            msg.contains("futures") && msg.contains("lies 1.414e300"),
            "{msg}"
        );
    }
    let scene = Scene::new(vec![walk([0.0, 0.0], [1.0, 0.0], 4); 2]);
    let plan = [(0, vec![[3.0, 0.0], [4.0, 0.0], [1e6, 0.0]])];
    let e = model
        .predict(&scene, Rollout::Hypothetical(&plan))
        .unwrap_err();
    assert!(
        e.to_string().contains("given") && e.to_string().contains("position 2"),
        "{e}"
    );
    // Within 1e5 of the agent: fine.
    let near = vec![vec![[4.0, 0.0], [5.0, 0.0], [9e4, 0.0]]; 2];
    assert!(model.log_likelihood(&scene, &near).is_ok());
}
