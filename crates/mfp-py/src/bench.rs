//! `mfp._mfp._bench_core`: the core's own time for a scene, for benches/binding_vs_rust.py.
//! It times `Model::predict_into` with a reused workspace of its own (as a Rust caller holds
//! one: `Workspace::with_threads`), so that calls through `Model.predict` and straight into
//! the core can alternate call by call in one process, under the same machine load.

use std::cell::RefCell;
use std::time::Instant;

use pyo3::prelude::*;

use mfp_core::{Prediction, Rollout, Workspace};

use crate::errors::{input_error, value_error};
use crate::input::Kind;
use crate::job::Job;
use crate::model::PyModel;

thread_local! {
    /// One workspace per thread count, kept between calls (a pool is started once).
    static WORKSPACES: RefCell<Vec<(usize, Workspace, Prediction)>> = const { RefCell::new(Vec::new()) };
}

/// Milliseconds of each of `reps` interactive predictions of `histories` by the core on a
/// reused `Workspace::with_threads(threads)` (0 = rayon's global pool, 1 = this thread).
#[pyfunction]
#[pyo3(signature = (model, histories, threads, reps=1))]
pub fn _bench_core(
    py: Python<'_>,
    model: &Bound<'_, PyModel>,
    histories: &Bound<'_, PyAny>,
    threads: usize,
    reps: usize,
) -> PyResult<Vec<f64>> {
    if threads > crate::threads::MAX_THREADS {
        return Err(value_error("threads: too many"));
    }
    let model = model.get().inner.clone();
    let job = Job::parse(&model, histories, None, None, None, Kind::Interactive)?;
    py.detach(|| {
        WORKSPACES.with(|cell| {
            let mut all = cell.borrow_mut();
            let i = match all.iter().position(|(t, _, _)| *t == threads) {
                Some(i) => i,
                None => {
                    let ws = Workspace::with_threads(threads);
                    all.push((threads, ws, Prediction::default()));
                    all.len() - 1
                }
            };
            let (_, ws, out) = &mut all[i];
            (0..reps)
                .map(|_| {
                    let t = Instant::now();
                    model.predict_into(ws, &job.scene, Rollout::Interactive, out)?;
                    Ok(t.elapsed().as_secs_f64() * 1e3)
                })
                .collect::<Result<Vec<f64>, _>>()
        })
    })
    .map_err(input_error)
}
