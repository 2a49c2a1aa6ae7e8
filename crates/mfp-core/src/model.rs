//! `Model`: a loaded MFP network and the operations users call on it.

use std::path::Path;

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Uniform};
use sha2::{Digest, Sha256};

use crate::attention::{attention_weights, history_feature, EdgeGeometry};
use crate::config::{ModelConfig, PointOfView};
use crate::encoder::encode_histories;
use crate::error::{MfpError, Result};
use crate::gaussian::{log_softmax, LocalGaussian};
use crate::pov::{estimate_heading, Frame};
use crate::prediction::{Likelihood, Prediction};
use crate::rollout::{self, DecoderInput, Feeds};
use crate::scene::{Neighbors, Scene};
use crate::weights::{read_config, serialize_model, tensor_layout, ModelParams, TensorStore};

/// A world-frame path, one `[x, y]` per future step.
pub type Path2 = Vec<[f64; 2]>;

/// How the decoders roll the future out.
#[derive(Debug, Clone, Copy)]
pub enum Rollout<'a> {
    /// No interaction in the future: `[enc; 0]` at every step (the reference's pre-training mode).
    Independent,
    /// Each step re-encodes the other agents' predicted positions (paper Sec. 3).
    Interactive,
    /// Reference teacher forcing: every agent's given future at the step being predicted.
    Teacher(&'a [Path2]),
    /// Reference classmates forcing: others' given futures, the agent's own predictions.
    Classmates(&'a [Path2]),
    /// Causal teacher forcing: the given futures one step late, so the per-step Gaussians
    /// factorise the joint density; this is what [`Model::log_likelihood`] evaluates under.
    Causal(&'a [Path2]),
    /// Hypothetical (paper Sec. 3.2): the listed agents follow their plans, fed back one step
    /// late like predictions; everyone else reacts.
    Hypothetical(&'a [(usize, Path2)]),
}

/// Intermediate results of the encoding stage, kept for inspection and parity tests.
#[derive(Debug, Clone)]
pub struct Encoding {
    pub frames: Vec<Frame>,
    /// Headings actually used by a rotating point of view (given or estimated).
    pub headings: Vec<f64>,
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
    /// `[N, enc_size]` = `[nbr_atten_enc; hist_enc]`.
    pub enc: Vec<f32>,
    /// `[N, K]` mode-head logits.
    pub mode_logits: Vec<f32>,
}

#[derive(Debug, Clone)]
pub struct Model {
    config: ModelConfig,
    params: ModelParams,
    hash: String,
}

impl Model {
    /// Parse a model file held in memory. Never panics on malformed input.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let config = read_config(bytes)?;
        let store = TensorStore::new(bytes)?;
        let params = ModelParams::from_store(&config, &store)?;
        let hash = hex(&Sha256::digest(bytes));
        Ok(Model {
            config,
            params,
            hash,
        })
    }

    /// Load a model file; errors name the file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| MfpError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Model::from_bytes(&bytes).map_err(|e| MfpError::InFile {
            path: path.display().to_string(),
            error: Box::new(e),
        })
    }

    /// A model with seeded random weights (uniform in ±1/√fan_in, PyTorch's default scale) and
    /// a small `y_mean`, for tests, examples and benchmarks.
    pub fn random(config: &ModelConfig, seed: u64) -> Result<Self> {
        Model::from_bytes(&random_model_bytes(config, seed)?)
    }

    pub fn config(&self) -> &ModelConfig {
        &self.config
    }
    pub fn name(&self) -> &str {
        &self.config.name
    }
    /// SHA-256 of the model file, hex.
    pub fn hash(&self) -> &str {
        &self.hash
    }
    pub fn params(&self) -> &ModelParams {
        &self.params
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

    /// Points of view, history encodings, attention and the mode head.
    pub fn encode(&self, scene: &Scene) -> Result<Encoding> {
        let cfg = &self.config;
        scene.validate(cfg.hist_steps)?;
        let neighbors = scene.neighbor_lists(&cfg.neighbors)?;
        let rows = scene.len();
        let mut headings = vec![0.0; rows];
        let frames: Vec<Frame> = scene
            .agents
            .iter()
            .enumerate()
            .map(|(n, a)| match cfg.point_of_view {
                PointOfView::Translate => Frame::translate(a.position()),
                PointOfView::Rotate => {
                    let h = a
                        .heading
                        .or_else(|| estimate_heading(&a.history))
                        .unwrap_or(0.0);
                    headings[n] = h;
                    Frame::rotate(a.position(), h)
                }
            })
            .collect();
        // Time-major local histories, [hist_steps, N, 2].
        let mut local = vec![0.0f32; cfg.hist_steps * rows * 2];
        for (n, (a, f)) in scene.agents.iter().zip(&frames).enumerate() {
            for (t, p) in a.history.iter().enumerate() {
                let l = f.to_local(*p);
                local[(t * rows + n) * 2] = l.x as f32;
                local[(t * rows + n) * 2 + 1] = l.y as f32;
            }
        }
        let (raw_enc, hist_enc) = encode_histories(&self.params.encoder, cfg, &local, rows);
        let geometry: Vec<EdgeGeometry> = (0..rows)
            .flat_map(|n| {
                neighbors
                    .of(n)
                    .iter()
                    .map(|&m| EdgeGeometry::between(&frames[n], &frames[m]))
                    .collect::<Vec<_>>()
            })
            .collect();
        let atten = attention_weights(&self.params.attention, cfg, &raw_enc, &neighbors, &geometry);
        let nbr_atten_enc =
            history_feature(&self.params.attention, cfg, &atten, &raw_enc, &neighbors);
        let (na, dy) = (cfg.nbr_atten_embedding_size, cfg.dyn_embedding_size);
        let mut enc = vec![0.0f32; rows * (na + dy)];
        for n in 0..rows {
            let row = &mut enc[n * (na + dy)..(n + 1) * (na + dy)];
            row[..na].copy_from_slice(&nbr_atten_enc[n * na..(n + 1) * na]);
            row[na..].copy_from_slice(&hist_enc[n * dy..(n + 1) * dy]);
        }
        let mut mode_logits = vec![0.0f32; rows * cfg.modes];
        self.params.op_modes.forward(&enc, rows, &mut mode_logits);
        Ok(Encoding {
            frames,
            headings,
            raw_enc,
            hist_enc,
            neighbors,
            geometry,
            atten,
            nbr_atten_enc,
            enc,
            mode_logits,
        })
    }

    /// Predict every agent's mixture of futures.
    pub fn predict(&self, scene: &Scene, rollout: Rollout<'_>) -> Result<Prediction> {
        let enc = self.encode(scene)?;
        self.decode(&enc, rollout)
    }

    /// Roll out an existing encoding.
    pub fn decode(&self, enc: &Encoding, rollout: Rollout<'_>) -> Result<Prediction> {
        let cfg = &self.config;
        let rows = enc.frames.len();
        let inp = DecoderInput {
            enc: &enc.enc,
            atten: &enc.atten,
            neighbors: &enc.neighbors,
            geometry: &enc.geometry,
            rows,
        };
        let mut plans = vec![None; rows];
        let out = match rollout {
            Rollout::Independent => rollout::independent(&self.params, cfg, &inp),
            Rollout::Interactive => rollout::stepwise(&self.params, cfg, &inp, &Feeds::none(rows)),
            Rollout::Teacher(f) | Rollout::Classmates(f) | Rollout::Causal(f) => {
                self.check_futures("futures", f, rows)?;
                let mut feeds = Feeds::none(rows);
                for (n, path) in f.iter().enumerate() {
                    let same = self.residuals(&enc.frames[n], path, 0);
                    let late = self.residuals(&enc.frames[n], path, 1);
                    match rollout {
                        Rollout::Teacher(_) => {
                            feeds.neighbor[n] = Some(same.clone());
                            feeds.ego[n] = Some(same);
                        }
                        Rollout::Classmates(_) => feeds.neighbor[n] = Some(same),
                        _ => {
                            feeds.neighbor[n] = Some(late.clone());
                            feeds.ego[n] = Some(late);
                        }
                    }
                }
                rollout::stepwise(&self.params, cfg, &inp, &feeds)
            }
            Rollout::Hypothetical(given) => {
                let mut feeds = Feeds::none(rows);
                for (n, path) in given {
                    let n = *n;
                    if n >= rows {
                        return Err(MfpError::argument(
                            "given",
                            format!("agent index {n} is out of range (scene has {rows} agents)"),
                        ));
                    }
                    if plans[n].is_some() {
                        return Err(MfpError::argument(
                            "given",
                            format!("agent {n} has two plans"),
                        ));
                    }
                    self.check_path("given", n, path)?;
                    let late = self.residuals(&enc.frames[n], path, 1);
                    feeds.neighbor[n] = Some(late.clone());
                    feeds.ego[n] = Some(late);
                    plans[n] = Some(path.iter().map(|p| Vector2::new(p[0], p[1])).collect());
                }
                rollout::stepwise(&self.params, cfg, &inp, &feeds)
            }
        };
        Ok(self.assemble(enc, out.raw, out.pos_enc, plans))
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
        self.check_futures("futures", futures, scene.len())?;
        let pred = self.predict(scene, Rollout::Hypothetical(given))?;
        Ok(pred.likelihood(futures))
    }

    fn check_futures(&self, what: &str, futures: &[Path2], rows: usize) -> Result<()> {
        if futures.len() != rows {
            return Err(MfpError::argument(
                what,
                format!("{} futures for {rows} agents", futures.len()),
            ));
        }
        for (n, f) in futures.iter().enumerate() {
            self.check_path(what, n, f)?;
        }
        Ok(())
    }

    fn check_path(&self, what: &str, n: usize, path: &[[f64; 2]]) -> Result<()> {
        let t = self.config.fut_steps;
        if path.len() != t {
            return Err(MfpError::argument(
                what,
                format!(
                    "agent {n}: {} future positions, the model predicts {t}",
                    path.len()
                ),
            ));
        }
        if let Some(i) = path
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(MfpError::argument(
                what,
                format!("agent {n}: future position {i} is not finite"),
            ));
        }
        Ok(())
    }

    /// Residual-frame vectors of a world path, fed at step t from path step `t - lag`
    /// (zeros before the path starts).
    fn residuals(&self, frame: &Frame, path: &[[f64; 2]], lag: usize) -> Vec<[f32; 2]> {
        let ym = &self.params.y_mean;
        (0..self.config.fut_steps)
            .map(|t| {
                if t < lag {
                    return [0.0, 0.0];
                }
                let s = t - lag;
                let l = frame.to_local(Vector2::new(path[s][0], path[s][1]));
                [
                    (l.x - ym[s][0] as f64) as f32,
                    (l.y - ym[s][1] as f64) as f32,
                ]
            })
            .collect()
    }

    fn assemble(
        &self,
        enc: &Encoding,
        raw: Vec<f32>,
        pos_enc: Option<Vec<f32>>,
        plans: Vec<Option<Vec<Vector2<f64>>>>,
    ) -> Prediction {
        let cfg = &self.config;
        let (rows, k_n, t_n) = (enc.frames.len(), cfg.modes, cfg.fut_steps);
        let mut gaussians = Vec::with_capacity(rows * k_n * t_n);
        for n in 0..rows {
            for k in 0..k_n {
                for t in 0..t_n {
                    let i = ((k * t_n + t) * rows + n) * 5;
                    gaussians.push(LocalGaussian::from_raw(
                        &raw[i..i + 5],
                        self.params.y_mean[t],
                        cfg.sigma,
                    ));
                }
            }
        }
        let log_mode_probs = enc
            .mode_logits
            .chunks_exact(k_n)
            .flat_map(log_softmax)
            .collect();
        Prediction {
            n_agents: rows,
            modes: k_n,
            fut_steps: t_n,
            log_mode_probs,
            gaussians,
            frames: enc.frames.clone(),
            plans,
            raw,
            pos_enc,
        }
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Bytes of a model file with seeded random weights for `config`.
pub fn random_model_bytes(config: &ModelConfig, seed: u64) -> Result<Vec<u8>> {
    config.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let tensors: Vec<(String, Vec<usize>, Vec<f32>)> = tensor_layout(config)
        .into_iter()
        .map(|(name, shape)| {
            let len: usize = shape.iter().product();
            let bound = if name == crate::weights::Y_MEAN {
                0.5
            } else if name.starts_with("slot_keys") {
                1.0
            } else {
                // fan_in of weights, or of the matching weight for biases (PyTorch's rule).
                let fan_in = if shape.len() == 2 { shape[1] } else { shape[0] };
                1.0 / (fan_in.max(1) as f32).sqrt()
            };
            let u = Uniform::new_inclusive(-bound, bound);
            let values = (0..len).map(|_| u.sample(&mut rng)).collect();
            (name, shape, values)
        })
        .collect();
    serialize_model(config, &tensors)
}
