//! `mfp-cli rasterize`: every agent's context crop drawn from lanes or a road image (the drawing
//! is in `crate::raster`).

use clap::Args as ClapArgs;

use crate::error::CliResult;
use crate::raster::{self, RasterArgs};

#[derive(ClapArgs)]
pub struct Args {
    #[arg(long, value_name = "SCENE.json")]
    pub scene: String,
    #[arg(long, value_name = "OUT_DIR")]
    pub out_dir: String,
    /// A use_context model: its crop size and neighbour policy are used.
    #[arg(long, value_name = "MODEL")]
    pub model: Option<String>,
    /// LANES.json: `{"lanes": [[[x, y], ...], ...]}` (world frame), drawn into blue.
    #[arg(long, value_name = "LANES.json")]
    pub lanes: Option<String>,
    /// A grey road / occupancy PNG (columns along +x, rows along +y), sampled into blue.
    #[arg(long, value_name = "MAP.png")]
    pub occupancy: Option<String>,
    /// World position of the occupancy image's top-left pixel.
    #[arg(long, value_name = "X,Y", value_parser = parse_xy, allow_hyphen_values = true)]
    pub map_origin: Option<[f64; 2]>,
    /// Metres per occupancy pixel.
    #[arg(long, value_name = "M")]
    pub map_resolution: Option<f64>,
    /// Crop height in pixels (default: the model's, else 660).
    #[arg(long)]
    pub height: Option<usize>,
    /// Crop width in pixels (default: the model's, else 60).
    #[arg(long)]
    pub width: Option<usize>,
    /// Metres per crop pixel (default 0.1524, the reference's 0.5 ft).
    #[arg(long, value_name = "M")]
    pub resolution: Option<f64>,
    /// Turn each crop so the agent's heading points down the rows (reference: world axes).
    #[arg(long)]
    pub heading_up: bool,
    /// Lane line thickness in pixels.
    #[arg(long, value_name = "PX", default_value_t = 1.0)]
    pub lane_width: f64,
}

/// `X,Y` → `[x, y]`.
fn parse_xy(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    match parts.as_slice() {
        [x, y] => match (x.parse::<f64>(), y.parse::<f64>()) {
            (Ok(x), Ok(y)) if x.is_finite() && y.is_finite() => Ok([x, y]),
            _ => Err(format!("`{s}` is not two finite numbers X,Y")),
        },
        _ => Err(format!("`{s}` is not X,Y")),
    }
}

pub fn run(a: &Args) -> CliResult<()> {
    raster::run(&RasterArgs {
        scene: &a.scene,
        out_dir: &a.out_dir,
        model: a.model.as_deref(),
        lanes: a.lanes.as_deref(),
        occupancy: a.occupancy.as_deref(),
        map_origin: a.map_origin,
        map_resolution: a.map_resolution,
        height: a.height,
        width: a.width,
        resolution: a.resolution,
        heading_up: a.heading_up,
        lane_width: a.lane_width,
    })
}
