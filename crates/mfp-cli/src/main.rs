//! `mfp-cli`: import reference checkpoints, predict futures, evaluate likelihoods, replay MCAP
//! logs.
//!
//! Every failure exits non-zero with one line on stderr: `mfp-cli: error: <what, where>`.

#![forbid(unsafe_code)]

use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use mfp_core::{Model, Path2, Rollout};

use mfp_cli::agent_type::AgentType;
use mfp_cli::error::{CliError, CliResult, Context};
use mfp_cli::scene_json::SceneFile;
use mfp_cli::{convert, fail, import, output, plot, raster, replay};

#[derive(Parser)]
#[command(
    name = "mfp-cli",
    version,
    about = "Multiple Futures Prediction inference"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum RolloutArg {
    /// Each step feeds back every agent's predicted position (paper Sec. 3).
    Interactive,
    /// No interaction in the future.
    Independent,
}

#[derive(Clone, Copy, ValueEnum)]
enum FormatArg {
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
enum ToArg {
    /// `mfp.AgentStates` JSON messages.
    Json,
    /// A rosbag2-style MCAP of Autoware `TrackedObjects` (CDR).
    Ros2,
}

// The embedded models and `--model NAME` live in `mfp_cli::models`.
use mfp_cli::models::{self, DEFAULT_MODEL, PEDESTRIAN_MODEL};

#[derive(Subcommand)]
enum Command {
    /// Predict every agent of an MCAP log at every model tick, write the predictions (and a
    /// Foxglove scene) into a new MCAP, and score them against the log's real future.
    Replay {
        #[arg(value_name = "LOG.mcap")]
        input: String,
        /// Output (default: `<input stem>.mfp.mcap` beside the input).
        #[arg(long, value_name = "OUT.mcap")]
        out: Option<String>,
        /// Model file or shipped model name (`mfp-cli models`) for every agent (`--model
        /// PATH`), or for one class (`--model vehicle=PATH`, `pedestrian=`, `cyclist=`;
        /// repeatable). Defaults: the models compiled into this binary, vehicle (also cyclists)
        /// and pedestrian.
        #[arg(long, value_name = "[TYPE=]MODEL")]
        model: Vec<String>,
        /// Monte-Carlo draws per highest-density-region level (calibration).
        #[arg(long, value_name = "N", default_value_t = mfp_core::calibration::DEFAULT_SAMPLES)]
        hdr_samples: usize,
        /// Topic with the agent states (default: every `mfp.AgentStates` channel and every
        /// Autoware `TrackedObjects` / `PredictedObjects` (CDR) one).
        #[arg(long, value_name = "NAME")]
        topic: Option<String>,
        /// Predict at every N-th model tick.
        #[arg(long, value_name = "N", default_value_t = 1)]
        every: u64,
        /// Predict agents with a short history too, repeating their oldest position.
        #[arg(long)]
        pad: bool,
        #[arg(long, value_enum, default_value = "interactive")]
        rollout: RolloutArg,
        /// Write the summary and scoring table as JSON.
        #[arg(long, value_name = "PATH")]
        metrics_json: Option<String>,
        /// Threads predicting ticks in parallel, each tick on one (default: all cores; 1: one tick
        /// at a time on the calling thread). The output is the same for any count.
        #[arg(long, value_name = "N")]
        threads: Option<usize>,
        /// Seconds without an observation after which an agent is dropped.
        #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
        timeout: f64,
        /// frame_id of the published scene.
        #[arg(long, value_name = "FRAME", default_value = "map")]
        frame_id: String,
        /// Leave the Foxglove scene (/mfp/scene, most of the output's size) out.
        #[arg(long)]
        no_scene: bool,
        /// Leave the per-step covariances out of /mfp/predictions.
        #[arg(long)]
        no_covariances: bool,
    },
    /// Convert a trajectory dataset into an `mfp.AgentStates` MCAP log.
    Convert {
        #[arg(long, value_enum)]
        format: FormatArg,
        #[arg(value_name = "INPUT")]
        input: String,
        #[arg(long, value_name = "LOG.mcap")]
        out: String,
        /// Seconds per frame step (default: 0.4 for eth-ucy, 0.1 otherwise).
        #[arg(long, value_name = "SECONDS")]
        dt: Option<f64>,
        /// Topic to write the agent states on.
        #[arg(long, value_name = "NAME", default_value = "/agents")]
        topic: String,
        /// Output messages.
        #[arg(long, value_enum, default_value = "json")]
        to: ToArg,
        /// Time of the first message: UTC `YYYY-MM-DDTHH:MM:SSZ` or seconds since 1970
        /// (default: datasets start at 2020-01-01T00:00:00Z plus their own times; MCAP inputs
        /// keep their log times).
        #[arg(long, value_name = "TIME")]
        start_time: Option<String>,
    },
    /// Render one tick of a replay output (agents, histories, modes, ellipses) to a PNG.
    Plot {
        #[arg(value_name = "LOG.mfp.mcap")]
        input: String,
        #[arg(long, value_name = "FRAME.png")]
        out: String,
        /// Seconds since the log's first message (default: the tick with the most agents);
        /// outside the log, a warning and the nearest tick.
        #[arg(long, value_name = "T")]
        time: Option<f64>,
        #[arg(long, default_value_t = 1000)]
        width: u32,
        /// Image height (default: 800, less for a wide view such as a highway).
        #[arg(long)]
        height: Option<u32>,
        /// Centre the view and the legend on this agent (its id as in the log); without
        /// `--time`, the tick with the most agents among those predicting it.
        #[arg(long, value_name = "ID")]
        agent: Option<String>,
        /// The view, in metres: X0,Y0,X1,Y1 (widened to the image's aspect).
        #[arg(long, value_name = "X0,Y0,X1,Y1", allow_hyphen_values = true)]
        bbox: Option<String>,
    },
    /// Convert a reference state_dict (safetensors) plus PARAMS.json into a model file.
    Import {
        #[arg(long, value_name = "SD.safetensors")]
        state_dict: String,
        #[arg(long, value_name = "PARAMS.json")]
        params: String,
        #[arg(long, value_name = "MODEL.safetensors")]
        out: String,
        /// Model name (default: `name` in PARAMS.json, else the output file stem).
        #[arg(long)]
        name: Option<String>,
    },
    /// Predict every agent's mixture of futures (world frame).
    Predict {
        /// A model file or a shipped model's name (`mfp-cli models` lists them).
        #[arg(long, value_name = "MODEL")]
        model: String,
        #[arg(long, value_name = "SCENE.json")]
        scene: String,
        #[arg(long, value_enum, default_value = "interactive")]
        rollout: RolloutArg,
        /// FUT.json fixing some agents' futures (hypothetical rollout; interactive only).
        #[arg(long, value_name = "FUT.json")]
        given: Option<String>,
        /// Output file (default: stdout).
        #[arg(long, value_name = "PRED.json")]
        out: Option<String>,
    },
    /// Exact log-likelihoods of the agents' true futures.
    Loglik {
        /// A model file or a shipped model's name (`mfp-cli models` lists them).
        #[arg(long, value_name = "MODEL")]
        model: String,
        #[arg(long, value_name = "SCENE.json")]
        scene: String,
        /// FUT.json with every agent's true future.
        #[arg(long, value_name = "FUT.json")]
        futures: String,
        /// FUT.json of plans: conditional likelihood of the others (paper Eq. 6).
        #[arg(long, value_name = "GIVEN.json")]
        given: Option<String>,
        #[arg(long, value_name = "OUT.json")]
        out: Option<String>,
    },
    /// Draw every agent's context crop (for use_context models) from lane polylines or a road
    /// image, as the reference pipeline does; writes OUT_DIR/crop_N.png and OUT_DIR/scene.json
    /// (the scene with each agent's `context` set). See docs/context.md.
    Rasterize {
        #[arg(long, value_name = "SCENE.json")]
        scene: String,
        #[arg(long, value_name = "OUT_DIR")]
        out_dir: String,
        /// A use_context model: its crop size and neighbour policy are used.
        #[arg(long, value_name = "MODEL")]
        model: Option<String>,
        /// LANES.json: `{"lanes": [[[x, y], ...], ...]}` (world frame), drawn into blue.
        #[arg(long, value_name = "LANES.json")]
        lanes: Option<String>,
        /// A grey road / occupancy PNG (columns along +x, rows along +y), sampled into blue.
        #[arg(long, value_name = "MAP.png")]
        occupancy: Option<String>,
        /// World position of the occupancy image's top-left pixel.
        #[arg(long, value_name = "X,Y", value_parser = parse_xy, allow_hyphen_values = true)]
        map_origin: Option<[f64; 2]>,
        /// Metres per occupancy pixel.
        #[arg(long, value_name = "M")]
        map_resolution: Option<f64>,
        /// Crop height in pixels (default: the model's, else 660).
        #[arg(long)]
        height: Option<usize>,
        /// Crop width in pixels (default: the model's, else 60).
        #[arg(long)]
        width: Option<usize>,
        /// Metres per crop pixel (default 0.1524, the reference's 0.5 ft).
        #[arg(long, value_name = "M")]
        resolution: Option<f64>,
        /// Turn each crop so the agent's heading points down the rows (reference: world axes).
        #[arg(long)]
        heading_up: bool,
        /// Lane line thickness in pixels.
        #[arg(long, value_name = "PX", default_value_t = 1.0)]
        lane_width: f64,
    },
    /// Score candidate ego plans by hypothetical rollouts (the others react to each plan) and
    /// print them ranked by risk, then log-likelihood.
    Plan {
        #[arg(long, value_name = "MODEL")]
        model: String,
        #[arg(long, value_name = "SCENE.json")]
        scene: String,
        /// PLANS.json: `{"ego": ID, "plans": [{"name": "go", "path": [[x, y], ...]}, ...]}`.
        #[arg(long, value_name = "PLANS.json")]
        plans: String,
        /// Safety radius around the ego (model units, centre to centre).
        #[arg(long, value_name = "R", default_value_t = mfp_core::planning::DEFAULT_RADIUS)]
        radius: f64,
        /// Monte-Carlo draws for the expected minimum distance.
        #[arg(long, value_name = "N", default_value_t = mfp_core::planning::DEFAULT_DISTANCE_SAMPLES)]
        samples: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Write every plan's figures and the others' reactions as JSON.
        #[arg(long, value_name = "PLAN.json")]
        out: Option<String>,
        /// Draw the plans and the reactions, one panel per plan.
        #[arg(long, value_name = "PLANS.png")]
        png: Option<String>,
        #[arg(long, default_value_t = 1500)]
        width: u32,
        #[arg(long, default_value_t = 560)]
        height: u32,
    },
    /// Print a model's config, parameter count, hash and model card (JSON).
    Info {
        /// A model file or a shipped model's name (`mfp-cli models` lists them).
        #[arg(long, value_name = "MODEL")]
        model: String,
        /// Print only the model card (markdown: data, protocol, scores, licence).
        #[arg(long)]
        card: bool,
    },
    /// List the shipped models that `--model NAME` finds, with their files.
    Models,
}

/// A `--model` argument: a file, or a shipped model's name (`mfp_cli::models`).
fn load_model(arg: &str) -> CliResult<Model> {
    models::load(arg)
}

fn predict(
    model: &str,
    scene: &str,
    rollout: RolloutArg,
    given: Option<&str>,
    out: Option<&str>,
) -> CliResult<()> {
    let model = load_model(model)?;
    let sf = SceneFile::read_for_model(scene, &model)?;
    let plans: Vec<(usize, Path2)> = match given {
        Some(g) => {
            if matches!(rollout, RolloutArg::Independent) {
                mfp_cli::fail!("--given needs --rollout interactive (an independent rollout cannot react to plans)");
            }
            sf.read_futures(g, model.fut_steps())?
        }
        None => Vec::new(),
    };
    let ids = sf.id_names();
    let ctx = Context {
        scene,
        futures: None,
        given,
        ids: &ids,
    };
    let (r, name) = match (rollout, given) {
        (RolloutArg::Independent, _) => (Rollout::Independent, "independent"),
        (RolloutArg::Interactive, Some(_)) => (Rollout::Hypothetical(&plans), "interactive"),
        (RolloutArg::Interactive, None) => (Rollout::Interactive, "interactive"),
    };
    let pred = model.predict(&sf.scene, r).map_err(|e| ctx.core(e))?;
    let fixed: Vec<usize> = plans.iter().map(|(n, _)| *n).collect();
    let doc = output::prediction(&model, &sf, &pred, name, &fixed);
    output::emit(&doc, out, false)
}

fn loglik(
    model: &str,
    scene: &str,
    futures: &str,
    given: Option<&str>,
    out: Option<&str>,
) -> CliResult<()> {
    let model = load_model(model)?;
    let sf = SceneFile::read_for_model(scene, &model)?;
    let plans = match given {
        Some(g) => sf.read_futures(g, model.fut_steps())?,
        None => Vec::new(),
    };
    let futs = sf.all_futures(futures, model.fut_steps(), &plans)?;
    let ids = sf.id_names();
    let ctx = Context {
        scene,
        futures: Some(futures),
        given,
        ids: &ids,
    };
    let (lik, name) = if given.is_some() {
        let lik = model
            .conditional_log_likelihood(&sf.scene, &plans, &futs)
            .map_err(|e| ctx.core(e))?;
        (lik, "hypothetical")
    } else {
        let lik = model
            .log_likelihood(&sf.scene, &futs)
            .map_err(|e| ctx.core(e))?;
        (lik, "causal")
    };
    let fixed: Vec<usize> = plans.iter().map(|(n, _)| *n).collect();
    let doc = output::likelihood(&model, &sf, &lik, name, &fixed);
    output::emit(&doc, out, false)
}

/// Where a class's model comes from.
#[derive(Clone, PartialEq)]
enum ModelSource {
    Path(String),
    Embedded(&'static str, &'static [u8]),
}

impl ModelSource {
    fn label(&self) -> String {
        match self {
            ModelSource::Path(p) => models::resolve(p).map_or_else(|_| p.clone(), |r| r.label()),
            ModelSource::Embedded(name, _) => format!("embedded weights/{name}"),
        }
    }
    fn load(&self) -> CliResult<Model> {
        match self {
            ModelSource::Path(p) => load_model(p),
            ModelSource::Embedded(name, bytes) => Model::from_bytes(bytes)
                .map_err(|e| CliError(format!("the bundled model weights/{name} is invalid: {e}"))),
        }
    }
}

/// `--model` arguments → one model per class: `TYPE=PATH` for that class, a bare `PATH` for
/// every class without its own, else the bundled vehicle model (also for cyclists) and the
/// bundled pedestrian model (the vehicle one when none is bundled). Classes whose models have
/// the same hash share one replay model.
fn replay_models(args: &[String]) -> CliResult<Vec<replay::ReplayModel>> {
    let mut every: Option<&str> = None;
    let mut typed: Vec<(AgentType, &str)> = Vec::new();
    for a in args {
        let split = a
            .split_once('=')
            .map(|(t, path)| (t, AgentType::parse_class(t), path));
        match split {
            Some((_, Some(class), path)) => {
                if path.is_empty() {
                    fail!("--model {a}: no model file after `=`");
                }
                if typed.iter().any(|(c, _)| *c == class) {
                    fail!("--model {class}=… given twice");
                }
                typed.push((class, path));
            }
            Some((t, None, _)) if !std::path::Path::new(a).exists() => {
                fail!("--model {a}: `{t}` is not a model class (vehicle, pedestrian or cyclist)")
            }
            _ => {
                if every.is_some() {
                    fail!("--model PATH (for every agent) given twice; name a class with --model TYPE=PATH");
                }
                every = Some(a);
            }
        }
    }
    let typed: Vec<(AgentType, ModelSource)> = typed
        .into_iter()
        .map(|(c, p)| (c, ModelSource::Path(p.to_string())))
        .collect();
    let Some(sources) = mfp_cli::replay_models::assign(
        every.map(|p| ModelSource::Path(p.to_string())),
        &typed,
        DEFAULT_MODEL.map(|b| ModelSource::Embedded("default.safetensors", b)),
        PEDESTRIAN_MODEL.map(|b| ModelSource::Embedded("pedestrian.safetensors", b)),
    ) else {
        fail!(
            "no default model is bundled in this build (weights/default.safetensors was absent when it was compiled); pass --model PATH"
        );
    };
    mfp_cli::replay_models::load(sources, ModelSource::load, ModelSource::label)
}

/// The command's work; a replay says how it ended (interrupted by a signal or not).
fn run(cli: Cli) -> CliResult<replay::Outcome> {
    let done = match cli.command {
        Command::Replay {
            input,
            out,
            model,
            hdr_samples,
            topic,
            every,
            pad,
            rollout,
            metrics_json,
            threads,
            timeout,
            frame_id,
            no_scene,
            no_covariances,
        } => {
            if !(timeout.is_finite() && timeout > 0.0) {
                fail!("--timeout must be a positive number of seconds");
            }
            if hdr_samples == 0 {
                fail!("--hdr-samples must be at least 1");
            }
            let models = replay_models(&model)?;
            let stop = replay::Stop::on_signals();
            let profile = mfp_cli::replay_output::OutputProfile {
                scene: !no_scene,
                covariances: !no_covariances,
            };
            return replay::run_with(
                &replay::ReplayArgs {
                    input: &input,
                    out: out.as_deref(),
                    models,
                    topic: topic.as_deref(),
                    every,
                    pad,
                    independent: matches!(rollout, RolloutArg::Independent),
                    metrics_json: metrics_json.as_deref(),
                    threads,
                    timeout,
                    frame_id: &frame_id,
                    hdr_samples,
                },
                profile,
                &stop,
            );
        }
        Command::Convert {
            format,
            input,
            out,
            dt,
            topic,
            to,
            start_time,
        } => {
            let format = match format {
                FormatArg::EthUcy => convert::Format::EthUcy,
                FormatArg::Ngsim => convert::Format::Ngsim,
                FormatArg::Argoverse => convert::Format::Argoverse,
                FormatArg::Mcap => convert::Format::Mcap,
            };
            let to = match to {
                ToArg::Json => convert::Target::Json,
                ToArg::Ros2 => convert::Target::Ros2,
            };
            let args = convert::ConvertArgs {
                format,
                input: &input,
                out: &out,
                dt,
                topic: &topic,
            };
            let start = match start_time {
                Some(t) => mfp_cli::convert_time::StartTime::At(mfp_cli::convert_time::parse(&t)?),
                None => mfp_cli::convert_time::StartTime::Default,
            };
            let (frames, rows, agents) = convert::run_at(&args, to, start)?;
            {
                use std::io::Write as _;
                let _ = writeln!(
                    std::io::stdout(),
                    "{out}: {frames} frames, {rows} agent states, {agents} agents"
                );
            }
            Ok(())
        }
        Command::Plot {
            input,
            out,
            time,
            width,
            height,
            agent,
            bbox,
        } => {
            let opts = plot::PlotOptions {
                time,
                width,
                height,
                agent,
                bbox: bbox
                    .as_deref()
                    .map(mfp_cli::plot_view::parse_bbox)
                    .transpose()?,
            };
            let (line, warnings) = plot::run_with(&input, &out, &opts)?;
            for w in warnings {
                eprintln!("mfp-cli: warning: {w}");
            }
            {
                use std::io::Write as _;
                let _ = writeln!(std::io::stdout(), "{line}");
            }
            Ok(())
        }
        Command::Import {
            state_dict,
            params,
            out,
            name,
        } => import::run(&import::ImportArgs {
            state_dict: &state_dict,
            params: &params,
            out: &out,
            name: name.as_deref(),
        }),
        Command::Predict {
            model,
            scene,
            rollout,
            given,
            out,
        } => predict(&model, &scene, rollout, given.as_deref(), out.as_deref()),
        Command::Loglik {
            model,
            scene,
            futures,
            given,
            out,
        } => loglik(&model, &scene, &futures, given.as_deref(), out.as_deref()),
        Command::Rasterize {
            scene,
            out_dir,
            model,
            lanes,
            occupancy,
            map_origin,
            map_resolution,
            height,
            width,
            resolution,
            heading_up,
            lane_width,
        } => raster::run(&raster::RasterArgs {
            scene: &scene,
            out_dir: &out_dir,
            model: model.as_deref(),
            lanes: lanes.as_deref(),
            occupancy: occupancy.as_deref(),
            map_origin,
            map_resolution,
            height,
            width,
            resolution,
            heading_up,
            lane_width,
        }),
        Command::Plan {
            model,
            scene,
            plans,
            radius,
            samples,
            seed,
            out,
            png,
            width,
            height,
        } => {
            let model = load_model(&model)?;
            let table = mfp_cli::plan::run(
                &model,
                &mfp_cli::plan::PlanArgs {
                    scene: &scene,
                    plans: &plans,
                    options: mfp_core::planning::PlanOptions {
                        radius,
                        distance_samples: samples,
                        seed,
                    },
                    out: out.as_deref(),
                    png: png.as_deref(),
                    size: (width, height),
                },
            )?;
            use std::io::Write as _;
            let _ = writeln!(std::io::stdout(), "{table}");
            Ok(())
        }
        Command::Info { model, card } => {
            let model = load_model(&model)?;
            if card {
                let Some(text) = models::card(&model) else {
                    fail!(
                        "model {} (sha256 {}) has no model card in weights/README.md",
                        model.name(),
                        model.hash()
                    );
                };
                use std::io::Write as _;
                let _ = writeln!(std::io::stdout(), "{text}");
                return Ok(replay::Outcome::Completed);
            }
            output::emit(&output::info(&model), None, true)
        }
        Command::Models => {
            use std::io::Write as _;
            let mut stdout = std::io::stdout().lock();
            let listed = mfp_core::catalog::list_models();
            for (name, path) in &listed {
                let _ = writeln!(stdout, "{name}\t{}", path.display());
            }
            for (name, _) in models::embedded() {
                if listed.iter().any(|(n, _)| n == name) {
                    continue;
                }
                let _ = writeln!(stdout, "{name}\tembedded weights/{name}.safetensors");
            }
            Ok(())
        }
    };
    done.map(|()| replay::Outcome::Completed)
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

fn report(e: &CliError) -> ExitCode {
    eprintln!("mfp-cli: error: {e}");
    ExitCode::FAILURE
}

fn main() -> ExitCode {
    // A bug must still end in one line, not a backtrace.
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown".to_string());
        let msg = msg.replace('\n', " ");
        eprintln!("mfp-cli: error: internal error (please report): {msg}");
    }));
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
                    let _ = e.print();
                    return ExitCode::SUCCESS;
                }
                ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                    eprintln!("mfp-cli: error: no command given: replay, convert, plot, import, predict, loglik, plan, rasterize, info or models (see mfp-cli --help)");
                    return ExitCode::from(2);
                }
                _ => {}
            }
            // clap's first paragraph (the error and any indented details), on one line.
            let text = e.to_string();
            let first: Vec<&str> = text
                .lines()
                .map(str::trim)
                .skip_while(|l| l.is_empty())
                .take_while(|l| !l.is_empty() && !l.starts_with("Usage:"))
                .collect();
            let first = first.join(" ");
            let first = first.strip_prefix("error: ").unwrap_or(&first);
            eprintln!("mfp-cli: error: {first} (see mfp-cli --help)");
            return ExitCode::from(2);
        }
    };
    match std::panic::catch_unwind(|| run(cli)) {
        // An interrupted replay wrote a complete output, but did not process the whole log.
        Ok(Ok(outcome)) => ExitCode::from(outcome.exit_status()),
        Ok(Err(e)) => report(&e),
        Err(_) => ExitCode::from(101),
    }
}
