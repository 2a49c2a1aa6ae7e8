//! Raster context (`use_context`): file layout, refusals that name the agent, the context's
//! effect on predictions, and allocation-free steady-state predictions.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use mfp_core::weights::tensor_layout;
use mfp_core::{
    Agent, ContextImage, MfpError, Model, ModelConfig, Prediction, Rollout, Scene, Workspace,
};

/// Counts allocations of the thread that set `COUNTING` (tests run in parallel).
struct Counting;
thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

fn counting() -> bool {
    COUNTING.try_with(Cell::get).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const H: usize = 100;
const W: usize = 30;

fn config() -> ModelConfig {
    let mut c = ModelConfig::reference(2);
    c.hist_steps = 6;
    c.fut_steps = 5;
    c.encoder_size = 16;
    c.decoder_size = 16;
    c.use_context = true;
    c.context_height = H;
    c.context_width = W;
    c
}

fn image(seed: usize) -> ContextImage {
    let data = (0..3 * H * W)
        .map(|i| ((i * 31 + seed * 97) % 256) as f32)
        .collect();
    ContextImage::new(H, W, data).unwrap()
}

fn scene(n: usize) -> Scene {
    Scene::new(
        (0..n)
            .map(|i| {
                let pts: Vec<[f64; 2]> = (0..6)
                    .map(|t| [i as f64 * 5.0 + t as f64, (i % 2) as f64 * 3.5])
                    .collect();
                Agent::new(&pts)
            })
            .collect(),
    )
}

#[test]
fn layout_carries_the_reference_context_tensors() {
    let c = config();
    let layout = tensor_layout(&c);
    let get = |n: &str| layout.iter().find(|(m, _)| m == n).map(|(_, s)| s.clone());
    assert_eq!(get("context_conv.weight"), Some(vec![16, 3, 3, 3]));
    assert_eq!(get("context_conv2.weight"), Some(vec![16, 16, 3, 3]));
    assert_eq!(get("context_conv3.bias"), Some(vec![16]));
    // 100 x 30 → 49 x 14 → 24 x 6 → 6 x 3 → 2 x 1
    assert_eq!(get("context_fc.weight"), Some(vec![64, 32]));
    assert_eq!(get("op_modes.weight"), Some(vec![2, 176]));
    assert_eq!(get("dec_lstm.0.weight_ih_l0"), Some(vec![48, 186]));
    let mut plain = c.clone();
    plain.use_context = false;
    assert!(tensor_layout(&plain)
        .iter()
        .all(|(n, _)| !n.starts_with("context_")));
}

#[test]
fn missing_wrong_or_unexpected_contexts_are_refused() {
    let model = Model::random(&config(), 1).unwrap();
    let err = model.predict(&scene(2), Rollout::Interactive).unwrap_err();
    assert!(matches!(err, MfpError::Agent { agent: 0, .. }), "{err}");
    assert!(err.to_string().contains("context"), "{err}");
    let err = model
        .predict(
            &scene(3).with_contexts(vec![image(0), image(1)]),
            Rollout::Independent,
        )
        .unwrap_err();
    assert!(matches!(err, MfpError::Agent { agent: 2, .. }), "{err}");
    let small = ContextImage::new(H - 1, W, vec![0.0; 3 * (H - 1) * W]).unwrap();
    let err = model
        .predict(
            &scene(2).with_contexts(vec![image(0), small]),
            Rollout::Independent,
        )
        .unwrap_err();
    assert!(
        err.to_string().contains("agent 1") && err.to_string().contains("99 x 30"),
        "{err}"
    );

    let mut plain = config();
    plain.use_context = false;
    let plain = Model::random(&plain, 1).unwrap();
    let err = plain
        .predict(
            &scene(1).with_contexts(vec![image(0)]),
            Rollout::Independent,
        )
        .unwrap_err();
    assert!(err.to_string().contains("no raster context"), "{err}");
}

#[test]
fn the_context_changes_the_prediction_and_sits_in_the_encoding() {
    let model = Model::random(&config(), 2).unwrap();
    let a = scene(2).with_contexts(vec![image(0), image(1)]);
    let b = scene(2).with_contexts(vec![image(0), image(5)]);
    let ea = model.encode(&a).unwrap();
    let eb = model.encode(&b).unwrap();
    assert_eq!(ea.context_enc.len(), 2 * 64);
    assert_eq!(ea.enc.len(), 2 * 176);
    assert_eq!(&ea.enc[112..176], &ea.context_enc[..64]);
    assert_eq!(
        ea.context_enc[..64],
        eb.context_enc[..64],
        "agent 0 has the same crop"
    );
    assert_ne!(ea.context_enc[64..], eb.context_enc[64..]);
    let pa = model.predict(&a, Rollout::Interactive).unwrap();
    let pb = model.predict(&b, Rollout::Interactive).unwrap();
    assert_ne!(pa.raw(), pb.raw());
}

#[test]
fn steady_state_context_predictions_allocate_nothing() {
    let model = Model::random(&config(), 3).unwrap();
    let s = scene(5).with_contexts((0..5).map(image).collect());
    let mut ws = Workspace::with_threads(1);
    let mut out = Prediction::default();
    ALLOCS.store(0, Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    model
        .predict_into(&mut ws, &s, Rollout::Interactive, &mut out)
        .unwrap();
    COUNTING.with(|c| c.set(false));
    assert!(
        ALLOCS.load(Ordering::SeqCst) > 0,
        "the counter sees the first call"
    );
    for _ in 0..3 {
        model
            .predict_into(&mut ws, &s, Rollout::Interactive, &mut out)
            .unwrap();
    }
    ALLOCS.store(0, Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    for _ in 0..20 {
        model
            .predict_into(&mut ws, &s, Rollout::Interactive, &mut out)
            .unwrap();
    }
    COUNTING.with(|c| c.set(false));
    assert_eq!(ALLOCS.load(Ordering::SeqCst), 0);
}

#[test]
fn context_features_do_not_depend_on_the_thread_count() {
    let model = Model::random(&config(), 5).unwrap();
    let s = scene(7).with_contexts((0..7).map(image).collect());
    let mut reference: Option<Vec<f32>> = None;
    for threads in [1, 2, 3] {
        let mut ws = Workspace::with_threads(threads);
        let mut out = Prediction::default();
        model
            .predict_into(&mut ws, &s, Rollout::Interactive, &mut out)
            .unwrap();
        match &reference {
            None => reference = Some(out.raw().to_vec()),
            Some(r) => assert!(r == out.raw(), "{threads} threads differ"),
        }
    }
}
