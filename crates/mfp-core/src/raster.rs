//! Agent-centred context crops for `use_context` models, drawn the way the reference's NGSIM
//! pipeline draws them (`dataset_ngsim.py`), so users can feed maps without their own renderer.
//!
//! The reference crop (660 × 60 pixels at 0.5 ft = 0.1524 m per pixel) is axis-aligned with the
//! world: image columns run along world +x (lateral on NGSIM), rows along world +y (the direction
//! of travel), the agent's current position at column 30, row 60 — 30 ft behind it and 300 ft ahead
//! are in view, ±15 ft to the sides. Channels:
//!
//! - **B** (2): the map — the grey road image, 0..255; here lane polylines drawn as lines, or an
//!   occupancy / road image sampled nearest-neighbour (outside the map: 0, like the reference's
//!   zero padding);
//! - **G** (1): the agent's own history as a polyline 3 px thick, and a filled disc of radius 5 at
//!   its current position;
//! - **R** (0): the neighbours' histories, 2 px lines, and discs of radius 4 at their current
//!   positions (the reference means to draw these, but its loop indexes the neighbour-list
//!   tuples instead of positions; we draw what it intends).
//!
//! Differences, by choice: points map to continuous pixel coordinates (the reference rounds to
//! whole feet and truncates to pixels), and a line covers the pixels whose centre lies within
//! half its thickness (OpenCV's `cv2.line` rasterises slightly differently). [`Orientation::Heading`]
//! additionally turns the crop so that the agent's heading points down the rows, for datasets
//! whose roads do not run along +y.

use nalgebra::Vector2;

use crate::error::{MfpError, Result};
use crate::pov::estimate_heading;
use crate::scene::{Neighbors, Scene};

/// Reference resolution: 0.5 ft per pixel, in metres.
pub const REFERENCE_RESOLUTION: f64 = 0.5 * 0.3048;

/// How the crop is oriented.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Orientation {
    /// Reference: columns along world +x, rows along world +y.
    World,
    /// Rows along the agent's heading (given, or estimated from the history), columns to its right.
    Heading,
}

/// The map drawn into the blue channel.
#[derive(Debug, Clone, Copy)]
pub enum MapLayer<'a> {
    None,
    /// Lane lines / boundaries as world-frame polylines, drawn `width_px` thick at 255.
    Lanes {
        polylines: &'a [Vec<[f64; 2]>],
        width_px: f64,
    },
    /// A grey image (`height × width`, row-major, 0..255): pixel (row r, column c) covers the
    /// world point `origin + resolution · (c, r)` (columns along +x, rows along +y).
    Occupancy {
        image: &'a [u8],
        height: usize,
        width: usize,
        origin: [f64; 2],
        resolution: f64,
    },
}

/// Crop geometry and drawing sizes.
#[derive(Debug, Clone, PartialEq)]
pub struct RasterConfig {
    pub height: usize,
    pub width: usize,
    /// Metres (model units) per pixel.
    pub resolution: f64,
    /// Pixel (column, row) of the agent's current position.
    pub origin_col: f64,
    pub origin_row: f64,
    pub orientation: Orientation,
    pub ego_line_px: f64,
    pub ego_dot_radius: f64,
    pub neighbor_line_px: f64,
    pub neighbor_dot_radius: f64,
}

impl RasterConfig {
    /// The reference's drawing for an `height × width` crop: 0.1524 m per pixel, the agent at
    /// column `width / 2` and row `height · 60 / 660` (60 for the 660-row reference crop).
    pub fn reference(height: usize, width: usize) -> Self {
        RasterConfig {
            height,
            width,
            resolution: REFERENCE_RESOLUTION,
            origin_col: (width / 2) as f64,
            origin_row: (height as f64 * 60.0 / 660.0).round(),
            orientation: Orientation::World,
            ego_line_px: 3.0,
            ego_dot_radius: 5.0,
            neighbor_line_px: 2.0,
            neighbor_dot_radius: 4.0,
        }
    }

