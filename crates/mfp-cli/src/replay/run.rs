//! One replay from the input file to the committed output: open both, read the log message
//! by message into the driver, then score, summarise and rename the output into place.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use mfp_core::HdrSampler;

use super::args::{default_output, threads, ReplayArgs, ReplayModel, PRED_TOPIC, SCENE_TOPIC};
use super::driver::Driver;
use super::metrics::Summary;
use super::metrics::{summarise, ReadCounts};
use super::pipeline::{Pipeline, TickCtx};
use super::read::{from_ros2, is_agent_channel, AGENT_SCHEMA};
use super::shared::{Shared, Skips};
use super::slot::Slot;
use super::stop::{Outcome, Stop};
use super::writer::Output;
use crate::agent_type::AgentType;
use crate::error::CliResult;
use crate::fail;
use crate::mcap_in::McapInput;
use crate::mcap_out::AtomicMcap;
use crate::replay_output::OutputProfile;
use crate::ros2::{self, Ros2};
use crate::viz;

/// A finished replay: its summary and how it ended.
pub struct Replayed {
    pub summary: Summary,
    pub outcome: Outcome,
}

fn check_models(models: &[ReplayModel]) -> CliResult<()> {
    for class in AgentType::ALL {
        let n = models.iter().filter(|m| m.classes.contains(&class)).count();
        if n != 1 {
            fail!("{n} models predict class `{class}` (replay needs exactly one per class)");
        }
    }
    Ok(())
}

fn progress_bar(total: Option<u64>) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let b = match total {
        Some(n) => ProgressBar::new(n),
        None => ProgressBar::new_spinner(),
    };
    if let Ok(style) = ProgressStyle::with_template(
        "{spinner} {elapsed_precise} [{bar:30}] {pos}/{len} messages {msg}",
    ) {
        b.set_style(style.progress_chars("=> "));
    }
    b
}

pub fn replay(args: &ReplayArgs<'_>, profile: OutputProfile, stop: &Stop) -> CliResult<Replayed> {
    if args.every == 0 {
        fail!("--every must be at least 1");
    }
    check_models(&args.models)?;
    let slots = args
        .models
        .iter()
        .map(|m| Slot::new(m, args))
        .collect::<CliResult<Vec<_>>>()?;
    let out_path = match args.out {
        Some(o) => PathBuf::from(o),
        None => default_output(args.input),
    };
    if let (Ok(a), Ok(b)) = (
        std::fs::canonicalize(args.input),
        std::fs::canonicalize(&out_path),
    ) {
        if a == b {
            fail!(
                "{}: output would overwrite the input; pass another --out",
                args.input
            );
        }
    }
    let input = McapInput::open(args.input)?;
    let mut out = AtomicMcap::create(&out_path)?;
    let pred_ch = out.add_json_channel(
        PRED_TOPIC,
        crate::messages::PREDICTIONS,
        viz::PREDICTIONS_SCHEMA,
    )?;
    let scene_ch = if profile.scene {
        Some(out.add_json_channel(
            SCENE_TOPIC,
            "foxglove.SceneUpdate",
            viz::SCENE_UPDATE_SCHEMA,
        )?)
    } else {
        None
    };
    let multi = slots.len() > 1;
    let ctx: Vec<TickCtx<'_>> = slots.iter().map(|s| s.ctx(args, profile, multi)).collect();
    let sh = Shared {
        args,
        out: Output::new(out, threads(args) > 1),
        pred_ch,
        scene_ch,
        profile,
        written: Default::default(),
        multi,
        labels: HashMap::new(),
        metrics: [None, None, None],
        hdr: HdrSampler::new(args.hdr_samples, mfp_core::calibration::DEFAULT_SEED),
        skips: Skips::default(),
        seen: HashSet::new(),
        predicted: HashSet::new(),
        ros2: Ros2::default(),
    };
    std::thread::scope(|scope| {
        let pipe = Pipeline::start(threads(args), &ctx, &sh.hdr, scope);
        let d = Driver {
            slots,
            sh,
            ctx: &ctx,
            pipe,
        };
        read_log(d, input, out_path, stop)
    })
}

