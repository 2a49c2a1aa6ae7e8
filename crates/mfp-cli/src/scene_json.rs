//! SCENE.json and FUT.json → `mfp_core` inputs, with every problem named by file, agent index
//! and the scene's own agent id.
// Parses untrusted input: no indexing panics here (issue 7), checked by clippy.
#![cfg_attr(not(test), deny(clippy::indexing_slicing))]

use std::collections::HashMap;
use std::path::Path;

use mfp_core::{Agent, AgentId, Model, Path2, Scene};
use serde_json::{Map, Value};

use crate::error::{CliError, CliResult};
use crate::fail;
use crate::messages::agent_id::{self, kind};

pub use crate::files::{parse_json, read_json};
// The JSON value readers live in the core, shared with its reference-params import.
pub use mfp_core::json::{number, path};

fn object<'a>(v: &'a Value, file: &str, what: &str) -> CliResult<&'a Map<String, Value>> {
    v.as_object()
        .ok_or_else(|| CliError(format!("{file}: {what} is {}, expected an object", kind(v))))
}

fn check_keys(map: &Map<String, Value>, allowed: &[&str], file: &str, what: &str) -> CliResult<()> {
    if let Some(k) = map.keys().find(|k| !allowed.contains(&k.as_str())) {
        let list: Vec<String> = allowed.iter().map(|a| format!("`{a}`")).collect();
        fail!(
            "{file}: {what}unknown key `{k}` (expected {})",
            list.join(", ")
        );
    }
    Ok(())
}

/// `rel` resolved against the directory of `file` (absolute paths stay as they are).
pub fn resolve_beside(file: &str, rel: &str) -> String {
    let p = Path::new(rel);
    if p.is_absolute() {
        return rel.to_string();
    }
    match Path::new(file).parent() {
        Some(d) if !d.as_os_str().is_empty() => d.join(p).to_string_lossy().into_owned(),
        _ => rel.to_string(),
    }
}

/// A scene read from SCENE.json.
pub struct SceneFile {
    pub path: String,
    pub scene: Scene,
    pub ids: Vec<AgentId>,
    index: HashMap<String, usize>,
    /// Per agent, the `context` PNG as written and resolved against the scene's directory.
    pub context_files: Vec<Option<(String, String)>>,
    /// The `memory` samples (crate::scene_memory), attached for a scene_flow model.
    pub memory: Vec<mfp_core::scene_flow::FlowSample>,
}

impl SceneFile {
    /// Read and validate SCENE.json for a model with `hist_steps` history positions.
    pub fn read(path: &str, hist_steps: usize) -> CliResult<Self> {
        let v = read_json(path)?;
        Self::from_value(path, &v, hist_steps)
    }

    /// Read SCENE.json for `model`, loading the agents' `context` crops when the model uses
    /// raster context (and refusing them when it does not).
    pub fn read_for_model(path: &str, model: &Model) -> CliResult<Self> {
        let mut sf = Self::read(path, model.hist_steps())?;
        sf.load_contexts(model)?;
        let scene = std::mem::take(&mut sf.scene);
        sf.scene = crate::scene_memory::attach(path, &sf.memory, model, scene)?;
        Ok(sf)
    }

    /// Load every agent's context PNG into the scene, checked against the model's crop size.
    pub fn load_contexts(&mut self, model: &Model) -> CliResult<()> {
        let c = model.config();
        let file = &self.path;
        if !c.use_context {
            if let Some(n) = self.context_files.iter().position(Option::is_some) {
                fail!(
                    "{file}: {} has a `context` image, but model {} has no raster context (use_context = false)",
                    self.who(n),
                    model.name()
                );
            }
            return Ok(());
        }
        let (h, w) = (c.context_height, c.context_width);
        let mut images = Vec::with_capacity(self.len());
        for (n, file_of) in self.context_files.iter().enumerate() {
            let Some((_, resolved)) = file_of else {
                fail!(
                    "{file}: {} has no `context`: model {} uses raster context and needs an RGB PNG of {w} x {h} pixels (width x height) per agent",
                    self.who(n),
                    model.name()
                );
            };
            let img = crate::files::read_context_png(resolved)?;
            if (img.height, img.width) != (h, w) {
                fail!(
                    "{resolved}: context of {} is {} x {} pixels (width x height), model {} needs {w} x {h}",
                    self.who(n),
                    img.width,
                    img.height,
                    model.name()
                );
            }
            images.push(img);
        }
        self.scene.contexts = Some(images);
        Ok(())
    }