    fn validate(&self) -> Result<()> {
        // checked: a wrapped product of two huge sides would pass and index out of bounds.
        let pixels = self.height.saturating_mul(self.width);
        if self.height == 0 || self.width == 0 || pixels > 1 << 24 {
            return Err(MfpError::argument(
                "raster",
                format!(
                    "crop {} x {} is empty or too large",
                    self.height, self.width
                ),
            ));
        }
        if !(self.resolution.is_finite() && self.resolution > 0.0) {
            return Err(MfpError::argument(
                "raster",
                "resolution must be a positive number of metres per pixel",
            ));
        }
        Ok(())
    }
}

/// World → pixel (column, row) for one agent's crop.
struct PixelFrame {
    origin: Vector2<f64>,
    col_axis: Vector2<f64>,
    row_axis: Vector2<f64>,
    px0: Vector2<f64>,
    inv_res: f64,
}

impl PixelFrame {
    fn to_px(&self, p: [f64; 2]) -> Vector2<f64> {
        let d = Vector2::new(p[0], p[1]) - self.origin;
        self.px0 + Vector2::new(d.dot(&self.col_axis), d.dot(&self.row_axis)) * self.inv_res
    }
    /// The world point at the centre of pixel (c, r).
    fn to_world(&self, c: f64, r: f64) -> Vector2<f64> {
        let u = (Vector2::new(c, r) - self.px0) / self.inv_res;
        self.origin + self.col_axis * u.x + self.row_axis * u.y
    }
}

/// An RGB crop being drawn, interleaved `[height, width, 3]`.
struct Canvas<'a> {
    h: usize,
    w: usize,
    rgb: &'a mut [u8],
}

impl Canvas<'_> {
    /// Set channel `ch` to `v` on every pixel whose centre is within `radius` of segment a–b.
    fn capsule(&mut self, a: Vector2<f64>, b: Vector2<f64>, radius: f64, ch: usize, v: u8) {
        if !(a.x.is_finite() && a.y.is_finite() && b.x.is_finite() && b.y.is_finite()) {
            return;
        }
        let lo = a.inf(&b) - Vector2::repeat(radius);
        let hi = a.sup(&b) + Vector2::repeat(radius);
        if hi.x < 0.0 || hi.y < 0.0 || lo.x > self.w as f64 || lo.y > self.h as f64 {
            return;
        }
        let (c0, c1) = (
            lo.x.ceil().max(0.0) as usize,
            hi.x.floor().min(self.w as f64 - 1.0),
        );
        let (r0, r1) = (
            lo.y.ceil().max(0.0) as usize,
            hi.y.floor().min(self.h as f64 - 1.0),
        );
        if c1 < 0.0 || r1 < 0.0 {
            return;
        }
        let ab = b - a;
        let len2 = ab.norm_squared();
        for r in r0..=r1 as usize {
            for c in c0..=c1 as usize {
                let p = Vector2::new(c as f64, r as f64);
                let t = if len2 > 0.0 {
                    ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                if (p - (a + ab * t)).norm_squared() <= radius * radius {
                    self.rgb[(r * self.w + c) * 3 + ch] = v;
                }
            }
        }
    }

    fn polyline(&mut self, f: &PixelFrame, pts: &[[f64; 2]], thickness: f64, ch: usize) {
        let r = thickness / 2.0;
        match pts {
            [] => {}
            [p] => self.capsule(f.to_px(*p), f.to_px(*p), r, ch, 255),
            _ => {
                for s in pts.windows(2) {
                    self.capsule(f.to_px(s[0]), f.to_px(s[1]), r, ch, 255);
                }
            }
        }
    }
}

