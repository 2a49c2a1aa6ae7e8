//! `mfp-cli convert`: a trajectory dataset → an `mfp.AgentStates` (or ROS 2) MCAP log (the
//! readers and writers are in `crate::convert`).

use clap::{Args as ClapArgs, ValueEnum};

use super::say;
use crate::convert::{self, ConvertArgs, Format, Target};
use crate::convert_time::{self, StartTime};
use crate::error::CliResult;

#[derive(Clone, Copy, ValueEnum)]
pub enum FormatArg {
    /// ETH/UCY `frame ped x y` (frames step by 10 at 2.5 Hz: 0.4 s).
    EthUcy,
    /// NGSIM FHWA trajectories (feet → metres, Global_Time in ms).
    Ngsim,
    /// Argoverse-2-style CSV `track_id,timestep,position_x,position_y[,heading]` (10 Hz).
    Argoverse,
    /// An `mfp.AgentStates` MCAP log (time = log time).
    Mcap,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ToArg {
    /// `mfp.AgentStates` JSON messages.
    Json,
    /// A rosbag2-style MCAP of Autoware `TrackedObjects` (CDR).
    Ros2,
}

#[derive(ClapArgs)]
pub struct Args {
    #[arg(long, value_enum)]
    pub format: FormatArg,
    #[arg(value_name = "INPUT")]
    pub input: String,
    #[arg(long, value_name = "LOG.mcap")]
    pub out: String,
    /// Seconds per frame step (default: 0.4 for eth-ucy, 0.1 otherwise).
    #[arg(long, value_name = "SECONDS")]
    pub dt: Option<f64>,
    /// Topic to write the agent states on.
    #[arg(long, value_name = "NAME", default_value = "/agents")]
    pub topic: String,
    /// Output messages.
    #[arg(long, value_enum, default_value = "json")]
    pub to: ToArg,
    /// Time of the first message: UTC `YYYY-MM-DDTHH:MM:SSZ` or seconds since 1970
    /// (default: datasets start at 2020-01-01T00:00:00Z plus their own times; MCAP inputs
    /// keep their log times).
    #[arg(long, value_name = "TIME")]
    pub start_time: Option<String>,
}

pub fn run(a: &Args) -> CliResult<()> {
    let format = match a.format {
        FormatArg::EthUcy => Format::EthUcy,
        FormatArg::Ngsim => Format::Ngsim,
        FormatArg::Argoverse => Format::Argoverse,
        FormatArg::Mcap => Format::Mcap,
    };
    let to = match a.to {
        ToArg::Json => Target::Json,
        ToArg::Ros2 => Target::Ros2,
    };
    let args = ConvertArgs {
        format,
        input: &a.input,
        out: &a.out,
        dt: a.dt,
        topic: &a.topic,
    };
    let start = match &a.start_time {
        Some(t) => StartTime::At(convert_time::parse(t)?),
        None => StartTime::Default,
    };
    let (frames, rows, agents) = convert::run_at(&args, to, start)?;
    say(&format!(
        "{}: {frames} frames, {rows} agent states, {agents} agents",
        a.out
    ));
    Ok(())
}
