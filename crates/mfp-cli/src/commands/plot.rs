//! `mfp-cli plot`: one tick of a replay output as a PNG (the drawing is in `crate::plot`).

use clap::Args as ClapArgs;

use super::say;
use crate::error::CliResult;
use crate::plot::{self, view, PlotOptions};

#[derive(ClapArgs)]
pub struct Args {
    #[arg(value_name = "LOG.mfp.mcap")]
    pub input: String,
    #[arg(long, value_name = "FRAME.png")]
    pub out: String,
    /// Seconds since the log's first message (default: the tick with the most agents);
    /// outside the log, a warning and the nearest tick.
    #[arg(long, value_name = "T")]
    pub time: Option<f64>,
    #[arg(long, default_value_t = 1000)]
    pub width: u32,
    /// Image height (default: 800, less for a wide view such as a highway).
    #[arg(long)]
    pub height: Option<u32>,
    /// Centre the view and the legend on this agent (its id as in the log); without
    /// `--time`, the tick with the most agents among those predicting it.
    #[arg(long, value_name = "ID")]
    pub agent: Option<String>,
    /// The view, in metres: X0,Y0,X1,Y1 (widened to the image's aspect).
    #[arg(long, value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true)]
    pub bbox: Option<String>,
}

pub fn run(a: &Args) -> CliResult<()> {
    let opts = PlotOptions {
        time: a.time,
        width: a.width,
        height: a.height,
        agent: a.agent.clone(),
        bbox: a.bbox.as_deref().map(view::parse_bbox).transpose()?,
    };
    let (line, warnings) = plot::run_with(&a.input, &a.out, &opts)?;
    for w in warnings {
        eprintln!("mfp-cli: warning: {w}");
    }
    say(&line);
    Ok(())
}
