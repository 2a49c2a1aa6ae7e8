//! What a firmware links: the embedded default model parsed from bytes, one interactive
//! prediction on the calling thread, and the heap that takes. Built lean with
//! `cargo build --release -p mfp-core --example minimal --no-default-features`
//! (no rayon, no random models, no SHA-256, no file paths); the README's "Embedded" section has
//! its size and the figures it prints.
//!
//! The counting allocator is the only `unsafe` here: it forwards every call to the system
//! allocator and keeps the current and peak number of bytes in use.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use mfp_core::{Agent, Model, Prediction, Rollout, Scene, Workspace};

/// The shipped default model, compiled into the binary.
const MODEL: &[u8] = include_bytes!("../../../weights/default.safetensors");

struct Counting;
static IN_USE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(bytes: usize) {
    let now = IN_USE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

// SAFETY: every method forwards its arguments unchanged to `System`, which upholds the
// `GlobalAlloc` contract; the counters do not affect the returned memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        // SAFETY: forwarded unchanged to the system allocator (same contract as ours).
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            grew(l.size());
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        IN_USE.fetch_sub(l.size(), Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator, which allocated `p` with `l`.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        // SAFETY: forwarded unchanged to the system allocator, which allocated `p` with `l`.
        let q = unsafe { System.realloc(p, l, n) };
        if !q.is_null() {
            IN_USE.fetch_sub(l.size(), Ordering::Relaxed);
            grew(n);
        }
        q
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// `n` vehicles in four lanes, 16 history steps at 5 Hz.
fn traffic(n: usize, steps: usize) -> Scene {
    Scene::new(
        (0..n)
            .map(|i| {
                let (x0, lane, v) = ((i / 4) as f64 * 12.0, (i % 4) as f64 * 3.5, 10.0 + i as f64);
                let pts: Vec<[f64; 2]> = (0..steps)
                    .map(|t| [x0 + v * 0.2 * t as f64, lane + 0.01 * t as f64])
                    .collect();
                Agent::new(&pts)
            })
            .collect(),
    )
}

/// Peak bytes in use while `f` runs, above what was in use before.
fn peak_of<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = IN_USE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let r = f();
    (r, PEAK.load(Ordering::Relaxed) - before)
}

fn main() {
    let (model, load_peak) = peak_of(|| Model::from_bytes(MODEL));
    let model = match model {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: embedded model: {e}");
            std::process::exit(1);
        }
    };
    println!(
        "model {} ({} bytes embedded): {} bytes on the heap after loading, peak {} while parsing",
        model.name(),
        MODEL.len(),
        IN_USE.load(Ordering::Relaxed),
        load_peak
    );
    for n in [1, 16, 32] {
        let scene = traffic(n, model.hist_steps());
        let (ws, peak) = peak_of(|| {
            let mut ws = Workspace::with_threads(1);
            let mut out = Prediction::default();
            let r = model.predict_into(&mut ws, &scene, Rollout::Interactive, &mut out);
            (
                r.map(|_| out.mean(0, 0, model.fut_steps() - 1)),
                ws.heap_bytes(),
            )
        });
        match ws {
            (Ok(m), ws_bytes) => println!(
                "N = {n:>2}: peak heap of one prediction {peak} bytes (workspace {ws_bytes}); \
                 agent 0 mode 0 ends at ({:.2}, {:.2})",
                m.x, m.y
            ),
            (Err(e), _) => {
                eprintln!("error: N = {n}: {e}");
                std::process::exit(1);
            }
        }
    }
}
