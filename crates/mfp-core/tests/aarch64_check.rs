//! The checks CI runs on aarch64 under `qemu-aarch64` (`scripts/aarch64-check`), where any
//! thread hangs: a `harness = false` target, so everything runs on the main thread — no libtest,
//! no rayon pool (every prediction through `Workspace::with_threads(1)`).
//!
//! One line per check, then `N passed, N failed`; exit status 1 on any failure. It runs on x86
//! too (`cargo test -p mfp-core --test aarch64_check`), where it is an ordinary test. Checks:
//! - kernels: the dispatched ones (NEON on aarch64) against the portable reference and an f64
//!   product, and that aarch64 dispatches to NEON;
//! - parity: the committed PyTorch fixtures, same tolerances as `tests/parity.rs`: the `small_*`
//!   ones always, the reference-size `ref_*` ones as `MFP_CHECK_REF` says — `all` (default),
//!   `interactive` (their encodings and interactive rollouts: CI's choice, as each rollout of
//!   a reference-size model takes seconds under qemu) or `none`;
//! - key properties of `tests/properties.rs` (point-of-view invariances, normalisation,
//!   determinism);
//! - cross-architecture agreement: the means of every shipped model (`weights/`) over a fixed
//!   scene set against `tests/fixtures/arch/expected_means.safetensors`, written on x86 by
//!   `cargo test -p mfp-core --test aarch64_check -- --write-expected`
//!   (max |difference| of means ≤ 1e-4 m).

mod common;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use common::{
    case_names, gaussian2d, given_futures, max_abs_diff, rollout_named, rows, small_config,
    walking, world, Case,
};
use mfp_core::nn::kernels::{self, reference, Isa, PackedMatrix};
use mfp_core::{Agent, Model, PointOfView, Prediction, Rollout, Scene, Workspace};
use nalgebra::{Matrix2, Rotation2, Vector2};

const ENC_TOL: f64 = 1e-5;
const MEAN_TOL: f64 = 1e-4;
/// Cross-architecture tolerance of world means, metres.
const ARCH_TOL: f64 = 1e-4;

type Outcome = Result<String, String>;

/// Runs checks on the calling thread, counting and printing one line each.
#[derive(Default)]
struct Runner {
    passed: usize,
    failed: usize,
}

impl Runner {
    fn check(&mut self, name: &str, f: impl FnOnce() -> Outcome) {
        let start = std::time::Instant::now();
        let outcome = catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|p| {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("panicked: {msg}"))
        });
        let ms = start.elapsed().as_millis();
        match outcome {
            Ok(detail) => {
                self.passed += 1;
                println!("ok   {name:<50} {ms:>6} ms  {detail}");
            }
            Err(detail) => {
                self.failed += 1;
                println!("FAIL {name:<50} {ms:>6} ms  {detail}");
            }
        }
    }
}

/// `max |ours − theirs| ≤ tol`, as a check outcome.
fn close(what: &str, ours: &[f64], theirs: &[f64], tol: f64) -> Outcome {
    if ours.len() != theirs.len() {
        return Err(format!("{what}: {} values vs {}", ours.len(), theirs.len()));
    }
    let (d, i) = max_abs_diff(ours, theirs);
    if d <= tol {
        Ok(format!("max|diff| {d:.2e}"))
    } else {
        Err(format!(
            "{what}: max|diff| {d:.3e} at {i} (ours {}, reference {}) > {tol:e}",
            ours[i], theirs[i]
        ))
    }
}

/// All of several outcomes, joined.
fn all(parts: Vec<Outcome>) -> Outcome {
    let mut ok = vec![];
    for p in parts {
        ok.push(p?);
    }
    Ok(ok.join(", "))
}

