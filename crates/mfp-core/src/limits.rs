//! Every bound `mfp-core` puts on untrusted input, in one place: what a config, a scene or a
//! plan may ask for. Far above any real MFP or traffic scene, low enough that a hostile file or
//! message cannot make us allocate gigabytes or leave f32's precision.

/// Largest layer width a config may ask for.
pub const MAX_WIDTH: usize = 4096;
/// Most history or future steps.
pub const MAX_STEPS: usize = 1000;
/// Most modes (K).
pub const MAX_MODES: usize = 64;
/// Most GRU layers.
pub const MAX_LAYERS: usize = 8;
/// Largest context crop side (pixels): bounds the convolution buffers (~60 MB at most).
pub const MAX_CONTEXT_SIDE: usize = 4096;
/// Largest context crop area (pixels).
pub const MAX_CONTEXT_PIXELS: usize = 1 << 21;

/// The `all` neighbour policy's reach: agents farther apart than this (model units) cannot
/// share a point of view in f32 without losing centimetres, and have no say in each other's
/// future.
pub const MAX_NEIGHBOR_DISTANCE: f64 = 1e5;
/// Largest distance (model units) between points one agent's point of view must hold in f32:
/// far beyond any real history or neighbour, small enough that f32 keeps 1 cm resolution.
pub const MAX_LOCAL_OFFSET: f64 = MAX_NEIGHBOR_DISTANCE;
/// Most neighbour edges a scene may have (memory grows with them).
pub const MAX_EDGES: usize = 1 << 22;

/// Most Monte-Carlo draws of a plan's expected minimum distance.
pub const MAX_DISTANCE_SAMPLES: usize = 1 << 20;
