//! Python bindings of `mfp-core` come with their own issue; this crate only reserves the name
//! and keeps the workspace layout of the product.

pub use mfp_core::VERSION;
