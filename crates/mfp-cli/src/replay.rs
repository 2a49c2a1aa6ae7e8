//! `mfp-cli replay`: drive a [`Tracker`] with the agent states of an MCAP log, predict at every
//! model tick, write the predictions back next to the input's messages, and score them against
//! the future the log itself holds.

use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use mfp_core::online::{ObserveError, Tracker, TrackerConfig};
use mfp_core::{AgentId, HdrSampler, Model, Prediction, Rollout, Workspace};
use serde::Deserialize;
use serde_json::{json, Value};

use crate::agent_type::AgentType;
use crate::error::{CliError, CliResult};
use crate::fail;
use crate::mcap_in::McapInput;
use crate::mcap_out::AtomicMcap;
use crate::ros2::{self, Ros2};
use crate::score::{score, Horizons, Metrics, Pending, PendingAgent};
use crate::viz::{self, Deletions, TickView};

/// `println!` that ignores a closed stdout (`mfp-cli replay … | head` must not panic).
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// Set by the binary's signal handler to the number of the signal (SIGINT, SIGTERM, SIGHUP)
/// that asked replay to stop: it stops reading, then finishes (scores, summary, atomic rename)
/// with what it has processed, and the summary says where it stopped. Zero: not interrupted.
pub static INTERRUPTED: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(0);

/// The name of the signal that interrupted replay, if one did.
pub fn interruption() -> Option<&'static str> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    match INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst) {
        0 => None,
        SIGINT => Some("SIGINT"),
        SIGTERM => Some("SIGTERM"),
        #[cfg(unix)]
        signal_hook::consts::SIGHUP => Some("SIGHUP"),
        _ => Some("a signal"),
    }
}

pub const AGENT_SCHEMA: &str = "mfp.AgentStates";
pub const PRED_TOPIC: &str = "/mfp/predictions";
pub const SCENE_TOPIC: &str = "/mfp/scene";

/// One model of a replay and the agent classes it predicts.
pub struct ReplayModel {
    pub model: Model,
    pub classes: Vec<AgentType>,
    /// Where it came from (a path, or the embedded default), for the summary.
    pub source: String,
}

impl ReplayModel {
    /// One model for every agent.
    pub fn every_agent(model: Model, source: impl Into<String>) -> Self {
        ReplayModel {
            model,
            classes: AgentType::ALL.to_vec(),
            source: source.into(),
        }
    }
}

pub struct ReplayArgs<'a> {
    pub input: &'a str,
    pub out: Option<&'a str>,
    /// Every class in exactly one model's `classes`.
    pub models: Vec<ReplayModel>,
    pub topic: Option<&'a str>,
    pub every: u64,
    pub pad: bool,
    pub independent: bool,
    pub metrics_json: Option<&'a str>,
    pub threads: Option<usize>,
    pub timeout: f64,
    pub frame_id: &'a str,
    /// Monte-Carlo draws per HDR level (calibration).
    pub hdr_samples: usize,
}

impl<'a> ReplayArgs<'a> {
    /// A replay of `input` with the command line's defaults for everything else (output beside
    /// the input, every tick, interactive rollout, all cores, 1 s timeout, frame `map`).
    pub fn new(input: &'a str, models: Vec<ReplayModel>) -> Self {
        ReplayArgs {
            input,
            out: None,
            models,
            topic: None,
            every: 1,
            pad: false,
            independent: false,
            metrics_json: None,
            threads: None,
            timeout: 1.0,
            frame_id: "map",
            hdr_samples: mfp_core::calibration::DEFAULT_SAMPLES,
        }
    }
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

#[derive(Deserialize)]
struct StatesMsg {
    agents: Vec<StateIn>,
}

#[derive(Deserialize)]
struct StateIn {
    id: Value,
    #[serde(default)]
    x: Option<f64>,
    #[serde(default)]
    y: Option<f64>,
    #[serde(default)]
    heading: Option<f64>,
    #[serde(rename = "type", default)]
    kind: Option<String>,
}

/// Replace bare `NaN`, `Infinity`, `-Infinity` tokens (outside strings) by `null`, as Python's
/// `json.dumps` writes them; `None` when there is nothing to replace.
fn sanitize_non_finite(text: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(text.len());
    let (mut in_str, mut esc, mut changed) = (false, false, false);
    let mut i = 0;
    while i < text.len() {
        let c = text[i];
        if in_str {
            out.push(c);
            if esc {
                esc = false;
            } else if c == b'\\' {
                esc = true;
            } else if c == b'"' {
                in_str = false;
            }
            i += 1;
            continue;
        }
        let rest = &text[i..];
        let token = [&b"-Infinity"[..], b"Infinity", b"NaN"]
            .into_iter()
            .find(|t| rest.starts_with(t));
        if let Some(t) = token {
            out.extend_from_slice(b"null");
            i += t.len();
            changed = true;
            continue;
        }
        if c == b'"' {
            in_str = true;
        }
        out.push(c);
        i += 1;
    }
    changed.then_some(out)
}

fn agent_id(v: &Value) -> Option<AgentId> {
    match v {
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                Some(AgentId::Int(i))
            } else if let Some(u) = n.as_u64() {
                Some(AgentId::from(u))
            } else {
                // 3.0 → 3 (some exporters write integer ids as floats).
                let f = n.as_f64()?;
                (f.fract() == 0.0 && f.abs() < 9e15).then_some(AgentId::Int(f as i64))
            }
        }
        Value::String(s) if !s.is_empty() => Some(AgentId::Str(s.clone())),
        _ => None,
    }
}

