//! Reading the parity fixtures written by `training/make_fixtures.py`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use mfp_core::scene_flow::{FlowSample, SceneMemory};
use mfp_core::{Agent, ContextImage, Model, Scene};
use safetensors::{Dtype, SafeTensors};

/// Scene-memory samples at time 0 of flat `[M, 2]` positions and velocities.
pub fn flow_samples(pos: &[f64], vel: &[f64]) -> Vec<FlowSample> {
    pos.chunks_exact(2)
        .zip(vel.chunks_exact(2))
        .map(|(p, v)| FlowSample {
            time: 0.0,
            position: [p[0], p[1]],
            velocity: [v[0], v[1]],
        })
        .collect()
}

pub fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// Every `NAME.case.safetensors`, sorted.
pub fn case_names() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(fixture_dir())
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter_map(|e| {
                    let n = e.file_name().to_string_lossy().to_string();
                    n.strip_suffix(".case.safetensors").map(str::to_string)
                })
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

pub struct Case {
    pub name: String,
    bytes: Vec<u8>,
    pub meta: serde_json::Value,
}

impl Case {
    pub fn load(name: &str) -> Case {
        let path = fixture_dir().join(format!("{name}.case.safetensors"));
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let (_, meta) = SafeTensors::read_metadata(&bytes).expect("fixture header");
        let json = meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get("mfp.case").cloned())
            .expect("mfp.case metadata");
        Case {
            name: name.to_string(),
            meta: serde_json::from_str(&json).expect("mfp.case json"),
            bytes,
        }
    }

    pub fn model(&self) -> Model {
        let file = self.meta["model"].as_str().expect("model name");
        Model::load(fixture_dir().join(file)).expect("fixture model loads")
    }

    fn st(&self) -> SafeTensors<'_> {
        SafeTensors::deserialize(&self.bytes).expect("fixture tensors")
    }

    pub fn has(&self, name: &str) -> bool {
        self.st().tensor(name).is_ok()
    }

    pub fn shape(&self, name: &str) -> Vec<usize> {
        self.st().tensor(name).expect(name).shape().to_vec()
    }

    /// Any float tensor as f64.
    pub fn f64s(&self, name: &str) -> Vec<f64> {
        let st = self.st();
        let v = st
            .tensor(name)
            .unwrap_or_else(|_| panic!("{}: no tensor {name}", self.name));
        match v.dtype() {
            Dtype::F32 => v
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64)
                .collect(),
            Dtype::F64 => v
                .data()
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect(),
            d => panic!("{name}: dtype {d:?}"),
        }
    }

    pub fn i64s(&self, name: &str) -> Vec<i64> {
        let st = self.st();
        let v = st.tensor(name).expect(name);
        assert_eq!(v.dtype(), Dtype::I64, "{name}");
        v.data()
            .chunks_exact(8)
            .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }

    pub fn n_agents(&self) -> usize {
        self.shape("hist")[0]
    }

    pub fn given(&self) -> Vec<usize> {
        self.meta["given"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_u64())
                    .map(|v| v as usize)
                    .collect()
            })
            .unwrap_or_default()
    }

    pub fn scene(&self) -> Scene {
        let shape = self.shape("hist");
        let (n, h) = (shape[0], shape[1]);
        let hist = self.f64s("hist");
        let headings = self.has("headings").then(|| self.f64s("headings"));
        let agents = (0..n)
            .map(|a| {
                let pts: Vec<[f64; 2]> = (0..h)
                    .map(|t| [hist[(a * h + t) * 2], hist[(a * h + t) * 2 + 1]])
                    .collect();
                let agent = Agent::new(&pts);
                match &headings {
                    Some(hd) => agent.with_heading(hd[a]),
                    None => agent,
                }
            })
            .collect();
        let offsets = self.i64s("nbr_offsets");
        let index = self.i64s("nbr_index");
        let lists = (0..n)
            .map(|a| {
                index[offsets[a] as usize..offsets[a + 1] as usize]
                    .iter()
                    .map(|&m| m as usize)
                    .collect()
            })
            .collect();
        let mut scene = Scene::new(agents).with_neighbors(lists);
        if let Some(memory) = self.memory() {
            scene = scene.with_memory(Arc::new(memory));
        }
        match self.contexts() {
            Some(c) => scene.with_contexts(c),
            None => scene,
        }
    }

    /// `mem_pos` / `mem_vel` (world frame) as the scene memory of the case model's
    /// `scene_flow` parameters.
    pub fn memory(&self) -> Option<SceneMemory> {
        if !self.has("mem_pos") {
            return None;
        }
        let params = self
            .model()
            .config()
            .scene_flow
            .expect("a memory needs a scene_flow model");
        let samples = flow_samples(&self.f64s("mem_pos"), &self.f64s("mem_vel"));
        let mut memory = SceneMemory::new(params, samples.len().max(1)).expect("memory");
        memory.observe(&samples).expect("finite samples");
        Some(memory)
    }

    /// `context` (`[N, 3, H, W]`, u8 or f32) as per-agent images.
    pub fn contexts(&self) -> Option<Vec<ContextImage>> {
        if !self.has("context") {
            return None;
        }
        let shape = self.shape("context");
        let (n, h, w) = (shape[0], shape[2], shape[3]);
        assert_eq!(shape[1], 3, "context channels");
        let st = self.st();
        let v = st.tensor("context").expect("context");
        let all: Vec<f32> = match v.dtype() {
            Dtype::U8 => v.data().iter().map(|&b| b as f32).collect(),
            _ => self.f64s("context").iter().map(|&x| x as f32).collect(),
        };
        let per = 3 * h * w;
        Some(
            (0..n)
                .map(|a| ContextImage::new(h, w, all[a * per..(a + 1) * per].to_vec()).unwrap())
                .collect(),
        )
    }

    /// `fut` as per-agent world paths.
    pub fn futures(&self) -> Vec<Vec<[f64; 2]>> {
        let shape = self.shape("fut");
        let (n, t) = (shape[0], shape[1]);
        let f = self.f64s("fut");
        (0..n)
            .map(|a| {
                (0..t)
                    .map(|s| [f[(a * t + s) * 2], f[(a * t + s) * 2 + 1]])
                    .collect()
            })
            .collect()
    }
}

