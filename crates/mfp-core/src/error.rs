//! Typed errors: every variant names what was at fault (file, tensor, agent, argument).

use thiserror::Error;

/// Everything `mfp-core` can refuse, with enough context to find the culprit.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MfpError {
    #[error("model file is not valid safetensors: {0}")]
    Format(String),
    #[error("model file has no `mfp.config` metadata (export it with training/export.py or `mfp-cli import`)")]
    MissingConfig,
    #[error("model config: {0}")]
    Config(String),
    /// A reference hyper-parameter (PARAMS.json) that cannot be imported; `reason` names it.
    #[error("{reason}")]
    Hyperparameter { key: String, reason: String },
    #[error("tensor `{name}` is missing from the model file")]
    MissingTensor { name: String },
    #[error("tensor `{name}` has shape {found:?}, expected {expected:?}")]
    Shape {
        name: String,
        expected: Vec<usize>,
        found: Vec<usize>,
    },
    #[error("tensor `{name}` has unsupported dtype {dtype} (f32, f16, bf16 or f64 expected)")]
    Dtype { name: String, dtype: String },
    #[error("tensor `{name}` holds a non-finite value at flat index {index}")]
    NonFiniteWeight { name: String, index: usize },
    #[error("tensor `{name}` is not in the reference layout for this config")]
    UnexpectedTensor { name: String },
    /// A result the network computed as NaN or infinite: the maths is finite for every input
    /// the checks accept, so this is f32 overflow (a model file with huge weights).
    #[error(
        "agent {agent}: the {what} is not finite: the network overflows f32 arithmetic on this \
         input (are the model's weights sane?)"
    )]
    NonFiniteResult { agent: usize, what: String },
    #[error("scene has no agents")]
    EmptyScene,
    #[error("agent {agent}: {reason}")]
    Agent { agent: usize, reason: String },
    #[error("neighbors of agent {agent}: {reason}")]
    Neighbor { agent: usize, reason: String },
    #[error("invalid argument `{argument}`: {reason}")]
    Argument { argument: String, reason: String },
    /// An argument's entry for one agent (its future or its plan) that cannot be used.
    #[error("invalid argument `{argument}`: agent {agent}: {reason}")]
    AgentArgument {
        argument: String,
        agent: usize,
        reason: String,
    },
    /// A candidate plan of [`crate::Model::score_plans`] that cannot be scored.
    #[error("plan {plan}: {reason}")]
    Plan { plan: usize, reason: String },
    #[error("{path}: {error}")]
    InFile { path: String, error: Box<MfpError> },
    /// `kind` lets callers tell a missing file from a permission problem without parsing text.
    #[error("io error on {path}: {message}")]
    Io {
        path: String,
        kind: std::io::ErrorKind,
        message: String,
    },
}

pub type Result<T> = std::result::Result<T, MfpError>;

impl MfpError {
    pub(crate) fn agent(agent: usize, reason: impl Into<String>) -> Self {
        MfpError::Agent {
            agent,
            reason: reason.into(),
        }
    }
    pub(crate) fn agent_argument(argument: &str, agent: usize, reason: impl Into<String>) -> Self {
        MfpError::AgentArgument {
            argument: argument.to_string(),
            agent,
            reason: reason.into(),
        }
    }
    /// The I/O error `e` on `path`, its kind kept as data.
    pub fn io(path: impl std::fmt::Display, e: &std::io::Error) -> Self {
        MfpError::Io {
            path: path.to_string(),
            kind: e.kind(),
            message: e.to_string(),
        }
    }
    pub(crate) fn argument(argument: &str, reason: impl Into<String>) -> Self {
        MfpError::Argument {
            argument: argument.to_string(),
            reason: reason.into(),
        }
    }
    #[cfg(feature = "sampling")]
    pub(crate) fn plan(plan: usize, reason: impl Into<String>) -> Self {
        MfpError::Plan {
            plan,
            reason: reason.into(),
        }
    }
    pub(crate) fn config(reason: impl Into<String>) -> Self {
        MfpError::Config(reason.into())
    }
}