/// Counts of what was skipped, by kind.
#[derive(Default)]
struct Skips(BTreeMap<&'static str, u64>);

impl Skips {
    fn add(&mut self, kind: &'static str) {
        *self.0.entry(kind).or_insert(0) += 1;
    }
    fn json(&self) -> Value {
        json!(self.0)
    }
}

fn f3(v: &Value) -> String {
    v.as_f64()
        .map(|x| format!("{x:>9.3}"))
        .unwrap_or_else(|| format!("{:>9}", "-"))
}

/// The scoring table of one class (`title`, e.g. "vehicle (model NAME)") or of the pool.
pub fn print_table(title: &str, m: &Value) {
    if m["scored"].as_u64().unwrap_or(0) == 0 {
        say!("scoring: {title}: no prediction had a fully observed future");
        return;
    }
    let k = m["modes"].as_u64().unwrap_or(0);
    say!(
        "scoring: {title}: {} predictions of {} agents with a fully observed future",
        m["scored"],
        m["agents_scored"],
    );
    if let Some(n) = m["not_observed"].as_u64().filter(|&n| n > 0) {
        say!("  ({n} more not scored: the agent was not observed through their whole future)");
    }
    say!("  {:<22}{:>9}{:>9}", "metric", "MFP", "CV");
    let rows = [
        ("ADE (m)", &m["mfp"]["ade"], &m["cv"]["ade"]),
        ("FDE (m)", &m["mfp"]["fde"], &m["cv"]["fde"]),
    ];
    for (name, a, b) in rows {
        say!("  {:<22}{}{}", name, f3(a), f3(b));
    }
    say!(
        "  {:<22}{}{}",
        format!("minADE_{k} (m)"),
        f3(&m["mfp"]["min_ade"]),
        f3(&Value::Null)
    );
    say!(
        "  {:<22}{}{}",
        format!("minFDE_{k} (m)"),
        f3(&m["mfp"]["min_fde"]),
        f3(&Value::Null)
    );
    say!(
        "  {:<22}{}{}",
        "NLL trajectory (nats)",
        f3(&m["mfp"]["nll"]),
        f3(&m["cv"]["nll"])
    );
    if let Some(at) = m["nll_at"].as_array() {
        for h in at {
            say!(
                "  {:<22}{}{}",
                format!("NLL @{}s (nats)", h["horizon_s"]),
                f3(&h["mfp_nll"]),
                f3(&h["cv_nll"])
            );
        }
    }
    if let Some(at) = m["calibration"]["at"].as_array() {
        for h in at {
            for (q, key) in [(50, "in_50"), (90, "in_90")] {
                say!(
                    "  {:<22}{}{}   (ideal {:.2})",
                    format!("in {q}% region @{}s", h["horizon_s"]),
                    f3(&h[format!("mfp_{key}")]),
                    f3(&h[format!("cv_{key}")]),
                    q as f64 / 100.0
                );
            }
        }
    }
}

/// `<stem>.mfp.mcap` beside the input.
pub fn default_output(input: &str) -> PathBuf {
    let p = Path::new(input);
    let stem = p
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "replay".into());
    p.with_file_name(format!("{stem}.mfp.mcap"))
}

/// One model of the run with everything that lives on its tick grid: each model has its own
/// `dt` and history length, so its own [`Tracker`] fed with every agent state (all agents are
/// its neighbours), its own ticks, and its own predictions waiting for their futures. It
/// outputs and scores only the agents of its classes.
struct Slot<'a> {
    model: &'a Model,
    classes: Vec<AgentType>,
    source: &'a str,
    /// `vehicle+cyclist`: the classes, as messages and the summary name them.
    label: String,
    tracker: Tracker,
    ws: Workspace,
    pred: Prediction,
    pending: VecDeque<Pending>,
    horizons: Horizons,
    ellipse_steps: Vec<usize>,
    /// Next tick to process.
    next_tick: Option<u64>,
    score_lag: u64,
    timeout_ticks: u64,
    ticks: u64,
    predicted_ticks: u64,
    agent_predictions: u64,
    short_history: u64,
    stale: u64,
    predict_secs: f64,
    /// Scene entities published at the previous tick (deleted by id when several models share
    /// the scene topic).
    entities: Vec<String>,
}