fn to64(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

/// A prediction on the calling thread only.
fn predict(model: &Model, scene: &Scene, rollout: Rollout<'_>) -> Prediction {
    let mut ws = Workspace::with_threads(1);
    let mut out = Prediction::default();
    model
        .predict_into(&mut ws, scene, rollout, &mut out)
        .expect("predict");
    out
}

// ---------------------------------------------------------------------------------- kernels

fn kernel_checks(run: &mut Runner) {
    run.check("kernels: dispatch", || {
        let isa = kernels::isa();
        let forced = std::env::var("MFP_ISA").is_ok_and(|v| v == "portable");
        let want_neon = cfg!(target_arch = "aarch64") && !forced;
        if want_neon && isa != Isa::Neon {
            return Err(format!("aarch64 dispatches to {isa:?}, not Neon"));
        }
        if !cfg!(target_arch = "aarch64") && isa == Isa::Neon {
            return Err("Neon outside aarch64".into());
        }
        Ok(format!("{isa:?} on {}", std::env::consts::ARCH))
    });
    for (rows, n, k) in [
        (1, 1, 1),
        (3, 17, 5),
        (9, 33, 130),
        (4, 16, 16),
        (13, 5, 1024),
        (21, 40, 3),
        (6, 18, 0),
        (8, 96, 48),
    ] {
        run.check(&format!("kernels: gemm {rows}x{n}x{k}"), || {
            let w: Vec<f32> = (0..n * (k + 3))
                .map(|i| ((i * 7919) % 101) as f32 / 50.0 - 1.0)
                .collect();
            let x: Vec<f32> = (0..(rows - 1) * (k + 2) + k)
                .map(|i| ((i * 104_729) % 97) as f32 / 40.0 - 1.2)
                .collect();
            let b: Vec<f32> = (0..n).map(|j| j as f32 * 0.1).collect();
            let p = PackedMatrix::pack(&w, n, k + 3, 1..k + 1);
            let mut y = vec![1.0f32; rows * (n + 1)];
            let mut y_ref = y.clone();
            kernels::gemm(&x, k + 2, rows, &p, Some(&b), &mut y, n + 1, true);
            reference::gemm(&x, k + 2, rows, &p, Some(&b), &mut y_ref, n + 1, true);
            let mut naive = vec![1.0f64; rows * (n + 1)];
            for r in 0..rows {
                for j in 0..n {
                    naive[r * (n + 1) + j] += b[j] as f64
                        + (0..k)
                            .map(|kk| x[r * (k + 2) + kk] as f64 * w[j * (k + 3) + 1 + kk] as f64)
                            .sum::<f64>();
                }
            }
            let scale = 1.0 + naive.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            all(vec![
                close("vs portable", &to64(&y), &to64(&y_ref), 1e-5 * scale),
                close("vs f64", &to64(&y), &naive, 1e-5 * scale),
            ])
        });
    }
    run.check("kernels: gemm row blocks change no bit", || {
        let (n, k) = (40, 77);
        let w: Vec<f32> = (0..n * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let x: Vec<f32> = (0..11 * k).map(|i| (i as f32 * 0.11).cos()).collect();
        let p = PackedMatrix::pack(&w, n, k, 0..k);
        let mut whole = vec![0.0; 11 * n];
        kernels::gemm(&x, k, 11, &p, None, &mut whole, n, false);
        let mut split = vec![0.0; 11 * n];
        kernels::gemm(&x, k, 8, &p, None, &mut split, n, false);
        kernels::gemm(&x[8 * k..], k, 3, &p, None, &mut split[8 * n..], n, false);
        (whole == split)
            .then(|| "bitwise".to_string())
            .ok_or_else(|| "a split at 8 rows changed the result".into())
    });
    // Inputs over the whole range of the gate math (saturation, the Taylor branch of tanh).
    for (rows, hidden, amp) in [(5, 19, 3.0f32), (3, 64, 40.0), (2, 7, 0.05)] {
        run.check(
            &format!("kernels: gru_gates {rows}x{hidden} ±{amp}"),
            || {
                let gi: Vec<f32> = (0..rows * 3 * hidden)
                    .map(|i| (i as f32 * 0.31).sin() * amp)
                    .collect();
                let gh: Vec<f32> = (0..rows * 3 * hidden)
                    .map(|i| (i as f32 * 0.17).cos() * amp)
                    .collect();
                let h0: Vec<f32> = (0..rows * hidden)
                    .map(|i| (i as f32 * 0.05).sin())
                    .collect();
                let (mut h, mut h_ref) = (h0.clone(), h0.clone());
                let s = 3 * hidden;
                kernels::gru_gates(&gi, s, &gh, s, &mut h, hidden, rows, hidden);
                reference::gru_gates(&gi, s, &gh, s, &mut h_ref, hidden, rows, hidden);
                let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
                let exact: Vec<f64> = (0..rows * hidden)
                    .map(|i| {
                        let (r, j) = (i / hidden, i % hidden);
                        let g = |a: &[f32], gate: usize| a[r * s + gate * hidden + j] as f64;
                        let rg = sig(g(&gi, 0) + g(&gh, 0));
                        let zg = sig(g(&gi, 1) + g(&gh, 1));
                        let ng = (g(&gi, 2) + rg * g(&gh, 2)).tanh();
                        (1.0 - zg) * ng + zg * h0[i] as f64
                    })
                    .collect();
                // The vector gate math runs the portable operation sequence: equal to the bit.
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                if bits(&h) != bits(&h_ref) {
                    return Err(format!(
                        "not bitwise equal to the portable gates ({})",
                        close("", &to64(&h), &to64(&h_ref), 0.0).unwrap_or_else(|e| e)
                    ));
                }
                close("vs exact", &to64(&h), &exact, 1e-5)
                    .map(|d| format!("bitwise = portable, {d}"))
            },
        );
    }
}

// ----------------------------------------------------------------------------------- parity

fn encoding_check(case: &Case, model: &Model) -> Outcome {
    let enc = model.encode(&case.scene()).map_err(|e| e.to_string())?;
    let mut parts = vec![
        close(
            "raw_enc",
            &to64(&enc.raw_enc),
            &case.f64s("raw_enc"),
            ENC_TOL,
        ),
        close(
            "hist_enc",
            &to64(&enc.hist_enc),
            &case.f64s("hist_enc"),
            ENC_TOL,
        ),
        close(
            "nbr_atten_enc",
            &to64(&enc.nbr_atten_enc),
            &case.f64s("nbr_atten_enc"),
            ENC_TOL,
        ),
        close("enc", &to64(&enc.enc), &case.f64s("enc"), ENC_TOL),
    ];
    if !enc.atten.is_empty() {
        parts.push(close(
            "atten",
            &to64(&enc.atten),
            &case.f64s("atten"),
            ENC_TOL,
        ));
    }
    if case.has("context_enc") {
        parts.push(close(
            "context_enc",
            &to64(&enc.context_enc),
            &case.f64s("context_enc"),
            ENC_TOL,
        ));
    }
    let pred = predict(model, &case.scene(), Rollout::Independent);
    let probs: Vec<f64> = (0..case.n_agents())
        .flat_map(|n| (0..model.modes()).map(move |k| (n, k)))
        .map(|(n, k)| pred.mode_prob(n, k))
        .collect();
    parts.push(close(
        "mode_probs",
        &probs,
        &case.f64s("mode_probs"),
        ENC_TOL,
    ));
    all(parts)
}

fn rollout_check(case: &Case, model: &Model, r: &str) -> Outcome {
    let scene = case.scene();
    let fut = case.futures();
    let given = given_futures(case, &fut);
    let Some(rollout) = rollout_named(r, &fut, &given) else {
        return Err(format!("unknown rollout {r}"));
    };
    let pred = predict(model, &scene, rollout);
    let n = case.n_agents();
    let free: Vec<usize> = (0..n).filter(|a| !pred.is_fixed(*a)).collect();
    let (m, c) = world(&pred, &free);
    let lik = pred.likelihood(&fut);
    let tol = |v: &[f64]| 1e-3 + 1e-5 * v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let traj = rows(&case.f64s(&format!("{r}.traj_loglik")), n, &free);
    let marginal = rows(&case.f64s(&format!("{r}.marginal")), n, &free);
    all(vec![
        close(
            "params",
            &gaussian2d(pred.raw()),
            &case.f64s(&format!("{r}.params")),
            MEAN_TOL,
        ),
        close(
            "mean",
            &m,
            &rows(&case.f64s(&format!("{r}.mean")), n, &free),
            MEAN_TOL,
        ),
        close(
            "cov",
            &c,
            &rows(&case.f64s(&format!("{r}.cov")), n, &free),
            1e-3,
        ),
        close(
            "traj_loglik",
            &rows(&lik.trajectory, n, &free),
            &traj,
            tol(&traj),
        ),
        close(
            "marginal",
            &rows(&lik.marginal, n, &free),
            &marginal,
            tol(&marginal),
        ),
        close(
            "posterior",
            &rows(&lik.posterior, n, &free),
            &rows(&case.f64s(&format!("{r}.posterior")), n, &free),
            1e-4,
        ),
    ])
}

fn parity_checks(run: &mut Runner) {
    let refs = std::env::var("MFP_CHECK_REF").unwrap_or_else(|_| "all".into());
    let names: Vec<String> = case_names()
        .into_iter()
        .filter(|n| refs != "none" || n.starts_with("small_"))
        .collect();
    run.check("parity: fixtures present", || {
        (names.iter().filter(|n| n.starts_with("small_")).count() >= 6)
            .then(|| format!("{} cases", names.len()))
            .ok_or_else(|| format!("expected the committed fixtures, found {names:?}"))
    });
    match refs.as_str() {
        "none" => println!("note: MFP_CHECK_REF=none: reference-size ref_* fixtures left out"),
        "interactive" => println!(
            "note: MFP_CHECK_REF=interactive: ref_* fixtures checked on encodings and the \
             interactive rollout only"
        ),
        _ => {}
    }
    for name in &names {
        let case = Case::load(name);
        let model = case.model();
        run.check(&format!("parity: {name} encode"), || {
            encoding_check(&case, &model)
        });
        for r in [
            "independent",
            "interactive",
            "teacher",
            "classmates",
            "causal",
            "hypothetical",
        ] {
            let wanted = refs != "interactive" || !name.starts_with("ref_") || r == "interactive";
            if wanted && case.has(&format!("{r}.params")) {
                run.check(&format!("parity: {name} {r}"), || {
                    rollout_check(&case, &model, r)
                });
            }
        }
    }
}

// ------------------------------------------------------------------------------- properties

fn property_checks(run: &mut Runner) {
    run.check("properties: translation at UTM scale", || {
        let model = Model::random(&small_config(3, PointOfView::Translate), 1).unwrap();
        let a = predict(&model, &walking([0.0, 0.0], 4, 6), Rollout::Interactive);
        let off = [512_345.6, 5_412_987.3];
        let b = predict(&model, &walking(off, 4, 6), Rollout::Interactive);
        let mut worst = 0.0f64;
        for n in 0..4 {
            for k in 0..3 {
                worst = worst.max((a.mode_prob(n, k) - b.mode_prob(n, k)).abs());
                for t in 0..8 {
                    let d = b.mean(n, k, t) - a.mean(n, k, t) - Vector2::new(off[0], off[1]);
                    worst = worst.max(d.norm());
                    worst = worst.max((b.cov(n, k, t) - a.cov(n, k, t)).norm());
                }
            }
        }
        (worst < 1e-6)
            .then(|| format!("max deviation {worst:.2e}"))
            .ok_or_else(|| format!("deviation {worst:.3e} ≥ 1e-6"))
    });
    run.check(
        "properties: rotation under the rotating point of view",
        || {
            let model = Model::random(&small_config(2, PointOfView::Rotate), 2).unwrap();
            let base = walking([1.0, -2.0], 3, 6);
            let rot = Rotation2::new(0.9);
            let turned = Scene::new(
                base.agents
                    .iter()
                    .map(|a| Agent {
                        history: a.history.iter().map(|p| rot * p).collect(),
                        heading: None,
                    })
                    .collect(),
            );
            let a = predict(&model, &base, Rollout::Interactive);
            let b = predict(&model, &turned, Rollout::Interactive);
            let mut worst = 0.0f64;
            for n in 0..3 {
                for k in 0..2 {
                    worst = worst.max((a.mode_prob(n, k) - b.mode_prob(n, k)).abs() * 10.0);
                    for t in 0..8 {
                        worst = worst.max((rot * a.mean(n, k, t) - b.mean(n, k, t)).norm());
                        let r = rot.matrix();
                        let ca: Matrix2<f64> = r * a.cov(n, k, t) * r.transpose();
                        worst = worst.max((ca - b.cov(n, k, t)).norm() / (1.0 + ca.norm()));
                    }
                }
            }
            (worst < 1e-4)
                .then(|| format!("max deviation {worst:.2e}"))
                .ok_or_else(|| format!("deviation {worst:.3e} ≥ 1e-4"))
        },
    );
    run.check("properties: mode probabilities sum to one", || {
        let mut worst = 0.0f64;
        for modes in [1, 3, 5] {
            let model = Model::random(&small_config(modes, PointOfView::Translate), 3).unwrap();
            let p = predict(&model, &walking([0.0, 0.0], 5, 6), Rollout::Independent);
            for n in 0..5 {
                let s: f64 = (0..modes).map(|k| p.mode_prob(n, k)).sum();
                worst = worst.max((s - 1.0).abs());
            }
        }
        (worst < 1e-12)
            .then(|| format!("max |Σπ − 1| {worst:.1e}"))
            .ok_or_else(|| format!("|Σπ − 1| = {worst:e}"))
    });
    run.check(
        "properties: deterministic, workspace reuse changes no bit",
        || {
            let model = Model::random(&small_config(3, PointOfView::Rotate), 7).unwrap();
            let s = walking([2.0, 1.0], 9, 6);
            let mut ws = Workspace::with_threads(1);
            let mut first = Prediction::default();
            model
                .predict_into(&mut ws, &s, Rollout::Interactive, &mut first)
                .unwrap();
            // A different scene in between, then the same one again in the reused buffers.
            let mut other = Prediction::default();
            model
                .predict_into(
                    &mut ws,
                    &walking([0.0, 0.0], 3, 6),
                    Rollout::Independent,
                    &mut other,
                )
                .unwrap();
            let mut again = Prediction::default();
            model
                .predict_into(&mut ws, &s, Rollout::Interactive, &mut again)
                .unwrap();
            let fresh = predict(&model, &s, Rollout::Interactive);
            (first.raw() == again.raw() && first.raw() == fresh.raw())
                .then(|| "bitwise".to_string())
                .ok_or_else(|| "repeated predictions differ".into())
        },
    );
}

// ------------------------------------------------------------------- x86 / aarch64 agreement

fn weights_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights")
}

fn expected_path() -> PathBuf {
    common::fixture_dir().join("arch/expected_means.safetensors")
}

/// Every shipped model: `weights/*.safetensors` and one directory level below, sorted.
fn shipped_models() -> Vec<(String, PathBuf)> {
    let mut out = vec![];
    let mut walk = |dir: &Path, prefix: &str| {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return vec![];
        };
        let mut subdirs = vec![];
        for e in entries.flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().to_string();
            if p.is_dir() {
                subdirs.push((p, name));
            } else if let Some(stem) = name.strip_suffix(".safetensors") {
                out.push((format!("{prefix}{stem}"), p));
            }
        }
        subdirs
    };
    for (sub, name) in walk(&weights_dir(), "") {
        walk(&sub, &format!("{name}/"));
    }
    out.sort();
    out
}

