//! One validated prediction request ([`Job`]): parsed from `predict`'s arguments or a scene
//! dict of `predict_many`, then run off the GIL where `threads=` says.

use pyo3::prelude::*;
use pyo3::types::PyDict;

use mfp_core::{MfpError, Model, Path2, Prediction, Rollout, Scene};

use crate::errors::value_error;
use crate::input::{
    build_scene, parse_context, parse_given, parse_headings, parse_histories_of, parse_neighbors,
    Kind,
};
use crate::memory::PySceneMemory;
use crate::threads::Threads;

/// One validated prediction request.
pub struct Job {
    pub scene: Scene,
    pub given: Vec<(usize, Path2)>,
    pub kind: Kind,
}

impl Job {
    pub fn parse(
        model: &Model,
        histories: &Bound<'_, PyAny>,
        neighbors: Option<&Bound<'_, PyAny>>,
        headings: Option<&Bound<'_, PyAny>>,
        given: Option<&Bound<'_, PyAny>>,
        kind: Kind,
    ) -> PyResult<Job> {
        Self::parse_of(model, histories, neighbors, headings, given, kind, false)
    }

    /// As [`Job::parse`], for `predict`: a scene without agents is valid (its prediction is
    /// empty), so that live loops need no special case.
    pub fn parse_prediction(
        model: &Model,
        histories: &Bound<'_, PyAny>,
        neighbors: Option<&Bound<'_, PyAny>>,
        headings: Option<&Bound<'_, PyAny>>,
        given: Option<&Bound<'_, PyAny>>,
        kind: Kind,
    ) -> PyResult<Job> {
        Self::parse_of(model, histories, neighbors, headings, given, kind, true)
    }

    fn parse_of(
        model: &Model,
        histories: &Bound<'_, PyAny>,
        neighbors: Option<&Bound<'_, PyAny>>,
        headings: Option<&Bound<'_, PyAny>>,
        given: Option<&Bound<'_, PyAny>>,
        kind: Kind,
        allow_empty: bool,
    ) -> PyResult<Job> {
        let hist = parse_histories_of(histories, model.hist_steps(), allow_empty)?;
        let rows = hist.len();
        let neighbors = parse_neighbors(neighbors, rows)?;
        let headings = parse_headings(headings, rows)?;
        let given = parse_given(given, rows, model.fut_steps(), kind)?;
        Ok(Job {
            scene: build_scene(model, &hist, neighbors, headings)?,
            given,
            kind,
        })
    }

    /// Attach the `context` argument (see [`parse_context`]).
    pub fn with_context(
        mut self,
        model: &Model,
        context: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Job> {
        if let Some(c) = parse_context(context, model, self.scene.len())? {
            self.scene = std::mem::take(&mut self.scene).with_contexts(c);
        }
        Ok(self)
    }

    /// Attach the `memory` argument (models with the scene_flow prior).
    pub fn with_memory(mut self, memory: Option<PyRef<'_, PySceneMemory>>) -> Job {
        self.scene = crate::memory::with_memory(std::mem::take(&mut self.scene), memory);
        self
    }

    /// Predict, where `threads` says.
    pub fn run(&self, model: &Model, threads: &Threads) -> Result<Prediction, MfpError> {
        let rollout = match self.kind {
            Kind::Independent => Rollout::Independent,
            Kind::Interactive if self.given.is_empty() => Rollout::Interactive,
            Kind::Interactive => Rollout::Hypothetical(&self.given),
        };
        let mut out = Prediction::default();
        threads.run(|ws| model.predict_into(ws, &self.scene, rollout, &mut out))?;
        Ok(out)
    }
}

const SCENE_KEYS: [&str; 6] = [
    "histories",
    "neighbors",
    "headings",
    "given",
    "context",
    "memory",
];

pub fn parse_scene(model: &Model, scene: &Bound<'_, PyAny>, kind: Kind) -> PyResult<Job> {
    let Ok(dict) = scene.cast::<PyDict>() else {
        return Job::parse_prediction(model, scene, None, None, None, kind)?
            .with_context(model, None);
    };
    for key in dict.keys() {
        let k: Option<String> = key.extract().ok();
        if !k.as_deref().is_some_and(|k| SCENE_KEYS.contains(&k)) {
            return Err(value_error(format!(
                "unknown scene key {} (expected {})",
                key.repr()?,
                SCENE_KEYS.join(", ")
            )));
        }
    }
    let get = |k: &str| -> PyResult<Option<Bound<'_, PyAny>>> {
        Ok(dict.get_item(k)?.filter(|v| !v.is_none()))
    };
    let histories = get("histories")?
        .ok_or_else(|| value_error("histories: a scene dict needs a \"histories\" entry"))?;
    let neighbors = get("neighbors")?;
    let headings = get("headings")?;
    let given = get("given")?;
    let context = get("context")?;
    let memory = match get("memory")? {
        None => None,
        Some(m) => Some(m.extract::<PyRef<'_, PySceneMemory>>().map_err(|_| {
            value_error(format!(
                "memory: expected an mfp.SceneMemory, got {}",
                m.get_type()
                    .name()
                    .map_or_else(|_| "?".into(), |n| n.to_string())
            ))
        })?),
    };
    let job = Job::parse_prediction(
        model,
        &histories,
        neighbors.as_ref(),
        headings.as_ref(),
        given.as_ref(),
        kind,
    )?
    .with_context(model, context.as_ref())?;
    Ok(job.with_memory(memory))
}
