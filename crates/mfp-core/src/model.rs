//! `Model`: a loaded MFP network and the operations users call on it.

#[cfg(feature = "fs")]
use std::path::Path;

use std::sync::Arc;

use nalgebra::Vector2;
#[cfg(feature = "sha256")]
use sha2::{Digest, Sha256};

use crate::attention::{attention_weights, history_feature, EdgeGeometry};
use crate::config::{ModelConfig, PointOfView, Prior};
use crate::context::encode_contexts;
use crate::encoder::{encode_histories, history_input};
use crate::error::{MfpError, Result};
use crate::futures::{check_futures, check_path, feed};
use crate::gaussian::{log_softmax_into, LocalGaussian};
use crate::pov::{estimate_heading, Frame};
use crate::prediction::{Likelihood, Prediction};
use crate::prior::{
    base_paths_into, flow_paths_into, mode_base_offset, mode_split, prior_turn_rate,
    prior_velocity, PriorState,
};
use crate::rollout;
use crate::scene::{Neighbors, Scene};
use crate::time_correlation::TimeCorrelation;
#[cfg(feature = "random-model")]
pub use crate::weights::random_model_bytes;
use crate::weights::{read_config, ModelParams, TensorStore};
use crate::workspace::{zeroed, Workspace};

pub use crate::limits::{MAX_EDGES, MAX_LOCAL_OFFSET};

mod precision;

pub use crate::futures::{Path2, Rollout};

/// Intermediate results of the encoding stage, kept for inspection and parity tests.
#[derive(Debug, Clone)]
pub struct Encoding {
    pub frames: Vec<Frame>,
    /// Headings actually used by a rotating point of view (given or estimated).
    pub headings: Vec<f64>,
    /// Per agent the prior's velocity per step, in its point of view (zeros without a prior).
    pub prior_velocity: Vec<[f64; 2]>,
    /// Per agent the constant-turn-rate prior's turn per step (radians, counter-clockwise;
    /// zeros with any other prior).
    pub prior_turn_rate: Vec<f64>,
    /// `[N, fut_steps]` world positions of the scene-flow prior's paths (empty with any other
    /// prior, or when the scene had no memory and the prior no speed trend: constant velocity
    /// then); `[2, N, fut_steps]` with modes without the trend (`scene_flow.plain_modes`): the
    /// trended paths, then the plain ones.
    pub prior_flow: Vec<[f64; 2]>,
    /// `[N, layers·encoder_size]`.
    pub raw_enc: Vec<f32>,
    /// `[N, dyn_embedding_size]`.
    pub hist_enc: Vec<f32>,
    pub neighbors: Neighbors,
    pub geometry: Vec<EdgeGeometry>,
    /// `[num_slots, edges]`.
    pub atten: Vec<f32>,
    /// `[N, nbr_atten_embedding_size]`.
    pub nbr_atten_enc: Vec<f32>,
    /// `[N, 64]` raster-context features (empty without `use_context`).
    pub context_enc: Vec<f32>,
    /// `[N, enc_size]` = `[nbr_atten_enc; hist_enc]` (`; context_enc` with `use_context`).
    pub enc: Vec<f32>,
    /// `[N, K]` mode-head logits.
    pub mode_logits: Vec<f32>,
}

#[derive(Debug, Clone)]
pub struct Model {
    config: ModelConfig,
    params: ModelParams,
    /// `config.time_correlation` factored once; shared with every prediction.
    time_corr: Option<Arc<TimeCorrelation>>,
    #[cfg(feature = "sha256")]
    hash: String,
    #[cfg(feature = "keep-file")]
    file: FileBytes,
}

/// The model file a [`Model`] was parsed from, kept so that the model can travel (pickled,
/// sent to another process) as exactly the file its [`hash`](Model::hash) names; shared by
/// clones.
#[cfg(feature = "keep-file")]
#[derive(Clone)]
struct FileBytes(std::sync::Arc<[u8]>);

