//! Neural building blocks over row-major f32 buffers: one batch row per agent.

pub mod activation;
pub mod conv;
pub mod gru;
#[allow(unsafe_code)]
pub mod kernels;
pub mod linear;
pub mod mlp;

pub use gru::Gru;
pub use linear::Linear;
pub use mlp::Mlp;