/// Every agent's crop of `scene` in agent order (each as [`rasterize_agent`] draws it), with
/// the neighbour lists `neighbors`. A crop that cannot be drawn fails as
/// [`MfpError::Agent`] naming the agent, its reason the drawing error's text.
pub fn rasterize_scene(
    cfg: &RasterConfig,
    map: &MapLayer<'_>,
    scene: &Scene,
    neighbors: &Neighbors,
) -> Result<Vec<Vec<u8>>> {
    (0..scene.len())
        .map(|n| {
            let mut rgb = Vec::new();
            rasterize_agent(cfg, map, scene, n, neighbors.of(n), &mut rgb)
                .map_err(|e| MfpError::agent(n, e.to_string()))?;
            Ok(rgb)
        })
        .collect()
}

fn points(scene: &Scene, n: usize) -> Vec<[f64; 2]> {
    scene.agents[n].history.iter().map(|p| [p.x, p.y]).collect()
}

/// Draw agent `agent`'s crop of `scene` into `rgb` (interleaved `[height, width, 3]`, resized),
/// with `neighbors` (agent indices) in the red channel.
pub fn rasterize_agent(
    cfg: &RasterConfig,
    map: &MapLayer<'_>,
    scene: &Scene,
    agent: usize,
    neighbors: &[usize],
    rgb: &mut Vec<u8>,
) -> Result<()> {
    cfg.validate()?;
    if agent >= scene.len() {
        return Err(MfpError::argument(
            "agent",
            format!(
                "index {agent} is out of range (scene has {} agents)",
                scene.len()
            ),
        ));
    }
    let a = &scene.agents[agent];
    let theta = match cfg.orientation {
        Orientation::World => std::f64::consts::FRAC_PI_2,
        Orientation::Heading => a
            .heading
            .or_else(|| estimate_heading(&a.history))
            .unwrap_or(std::f64::consts::FRAC_PI_2),
    };
    // Rows along the heading; columns to its right (for heading +y that is world +x).
    let row_axis = Vector2::new(theta.cos(), theta.sin());
    let col_axis = Vector2::new(theta.sin(), -theta.cos());
    let f = PixelFrame {
        origin: a.position(),
        col_axis,
        row_axis,
        px0: Vector2::new(cfg.origin_col, cfg.origin_row),
        inv_res: 1.0 / cfg.resolution,
    };
    let (h, w) = (cfg.height, cfg.width);
    rgb.clear();
    rgb.resize(h * w * 3, 0);
    let mut canvas = Canvas { h, w, rgb };
    match map {
        MapLayer::None => {}
        MapLayer::Lanes {
            polylines,
            width_px,
        } => {
            for line in polylines.iter() {
                canvas.polyline(&f, line, *width_px, 2);
            }
        }
        MapLayer::Occupancy {
            image,
            height,
            width,
            origin,
            resolution,
        } => {
            if image.len() != height * width || !(resolution.is_finite() && *resolution > 0.0) {
                return Err(MfpError::argument(
                    "occupancy",
                    format!(
                        "{} bytes for a {height} x {width} image (resolution {resolution})",
                        image.len()
                    ),
                ));
            }
            for r in 0..h {
                for c in 0..w {
                    let p = f.to_world(c as f64, r as f64);
                    let mc = ((p.x - origin[0]) / resolution).round();
                    let mr = ((p.y - origin[1]) / resolution).round();
                    if mc >= 0.0 && mr >= 0.0 && (mc as usize) < *width && (mr as usize) < *height {
                        canvas.rgb[(r * w + c) * 3 + 2] = image[mr as usize * width + mc as usize];
                    }
                }
            }
        }
    }
    for &m in neighbors {
        if m == agent || m >= scene.len() {
            continue;
        }
        let pts = points(scene, m);
        canvas.polyline(&f, &pts, cfg.neighbor_line_px, 0);
        let now = f.to_px([scene.agents[m].position().x, scene.agents[m].position().y]);
        canvas.capsule(now, now, cfg.neighbor_dot_radius, 0, 255);
    }
    let pts = points(scene, agent);
    canvas.polyline(&f, &pts, cfg.ego_line_px, 1);
    let now = f.px0;
    canvas.capsule(now, now, cfg.ego_dot_radius, 1, 255);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Agent;

    fn px(rgb: &[u8], w: usize, c: usize, r: usize) -> [u8; 3] {
        let i = (r * w + c) * 3;
        [rgb[i], rgb[i + 1], rgb[i + 2]]
    }

    #[test]
    fn reference_geometry_puts_the_agent_at_column_30_row_60() {
        let cfg = RasterConfig::reference(660, 60);
        assert_eq!((cfg.origin_col, cfg.origin_row), (30.0, 60.0));
        let res = cfg.resolution;
        // Agent driving along +y; a neighbour 10 m ahead; a lane line 1.2 m to the right (+x).
        let ego = Agent::new(&[[0.0, -2.0], [0.0, -1.0], [0.0, 0.0]]);
        let other = Agent::new(&[[0.0, 8.0], [0.0, 9.0], [0.0, 10.0]]);
        let scene = Scene::new(vec![ego, other]);
        let lanes = vec![vec![[1.2, -20.0], [1.2, 120.0]]];
        let map = MapLayer::Lanes {
            polylines: &lanes,
            width_px: 1.0,
        };
        let mut rgb = Vec::new();
        rasterize_agent(&cfg, &map, &scene, 0, &[1], &mut rgb).unwrap();
        assert_eq!(rgb.len(), 660 * 60 * 3);
        assert_eq!(px(&rgb, 60, 30, 60)[1], 255, "ego dot");
        assert_eq!(
            px(&rgb, 60, 30, 60 - (1.5 / res) as usize)[1],
            255,
            "ego history behind"
        );
        let ahead = 60 + (10.0 / res).round() as usize;
        assert_eq!(
            px(&rgb, 60, 30, ahead)[0],
            255,
            "neighbour ahead, down the rows"
        );
        let lane_col = 30 + (1.2 / res).round() as usize;
        assert_eq!(
            px(&rgb, 60, lane_col, 300)[2],
            255,
            "lane to the right (+x)"
        );
        assert_eq!(px(&rgb, 60, 5, 300), [0, 0, 0]);
    }

    #[test]
    fn crop_sizes_whose_product_overflows_are_refused() {
        // 2**32 x 2**32 wrapped to 0 pixels, passed the size check and indexed out of bounds.
        let scene = Scene::new(vec![Agent::new(&[[-1.0, 0.0], [0.0, 0.0]])]);
        let mut rgb = Vec::new();
        for (h, w) in [(1 << 32, 1 << 32), (usize::MAX, 2), (1 << 13, 1 << 12)] {
            let cfg = RasterConfig::reference(h, w);
            let err = rasterize_agent(&cfg, &MapLayer::None, &scene, 0, &[], &mut rgb);
            assert!(
                err.unwrap_err().to_string().contains("too large"),
                "{h} x {w}"
            );
        }
    }

    #[test]
    fn heading_orientation_turns_the_crop_and_occupancy_is_sampled() {
        let mut cfg = RasterConfig::reference(110, 30);
        cfg.orientation = Orientation::Heading;
        cfg.resolution = 1.0;
        // Driving along +x: the point 20 m ahead must land 20 rows below the agent.
        let ego = Agent::new(&[[-1.0, 0.0], [0.0, 0.0]]);
        let scene = Scene::new(vec![ego]);
        // Occupancy: 1 m cells, a stripe of 200 at world x = 20 (column 20 from origin 0).
        let (mh, mw) = (50, 50);
        let mut img = vec![0u8; mh * mw];
        for r in 0..mh {
            img[r * mw + 45] = 200;
        }
        let map = MapLayer::Occupancy {
            image: &img,
            height: mh,
            width: mw,
            origin: [-25.0, -25.0],
            resolution: 1.0,
        };
        let mut rgb = Vec::new();
        rasterize_agent(&cfg, &map, &scene, 0, &[], &mut rgb).unwrap();
        let row = cfg.origin_row as usize + 20;
        assert_eq!(px(&rgb, 30, 15, row)[2], 200);
        assert_eq!(px(&rgb, 30, 15, row + 1)[2], 0);
    }
}
