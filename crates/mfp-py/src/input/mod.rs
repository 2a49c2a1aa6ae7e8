//! Conversion of Python arguments into `mfp-core` inputs, by kind of argument. Everything a
//! caller can get wrong is refused here with a `ValueError` that names the argument and the
//! expected shape, before any computation starts; nothing here panics on user input.

mod arrays;
mod context;
mod map;
mod scalars;
mod scene;

pub use arrays::{float_array, shape_str};
pub use context::parse_context;
pub use map::{parse_lanes, parse_occupancy, parse_placement};
pub use scalars::{parse_rollout, parse_size, seed_from, Kind};
pub use scene::{
    build_scene, parse_futures, parse_given, parse_headings, parse_histories, parse_histories_of,
    parse_neighbors, parse_raster_histories, MAX_EDGES,
};