    pub fn from_value(file: &str, v: &Value, hist_steps: usize) -> CliResult<Self> {
        let top = object(v, file, "the scene")?;
        check_keys(top, &["agents", "neighbors", "memory"], file, "")?;
        let agents = match top.get("agents") {
            Some(Value::Array(a)) => a,
            Some(other) => fail!("{file}: `agents` is {}, expected a list", kind(other)),
            None => fail!("{file}: no `agents` list"),
        };
        if agents.is_empty() {
            fail!("{file}: scene has no agents");
        }
        let mut ids = Vec::with_capacity(agents.len());
        let mut index = HashMap::new();
        let mut out = Vec::with_capacity(agents.len());
        let mut context_files = Vec::with_capacity(agents.len());
        for (n, a) in agents.iter().enumerate() {
            let obj = object(a, file, &format!("agent {n}"))?;
            let id = match obj.get("id") {
                Some(idv) => {
                    agent_id::parse(idv).map_err(|e| CliError(format!("{file}: agent {n}: {e}")))?
                }
                None => fail!("{file}: agent {n}: no `id`"),
            };
            let shown = agent_id::display(&id);
            let who = format!("{file}: agent {n} (id {shown})");
            check_keys(
                obj,
                &["id", "history", "heading", "context"],
                file,
                &format!("agent {n} (id {shown}): "),
            )?;
            let key = agent_id::key(&id);
            if let Some(&m) = index.get(&key) {
                fail!("{who}: id {shown} is already used by agent {m}");
            }
            index.insert(key, n);
            let Some(hv) = obj.get("history") else {
                fail!("{who}: no `history`");
            };
            let hist = path(hv, "history position").map_err(|e| CliError(format!("{who}: {e}")))?;
            if hist.len() != hist_steps {
                fail!(
                    "{who}: history has {} positions, the model needs exactly {hist_steps}",
                    hist.len()
                );
            }
            let mut agent = Agent::new(&hist);
            match obj.get("heading") {
                None | Some(Value::Null) => {}
                Some(h) => {
                    let h = number(h, "heading").map_err(|e| CliError(format!("{who}: {e}")))?;
                    agent = agent.with_heading(h);
                }
            }
            context_files.push(match obj.get("context") {
                None | Some(Value::Null) => None,
                Some(Value::String(p)) => Some((p.clone(), resolve_beside(file, p))),
                Some(other) => fail!(
                    "{who}: `context` is {}, expected the path of a PNG (relative to the scene file)",
                    kind(other)
                ),
            });
            ids.push(id);
            out.push(agent);
        }
        let mut scene = Scene::new(out);
        let mut sf = SceneFile {
            path: file.to_string(),
            scene: Scene::default(),
            ids,
            index,
            context_files,
            memory: match top.get("memory") {
                None | Some(Value::Null) => Vec::new(),
                Some(m) => crate::scene_memory::parse(file, m)?,
            },
        };
        match top.get("neighbors") {
            None | Some(Value::Null) => {}
            Some(nv) => scene = scene.with_neighbors(sf.neighbor_lists(nv)?),
        }
        sf.scene = scene;
        Ok(sf)
    }