/// Largest |a − b| and where it is.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> (f64, usize) {
    assert_eq!(a.len(), b.len(), "length mismatch");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .enumerate()
        .fold(
            (0.0, 0),
            |(m, i), (j, d)| if d > m || d.is_nan() { (d, j) } else { (m, i) },
        )
}

/// World means `[N, K, T, 2]`, covariances `[N, K, T, 2, 2]` of a prediction, restricted to
/// `agents` (the fixtures' layout).
pub fn world(pred: &mfp_core::Prediction, agents: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let (mut m, mut c) = (vec![], vec![]);
    for &n in agents {
        for k in 0..pred.modes() {
            for t in 0..pred.fut_steps() {
                let mu = pred.mean(n, k, t);
                m.extend([mu.x, mu.y]);
                let s = pred.cov(n, k, t);
                c.extend([s[(0, 0)], s[(0, 1)], s[(1, 0)], s[(1, 1)]]);
            }
        }
    }
    (m, c)
}

/// A fixture tensor shaped `[N, …]` restricted to rows `agents`.
pub fn rows(v: &[f64], n_agents: usize, agents: &[usize]) -> Vec<f64> {
    let w = v.len() / n_agents;
    agents
        .iter()
        .flat_map(|&n| v[n * w..(n + 1) * w].to_vec())
        .collect()
}

/// Gaussian2d of our raw outputs: (mu_x, mu_y, exp, exp, tanh), `[K, T, N, 5]`.
pub fn gaussian2d(raw: &[f32]) -> Vec<f64> {
    raw.chunks_exact(5)
        .flat_map(|r| {
            [
                r[0] as f64,
                r[1] as f64,
                (r[2] as f64).exp(),
                (r[3] as f64).exp(),
                (r[4] as f64).tanh(),
            ]
        })
        .collect()
}

/// The given futures `(agent, path)` of the case's hypothetical rollout, from `fut`.
pub fn given_futures(case: &Case, fut: &[Vec<[f64; 2]>]) -> Vec<(usize, Vec<[f64; 2]>)> {
    case.given()
        .into_iter()
        .map(|g| (g, fut[g].clone()))
        .collect()
}

/// The rollout a fixture names (`"independent"`, …, `"hypothetical"`), fed `fut` / `given`.
pub fn rollout_named<'a>(
    name: &str,
    fut: &'a [Vec<[f64; 2]>],
    given: &'a [(usize, Vec<[f64; 2]>)],
) -> Option<mfp_core::Rollout<'a>> {
    use mfp_core::Rollout;
    Some(match name {
        "independent" => Rollout::Independent,
        "interactive" => Rollout::Interactive,
        "teacher" => Rollout::Teacher(fut),
        "classmates" => Rollout::Classmates(fut),
        "causal" => Rollout::Causal(fut),
        "hypothetical" => Rollout::Hypothetical(given),
        _ => return None,
    })
}

/// A small seeded-model architecture for property checks.
pub fn small_config(modes: usize, pov: mfp_core::PointOfView) -> mfp_core::ModelConfig {
    let mut c = mfp_core::ModelConfig::reference(modes);
    c.hist_steps = 6;
    c.fut_steps = 8;
    c.encoder_size = 16;
    c.decoder_size = 24;
    c.input_embedding_size = 8;
    c.dyn_embedding_size = 8;
    c.nbr_atten_embedding_size = 12;
    c.dec_nbr_enc_size = 4;
    c.point_of_view = pov;
    c
}

/// Agents walking on gently curving paths around `origin`.
pub fn walking(origin: [f64; 2], n: usize, steps: usize) -> Scene {
    let agents = (0..n)
        .map(|a| {
            let (a, speed) = (a as f64, 1.0 + 0.3 * a as f64);
            let pts: Vec<[f64; 2]> = (0..steps)
                .map(|t| {
                    let t = t as f64 * 0.4;
                    let th = 0.7 * a + 0.1 * t;
                    [
                        origin[0] + 3.0 * a + speed * t * th.cos(),
                        origin[1] - 2.0 * a + speed * t * th.sin(),
                    ]
                })
                .collect();
            Agent::new(&pts)
        })
        .collect();
    Scene::new(agents)
}
