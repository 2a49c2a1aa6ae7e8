//! `mfp.rasterize`: agent-centred raster-context crops for `use_context` models. The
//! arguments are checked here; the drawing loop is [`crops`].

use numpy::PyArrayDyn;
use pyo3::prelude::*;

use mfp_core::raster::{rasterize_scene, MapLayer, Orientation, RasterConfig};
use mfp_core::{Agent, MfpError, NeighborPolicy, Scene};

use crate::errors::{input_error, value_error};
use crate::input::{self, parse_headings, parse_neighbors};
use crate::output::array;

/// Largest `rasterize` result: 2**31 bytes (2 GiB), e.g. 54,000 reference 660 x 60 crops.
const MAX_RASTER_BYTES: usize = 1 << 31;
/// Largest crop, pixels (the core's limit of `RasterConfig`).
const MAX_CROP_PIXELS: usize = 1 << 24;

/// Agent-centred raster-context crops for `use_context` models, drawn as the reference NGSIM
/// pipeline does (see docs/context.md): [N, 3, height, width] uint8, channels R (neighbours'
/// histories), G (the agent's own history), B (the map).
///
/// histories: [N, T, 2] world-frame histories (any T >= 1), oldest first.
/// lanes: None or a list of polylines [M_i, 2] (world frame), drawn `lane_width` px thick.
/// occupancy: None or a grey image [rows, cols] (uint8, or float 0..255): pixel (r, c) covers
///     the world point map_origin + map_resolution * (c, r); sampled nearest-neighbour.
/// height, width: crop size in pixels (a model's context_height, context_width); at most
///     2**24 pixels per crop and 2**31 bytes in all.
/// resolution: metres per crop pixel (reference: 0.1524, i.e. 0.5 ft).
/// neighbors: None (every other agent) or N lists of agent indices drawn in red.
/// headings: None or [N] radians, used with heading_up.
/// heading_up: turn each crop so the agent's heading points down the rows (reference: world
///     axes, +y down the rows).
/// NaN and inf are refused everywhere.
#[pyfunction]
#[pyo3(signature = (histories, lanes=None, occupancy=None, map_origin=None, map_resolution=None, height=None, width=None, resolution=0.1524, neighbors=None, headings=None, heading_up=false, lane_width=1.0))]
#[pyo3(
    text_signature = "(histories, lanes=None, occupancy=None, map_origin=None, map_resolution=None, height=660, width=60, resolution=0.1524, neighbors=None, headings=None, heading_up=False, lane_width=1.0)"
)]
#[allow(clippy::too_many_arguments)]
pub fn rasterize<'py>(
    py: Python<'py>,
    histories: &Bound<'py, PyAny>,
    lanes: Option<&Bound<'py, PyAny>>,
    occupancy: Option<&Bound<'py, PyAny>>,
    map_origin: Option<&Bound<'py, PyAny>>,
    map_resolution: Option<f64>,
    height: Option<&Bound<'py, PyAny>>,
    width: Option<&Bound<'py, PyAny>>,
    resolution: f64,
    neighbors: Option<&Bound<'py, PyAny>>,
    headings: Option<&Bound<'py, PyAny>>,
    heading_up: bool,
    lane_width: f64,
) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
    let height = input::parse_size(height, "height", 660)?;
    let width = input::parse_size(width, "width", 60)?;
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(value_error(format!(
            "resolution: expected a positive number of metres per pixel, got {resolution}"
        )));
    }
    if !(lane_width.is_finite() && lane_width >= 0.0) {
        return Err(value_error(format!(
            "lane_width: expected a finite number of pixels >= 0, got {lane_width}"
        )));
    }
    let paths = input::parse_raster_histories(histories)?;
    let n = paths.len();
    let plane = height
        .checked_mul(width)
        .filter(|&p| p <= MAX_CROP_PIXELS)
        .ok_or_else(|| {
            value_error(format!(
                "height, width: a crop of {height} x {width} pixels exceeds the limit of \
                 {MAX_CROP_PIXELS} pixels"
            ))
        })?;
    let total = plane
        .checked_mul(3 * n)
        .filter(|&b| b <= MAX_RASTER_BYTES)
        .ok_or_else(|| {
            value_error(format!(
                "histories: {n} crops of 3 x {height} x {width} exceed the limit of \
                 {MAX_RASTER_BYTES} bytes per call; rasterize fewer agents at a time"
            ))
        })?;
    let agents: Vec<Agent> = paths.iter().map(|p| Agent::new(p)).collect();
    let mut scene = Scene::new(agents);
    if let Some(hs) = parse_headings(headings, n)? {
        for (a, hd) in scene.agents.iter_mut().zip(hs) {
            a.heading = Some(hd);
        }
    }
    match parse_neighbors(neighbors, n)? {
        Some(l) => scene = scene.with_neighbors(l),
        None if n.saturating_mul(n - 1) > input::MAX_EDGES => {
            return Err(value_error(format!(
                "neighbors: {n} agents that all see each other exceed the limit of {} \
                 neighbour edges; pass sparser `neighbors` lists",
                input::MAX_EDGES
            )))
        }
        None => {}
    }
    let polylines = input::parse_lanes(lanes)?;
    let grid = input::parse_occupancy(occupancy)?;
    let map = match (&polylines, &grid) {
        (Some(_), Some(_)) => {
            return Err(value_error(
                "lanes, occupancy: give either lanes or occupancy, not both",
            ))
        }
        (Some(l), None) => MapLayer::Lanes {
            polylines: l,
            width_px: lane_width,
        },
        (None, Some((img, r, c))) => {
            let (origin, resolution) = input::parse_placement(map_origin, map_resolution)?;
            MapLayer::Occupancy {
                image: img,
                height: *r,
                width: *c,
                origin,
                resolution,
            }
        }
        (None, None) => MapLayer::None,
    };
    let mut cfg = RasterConfig::reference(height, width);
    cfg.resolution = resolution;
    if heading_up {
        cfg.orientation = Orientation::Heading;
    }
    let out = crops(&cfg, &map, &scene, plane, total)?;
    array(py, &[n, 3, height, width], out)
}

/// Every agent's crop, planar `[N, 3, H, W]` (`plane` = H·W pixels, `total` bytes in all).
fn crops(
    cfg: &RasterConfig,
    map: &MapLayer<'_>,
    scene: &Scene,
    plane: usize,
    total: usize,
) -> PyResult<Vec<u8>> {
    let nbrs = scene
        .neighbor_lists(&NeighborPolicy::All)
        .map_err(input_error)?;
    let mut out = vec![0u8; total];
    let crops = rasterize_scene(cfg, map, scene, &nbrs).map_err(|e| match e {
        MfpError::Agent { reason, .. } => value_error(reason),
        other => value_error(other.to_string()),
    })?;
    for (a, rgb) in crops.iter().enumerate() {
        for (p, px) in rgb.chunks_exact(3).enumerate() {
            for c in 0..3 {
                out[(a * 3 + c) * plane + p] = px[c];
            }
        }
    }
    Ok(out)
}
