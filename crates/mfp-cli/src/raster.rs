//! `mfp-cli rasterize`: context crops as PNG files for `use_context` models (reading one is in
//! `files`). It draws every agent's crop from lane polylines or a road image the way
//! the reference pipeline does (`mfp_core::raster`) and writes a scene that points at them.

use mfp_core::raster::{rasterize_scene, MapLayer, Orientation, RasterConfig};
use mfp_core::{MfpError, NeighborPolicy};
use serde_json::Value;

use crate::error::{CliError, CliResult};
use crate::fail;
use crate::files::{read_json, read_png, write_atomic, write_png_rgb};
use crate::scene_json::{path, SceneFile};

pub struct RasterArgs<'a> {
    pub scene: &'a str,
    pub out_dir: &'a str,
    pub model: Option<&'a str>,
    pub lanes: Option<&'a str>,
    pub occupancy: Option<&'a str>,
    pub map_origin: Option<[f64; 2]>,
    pub map_resolution: Option<f64>,
    pub height: Option<usize>,
    pub width: Option<usize>,
    pub resolution: Option<f64>,
    pub heading_up: bool,
    pub lane_width: f64,
}

/// LANES.json: `{"lanes": [[[x, y], ...], ...]}` or the bare list of polylines.
fn read_lanes(file: &str) -> CliResult<Vec<Vec<[f64; 2]>>> {
    let v = read_json(file)?;
    let list = match &v {
        Value::Array(a) => a,
        Value::Object(o) => match o.get("lanes") {
            Some(Value::Array(a)) => a,
            _ => {
                fail!("{file}: expected {{\"lanes\": [[[x, y], ...], ...]}} or a list of polylines")
            }
        },
        _ => fail!("{file}: expected {{\"lanes\": [[[x, y], ...], ...]}} or a list of polylines"),
    };
    list.iter()
        .enumerate()
        .map(|(i, l)| path(l, "point").map_err(|e| CliError(format!("{file}: lane {i}: {e}"))))
        .collect()
}

pub fn run(a: &RasterArgs<'_>) -> CliResult<()> {
    let model = a.model.map(crate::models::load).transpose()?;
    let v = read_json(a.scene)?;
    let hist_steps = match &model {
        Some(m) => m.hist_steps(),
        // Without a model, every history must have the length of the first one.
        None => v["agents"][0]["history"]
            .as_array()
            .map_or(0, Vec::len)
            .max(1),
    };
    let sf = SceneFile::from_value(a.scene, &v, hist_steps)?;
    let (mut h, mut w) = (660, 60);
    if let Some(m) = &model {
        let c = m.config();
        if !c.use_context {
            fail!(
                "{}: model {} has no raster context (use_context = false); crops are for use_context models",
                a.model.unwrap_or_default(),
                m.name()
            );
        }
        (h, w) = (c.context_height, c.context_width);
    }
    h = a.height.unwrap_or(h);
    w = a.width.unwrap_or(w);
    let mut cfg = RasterConfig::reference(h, w);
    if let Some(r) = a.resolution {
        if !(r.is_finite() && r > 0.0) {
            fail!("--resolution {r} must be a positive number of metres per pixel");
        }
        cfg.resolution = r;
    }
    if a.heading_up {
        cfg.orientation = Orientation::Heading;
    }

    let lanes = a.lanes.map(read_lanes).transpose()?;
    let occupancy = match a.occupancy {
        Some(file) => {
            let (mw, mh, ch, data) = read_png(file)?;
            let grey: Vec<u8> = data
                .chunks_exact(ch)
                .map(|p| match ch {
                    1 | 2 => p[0],
                    _ => ((p[0] as u32 + p[1] as u32 + p[2] as u32) / 3) as u8,
                })
                .collect();
            let Some(origin) = a.map_origin else {
                fail!("--occupancy needs --map-origin X,Y (world position of the image's top-left pixel)");
            };
            let Some(res) = a.map_resolution.filter(|r| r.is_finite() && *r > 0.0) else {
                fail!("--occupancy needs --map-resolution M (positive metres per map pixel)");
            };
            Some((grey, mh, mw, origin, res))
        }
        None => None,
    };
    let map = match (&lanes, &occupancy) {
        (Some(_), Some(_)) => fail!("give either --lanes or --occupancy, not both"),
        (Some(l), None) => MapLayer::Lanes {
            polylines: l,
            width_px: a.lane_width,
        },
        (None, Some((img, mh, mw, origin, res))) => MapLayer::Occupancy {
            image: img,
            height: *mh,
            width: *mw,
            origin: *origin,
            resolution: *res,
        },
        (None, None) => MapLayer::None,
    };
    let policy = model
        .as_ref()
        .map_or(NeighborPolicy::All, |m| m.config().neighbors.clone());
    let nbrs = sf
        .scene
        .neighbor_lists(&policy)
        .map_err(|e| CliError(format!("{}: {e}", a.scene)))?;

    std::fs::create_dir_all(a.out_dir)
        .map_err(|e| CliError(format!("{}: cannot create: {e}", a.out_dir)))?;
    let mut out_scene = v.clone();
    let crops = rasterize_scene(&cfg, &map, &sf.scene, &nbrs).map_err(|e| match e {
        MfpError::Agent { agent, reason } => {
            CliError(format!("{}: {}: {reason}", a.scene, sf.who(agent)))
        }
        other => CliError(format!("{}: {other}", a.scene)),
    })?;
    for (n, rgb) in crops.iter().enumerate() {
        let name = format!("crop_{n}.png");
        let file = std::path::Path::new(a.out_dir).join(&name);
        write_png_rgb(&file.to_string_lossy(), w, h, rgb)?;
        out_scene["agents"][n]["context"] = Value::String(name);
    }
    let scene_out = std::path::Path::new(a.out_dir).join("scene.json");
    let text = serde_json::to_string_pretty(&out_scene).unwrap_or_default();
    write_atomic(&scene_out.to_string_lossy(), text.as_bytes())?;
    println!(
        "wrote {} crops of {w} x {h} pixels (width x height, {} m per pixel) and {}",
        sf.len(),
        cfg.resolution,
        scene_out.display()
    );
    Ok(())
}