/// What every slot shares: the output, the counts, the scores per class.
struct Shared<'a> {
    args: &'a ReplayArgs<'a>,
    out: AtomicMcap,
    pred_ch: u16,
    /// `None` with `--no-scene`.
    scene_ch: Option<u16>,
    /// What optional output is written, and the bytes written per topic (replay_output.rs).
    profile: crate::replay_output::OutputProfile,
    written: crate::replay_output::OutputBytes,
    /// Several models: scene entities are named per model and deleted by id.
    multi: bool,
    /// Latest `type` label per agent.
    labels: HashMap<AgentId, String>,
    metrics: [Option<Metrics>; 3],
    hdr: HdrSampler,
    skips: Skips,
    seen: HashSet<AgentId>,
    predicted: HashSet<AgentId>,
    /// ROS 2 input channels and the Autoware output (inactive for JSON logs).
    ros2: Ros2,
}

impl Shared<'_> {
    fn class_of(&self, id: &AgentId) -> AgentType {
        AgentType::from_label(self.labels.get(id).map(String::as_str))
    }
}

impl<'a> Slot<'a> {
    fn new(m: &'a ReplayModel, args: &ReplayArgs<'_>) -> CliResult<Self> {
        let cfg = m.model.config();
        if !(cfg.dt.is_finite() && cfg.dt > 0.0) {
            fail!(
                "model `{}`: dt {} is not a positive number of seconds",
                cfg.name,
                cfg.dt
            );
        }
        let mut tcfg = TrackerConfig::for_model(cfg);
        tcfg.pad = args.pad;
        tcfg.timeout = args.timeout;
        // Sensors rarely tick exactly at the model's rate: carry an agent up to two steps past
        // its latest observation (constant velocity) before calling it stale.
        tcfg.max_extrapolation = 2.0 * cfg.dt;
        let dt_ns = (cfg.dt * 1e9).round().max(1.0);
        let score_lag = (args.timeout * 1e9 / dt_ns).ceil() as u64 + 1;
        tcfg.keep_ticks = cfg.hist_steps + cfg.fut_steps + score_lag as usize + 2;
        // Ellipses at a third, two thirds and the end of the horizon.
        let f = cfg.fut_steps;
        let mut ellipse_steps: Vec<usize> = [f / 3, 2 * f / 3, f]
            .iter()
            .filter(|&&t| t >= 1)
            .map(|t| t - 1)
            .collect();
        ellipse_steps.dedup();
        let tracker = Tracker::new(tcfg);
        let timeout_ticks = (args.timeout * 1e9 / tracker.dt_ns() as f64).ceil() as u64 + 1;
        Ok(Slot {
            model: &m.model,
            classes: m.classes.clone(),
            source: &m.source,
            label: m
                .classes
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join("+"),
            tracker,
            ws: match args.threads {
                Some(n) => Workspace::with_threads(n),
                None => Workspace::default(),
            },
            pred: Prediction::default(),
            pending: VecDeque::new(),
            horizons: Horizons {
                dt: cfg.dt,
                fut_steps: cfg.fut_steps,
                modes: cfg.modes,
            },
            ellipse_steps,
            next_tick: None,
            score_lag,
            timeout_ticks,
            ticks: 0,
            predicted_ticks: 0,
            agent_predictions: 0,
            short_history: 0,
            stale: 0,
            predict_secs: 0.0,
            entities: Vec::new(),
        })
    }