/// The message loop and everything after it.
fn read_log(
    mut d: Driver<'_, '_>,
    input: McapInput,
    out_path: PathBuf,
    stop: &Stop,
) -> CliResult<Replayed> {
    let args = d.sh.args;
    let layout = input.layout;
    let bad_chunks = input.bad_chunks;
    let bar = progress_bar(input.message_count);
    let started = Instant::now();
    let (mut messages, mut agent_messages, mut copied_other) = (0u64, 0u64, 0u64);
    let mut read_error: Option<String> = None;
    let mut last_time = 0u64;
    let mut agent_topics: BTreeMap<String, u64> = BTreeMap::new();
    let mut other_topics: BTreeMap<String, String> = BTreeMap::new();
    let mut outcome = Outcome::Completed;
    for item in input {
        if let Some(o) = stop.requested() {
            outcome = o;
            break;
        }
        let m = match item {
            Ok(m) => m,
            Err(e) => {
                read_error = Some(e);
                break;
            }
        };
        messages += 1;
        if messages % 64 == 0 {
            bar.set_position(messages);
            bar.set_message(format!(
                "{} predictions",
                d.slots.iter().map(|s| s.agent_predictions).sum::<u64>()
            ));
        }
        let topic = m.channel.topic.as_str();
        if topic == PRED_TOPIC || topic == SCENE_TOPIC || topic == ros2::PREDICTED_OBJECTS_TOPIC {
            d.sh.skips
                .add("message: earlier /mfp output in the input (not copied)");
            continue;
        }
        let channel = m.channel.clone();
        let (log_time, data) = if is_agent_channel(&channel, args.topic) {
            // The agent states are read after the copy, so keep their bytes.
            (m.log_time, Some(m.data.clone()))
        } else {
            (m.log_time, None)
        };
        d.copy(m)?;
        let Some(data) = data else {
            d.sh.ros2.note_other(&channel, args.topic);
            copied_other += 1;
            other_topics
                .entry(channel.topic.clone())
                .or_insert_with(|| {
                    channel
                        .schema
                        .as_ref()
                        .map(|s| s.name.clone())
                        .unwrap_or_else(|| "no schema".into())
                });
            continue;
        };
        if channel.message_encoding == "cdr" {
            // ROS 2: records like the JSON path's, timed by their header stamps.
            let Ok(states) =
                d.sh.ros2
                    .decode(&channel, log_time, &data)
                    .map_err(|why| d.sh.skips.add(why))
            else {
                continue;
            };
            *agent_topics.entry(channel.topic.clone()).or_insert(0) += 1;
            agent_messages += 1;
            d.advance_to(states.time_ns, false)?;
            let agents = states.agents.into_iter().map(from_ros2).collect();
            d.observe_agents(states.time_ns, agents);
            last_time = last_time.max(states.time_ns);
            continue;
        }
        if channel.message_encoding != "json" {
            d.sh.skips.add("message: agent channel not JSON-encoded");
            continue;
        }
        *agent_topics.entry(channel.topic.clone()).or_insert(0) += 1;
        agent_messages += 1;
        d.advance_to(log_time, false)?;
        d.observe_message(log_time, &data);
        last_time = last_time.max(log_time);
    }
    bar.finish_and_clear();
    if messages == 0 && outcome != Outcome::Completed {
        fail!(
            "{}: interrupted before any message was read; no output written",
            args.input
        );
    }
    if messages == 0 {
        match read_error {
            Some(e) => fail!("{}: cannot read any message: {e}", args.input),
            None => fail!("{}: the file holds no messages", args.input),
        }
    }
    if agent_messages == 0 {
        let seen: Vec<String> = other_topics
            .iter()
            .map(|(t, s)| format!("{t} ({s})"))
            .collect();
        match args.topic {
            Some(t) => fail!(
                "{}: no JSON messages on topic `{t}` (topics: {}){}",
                args.input,
                seen.join(", "),
                d.sh.ros2.skipped_note()
            ),
            None => fail!(
                "{}: no channel with schema `{AGENT_SCHEMA}` (topics: {}) or a readable Autoware TrackedObjects / PredictedObjects channel{}; name the agent topic with --topic",
                args.input,
                if seen.is_empty() { "none".to_string() } else { seen.join(", ") },
                d.sh.ros2.skipped_note()
            ),
        }
    }
    d.advance_to(last_time, true)?;
    let unscored_end = d.finish_scores(last_time)?;
    let interrupted = outcome.signal_name();
    let mut summary = summarise(
        &d.slots,
        &d.sh,
        ReadCounts {
            input: args.input.to_string(),
            output: out_path.display().to_string(),
            layout,
            messages,
            agent_messages,
            agent_topics,
            other_messages_copied: copied_other,
            bad_chunks,
            read_error,
            interrupted,
            last_time,
            unscored_end,
            seconds: started.elapsed().as_secs_f64(),
        },
    );
    let mut meta = BTreeMap::new();
    meta.insert("complete".to_string(), interrupted.is_none().to_string());
    meta.insert("messages".to_string(), messages.to_string());
    meta.insert("last_log_time_ns".to_string(), last_time.to_string());
    if let Some(signal) = interrupted {
        meta.insert("interrupted".to_string(), signal.to_string());
    }
    let Driver { sh, .. } = d;
    let (mut out, written) = (sh.out.finish()?, sh.written);
    out.metadata("mfp.replay", meta)?;
    out.commit()?;
    summary.output_size = Some(crate::replay_output::size_json(
        std::fs::metadata(&out_path).ok().map(|m| m.len()),
        &written,
        sh.profile,
    ));
    Ok(Replayed { summary, outcome })
}