/// The fixed scene set, scaled to the model's history length: a lone agent, a group of three
/// walking side by side, and six agents converging on a crossing, with non-round positions.
fn scene_set(hist: usize) -> Vec<(&'static str, Scene)> {
    let track = |x0: f64, y0: f64, vx: f64, vy: f64, turn: f64| {
        let pts: Vec<[f64; 2]> = (0..hist)
            .map(|t| {
                let t = t as f64 - (hist - 1) as f64;
                let th = turn * t;
                [
                    x0 + vx * t * th.cos() - vy * t * th.sin(),
                    y0 + vx * t * th.sin() + vy * t * th.cos(),
                ]
            })
            .collect();
        Agent::new(&pts)
    };
    let lone = Scene::new(vec![track(3.1, -1.7, 0.41, 0.07, 0.02)]);
    let group = Scene::new(
        (0..3)
            .map(|i| track(10.3, 2.2 + 0.8 * i as f64, 0.35, 0.01 * i as f64, -0.01))
            .collect(),
    );
    let crossing = Scene::new(
        (0..6)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 6.0 + 0.3;
                let r = 6.0 + 0.7 * i as f64;
                track(
                    r * a.cos(),
                    r * a.sin(),
                    -0.5 * a.cos(),
                    -0.5 * a.sin(),
                    0.015 * (i as f64 - 2.5),
                )
            })
            .collect(),
    );
    vec![("lone", lone), ("group", group), ("crossing", crossing)]
}