    fn process_tick(&mut self, tick: u64, sh: &mut Shared<'_>) -> CliResult<()> {
        let cfg = self.model.config();
        let fut = cfg.fut_steps as u64;
        let time = self.tracker.tick_time(tick);
        self.ticks += 1;
        let at = self.tracker.scene_at(time);
        // Score what has become observable: the last future tick plus `score_lag` ticks, so that
        // the observation after it (arriving up to the timeout later) is in.
        while let Some(p) = self.pending.front() {
            if p.tick + fut + self.score_lag > tick {
                break;
            }
            if let Some(p) = self.pending.pop_front() {
                score(
                    &self.tracker,
                    &p,
                    &mut sh.metrics,
                    &self.horizons,
                    &mut sh.hdr,
                );
            }
        }
        if !tick.is_multiple_of(sh.args.every) {
            return Ok(());
        }
        self.short_history += at.skipped.short_history as u64;
        self.stale += at.skipped.stale as u64;
        // This model's agents; the others are in the scene as neighbours only.
        let own: Vec<(usize, AgentType)> = at
            .ids
            .iter()
            .enumerate()
            .map(|(n, id)| (n, sh.class_of(id)))
            .filter(|(_, c)| self.classes.contains(c))
            .collect();
        if own.is_empty() {
            return Ok(());
        }
        let rollout = if sh.args.independent {
            Rollout::Independent
        } else {
            Rollout::Interactive
        };
        let t0 = Instant::now();
        let r = self
            .model
            .predict_into(&mut self.ws, &at.scene, rollout, &mut self.pred);
        self.predict_secs += t0.elapsed().as_secs_f64();
        if r.is_err() {
            sh.skips.add("tick: prediction failed");
            return Ok(());
        }
        self.predicted_ticks += 1;
        self.agent_predictions += own.len() as u64;
        for &(n, _) in &own {
            if !sh.predicted.contains(&at.ids[n]) {
                sh.predicted.insert(at.ids[n].clone());
            }
        }
        let rows: Vec<usize> = own.iter().map(|&(n, _)| n).collect();
        let labels: Vec<Option<String>> = rows
            .iter()
            .map(|&n| sh.labels.get(&at.ids[n]).cloned())
            .collect();
        let classes: Vec<&str> = own.iter().map(|(_, c)| c.name()).collect();
        let prefix = if sh.multi {
            format!("{}/", self.label)
        } else {
            String::new()
        };
        let model_classes: Vec<&str> = self.classes.iter().map(|c| c.name()).collect();
        let view = TickView {
            time_ns: time,
            tick,
            model: self.model,
            model_classes: &model_classes,
            rollout: if sh.args.independent {
                "independent"
            } else {
                "interactive"
            },
            frame_id: sh.args.frame_id,
            scene: &at.scene,
            ids: &at.ids,
            rows: &rows,
            types: &labels,
            classes: &classes,
            pred: &self.pred,
            ellipse_steps: &self.ellipse_steps,
            lifetime_ns: self.tracker.dt_ns().saturating_mul(sh.args.every),
            entity_prefix: &prefix,
            delete: if sh.multi {
                Deletions::Ids(&self.entities)
            } else {
                Deletions::All
            },
        };
        let pj = viz::predictions_json_with(&view, sh.profile.covariances);
        sh.out.write(sh.pred_ch, time, pj.as_bytes())?;
        sh.written.predictions += pj.len() as u64;
        if let Some(scene_ch) = sh.scene_ch {
            let sj = viz::scene_update_json(&view);
            sh.out.write(scene_ch, time, sj.as_bytes())?;
            sh.written.scene += sj.len() as u64;
        }
        sh.ros2.write_tick(&mut sh.out, &view)?;
        if sh.multi {
            self.entities = rows
                .iter()
                .map(|&n| viz::entity_id(&prefix, &at.ids[n]))
                .collect();
        }
        let h = cfg.hist_steps;
        let agents = own
            .iter()
            .map(|&(n, class)| {
                let a = &at.scene.agents[n];
                let p = a.history[h - 1];
                let v = if h >= 2 {
                    p - a.history[h - 2]
                } else {
                    p * 0.0
                };
                PendingAgent {
                    row: n,
                    id: at.ids[n].clone(),
                    class,
                    cv: ([p.x, p.y], [v.x, v.y]),
                }
            })
            .collect();
        self.pending.push_back(Pending {
            tick,
            pred: self.pred.clone(),
            agents,
        });
        Ok(())
    }

    /// The last tick to process before (or at, when `inclusive`) `time`; `None` when there is
    /// none yet. The first message only sets the first tick (at or after it).
    fn last_tick(&mut self, time: u64, inclusive: bool) -> Option<u64> {
        let dt = self.tracker.dt_ns();
        if self.next_tick.is_none() {
            self.next_tick = Some(time.div_ceil(dt));
            return None;
        }
        if inclusive {
            Some(time / dt)
        } else if time == 0 {
            None
        } else {
            Some((time - 1) / dt)
        }
    }
}

struct Driver<'a> {
    slots: Vec<Slot<'a>>,
    sh: Shared<'a>,
}