    pub fn len(&self) -> usize {
        self.ids.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Display form of every id, by agent index.
    pub fn id_names(&self) -> Vec<String> {
        self.ids.iter().map(agent_id::display).collect()
    }

    pub fn who(&self, n: usize) -> String {
        match self.ids.get(n) {
            Some(id) => format!("agent {n} (id {})", agent_id::display(id)),
            None => format!("agent {n}"),
        }
    }

    /// The agent index of an id given as a JSON object key.
    pub fn lookup_key(&self, key: &str) -> Option<usize> {
        self.index.get(key).copied()
    }

    /// The agent index of an id given as a JSON value.
    pub fn lookup_value(&self, v: &Value) -> Result<usize, String> {
        let id = agent_id::parse(v).map_err(|e| e.to_string())?;
        self.lookup_key(&agent_id::key(&id))
            .ok_or_else(|| format!("unknown agent id {}", agent_id::display(&id)))
    }

    /// `{"7": [3, 9], ...}` → per-index lists; agents absent from the map have no neighbours.
    fn neighbor_lists(&self, v: &Value) -> CliResult<Vec<Vec<usize>>> {
        let file = &self.path;
        let map = object(v, file, "`neighbors`")?;
        let mut lists = vec![Vec::new(); self.len()];
        for (key, list) in map {
            let Some(n) = self.lookup_key(key) else {
                fail!("{file}: neighbors: unknown agent id {key:?}");
            };
            let who = format!("{file}: neighbors of {}", self.who(n));
            let Some(items) = list.as_array() else {
                fail!("{who}: {} instead of a list of ids", kind(list));
            };
            for item in items {
                let m = self
                    .lookup_value(item)
                    .map_err(|e| CliError(format!("{who}: {e}")))?;
                if m == n {
                    fail!("{who}: an agent cannot be its own neighbour");
                }
                let Some(list) = lists.get_mut(n) else {
                    fail!("{who}: no such agent");
                };
                if list.contains(&m) {
                    fail!("{who}: {} is listed twice", self.who(m));
                }
                list.push(m);
            }
        }
        Ok(lists)
    }

    /// FUT.json `{"futures": {"7": [[x, y], ...]}}` → (agent index, path) in file order, each
    /// path checked to have `fut_steps` finite positions.
    pub fn read_futures(&self, file: &str, fut_steps: usize) -> CliResult<Vec<(usize, Path2)>> {
        let v = read_json(file)?;
        let top = object(&v, file, "the file")?;
        check_keys(top, &["futures"], file, "")?;
        let Some(fv) = top.get("futures") else {
            fail!("{file}: no `futures` object");
        };
        let map = object(fv, file, "`futures`")?;
        let mut out: Vec<(usize, Path2)> = Vec::with_capacity(map.len());
        for (key, pv) in map {
            let Some(n) = self.lookup_key(key) else {
                fail!(
                    "{file}: futures: unknown agent id {key:?} (not in {})",
                    self.path
                );
            };
            let who = format!("{file}: {}", self.who(n));
            let p = path(pv, "future position").map_err(|e| CliError(format!("{who}: {e}")))?;
            if p.len() != fut_steps {
                fail!(
                    "{who}: future has {} positions, the model predicts exactly {fut_steps}",
                    p.len()
                );
            }
            out.push((n, p));
        }
        Ok(out)
    }

    /// Every agent's future from FUT.json, by index; `fallback` fills agents the file omits
    /// (e.g. agents whose plans are given), anyone else missing is an error.
    pub fn all_futures(
        &self,
        file: &str,
        fut_steps: usize,
        fallback: &[(usize, Path2)],
    ) -> CliResult<Vec<Path2>> {
        let mut slots: Vec<Option<Path2>> = vec![None; self.len()];
        for (n, p) in self.read_futures(file, fut_steps)? {
            if let Some(slot) = slots.get_mut(n) {
                *slot = Some(p);
            }
        }
        for (n, p) in fallback {
            if let Some(slot @ None) = slots.get_mut(*n) {
                *slot = Some(p.clone());
            }
        }
        slots
            .into_iter()
            .enumerate()
            .map(|(n, p)| {
                p.ok_or_else(|| {
                    CliError(format!(
                        "{file}: {} has no future (every agent's true future is needed)",
                        self.who(n)
                    ))
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn scene(id: Value) -> Value {
        json!({"agents": [
            {"id": id, "history": [[0, 0], [1, 0]]},
            {"id": "b", "history": [[0, 1], [1, 1]]},
        ], "neighbors": {"3": ["b"]}})
    }

    #[test]
    fn scene_ids_follow_the_one_agent_id_rule() {
        // An integral float is the integer: `"3"` in `neighbors` finds it.
        let sf = SceneFile::from_value("s.json", &scene(json!(3.0)), 2).unwrap();
        assert_eq!(sf.ids[0], AgentId::Int(3));
        assert_eq!(sf.id_names(), vec!["3", "\"b\""]);
        for (id, why) in [
            (json!(1.5), "agent 0: id 1.5 is not an integer"),
            (json!(""), "agent 0: id is an empty string"),
            (
                json!(null),
                "agent 0: id is null, expected an integer or a string",
            ),
        ] {
            let e = SceneFile::from_value("s.json", &scene(id), 2)
                .err()
                .unwrap()
                .0;
            assert_eq!(e, format!("s.json: {why}"));
        }
    }
}