#[cfg(feature = "keep-file")]
impl std::fmt::Debug for FileBytes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "FileBytes({} bytes)", self.0.len())
    }
}

impl Model {
    /// Parse a model file held in memory. Never panics on malformed input.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let config = read_config(bytes)?;
        let store = TensorStore::new(bytes)?;
        let params = ModelParams::from_store(&config, &store)?;
        let time_corr = match &config.time_correlation {
            Some(rows) => Some(Arc::new(TimeCorrelation::new(rows, config.fut_steps)?)),
            None => None,
        };
        Ok(Model {
            config,
            params,
            time_corr,
            #[cfg(feature = "sha256")]
            hash: hex(&Sha256::digest(bytes)),
            #[cfg(feature = "keep-file")]
            file: FileBytes(bytes.into()),
        })
    }

    /// Load a model file; errors name the file.
    #[cfg(feature = "fs")]
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| MfpError::io(path.display(), &e))?;
        Model::from_bytes(&bytes).map_err(|e| MfpError::InFile {
            path: path.display().to_string(),
            error: Box::new(e),
        })
    }

    /// A model with seeded random weights (uniform in ±1/√fan_in, PyTorch's default scale) and
    /// a small `y_mean`, for tests, examples and benchmarks.
    #[cfg(feature = "random-model")]
    pub fn random(config: &ModelConfig, seed: u64) -> Result<Self> {
        Model::from_bytes(&random_model_bytes(config, seed)?)
    }

    pub fn config(&self) -> &ModelConfig {
        &self.config
    }
    pub fn name(&self) -> &str {
        &self.config.name
    }
    /// The correlation of a mode's errors across the horizon, if the model has one.
    pub fn time_correlation(&self) -> Option<&TimeCorrelation> {
        self.time_corr.as_deref()
    }
    /// SHA-256 of the model file, hex.
    #[cfg(feature = "sha256")]
    pub fn hash(&self) -> &str {
        &self.hash
    }
    /// The model file this model was parsed from ([`Model::from_bytes`] of it gives the same
    /// model and hash): how a model is sent to another process.
    #[cfg(feature = "keep-file")]
    pub fn to_bytes(&self) -> &[u8] {
        &self.file.0
    }
    pub fn params(&self) -> &ModelParams {
        &self.params
    }
    /// Trained parameters, as the reference counts them ([`crate::weights::parameter_count`]).
    pub fn parameter_count(&self) -> usize {
        crate::weights::parameter_count(&self.config)
    }
    pub fn modes(&self) -> usize {
        self.config.modes
    }
    pub fn hist_steps(&self) -> usize {
        self.config.hist_steps
    }
    pub fn fut_steps(&self) -> usize {
        self.config.fut_steps
    }

    /// Points of view, history encodings, attention and the mode head, kept for inspection.
    pub fn encode(&self, scene: &Scene) -> Result<Encoding> {
        let mut ws = Workspace::with_threads(1);
        self.encode_into(&mut ws, scene)?;
        Ok(Encoding {
            frames: ws.frames,
            headings: ws.headings,
            prior_velocity: ws.prior_velocity,
            prior_turn_rate: ws.prior_turn_rate,
            prior_flow: ws.prior_flow,
            raw_enc: ws.raw_enc,
            hist_enc: ws.hist_enc,
            neighbors: ws.neighbors,
            geometry: ws.geometry,
            atten: ws.atten,
            nbr_atten_enc: ws.nbr_atten_enc,
            context_enc: ws.context_enc,
            enc: ws.enc,
            mode_logits: ws.mode_logits,
        })
    }

    /// Predict every agent's mixture of futures (allocates a workspace; a real-time caller
    /// keeps one and uses [`predict_into`](Self::predict_into)).
    pub fn predict(&self, scene: &Scene, rollout: Rollout<'_>) -> Result<Prediction> {
        let mut ws = Workspace::default();
        let mut out = Prediction::default();
        self.predict_into(&mut ws, scene, rollout, &mut out)?;
        Ok(out)
    }

    /// Predict into `out`, reusing the buffers of `ws` and `out`: once both have seen a scene of
    /// this size, the call allocates nothing.
    pub fn predict_into(
        &self,
        ws: &mut Workspace,
        scene: &Scene,
        rollout: Rollout<'_>,
        out: &mut Prediction,
    ) -> Result<()> {
        if scene.is_empty() {
            return self.empty_into(rollout, out);
        }
        // One pool entry per prediction: the encoder's and the rollout's parallel parts then
        // run as nested (in-pool) calls.
        ws.threads.entry().install(|| {
            self.encode_into(ws, scene)?;
            self.rollout_into(ws, rollout, out)
        })
    }

    /// The prediction of a scene without agents: no mixtures, the model's K and T, so that a
    /// live loop whose sensors see nobody needs no special case. Plans or futures given for
    /// agents of an empty scene are still refused.
    fn empty_into(&self, rollout: Rollout<'_>, out: &mut Prediction) -> Result<()> {
        match rollout {
            Rollout::Teacher(f) | Rollout::Classmates(f) | Rollout::Causal(f) => {
                check_futures(self.fut_steps(), "futures", f, 0, |_| Vector2::zeros())?;
            }
            Rollout::Hypothetical(given) => {
                if let Some((n, _)) = given.first() {
                    return Err(MfpError::argument(
                        "given",
                        format!("agent index {n} is out of range (scene has 0 agents)"),
                    ));
                }
            }
            Rollout::Independent | Rollout::Interactive => {}
        }
        out.n_agents = 0;
        out.modes = self.config.modes;
        out.fut_steps = self.config.fut_steps;
        out.time_corr.clone_from(&self.time_corr);
        out.log_mode_probs.clear();
        out.gaussians.clear();
        out.frames.clear();
        out.plans.clear();
        out.raw.clear();
        if let Some(pos) = &mut out.pos_enc {
            pos.clear();
        }
        Ok(())
    }

    /// Roll out an existing encoding.
    pub fn decode(&self, enc: &Encoding, rollout: Rollout<'_>) -> Result<Prediction> {
        let mut ws = Workspace::default();
        ws.frames.clone_from(&enc.frames);
        ws.headings.clone_from(&enc.headings);
        ws.prior_velocity.clone_from(&enc.prior_velocity);
        ws.prior_turn_rate.clone_from(&enc.prior_turn_rate);
        ws.prior_flow.clone_from(&enc.prior_flow);
        ws.raw_enc.clone_from(&enc.raw_enc);
        ws.hist_enc.clone_from(&enc.hist_enc);
        ws.neighbors.clone_from(&enc.neighbors);
        ws.geometry.clone_from(&enc.geometry);
        ws.atten.clone_from(&enc.atten);
        ws.nbr_atten_enc.clone_from(&enc.nbr_atten_enc);
        ws.context_enc.clone_from(&enc.context_enc);
        ws.enc.clone_from(&enc.enc);
        ws.mode_logits.clone_from(&enc.mode_logits);
        let mut out = Prediction::default();
        self.rollout_into(&mut ws, rollout, &mut out)?;
        Ok(out)
    }

    fn encode_into(&self, ws: &mut Workspace, scene: &Scene) -> Result<()> {
        let cfg = &self.config;
        scene.validate(cfg.hist_steps)?;
        scene.validate_contexts(
            cfg.use_context
                .then_some((cfg.context_height, cfg.context_width)),
        )?;
        scene.validate_memory(match cfg.prior {
            Prior::SceneFlow => cfg.scene_flow.as_ref(),
            _ => None,
        })?;
        scene.neighbor_lists_into(&cfg.neighbors, &mut ws.neighbors)?;
        let rows = scene.len();
        ws.headings.clear();
        ws.headings.resize(rows, 0.0);
        ws.frames.clear();
        for (n, a) in scene.agents.iter().enumerate() {
            ws.frames.push(match cfg.point_of_view {
                PointOfView::Translate => Frame::translate(a.position()),
                PointOfView::Rotate => {
                    let h = a
                        .heading
                        .or_else(|| estimate_heading(&a.history))
                        .unwrap_or(0.0);
                    ws.headings[n] = h;
                    Frame::rotate(a.position(), h)
                }
            });
        }
        ws.prior_velocity.clear();
        ws.prior_turn_rate.clear();
        for (a, f) in scene.agents.iter().zip(&ws.frames) {
            let fit = cfg.prior_fit_steps();
            let (v, w) = match cfg.prior {
                Prior::None => ([0.0; 2], 0.0),
                Prior::ConstantVelocity | Prior::SceneFlow => {
                    (prior_velocity(f, &a.history, fit), 0.0)
                }
                Prior::ConstantTurnRate => (
                    prior_velocity(f, &a.history, fit),
                    prior_turn_rate(f, &a.history, cfg.prior_turn_steps()),
                ),
            };
            ws.prior_velocity.push(v);
            ws.prior_turn_rate.push(w);
        }
        ws.prior_flow.clear();
        if let (Prior::SceneFlow, Some(params)) = (cfg.prior, cfg.scene_flow.as_ref()) {
            let histories = scene.agents.iter().map(|a| a.history.as_slice());
            let memory = scene.memory.as_deref();
            let state = (ws.frames.as_slice(), ws.prior_velocity.as_slice());
            flow_paths_into(
                params,
                memory,
                histories,
                state,
                cfg.fut_steps,
                &mut ws.prior_flow,
            );
        }
        // Time-major encoder inputs, [encoder_steps, N, 2]: local positions or displacements.
        zeroed(&mut ws.local, cfg.encoder_steps() * rows * 2);
        for (n, (a, f)) in scene.agents.iter().zip(&ws.frames).enumerate() {
            let mut prev = None;
            for (t, p) in a.history.iter().enumerate() {
                let l = f.to_local(*p);
                if l.norm() > MAX_LOCAL_OFFSET {
                    return Err(MfpError::agent(
                        n,
                        format!(
                            "history position {t} lies {:.3e} from the current position (more \
                             than {MAX_LOCAL_OFFSET:e}: not a trajectory the network can encode)",
                            l.norm()
                        ),
                    ));
                }
                if let Some((s, x)) = history_input(cfg, t, prev, l) {
                    ws.local[(s * rows + n) * 2] = x[0];
                    ws.local[(s * rows + n) * 2 + 1] = x[1];
                }
                prev = Some(l);
            }
        }
        encode_histories(&self.params.encoder, cfg, ws, rows);
        if ws.neighbors.edges() > MAX_EDGES {
            return Err(MfpError::argument(
                "neighbors",
                format!(
                    "{} neighbour edges in one scene (at most {MAX_EDGES})",
                    ws.neighbors.edges()
                ),
            ));
        }
        ws.geometry.clear();
        for n in 0..rows {
            for &m in ws.neighbors.of(n) {
                let d = (ws.frames[m].origin - ws.frames[n].origin).norm();
                if d > MAX_LOCAL_OFFSET {
                    return Err(MfpError::Neighbor {
                        agent: n,
                        reason: format!(
                            "agent {m} is {d:.3e} away (more than {MAX_LOCAL_OFFSET:e})"
                        ),
                    });
                }
                ws.geometry
                    .push(EdgeGeometry::between(&ws.frames[n], &ws.frames[m]));
            }
        }
        attention_weights(&self.params.attention, cfg, ws, rows);
        history_feature(&self.params.attention, cfg, ws, rows);
        let (na, dy, cx) = (
            cfg.nbr_atten_embedding_size,
            cfg.dyn_embedding_size,
            cfg.context_size(),
        );
        match (&self.params.context, &scene.contexts) {
            // validate_contexts checked one image per agent.
            (Some(ctx), Some(images)) => encode_contexts(ctx, &images[..rows], ws),
            _ => zeroed(&mut ws.context_enc, 0),
        }
        let e = na + dy + cx;
        zeroed(&mut ws.enc, rows * e);
        for n in 0..rows {
            let row = &mut ws.enc[n * e..(n + 1) * e];
            row[..na].copy_from_slice(&ws.nbr_atten_enc[n * na..(n + 1) * na]);
            row[na..na + dy].copy_from_slice(&ws.hist_enc[n * dy..(n + 1) * dy]);
            row[na + dy..].copy_from_slice(&ws.context_enc[n * cx..(n + 1) * cx]);
        }
        zeroed(&mut ws.mode_logits, rows * cfg.modes);
        self.params
            .op_modes
            .forward(&ws.enc, rows, &mut ws.mode_logits);
        Ok(())
    }

    fn rollout_into(
        &self,
        ws: &mut Workspace,
        rollout: Rollout<'_>,
        out: &mut Prediction,
    ) -> Result<()> {
        let cfg = &self.config;
        let rows = ws.frames.len();
        let steps = cfg.fut_steps;
        ws.feeds.reset(rows, steps);
        reset_plans(&mut out.plans, rows);
        let stepwise = match rollout {
            Rollout::Independent => false,
            Rollout::Interactive => true,
            Rollout::Teacher(f) | Rollout::Classmates(f) | Rollout::Causal(f) => {
                check_futures(steps, "futures", f, rows, |n| ws.frames[n].origin)?;
                let (lag, ego) = match rollout {
                    Rollout::Teacher(_) => (0, true),
                    Rollout::Classmates(_) => (0, false),
                    _ => (1, true),
                };
                for (n, path) in f.iter().enumerate() {
                    ws.feeds.q_fixed[n] = true;
                    ws.feeds.ego_fixed[n] = ego;
                    for t in 0..steps {
                        let r = feed(cfg.prior, &self.params.y_mean, &ws.frames[n], path, t, lag);
                        ws.feeds.q[n * steps + t] = r;
                        ws.feeds.ego[n * steps + t] = r;
                    }
                }
                true
            }
            Rollout::Hypothetical(given) => {
                for (n, path) in given {
                    let n = *n;
                    if n >= rows {
                        return Err(MfpError::argument(
                            "given",
                            format!("agent index {n} is out of range (scene has {rows} agents)"),
                        ));
                    }
                    if ws.feeds.q_fixed[n] {
                        return Err(MfpError::argument(
                            "given",
                            format!("agent {n} has two plans"),
                        ));
                    }
                    check_path(steps, "given", n, path, ws.frames[n].origin)?;
                    ws.feeds.q_fixed[n] = true;
                    ws.feeds.ego_fixed[n] = true;
                    for t in 0..steps {
                        let r = feed(cfg.prior, &self.params.y_mean, &ws.frames[n], path, t, 1);
                        ws.feeds.q[n * steps + t] = r;
                        ws.feeds.ego[n * steps + t] = r;
                    }
                    let plan = out.plans[n].get_or_insert_with(Vec::new);
                    plan.clear();
                    plan.extend(path.iter().map(|p| Vector2::new(p[0], p[1])));
                }
                true
            }
        };
        let state = PriorState {
            velocity: &ws.prior_velocity,
            turn_rate: &ws.prior_turn_rate,
            flow: &ws.prior_flow,
            frames: &ws.frames,
            modes: mode_split(cfg),
        };
        base_paths_into(
            cfg.prior,
            &self.params.y_mean,
            &state,
            cfg.prior_turn_decay(),
            &mut ws.prior_base,
        );
        rollout::run(&self.params, cfg, ws, rows, stepwise);
        self.assemble(ws, stepwise, out);
        Ok(())
    }

    /// Exact likelihoods of the agents' true futures (`[N][fut_steps]`, world frame) under the
    /// causal teacher-forced rollout.
    pub fn log_likelihood(&self, scene: &Scene, futures: &[Path2]) -> Result<Likelihood> {
        let pred = self.predict(scene, Rollout::Causal(futures))?;
        Ok(pred.likelihood(futures))
    }

    /// Paper Eq. 6: likelihoods of the other agents' futures given that the `given` agents
    /// follow their plans. Fixed agents are marked not evaluated.
    pub fn conditional_log_likelihood(
        &self,
        scene: &Scene,
        given: &[(usize, Path2)],
        futures: &[Path2],
    ) -> Result<Likelihood> {
        check_futures(self.fut_steps(), "futures", futures, scene.len(), |n| {
            scene.agents[n].position()
        })?;
        let pred = self.predict(scene, Rollout::Hypothetical(given))?;
        Ok(pred.likelihood(futures))
    }

    fn assemble(&self, ws: &Workspace, stepwise: bool, out: &mut Prediction) {
        let cfg = &self.config;
        let (rows, k_n, t_n, pe) = (
            ws.frames.len(),
            cfg.modes,
            cfg.fut_steps,
            cfg.dec_nbr_enc_size,
        );
        out.n_agents = rows;
        out.modes = k_n;
        out.fut_steps = t_n;
        out.raw.clear();
        out.raw.resize(k_n * t_n * rows * 5, 0.0);
        let pos = out.pos_enc.get_or_insert_with(Vec::new);
        pos.clear();
        if stepwise {
            pos.resize(k_n * t_n * rows * pe, 0.0);
        }
        for task in &ws.tasks {
            for t in 0..t_n {
                let dst = ((task.mode * t_n + t) * rows + task.row0) * 5;
                let src = t * task.rows * 5;
                out.raw[dst..dst + task.rows * 5]
                    .copy_from_slice(&task.raw[src..src + task.rows * 5]);
                if stepwise {
                    let dst = ((task.mode * t_n + t) * rows + task.row0) * pe;
                    let src = t * task.rows * pe;
                    pos[dst..dst + task.rows * pe]
                        .copy_from_slice(&task.pos_hist[src..src + task.rows * pe]);
                }
            }
        }
        if !stepwise {
            out.pos_enc = None;
        }
        out.gaussians.clear();
        let split = mode_split(cfg);
        for n in 0..rows {
            for k in 0..k_n {
                for t in 0..t_n {
                    let i = ((k * t_n + t) * rows + n) * 5;
                    let ym = self.params.y_mean[t];
                    let raw = &out.raw[i..i + 5];
                    out.gaussians.push(match cfg.prior {
                        Prior::None => LocalGaussian::from_raw(raw, ym, cfg.sigma),
                        Prior::ConstantVelocity | Prior::ConstantTurnRate | Prior::SceneFlow => {
                            let at = mode_base_offset(ws.prior_base.len(), rows * t_n, split, k);
                            let b = ws.prior_base[at + n * t_n + t];
                            LocalGaussian::from_raw_base(raw, b, cfg.sigma)
                        }
                    });
                }
            }
        }
        out.log_mode_probs.clear();
        for logits in ws.mode_logits.chunks_exact(k_n) {
            log_softmax_into(logits, &mut out.log_mode_probs);
        }
        out.frames.clone_from(&ws.frames);
        out.time_corr.clone_from(&self.time_corr);
    }
}

/// `plans` of length `rows`, all `None`, keeping the inner buffers of earlier plans alive is not
/// worth the complexity: plans only exist in hypothetical rollouts.
fn reset_plans(plans: &mut Vec<Option<Vec<Vector2<f64>>>>, rows: usize) {
    for p in plans.iter_mut() {
        *p = None;
    }
    plans.resize(rows, None);
}

#[cfg(feature = "sha256")]
fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