impl Driver<'_> {
    /// Process every tick of every model strictly before `time` (all messages up to a tick's
    /// time are in), in time order across the models.
    fn advance_to(&mut self, time: u64, inclusive: bool) -> CliResult<()> {
        let last: Vec<Option<u64>> = self
            .slots
            .iter_mut()
            .map(|s| s.last_tick(time, inclusive))
            .collect();
        loop {
            let mut best: Option<(u64, usize)> = None;
            for (i, s) in self.slots.iter_mut().enumerate() {
                let (Some(next), Some(last)) = (s.next_tick, last[i]) else {
                    continue;
                };
                if next > last {
                    continue;
                }
                // A gap longer than the timeout: every agent is gone, skip the empty ticks.
                let next = if next + s.timeout_ticks < last && s.tracker.is_empty() {
                    last
                } else {
                    next
                };
                s.next_tick = Some(next);
                let t = s.tracker.tick_time(next);
                if best.is_none_or(|(bt, _)| t < bt) {
                    best = Some((t, i));
                }
            }
            let Some((_, i)) = best else {
                return Ok(());
            };
            let slot = &mut self.slots[i];
            let Some(tick) = slot.next_tick else {
                return Ok(());
            };
            slot.process_tick(tick, &mut self.sh)?;
            slot.next_tick = Some(tick + 1);
        }
    }

    fn observe_message(&mut self, time: u64, data: &[u8]) {
        let sh = &mut self.sh;
        let parsed: Result<StatesMsg, serde_json::Error> = serde_json::from_slice(data);
        let parsed = match parsed {
            Ok(m) => Ok(m),
            Err(e) => match sanitize_non_finite(data) {
                Some(clean) => serde_json::from_slice(&clean).map_err(|_| e),
                None => Err(e),
            },
        };
        let msg = match parsed {
            Ok(m) => m,
            Err(e) => {
                sh.skips.add(match e.classify() {
                    serde_json::error::Category::Data => {
                        "message: JSON is not an mfp.AgentStates message"
                    }
                    _ => "message: invalid JSON",
                });
                return;
            }
        };
        self.observe_agents(time, msg.agents);
    }

    /// One message's agent states (JSON or ROS 2 alike) into the tracker.
    fn observe_agents(&mut self, time: u64, agents: Vec<StateIn>) {
        let sh = &mut self.sh;
        for a in agents {
            let Some(id) = agent_id(&a.id) else {
                sh.skips
                    .add("agent state: id is not an integer or a string");
                continue;
            };
            let (Some(x), Some(y)) = (a.x, a.y) else {
                sh.skips.add("agent state: position missing or not finite");
                continue;
            };
            // Every model sees every agent. The first model's tracker decides whether the state
            // is accepted (the trackers only differ after one of them timed an agent out).
            let Some((first, rest)) = self.slots.split_first_mut() else {
                return;
            };
            match first.tracker.observe(time, id.clone(), x, y, a.heading) {
                Ok(()) => {
                    for s in rest.iter_mut() {
                        let _ = s.tracker.observe(time, id.clone(), x, y, a.heading);
                    }
                    if let Some(k) = a.kind {
                        sh.labels.insert(id.clone(), k);
                    }
                    if !sh.seen.contains(&id) {
                        sh.seen.insert(id);
                    }
                }
                Err(ObserveError::NonFinite) => {
                    sh.skips.add("agent state: position missing or not finite")
                }
                Err(ObserveError::TimeBackwards { .. }) => {
                    sh.skips.add("agent state: time goes backwards")
                }
                Err(ObserveError::Duplicate { .. }) => sh.skips.add("agent state: duplicate time"),
            }
        }
    }
}

fn is_agent_channel(ch: &mcap::Channel<'_>, topic: Option<&str>) -> bool {
    match topic {
        Some(t) => ch.topic == t,
        None => ch
            .schema
            .as_ref()
            .is_some_and(|s| s.name == AGENT_SCHEMA || ros2::is_agent_schema(&s.name)),
    }
}

/// `mfp-cli replay`: [`replay`], then the summary and tables on stdout and `--metrics-json`.
pub fn run(args: &ReplayArgs<'_>) -> CliResult<()> {
    run_with(args, crate::replay_output::OutputProfile::default())
}

/// [`run`] writing only the optional output `profile` asks for (`--no-scene`,
/// `--no-covariances`).
pub fn run_with(
    args: &ReplayArgs<'_>,
    profile: crate::replay_output::OutputProfile,
) -> CliResult<()> {
    let summary = replay_with(args, profile)?;
    if let Some(signal) = summary["interrupted"]["signal"].as_str() {
        say!(
            "replay: interrupted ({signal}) after {} messages, at log time {} ns; \
             the output holds everything up to there",
            summary["messages"],
            summary["interrupted"]["last_log_time_ns"]
        );
    }
    print_summary(&summary);
    print_tables(&summary);
    if let Some(p) = args.metrics_json {
        let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
        std::fs::write(p, text + "\n").map_err(|e| CliError(format!("{p}: cannot write: {e}")))?;
    }
    Ok(())
}

/// The replay itself, printing nothing (a progress bar on a terminal's stderr only): writes
/// the output MCAP and returns the summary with the scores, the document `--metrics-json`
/// writes. The library entry of `mfp.replay` (Python).
pub fn replay(args: &ReplayArgs<'_>) -> CliResult<Value> {
    replay_with(args, crate::replay_output::OutputProfile::default())
}

