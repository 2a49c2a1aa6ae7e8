//! `threads=`: where a prediction runs. `1` is the calling thread alone; `0` (the default) is
//! rayon's global pool over all cores (`RAYON_NUM_THREADS` sets its size); `N >= 2` is a pool
//! of exactly N threads, shared by every call that asks for N.
//!
//! A pooled prediction enters its pool once and runs there whole. The core's rollout splits
//! each of its steps into parallel tasks; called from a thread outside any pool (a Python
//! thread), every one of those splits would cross into the pool and back (one injector job
//! and one wake-up per step and layer), which made two threads slower than one through Python
//! (issue 15). The workspace of the calling thread is lent to the pool for the call, so
//! concurrent Python threads never share buffers.

use std::cell::RefCell;
use std::sync::{Arc, Mutex};
use std::thread::LocalKey;

use pyo3::exceptions::{PyRuntimeError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::PyInt;
use rayon::{ThreadPool, ThreadPoolBuilder};

use mfp_core::Workspace;

use crate::errors::value_error;

/// Most threads one call may ask for (far above any machine's cores; each is an OS thread).
pub const MAX_THREADS: usize = 1024;

/// How many pools of distinct sizes stay alive between calls (a pool in use by a call lives
/// until that call ends).
const KEPT_POOLS: usize = 4;

thread_local! {
    /// Per-thread buffers of the core for `threads=1`: no pool at all.
    static CALLING: RefCell<Workspace> = RefCell::new(Workspace::with_threads(1));
    /// Per-thread buffers for pooled calls: the workspace runs its tasks on whichever pool
    /// the call has entered (rayon's current pool).
    static POOLED: RefCell<Workspace> = RefCell::new(Workspace::with_threads(0));
}

/// Pools of N >= 2 threads, most recently used last.
static POOLS: Mutex<Vec<(usize, Arc<ThreadPool>)>> = Mutex::new(Vec::new());

/// Where one call runs.
pub enum Threads {
    /// rayon's global pool (`threads=None` or `0`).
    Global,
    /// The calling thread only (`threads=1`).
    Calling,
    /// A pool of its own size (`threads=N`, N >= 2).
    Pool(Arc<ThreadPool>),
}

impl Threads {
    /// Run `f` with this thread's workspace, inside the pool (entered once).
    pub fn run<R: Send>(&self, f: impl FnOnce(&mut Workspace) -> R + Send) -> R {
        match self {
            Threads::Calling => with_workspace(&CALLING, 1, f),
            // `scope` from outside the global pool runs its body on a pool thread (from
            // inside, here: `predict_many`'s workers, it runs in place).
            Threads::Global => with_workspace(&POOLED, 0, |ws| rayon::scope(|_| f(ws))),
            Threads::Pool(pool) => with_workspace(&POOLED, 0, |ws| pool.install(|| f(ws))),
        }
    }
}

/// `f` on this thread's workspace; re-entered on the same thread (rayon work stealing inside
/// a prediction), on fresh buffers of the same kind.
fn with_workspace<R>(
    local: &'static LocalKey<RefCell<Workspace>>,
    threads: usize,
    f: impl FnOnce(&mut Workspace) -> R,
) -> R {
    local.with(|ws| match ws.try_borrow_mut() {
        Ok(mut ws) => f(&mut ws),
        Err(_) => f(&mut Workspace::with_threads(threads)),
    })
}

/// The shared pool of `n` threads, started on first use.
fn pool(n: usize) -> PyResult<Arc<ThreadPool>> {
    let mut pools = POOLS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(i) = pools.iter().position(|(size, _)| *size == n) {
        let entry = pools.remove(i);
        let pool = entry.1.clone();
        pools.push(entry);
        return Ok(pool);
    }
    let pool = ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(move |i| format!("mfp-{n}-{i}"))
        .build()
        .map(Arc::new)
        .map_err(|e| PyRuntimeError::new_err(format!("threads: cannot start {n} threads: {e}")))?;
    pools.push((n, pool.clone()));
    if pools.len() > KEPT_POOLS {
        pools.remove(0);
    }
    Ok(pool)
}

const EXPECTED: &str = "None, 0 (all cores) or 1 (calling thread)";

/// `threads`: None or 0 (rayon's global pool), 1 (the calling thread), 2..=[`MAX_THREADS`]
/// (a pool of that many threads).
pub fn parse_threads(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Threads> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Threads::Global);
    };
    let type_name = || {
        obj.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "?".to_string())
    };
    if !obj.is_instance_of::<PyInt>() && obj.getattr("__index__").is_err() {
        return Err(PyTypeError::new_err(format!(
            "threads: expected {EXPECTED} or a pool size up to {MAX_THREADS}, got {}",
            type_name()
        )));
    }
    match obj.extract::<i64>() {
        Ok(0) => Ok(Threads::Global),
        Ok(1) => Ok(Threads::Calling),
        Ok(n) if n >= 2 && n as u64 <= MAX_THREADS as u64 => pool(n as usize).map(Threads::Pool),
        _ => Err(value_error(format!(
            "threads: expected {EXPECTED}, got {} (nor is it a pool size from 2 to {MAX_THREADS})",
            obj.repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| type_name())
        ))),
    }
}