/// World means of both unconditioned rollouts, per (model, scene, rollout).
fn arch_outputs() -> Vec<(String, Vec<f64>)> {
    let mut out = vec![];
    for (name, path) in shipped_models() {
        let model = Model::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        for (scene_name, scene) in scene_set(model.hist_steps()) {
            for (r, rollout) in [
                ("independent", Rollout::Independent),
                ("interactive", Rollout::Interactive),
            ] {
                let pred = predict(&model, &scene, rollout);
                let agents: Vec<usize> = (0..pred.n_agents()).collect();
                out.push((format!("{name}/{scene_name}/{r}"), world(&pred, &agents).0));
            }
        }
    }
    out
}

fn write_expected() {
    use safetensors::{tensor::TensorView, Dtype};
    let outputs = arch_outputs();
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = outputs
        .iter()
        .map(|(n, v)| {
            let b = v.iter().flat_map(|x| (*x as f32).to_le_bytes()).collect();
            (n.clone(), vec![v.len()], b)
        })
        .collect();
    let views: Vec<(String, TensorView<'_>)> = bytes
        .iter()
        .map(|(n, s, b)| {
            (
                n.clone(),
                TensorView::new(Dtype::F32, s.clone(), b).unwrap(),
            )
        })
        .collect();
    let meta = std::collections::HashMap::from([(
        "mfp.arch".to_string(),
        format!(
            "world means (f32) of every shipped model over the aarch64_check scene set, \
             computed on {} with kernels {:?}",
            std::env::consts::ARCH,
            kernels::isa()
        ),
    )]);
    let file = safetensors::serialize(views, Some(meta)).expect("serialize");
    let path = expected_path();
    std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
    std::fs::write(&path, file).expect("write expected means");
    println!("wrote {} ({} tensors)", path.display(), outputs.len());
}

fn arch_checks(run: &mut Runner) {
    let expected = std::fs::read(expected_path());
    let models = shipped_models();
    run.check(
        "x86 agreement: expected means and models present",
        || match (&expected, models.len()) {
            (Err(e), _) => Err(format!("{}: {e}", expected_path().display())),
            (_, 0) => Err(format!("no models in {}", weights_dir().display())),
            (Ok(_), n) => Ok(format!("{n} shipped models")),
        },
    );
    let Ok(bytes) = expected else { return };
    let st = match safetensors::SafeTensors::deserialize(&bytes) {
        Ok(st) => st,
        Err(e) => {
            run.check("x86 agreement: expected file parses", || Err(e.to_string()));
            return;
        }
    };
    for (name, path) in models {
        run.check(&format!("x86 agreement: {name}"), || {
            let model = Model::load(&path).map_err(|e| e.to_string())?;
            let mut worst = 0.0f64;
            for (scene_name, scene) in scene_set(model.hist_steps()) {
                for (r, rollout) in [
                    ("independent", Rollout::Independent),
                    ("interactive", Rollout::Interactive),
                ] {
                    let key = format!("{name}/{scene_name}/{r}");
                    let want: Vec<f64> = st
                        .tensor(&key)
                        .map_err(|_| format!("no expected means for {key} (regenerate)"))?
                        .data()
                        .chunks_exact(4)
                        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
                        .collect();
                    let pred = predict(&model, &scene, rollout);
                    let agents: Vec<usize> = (0..pred.n_agents()).collect();
                    let (m, _) = world(&pred, &agents);
                    // Stored as f32: its rounding (~1e-6 m at these magnitudes) is well inside.
                    close(&key, &m, &want, ARCH_TOL)?;
                    worst = worst.max(max_abs_diff(&m, &want).0);
                }
            }
            Ok(format!(
                "max |Δ mean| {worst:.2e} m over 3 scenes × 2 rollouts"
            ))
        });
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--write-expected") {
        write_expected();
        return;
    }
    // libtest's own flags (e.g. `--list`, from `cargo test -- --list`) mean nothing here.
    if args.iter().any(|a| a == "--list") {
        return;
    }
    let start = std::time::Instant::now();
    let mut run = Runner::default();
    kernel_checks(&mut run);
    parity_checks(&mut run);
    property_checks(&mut run);
    arch_checks(&mut run);
    println!(
        "{} passed, {} failed ({:.1} s, {:?} kernels, {})",
        run.passed,
        run.failed,
        start.elapsed().as_secs_f64(),
        kernels::isa(),
        std::env::consts::ARCH
    );
    if run.failed > 0 {
        std::process::exit(1);
    }
}
