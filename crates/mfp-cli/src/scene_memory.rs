//! SCENE.json's optional `memory`: what the place has seen move, read by models with the
//! scene_flow prior (docs/model-format.md) — the same input as `mfp.SceneMemory.observe`.
//!
//! ```json
//! "memory": {"positions": [[x, y], ...], "velocities": [[dx, dy], ...], "times": [t, ...]}
//! ```
//! velocities are displacements per model step (world frame), times seconds (optional: all 0).
// Parses untrusted input: no indexing panics here, checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::sync::Arc;

use mfp_core::scene_flow::{FlowSample, SceneMemory, MAX_CAPACITY};
use mfp_core::{Model, Scene};
use serde_json::Value;

use crate::error::{CliError, CliResult};
use crate::fail;
use crate::messages::agent_id::kind;
use mfp_core::json::{number, path};

/// The samples of a `memory` value (`file` names the scene file in errors).
pub fn parse(file: &str, v: &Value) -> CliResult<Vec<FlowSample>> {
    let Some(obj) = v.as_object() else {
        fail!(
            "{file}: memory is {}, expected an object with `positions`, `velocities` and `times`",
            kind(v)
        );
    };
    if let Some(k) = obj
        .keys()
        .find(|k| !["positions", "velocities", "times"].contains(&k.as_str()))
    {
        fail!("{file}: memory: unknown key `{k}` (expected `positions`, `velocities`, `times`)");
    }
    let list = |key: &str, noun: &str| -> CliResult<Vec<[f64; 2]>> {
        match obj.get(key) {
            Some(v) => path(v, noun).map_err(|e| CliError(format!("{file}: memory: {e}"))),
            None => fail!("{file}: memory: no `{key}`"),
        }
    };
    let (positions, velocities) = (
        list("positions", "position")?,
        list("velocities", "velocity")?,
    );
    if positions.len() != velocities.len() {
        fail!(
            "{file}: memory: {} positions but {} velocities",
            positions.len(),
            velocities.len()
        );
    }
    if positions.len() > MAX_CAPACITY {
        fail!(
            "{file}: memory: {} samples, at most {MAX_CAPACITY}",
            positions.len()
        );
    }
    let times = match obj.get("times") {
        None | Some(Value::Null) => vec![0.0; positions.len()],
        Some(Value::Array(t)) if t.len() == positions.len() => t
            .iter()
            .enumerate()
            .map(|(i, x)| number(x, &format!("time {i}")))
            .collect::<Result<Vec<f64>, String>>()
            .map_err(|e| CliError(format!("{file}: memory: {e}")))?,
        Some(Value::Array(t)) => fail!(
            "{file}: memory: {} times for {} positions",
            t.len(),
            positions.len()
        ),
        Some(other) => fail!(
            "{file}: memory: `times` is {}, expected a list of seconds",
            kind(other)
        ),
    };
    Ok(positions
        .into_iter()
        .zip(velocities)
        .zip(times)
        .map(|((position, velocity), time)| FlowSample {
            time,
            position,
            velocity,
        })
        .collect())
}

/// `scene` with a memory of `samples` for `model` (none given: as it is). A model without the
/// scene_flow prior refuses a memory, naming the file.
pub fn attach(file: &str, samples: &[FlowSample], model: &Model, scene: Scene) -> CliResult<Scene> {
    if samples.is_empty() {
        return Ok(scene);
    }
    let Some(params) = model.config().scene_flow else {
        fail!(
            "{file}: has a `memory`, but model {} has no scene_flow prior (remove the memory)",
            model.name()
        );
    };
    let mut memory = SceneMemory::new(params, samples.len())
        .map_err(|e| CliError(format!("{file}: memory: {e}")))?;
    memory
        .observe(samples)
        .map_err(|e| CliError(format!("{file}: memory: {e}")))?;
    Ok(scene.with_memory(Arc::new(memory)))
}