/// [`replay`] writing only the optional output `profile` asks for.
pub fn replay_with(
    args: &ReplayArgs<'_>,
    profile: crate::replay_output::OutputProfile,
) -> CliResult<Value> {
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
    let layout = input.layout;
    let bad_chunks = input.bad_chunks;
    let total = input.message_count;
    let mut out = AtomicMcap::create(&out_path)?;
    let pred_ch = out.add_json_channel(PRED_TOPIC, "mfp.Predictions", viz::PREDICTIONS_SCHEMA)?;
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
    let mut d = Driver {
        slots,
        sh: Shared {
            args,
            out,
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
        },
    };
    let bar = if std::io::stderr().is_terminal() {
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
    } else {
        ProgressBar::hidden()
    };
    let started = Instant::now();
    let (mut messages, mut agent_messages, mut copied_other) = (0u64, 0u64, 0u64);
    let mut read_error: Option<String> = None;
    let mut last_time = 0u64;
    let mut agent_topics: BTreeMap<String, u64> = BTreeMap::new();
    let mut other_topics: BTreeMap<String, String> = BTreeMap::new();
    let mut interrupted: Option<&'static str> = None;
    for item in input {
        if let Some(signal) = interruption() {
            interrupted = Some(signal);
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
        d.sh.out
            .copy(&m.channel, m.log_time, m.publish_time, m.sequence, &m.data)?;
        if !is_agent_channel(&m.channel, args.topic) {
            d.sh.ros2.note_other(&m.channel, args.topic);
            copied_other += 1;
            other_topics
                .entry(m.channel.topic.clone())
                .or_insert_with(|| {
                    m.channel
                        .schema
                        .as_ref()
                        .map(|s| s.name.clone())
                        .unwrap_or_else(|| "no schema".into())
                });
            continue;
        }
        if m.channel.message_encoding == "cdr" {
            // ROS 2: records like the JSON path's, timed by their header stamps.
            let Ok(states) =
                d.sh.ros2
                    .decode(&m.channel, m.log_time, &m.data)
                    .map_err(|why| d.sh.skips.add(why))
            else {
                continue;
            };
            *agent_topics.entry(m.channel.topic.clone()).or_insert(0) += 1;
            agent_messages += 1;
            d.advance_to(states.time_ns, false)?;
            let agents = states.agents.into_iter().map(|a| StateIn {
                id: Value::String(a.id),
                x: Some(a.x).filter(|x| x.is_finite()),
                y: Some(a.y).filter(|y| y.is_finite()),
                heading: a.heading,
                kind: Some(a.kind.to_string()),
            });
            d.observe_agents(states.time_ns, agents.collect());
            last_time = last_time.max(states.time_ns);
            continue;
        }
        if m.channel.message_encoding != "json" {
            d.sh.skips.add("message: agent channel not JSON-encoded");
            continue;
        }
        *agent_topics.entry(m.channel.topic.clone()).or_insert(0) += 1;
        agent_messages += 1;
        d.advance_to(m.log_time, false)?;
        d.observe_message(m.log_time, &m.data);
        last_time = last_time.max(m.log_time);
    }
    bar.finish_and_clear();
    if messages == 0 && interrupted.is_some() {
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
    // Everything observed is in: score what lies inside the log; the rest runs past its end.
    let mut unscored_end = 0u64;
    for slot in &mut d.slots {
        let last_tick = slot.tracker.tick_at_or_before(last_time);
        let fut = slot.horizons.fut_steps as u64;
        while let Some(p) = slot.pending.pop_front() {
            if p.tick + fut <= last_tick {
                score(
                    &slot.tracker,
                    &p,
                    &mut d.sh.metrics,
                    &slot.horizons,
                    &mut d.sh.hdr,
                );
            } else {
                unscored_end += p.agents.len() as u64;
            }
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    let (metrics, by_type) = metrics_json(&d);
    let never_predicted = d.sh.seen.len() - d.sh.predicted.len().min(d.sh.seen.len());
    let mut skipped = d.sh.skips.json();
    if bad_chunks > 0 {
        skipped["input: corrupt chunk (CRC or decompression), left out"] = json!(bad_chunks);
    }
    if let Some(e) = &read_error {
        skipped["input: reading stopped early (corrupt or truncated file)"] = json!(1);
        let _ = e;
    }
    // The top-level model fields are the vehicle model's (every run has one); `models` lists
    // each model with its classes and counts.
    let main = d
        .slots
        .iter()
        .find(|s| s.classes.contains(&AgentType::Vehicle))
        .unwrap_or(&d.slots[0]);
    let cfg = main.model.config();
    let sum = |f: fn(&Slot<'_>) -> u64| d.slots.iter().map(f).sum::<u64>();
    let (predicted_ticks, predictions) = (sum(|s| s.predicted_ticks), sum(|s| s.agent_predictions));
    let predict_secs: f64 = d.slots.iter().map(|s| s.predict_secs).sum();
    let models: Vec<Value> = d
        .slots
        .iter()
        .map(|s| {
            let c = s.model.config();
            json!({
                "name": c.name, "hash": s.model.hash(), "source": s.source,
                "types": s.classes.iter().map(|c| c.name()).collect::<Vec<_>>(),
                "dt": c.dt, "hist_steps": c.hist_steps, "fut_steps": c.fut_steps, "modes": c.modes,
                "ticks": s.ticks, "predicted_ticks": s.predicted_ticks, "predictions": s.agent_predictions,
                "agent_ticks_short_history": s.short_history, "agent_ticks_stale": s.stale,
                "predict_seconds": s.predict_secs,
            })
        })
        .collect();
    let mut agents_by_type = serde_json::Map::new();
    let mut labels: BTreeMap<String, u64> = BTreeMap::new();
    for class in AgentType::ALL {
        let n =
            d.sh.seen
                .iter()
                .filter(|id| d.sh.class_of(id) == class)
                .count();
        agents_by_type.insert(class.name().into(), json!(n));
    }
    for id in &d.sh.seen {
        let l =
            d.sh.labels
                .get(id)
                .cloned()
                .unwrap_or_else(|| "(none)".into());
        *labels.entry(l).or_insert(0) += 1;
    }
    let mut summary = json!({
        "input": args.input,
        "output": out_path.display().to_string(),
        "layout": layout,
        "model": {"name": cfg.name, "hash": main.model.hash()},
        "dt": cfg.dt, "hist_steps": cfg.hist_steps, "fut_steps": cfg.fut_steps,
        "models": models,
        "rollout": if args.independent { "independent" } else { "interactive" },
        "messages": messages,
        "agent_messages": agent_messages,
        "agent_topics": agent_topics,
        "other_messages_copied": copied_other,
        "agents": d.sh.seen.len(),
        "agents_by_type": agents_by_type,
        "agent_type_labels": labels,
        "agents_predicted": d.sh.predicted.len(),
        "agents_never_predicted": never_predicted,
        "ticks": sum(|s| s.ticks),
        "predicted_ticks": predicted_ticks,
        "predictions": predictions,
        "agent_ticks_short_history": sum(|s| s.short_history),
        "agent_ticks_stale": sum(|s| s.stale),
        "future_past_end_of_log": unscored_end,
        "skipped": skipped,
        "read_error": read_error,
        "interrupted": interrupted.map(|signal| json!({
            "signal": signal,
            "after_messages": messages,
            "last_log_time_ns": last_time,
        })),
        "seconds": elapsed,
        "predict_seconds": predict_secs,
        "ticks_per_second": if predict_secs > 0.0 { predicted_ticks as f64 / predict_secs } else { 0.0 },
        "agents_per_tick": if predicted_ticks > 0 { predictions as f64 / predicted_ticks as f64 } else { 0.0 },
        "metrics": metrics,
        "metrics_by_type": by_type,
    });
    if let Some(r) = d.sh.ros2.summary() {
        summary["ros2"] = r;
    }
    let mut meta = BTreeMap::new();
    meta.insert("complete".to_string(), interrupted.is_none().to_string());
    meta.insert("messages".to_string(), messages.to_string());
    meta.insert("last_log_time_ns".to_string(), last_time.to_string());
    if let Some(signal) = interrupted {
        meta.insert("interrupted".to_string(), signal.to_string());
    }
    d.sh.out.metadata("mfp.replay", meta)?;
    d.sh.out.commit()?;
    summary["output_size"] = crate::replay_output::size_json(
        std::fs::metadata(&out_path).ok().map(|m| m.len()),
        &d.sh.written,
        profile,
    );
    Ok(summary)
}

/// The scores as JSON: pooled over the classes when their models' horizons agree (else a
/// note and the totals), and per class.
fn metrics_json(d: &Driver<'_>) -> (Value, Value) {
    let mut by_type = serde_json::Map::new();
    let present: Vec<(AgentType, &Metrics)> = AgentType::ALL
        .into_iter()
        .zip(&d.sh.metrics)
        .filter_map(|(c, m)| m.as_ref().map(|m| (c, m)))
        .collect();
    for &(class, m) in &present {
        let mut v = m.json(&d.sh.hdr);
        if let Some(slot) = d.slots.iter().find(|s| s.classes.contains(&class)) {
            v["model"] = json!({"name": slot.model.name(), "hash": slot.model.hash()});
        }
        by_type.insert(class.name().into(), v);
    }
    let pooled = match present.first() {
        None => json!({"scored": 0, "not_observed": 0}),
        Some((_, first)) if present.iter().all(|(_, m)| m.horizons == first.horizons) => {
            let mut all = Metrics::new(first.horizons.clone());
            for (_, m) in &present {
                all.merge(m);
            }
            all.json(&d.sh.hdr)
        }
        Some(_) => json!({
            "pooled": false,
            "scored": present.iter().map(|(_, m)| m.scored()).sum::<u64>(),
            "note": "the classes' models differ in dt, fut_steps or modes: see metrics_by_type",
        }),
    };
    (pooled, Value::Object(by_type))
}

/// One table per class, then the pool when there are several classes and it exists.
fn print_tables(s: &Value) {
    let by_type = s["metrics_by_type"].as_object();
    let n = by_type.map_or(0, |m| m.len());
    if let Some(m) = by_type {
        for class in AgentType::ALL {
            if let Some(v) = m.get(class.name()) {
                let name = v["model"]["name"].as_str().unwrap_or("");
                print_table(&format!("{class} (model {name})"), v);
            }
        }
    }
    if n == 0 {
        print_table("all agents", &s["metrics"]);
    } else if n > 1 {
        if s["metrics"]["pooled"] == false {
            say!("scoring: all agents: not pooled (the models' horizons differ)");
        } else {
            print_table("all agents", &s["metrics"]);
        }
    }
    if s["metrics"]["scored"].as_u64().unwrap_or(0) > 0 {
        say!("  (MFP ADE/FDE: most likely mode; CV NLL: Gaussian with per-horizon variance fitted on this log;");
        say!("   in q% region: fraction of true positions inside the highest-density region holding q)");
    }
}

fn print_summary(s: &Value) {
    let short = |h: &Value| {
        let h = h.as_str().unwrap_or("");
        h[..12.min(h.len())].to_string()
    };
    let models: Vec<String> = s["models"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|m| {
            let types: Vec<&str> = m["types"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(Value::as_str)
                .collect();
            let name = m["name"].as_str().unwrap_or("");
            if s["models"].as_array().is_some_and(|a| a.len() == 1) {
                format!("model {name} {}", short(&m["hash"]))
            } else {
                format!(
                    "{}: model {name} {} (dt {} s, {}→{})",
                    types.join("+"),
                    short(&m["hash"]),
                    m["dt"],
                    m["hist_steps"],
                    m["fut_steps"]
                )
            }
        })
        .collect();
    say!(
        "replay: {} → {} ({} input, {})",
        s["input"].as_str().unwrap_or(""),
        s["output"].as_str().unwrap_or(""),
        s["layout"].as_str().unwrap_or(""),
        models.join("; "),
    );
    say!(
        "  {} messages ({} agent states); {} agents, {} predicted, {} never predicted (short history)",
        s["messages"], s["agent_messages"], s["agents"], s["agents_predicted"], s["agents_never_predicted"]
    );
    let by_type: Vec<String> = AgentType::ALL
        .iter()
        .map(|c| format!("{c} {}", s["agents_by_type"][c.name()]))
        .collect();
    let labels: Vec<String> = s["agent_type_labels"]
        .as_object()
        .into_iter()
        .flatten()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    say!(
        "  agents by type: {} (labels: {})",
        by_type.join(", "),
        labels.join(", ")
    );
    say!(
        "  {} ticks, {} predicted; {} agent predictions ({:.1} agents/tick); {} agent-ticks skipped for short history, {} stale",
        s["ticks"],
        s["predicted_ticks"],
        s["predictions"],
        s["agents_per_tick"].as_f64().unwrap_or(0.0),
        s["agent_ticks_short_history"],
        s["agent_ticks_stale"]
    );
    say!(
        "  {:.2} s total, {:.2} s predicting ({:.0} ticks/s)",
        s["seconds"].as_f64().unwrap_or(0.0),
        s["predict_seconds"].as_f64().unwrap_or(0.0),
        s["ticks_per_second"].as_f64().unwrap_or(0.0)
    );
    if let Some(m) = s["skipped"].as_object() {
        if m.is_empty() {
            say!("  skipped: nothing");
        } else {
            let parts: Vec<String> = m.iter().map(|(k, v)| format!("{k}: {v}")).collect();
            say!("  skipped: {}", parts.join("; "));
        }
    }
    for line in ros2::summary_lines(&s["ros2"]) {
        say!("  {line}");
    }
    if let Some(e) = s["read_error"].as_str() {
        say!("  warning: reading stopped early: {e}; replayed what came before it");
    }
    if let Some(line) = crate::replay_output::size_line(&s["output_size"]) {
        say!("  {line}");
    }
    if let Some(n) = s["future_past_end_of_log"].as_u64().filter(|&n| n > 0) {
        say!("  {n} predictions not scored: their future runs past the end of the log");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_tokens_become_null_outside_strings() {
        let s = br#"{"agents":[{"id":"NaN","x":NaN,"y":-Infinity}]}"#;
        let clean = sanitize_non_finite(s).unwrap();
        assert_eq!(
            std::str::from_utf8(&clean).unwrap(),
            r#"{"agents":[{"id":"NaN","x":null,"y":null}]}"#
        );
        assert!(sanitize_non_finite(br#"{"a":"NaN"}"#).is_none());
    }

    #[test]
    fn ids_accept_integers_strings_and_integral_floats() {
        assert_eq!(agent_id(&json!(7)), Some(AgentId::Int(7)));
        assert_eq!(agent_id(&json!("ped")), Some(AgentId::from("ped")));
        assert_eq!(agent_id(&json!(3.0)), Some(AgentId::Int(3)));
        assert_eq!(agent_id(&json!(3.5)), None);
        assert_eq!(agent_id(&json!(null)), None);
    }
}
