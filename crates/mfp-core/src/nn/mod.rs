//! Neural building blocks over row-major f32 buffers: one batch row per agent.

pub mod activation;
pub mod conv;
pub mod gru;
pub mod linear;
pub mod mlp;

/// The SIMD kernels (packed GEMM, GRU gates, fast exp/sigmoid/tanh, [`kernels::isa`]), kept
/// at their former path; they live in the `mfp-kernels` crate, the only one allowed `unsafe`.
pub use mfp_kernels as kernels;

pub use gru::Gru;
pub use linear::Linear;
pub use mlp::Mlp;
