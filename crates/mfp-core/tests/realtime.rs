//! Real-time discipline: a steady-state prediction allocates nothing, and results are bitwise
//! identical whatever the number of threads.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use mfp_core::scene_flow::{FlowParams, FlowSample, SceneMemory};
use mfp_core::{Agent, Model, ModelConfig, Prediction, Rollout, Scene, Workspace};

/// Counts allocations while `COUNTING` is set (on any thread).
struct Counting;
static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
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
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn config() -> ModelConfig {
    let mut c = ModelConfig::reference(3);
    c.fut_steps = 10;
    c.encoder_size = 16;
    c.decoder_size = 32;
    c
}

fn model() -> Model {
    Model::random(&config(), 3).unwrap()
}

fn scene(n: usize) -> Scene {
    Scene::new(
        (0..n)
            .map(|i| {
                let pts: Vec<[f64; 2]> = (0..16)
                    .map(|t| [i as f64 * 6.0 + 2.0 * t as f64 * 0.2, (i % 3) as f64 * 3.5])
                    .collect();
                Agent::new(&pts)
            })
            .collect(),
    )
}

fn allocations_of(f: impl FnOnce()) -> usize {
    ALLOCS.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    f();
    COUNTING.store(false, Ordering::SeqCst);
    ALLOCS.load(Ordering::SeqCst)
}

/// One test, so no other test allocates while counting; also for the prior models (their
/// per-agent velocities, turn rates and base paths live in the workspace) and a
/// displacement-input model.
#[test]
fn steady_state_predictions_allocate_nothing_and_thread_count_changes_no_bit() {
    check(&model());
    check(&Model::random(&config().with_constant_velocity(4), 3).unwrap());
    check(&Model::random(&config().with_constant_turn_rate(4, 2), 3).unwrap());
    let decaying = config().with_constant_turn_rate(4, 2).with_turn_decay(0.9);
    check(&Model::random(&decaying, 3).unwrap());
    let disp = config().with_displacement_inputs([0.3, -0.1], [0.8, 0.4]);
    check(&Model::random(&disp, 3).unwrap());
    // A time correlation is shared with every prediction, never copied into it.
    let mut corr = config().with_constant_velocity(4);
    corr.time_correlation = Some(
        (0..corr.fut_steps)
            .map(|i| {
                (0..corr.fut_steps)
                    .map(|j| 0.9f64.powi((i as i32 - j as i32).abs()))
                    .collect()
            })
            .collect(),
    );
    check(&Model::random(&corr, 3).unwrap());
    // The scene-flow prior with a memory: its world paths live in the workspace too, and the
    // memory's grid is read in place.
    let flow = FlowParams {
        radius: 3.0,
        ..FlowParams::PEDESTRIANS
    };
    let mut memory = SceneMemory::new(flow, 4096).unwrap();
    let samples: Vec<FlowSample> = (0..2000)
        .map(|j| FlowSample {
            time: 0.0,
            position: [(j % 100) as f64 * 0.8, (j / 100) as f64 * 0.5],
            velocity: [0.3, 0.1 * ((j % 7) as f64 - 3.0)],
        })
        .collect();
    memory.observe(&samples).unwrap();
    let model = Model::random(&config().with_scene_flow(2, flow), 3).unwrap();
    check_scene(&model, scene(13).with_memory(Arc::new(memory)));
}

fn check(model: &Model) {
    check_scene(model, scene(13));
}

fn check_scene(model: &Model, s: Scene) {
    let fut: Vec<Vec<[f64; 2]>> = (0..13)
        .map(|i| (0..10).map(|t| [i as f64 + t as f64, 1.0]).collect())
        .collect();
    let mut reference: Option<Vec<f32>> = None;
    for threads in [1, 2, 3] {
        let mut ws = Workspace::with_threads(threads);
        let mut out = Prediction::default();
        let first = allocations_of(|| {
            model
                .predict_into(&mut ws, &s, Rollout::Interactive, &mut out)
                .unwrap();
        });
        assert!(
            first > 0,
            "the counter sees the first call's buffers being created"
        );
        for rollout in [
            Rollout::Interactive,
            Rollout::Independent,
            Rollout::Causal(&fut),
        ] {
            let name = format!("{rollout:?}").chars().take(11).collect::<String>();
            // Warm-up: buffers grow, and pool threads run their first jobs (thread-local setup).
            for _ in 0..5 {
                model.predict_into(&mut ws, &s, rollout, &mut out).unwrap();
            }
            let calls: usize = 126;
            let n = allocations_of(|| {
                for _ in 0..calls {
                    model.predict_into(&mut ws, &s, rollout, &mut out).unwrap();
                }
            });
            // On the calling thread: nothing. With a pool, entering it from outside queues one
            // job on rayon's injector, which allocates one 63-job block every 63 entries.
            let allowed = if threads == 1 { 0 } else { calls.div_ceil(63) };
            assert!(
                n <= allowed,
                "{threads} threads, {name}: {n} allocations in {calls} steady-state calls"
            );
        }
        model
            .predict_into(&mut ws, &s, Rollout::Interactive, &mut out)
            .unwrap();
        match &reference {
            None => reference = Some(out.raw().to_vec()),
            Some(r) => assert!(r == out.raw(), "{threads} threads differ from 1 thread"),
        }
    }
    // The allocating convenience path on rayon's global pool agrees too.
    let p = model.predict(&s, Rollout::Interactive).unwrap();
    assert!(reference.as_deref() == Some(p.raw()));
}
