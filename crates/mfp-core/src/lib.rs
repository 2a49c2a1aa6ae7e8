//! # mfp-core
//!
//! Multiple Futures Prediction (Tang & Salakhutdinov, NeurIPS 2019) over weights exported from
//! PyTorch: for every agent of a scene, a mixture of K futures — a probability per latent mode
//! and, per mode, a Gaussian path — rolled out interactively, with exact likelihoods and
//! hypothetical ("what if I drive this plan") rollouts.
//!
//! ```
//! use mfp_core::{Agent, Model, ModelConfig, Rollout, Scene};
//!
//! // A real model comes from `Model::load("weights/….safetensors")`; here random weights.
//! let mut config = ModelConfig::reference(3);
//! config.hist_steps = 4;
//! config.fut_steps = 5;
//! let model = Model::random(&config, 7)?;
//! let walk = |y: f64| Agent::new(&[[0.0, y], [0.4, y], [0.8, y], [1.2, y]]);
//! let scene = Scene::new(vec![walk(0.0), walk(2.0)]);
//! let pred = model.predict(&scene, Rollout::Interactive)?;
//! let p: f64 = (0..3).map(|k| pred.mode_prob(0, k)).sum();
//! assert!((p - 1.0).abs() < 1e-9);
//! let last = pred.mean(1, 0, 4); // agent 1, mode 0, step 5, world frame
//! # let _ = last;
//! # Ok::<(), mfp_core::MfpError>(())
//! ```

// No unsafe code: the SIMD kernels that need it are the `mfp-kernels` crate (re-exported as
// `nn::kernels`), each block with its argument. Library code never unwraps: untrusted input
// gets a typed error, not a panic.
#![forbid(unsafe_code)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub mod agent_id;
pub mod attention;
pub mod calibration;
pub mod catalog;
pub mod config;
pub mod context;
pub mod crop;
pub mod decoder;
pub mod disc;
pub mod encoder;
pub mod error;
pub mod futures;
pub mod gaussian;
pub mod import;
pub mod json;
pub mod limits;
pub mod model;
pub mod nn;
pub mod online;
#[cfg(feature = "sampling")]
pub mod planning;
pub mod pov;
pub mod prediction;
pub mod prior;
pub mod raster;
pub mod rollout;
pub mod scene;
pub mod scene_flow;
pub mod store;
pub mod time_correlation;
pub mod tracking;
pub mod variants;
pub mod vars;
pub mod weights;
pub mod workspace;

pub use calibration::gaussian_hdr_level;
#[cfg(feature = "sampling")]
pub use calibration::HdrSampler;
pub use config::{
    HistoryInput, ModelConfig, NeighborPolicy, PointOfView, Prior, RbfKernel, SigmaConvention,
};
pub use context::ContextImage;
pub use error::{MfpError, Result};
pub use model::{Encoding, Model, Path2, Rollout};
/// Storage of the weight matrices ([`Model::with_weight_precision`]).
pub use nn::kernels::Precision as WeightPrecision;
pub use online::{AgentId, Tracker, TrackerConfig};
#[cfg(feature = "sampling")]
pub use planning::{PlanOptions, PlanScore};
pub use prediction::{Likelihood, Prediction};
pub use scene::{Agent, Neighbors, Scene};
pub use time_correlation::TimeCorrelation;
pub use workspace::Workspace;

/// Version of this crate.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
