//! `mfp-cli replay`: drive a [`Tracker`] with the agent states of an MCAP log, predict at every
//! model tick, write the predictions back next to the input's messages, and score them against
//! the future the log itself holds.

use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use mfp_core::online::{ObserveError, Tracker, TrackerConfig};
use mfp_core::{AgentId, Model, Prediction, Rollout, Workspace};
use serde::Deserialize;
use serde_json::{json, Value};

use crate::error::{CliError, CliResult};
use crate::fail;
use crate::mcap_in::McapInput;
use crate::mcap_out::AtomicMcap;
use crate::ros2::{self, Ros2};
use crate::viz::{self, TickView};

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

pub struct ReplayArgs<'a> {
    pub input: &'a str,
    pub out: Option<&'a str>,
    pub model: Model,
    pub topic: Option<&'a str>,
    pub every: u64,
    pub pad: bool,
    pub independent: bool,
    pub metrics_json: Option<&'a str>,
    pub threads: Option<usize>,
    pub timeout: f64,
    pub frame_id: &'a str,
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

/// A prediction waiting for its future to be observed.
struct Pending {
    tick: u64,
    ids: Vec<AgentId>,
    pred: Prediction,
    /// Per agent: current position and last step's velocity (per tick), for the CV baseline.
    cv: Vec<([f64; 2], [f64; 2])>,
}

/// Horizons reported separately: the step nearest to each whole second.
pub fn horizon_steps(dt: f64, fut_steps: usize) -> Vec<usize> {
    let mut out = Vec::new();
    for s in 1.. {
        let step = (s as f64 / dt).round() as usize;
        if step == 0 {
            continue;
        }
        if step > fut_steps {
            break;
        }
        if !out.contains(&(step - 1)) {
            out.push(step - 1);
        }
        if s > 10_000 {
            break;
        }
    }
    out
}

#[derive(Default)]
struct Metrics {
    n: u64,
    agents: HashSet<AgentId>,
    ade: f64,
    fde: f64,
    min_ade: f64,
    min_fde: f64,
    nll: f64,
    nll_n: u64,
    nll_non_finite: u64,
    /// Per step: sum of -log marginal density.
    nll_step: Vec<f64>,
    cv_ade: f64,
    cv_fde: f64,
    /// Per step: sum of squared CV errors (m²).
    cv_e2: Vec<f64>,
    not_observed: u64,
}

impl Metrics {
    fn score(&mut self, tracker: &Tracker, p: &Pending) {
        let (k_n, t_n) = (p.pred.modes(), p.pred.fut_steps());
        if self.nll_step.is_empty() {
            self.nll_step = vec![0.0; t_n];
            self.cv_e2 = vec![0.0; t_n];
        }
        let mut futures: Vec<Vec<[f64; 2]>> = Vec::with_capacity(p.ids.len());
        let mut observed = Vec::with_capacity(p.ids.len());
        for (n, id) in p.ids.iter().enumerate() {
            let fut: Option<Vec<[f64; 2]>> = (1..=t_n as u64)
                .map(|s| {
                    tracker
                        .observed_at(id, tracker.tick_time(p.tick + s))
                        .map(|v| [v.x, v.y])
                })
                .collect();
            observed.push(fut.is_some());
            futures.push(fut.unwrap_or_else(|| vec![p.cv[n].0; t_n]));
        }
        if !observed.iter().any(|&o| o) {
            self.not_observed += p.ids.len() as u64;
            return;
        }
        let lik = p.pred.likelihood(&futures);
        for (n, fut) in futures.iter().enumerate() {
            if !observed[n] {
                self.not_observed += 1;
                continue;
            }
            let err = |k: usize, t: usize| {
                let m = p.pred.mean(n, k, t);
                ((m.x - fut[t][0]).powi(2) + (m.y - fut[t][1]).powi(2)).sqrt()
            };
            let best = (0..k_n)
                .max_by(|&a, &b| p.pred.mode_prob(n, a).total_cmp(&p.pred.mode_prob(n, b)))
                .unwrap_or(0);
            let ade_k = |k: usize| (0..t_n).map(|t| err(k, t)).sum::<f64>() / t_n as f64;
            self.ade += ade_k(best);
            self.fde += err(best, t_n - 1);
            self.min_ade += (0..k_n).map(ade_k).fold(f64::INFINITY, f64::min);
            self.min_fde += (0..k_n)
                .map(|k| err(k, t_n - 1))
                .fold(f64::INFINITY, f64::min);
            let l = lik.trajectory[n];
            let marg = &lik.marginal[n * t_n..(n + 1) * t_n];
            if l.is_finite() && marg.iter().all(|m| m.is_finite()) {
                self.nll -= l;
                for t in 0..t_n {
                    self.nll_step[t] -= marg[t];
                }
                self.nll_n += 1;
            } else {
                self.nll_non_finite += 1;
            }
            let (pos, vel) = p.cv[n];
            let mut cv_sum = 0.0;
            for t in 0..t_n {
                let s = (t + 1) as f64;
                let e2 = (pos[0] + vel[0] * s - fut[t][0]).powi(2)
                    + (pos[1] + vel[1] * s - fut[t][1]).powi(2);
                self.cv_e2[t] += e2;
                cv_sum += e2.sqrt();
                if t == t_n - 1 {
                    self.cv_fde += e2.sqrt();
                }
            }
            self.cv_ade += cv_sum / t_n as f64;
            self.n += 1;
            self.agents.insert(p.ids[n].clone());
        }
    }

    /// Fitted per-step isotropic variance of the CV baseline (m² per coordinate), floored.
    fn cv_var(&self, t: usize) -> f64 {
        (self.cv_e2[t] / (2.0 * self.n as f64)).max(1e-6)
    }
    /// Mean NLL of the CV Gaussian at step t with its in-sample MLE variance.
    fn cv_nll_step(&self, t: usize) -> f64 {
        let var = self.cv_var(t);
        let mean_e2 = self.cv_e2[t] / self.n as f64;
        (std::f64::consts::TAU * var).ln() + mean_e2 / (2.0 * var)
    }

    fn json(&self, dt: f64, k_n: usize, horizons: &[usize]) -> Value {
        if self.n == 0 {
            return json!({"scored": 0, "not_observed": self.not_observed});
        }
        let n = self.n as f64;
        let nn = self.nll_n.max(1) as f64;
        let t_n = self.cv_e2.len();
        let at: Vec<Value> = horizons
            .iter()
            .map(|&t| {
                json!({
                    "horizon_s": ((t + 1) as f64 * dt * 1e6).round() / 1e6,
                    "step": t + 1,
                    "mfp_nll": self.nll_step[t] / nn,
                    "cv_nll": self.cv_nll_step(t),
                })
            })
            .collect();
        json!({
            "scored": self.n,
            "agents_scored": self.agents.len(),
            "not_observed": self.not_observed,
            "modes": k_n,
            "mfp": {
                "ade": self.ade / n, "fde": self.fde / n,
                "min_ade": self.min_ade / n, "min_fde": self.min_fde / n,
                "nll": self.nll / nn, "nll_scored": self.nll_n, "nll_non_finite": self.nll_non_finite,
            },
            "cv": {
                "ade": self.cv_ade / n, "fde": self.cv_fde / n,
                "nll": (0..t_n).map(|t| self.cv_nll_step(t)).sum::<f64>(),
                "sigma_m": (0..t_n).map(|t| self.cv_var(t).sqrt()).collect::<Vec<_>>(),
            },
            "nll_at": at,
            "notes": {
                "ade_fde": "MFP ADE/FDE use the most likely mode; minADE/minFDE the best of K modes (independently)",
                "nll": "nats per trajectory (sum over steps, 2-D positions); MFP: exact mixture likelihood of the true future under the rollout's prediction",
                "cv": "constant velocity from the last two history positions; its NLL is an isotropic Gaussian per step whose variance is the maximum-likelihood fit on this same log (in-sample, so optimistic for the baseline)",
            }
        })
    }
}

fn f3(v: &Value) -> String {
    v.as_f64()
        .map(|x| format!("{x:>9.3}"))
        .unwrap_or_else(|| format!("{:>9}", "-"))
}

pub fn print_table(m: &Value) {
    if m["scored"].as_u64().unwrap_or(0) == 0 {
        say!("scoring: no prediction had a fully observed future");
        return;
    }
    let k = m["modes"].as_u64().unwrap_or(0);
    say!(
        "scoring: {} predictions of {} agents with a fully observed future ({} without)",
        m["scored"],
        m["agents_scored"],
        m["not_observed"]
    );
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
    say!("  (MFP ADE/FDE: most likely mode; CV NLL: Gaussian with per-horizon variance fitted on this log)");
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

struct Driver<'a> {
    args: &'a ReplayArgs<'a>,
    tracker: Tracker,
    ws: Workspace,
    pred: Prediction,
    out: AtomicMcap,
    pred_ch: u16,
    scene_ch: u16,
    types: HashMap<AgentId, String>,
    pending: VecDeque<Pending>,
    metrics: Metrics,
    skips: Skips,
    ellipse_steps: Vec<usize>,
    /// Next tick to process.
    next_tick: Option<u64>,
    ticks: u64,
    predicted_ticks: u64,
    agent_predictions: u64,
    short_history: u64,
    stale: u64,
    seen: HashSet<AgentId>,
    predicted: HashSet<AgentId>,
    predict_secs: f64,
    score_lag: u64,
    ros2: Ros2,
}

impl Driver<'_> {
    fn process_tick(&mut self, tick: u64) -> CliResult<()> {
        let cfg = self.args.model.config();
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
                self.metrics.score(&self.tracker, &p);
            }
        }
        if !tick.is_multiple_of(self.args.every) {
            return Ok(());
        }
        self.short_history += at.skipped.short_history as u64;
        self.stale += at.skipped.stale as u64;
        if at.scene.is_empty() {
            return Ok(());
        }
        let rollout = if self.args.independent {
            Rollout::Independent
        } else {
            Rollout::Interactive
        };
        let t0 = Instant::now();
        let r = self
            .args
            .model
            .predict_into(&mut self.ws, &at.scene, rollout, &mut self.pred);
        self.predict_secs += t0.elapsed().as_secs_f64();
        if r.is_err() {
            self.skips.add("tick: prediction failed");
            return Ok(());
        }
        self.predicted_ticks += 1;
        self.agent_predictions += at.ids.len() as u64;
        for id in &at.ids {
            if !self.predicted.contains(id) {
                self.predicted.insert(id.clone());
            }
        }
        let types: Vec<Option<String>> =
            at.ids.iter().map(|i| self.types.get(i).cloned()).collect();
        let view = TickView {
            time_ns: time,
            tick,
            model: &self.args.model,
            rollout: if self.args.independent {
                "independent"
            } else {
                "interactive"
            },
            frame_id: self.args.frame_id,
            scene: &at.scene,
            ids: &at.ids,
            types: &types,
            pred: &self.pred,
            ellipse_steps: &self.ellipse_steps,
            lifetime_ns: self.tracker.dt_ns().saturating_mul(self.args.every),
        };
        let pj = viz::predictions_json(&view);
        let sj = viz::scene_update_json(&view);
        self.out.write(self.pred_ch, time, pj.as_bytes())?;
        self.out.write(self.scene_ch, time, sj.as_bytes())?;
        self.ros2.write_tick(&mut self.out, &view)?;
        let h = cfg.hist_steps;
        let cv = at
            .scene
            .agents
            .iter()
            .map(|a| {
                let p = a.history[h - 1];
                let v = if h >= 2 {
                    p - a.history[h - 2]
                } else {
                    p * 0.0
                };
                ([p.x, p.y], [v.x, v.y])
            })
            .collect();
        self.pending.push_back(Pending {
            tick,
            ids: at.ids,
            pred: self.pred.clone(),
            cv,
        });
        Ok(())
    }

    /// Process every tick strictly before `time` (all messages up to a tick's time are in).
    fn advance_to(&mut self, time: u64, inclusive: bool) -> CliResult<()> {
        let dt = self.tracker.dt_ns();
        let Some(mut next) = self.next_tick else {
            // First message: the first tick at or after it.
            self.next_tick = Some(time.div_ceil(dt));
            return Ok(());
        };
        let last = if inclusive {
            time / dt
        } else if time == 0 {
            return Ok(());
        } else {
            (time - 1) / dt
        };
        if last < next {
            return Ok(());
        }
        // A gap longer than the timeout: every agent is gone, skip the empty ticks.
        let timeout_ticks = (self.args.timeout * 1e9 / dt as f64).ceil() as u64 + 1;
        while next <= last {
            if next + timeout_ticks < last && self.tracker.is_empty() {
                next = last;
            }
            self.process_tick(next)?;
            next += 1;
            if self.tracker.is_empty() && next + timeout_ticks < last {
                next = last;
            }
        }
        self.next_tick = Some(next);
        Ok(())
    }

    fn observe_message(&mut self, time: u64, data: &[u8]) {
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
                self.skips.add(match e.classify() {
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
        for a in agents {
            let Some(id) = agent_id(&a.id) else {
                self.skips
                    .add("agent state: id is not an integer or a string");
                continue;
            };
            let (Some(x), Some(y)) = (a.x, a.y) else {
                self.skips
                    .add("agent state: position missing or not finite");
                continue;
            };
            match self.tracker.observe(time, id.clone(), x, y, a.heading) {
                Ok(()) => {
                    if let Some(k) = a.kind {
                        self.types.insert(id.clone(), k);
                    }
                    if !self.seen.contains(&id) {
                        self.seen.insert(id);
                    }
                }
                Err(ObserveError::NonFinite) => self
                    .skips
                    .add("agent state: position missing or not finite"),
                Err(ObserveError::TimeBackwards { .. }) => {
                    self.skips.add("agent state: time goes backwards")
                }
                Err(ObserveError::Duplicate { .. }) => {
                    self.skips.add("agent state: duplicate time")
                }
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

pub fn run(args: &ReplayArgs<'_>) -> CliResult<()> {
    let cfg = args.model.config().clone();
    if args.every == 0 {
        fail!("--every must be at least 1");
    }
    if !(cfg.dt.is_finite() && cfg.dt > 0.0) {
        fail!(
            "model `{}`: dt {} is not a positive number of seconds",
            cfg.name,
            cfg.dt
        );
    }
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
    let scene_ch = out.add_json_channel(
        SCENE_TOPIC,
        "foxglove.SceneUpdate",
        viz::SCENE_UPDATE_SCHEMA,
    )?;
    let mut tcfg = TrackerConfig::for_model(&cfg);
    tcfg.pad = args.pad;
    tcfg.timeout = args.timeout;
    // Sensors rarely tick exactly at the model's rate: carry an agent up to two steps past its
    // latest observation (constant velocity) before calling it stale.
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
    let mut d = Driver {
        args,
        tracker: Tracker::new(tcfg),
        ws: match args.threads {
            Some(n) => Workspace::with_threads(n),
            None => Workspace::default(),
        },
        pred: Prediction::default(),
        out,
        pred_ch,
        scene_ch,
        types: HashMap::new(),
        pending: VecDeque::new(),
        metrics: Metrics::default(),
        skips: Skips::default(),
        ellipse_steps,
        next_tick: None,
        ticks: 0,
        predicted_ticks: 0,
        agent_predictions: 0,
        short_history: 0,
        stale: 0,
        seen: HashSet::new(),
        predicted: HashSet::new(),
        predict_secs: 0.0,
        score_lag,
        ros2: Ros2::default(),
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
            bar.set_message(format!("{} predictions", d.agent_predictions));
        }
        let topic = m.channel.topic.as_str();
        if topic == PRED_TOPIC || topic == SCENE_TOPIC || topic == ros2::PREDICTED_OBJECTS_TOPIC {
            d.skips
                .add("message: earlier /mfp output in the input (not copied)");
            continue;
        }
        d.out
            .copy(&m.channel, m.log_time, m.publish_time, m.sequence, &m.data)?;
        if !is_agent_channel(&m.channel, args.topic) {
            d.ros2.note_other(&m.channel, args.topic);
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
            let Ok(states) = d
                .ros2
                .decode(&m.channel, m.log_time, &m.data)
                .map_err(|why| d.skips.add(why))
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
            d.skips.add("message: agent channel not JSON-encoded");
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
                d.ros2.skipped_note()
            ),
            None => fail!(
                "{}: no channel with schema `{AGENT_SCHEMA}` (topics: {}) or a readable Autoware TrackedObjects / PredictedObjects channel{}; name the agent topic with --topic",
                args.input,
                if seen.is_empty() { "none".to_string() } else { seen.join(", ") },
                d.ros2.skipped_note()
            ),
        }
    }
    d.advance_to(last_time, true)?;
    // Everything observed is in: score what lies inside the log; the rest runs past its end.
    let last_tick = d.tracker.tick_at_or_before(last_time);
    let fut = cfg.fut_steps as u64;
    let mut unscored_end = 0u64;
    while let Some(p) = d.pending.pop_front() {
        if p.tick + fut <= last_tick {
            d.metrics.score(&d.tracker, &p);
        } else {
            unscored_end += p.ids.len() as u64;
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    let horizons = horizon_steps(cfg.dt, cfg.fut_steps);
    let metrics = d.metrics.json(cfg.dt, cfg.modes, &horizons);
    let never_predicted = d.seen.len() - d.predicted.len().min(d.seen.len());
    let mut skipped = d.skips.json();
    if bad_chunks > 0 {
        skipped["input: corrupt chunk (CRC or decompression), left out"] = json!(bad_chunks);
    }
    if let Some(e) = &read_error {
        skipped["input: reading stopped early (corrupt or truncated file)"] = json!(1);
        let _ = e;
    }
    let mut summary = json!({
        "input": args.input,
        "output": out_path.display().to_string(),
        "layout": layout,
        "model": {"name": cfg.name, "hash": args.model.hash()},
        "dt": cfg.dt, "hist_steps": cfg.hist_steps, "fut_steps": cfg.fut_steps,
        "rollout": if args.independent { "independent" } else { "interactive" },
        "messages": messages,
        "agent_messages": agent_messages,
        "agent_topics": agent_topics,
        "other_messages_copied": copied_other,
        "agents": d.seen.len(),
        "agents_predicted": d.predicted.len(),
        "agents_never_predicted": never_predicted,
        "ticks": d.ticks,
        "predicted_ticks": d.predicted_ticks,
        "predictions": d.agent_predictions,
        "agent_ticks_short_history": d.short_history,
        "agent_ticks_stale": d.stale,
        "future_past_end_of_log": unscored_end,
        "skipped": skipped,
        "read_error": read_error,
        "interrupted": interrupted.map(|signal| json!({
            "signal": signal,
            "after_messages": messages,
            "last_log_time_ns": last_time,
        })),
        "seconds": elapsed,
        "predict_seconds": d.predict_secs,
        "ticks_per_second": if d.predict_secs > 0.0 { d.predicted_ticks as f64 / d.predict_secs } else { 0.0 },
        "agents_per_tick": if d.predicted_ticks > 0 { d.agent_predictions as f64 / d.predicted_ticks as f64 } else { 0.0 },
        "metrics": metrics,
    });
    if let Some(r) = d.ros2.summary() {
        summary["ros2"] = r;
    }
    let mut meta = BTreeMap::new();
    meta.insert("complete".to_string(), interrupted.is_none().to_string());
    meta.insert("messages".to_string(), messages.to_string());
    meta.insert("last_log_time_ns".to_string(), last_time.to_string());
    if let Some(signal) = interrupted {
        meta.insert("interrupted".to_string(), signal.to_string());
    }
    d.out.metadata("mfp.replay", meta)?;
    d.out.commit()?;
    if let Some(signal) = interrupted {
        say!(
            "replay: interrupted ({signal}) after {messages} messages, at log time {last_time} ns; \
             the output holds everything up to there"
        );
    }
    print_summary(&summary);
    print_table(&summary["metrics"]);
    if let Some(p) = args.metrics_json {
        let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
        std::fs::write(p, text + "\n").map_err(|e| CliError(format!("{p}: cannot write: {e}")))?;
    }
    Ok(())
}

fn print_summary(s: &Value) {
    say!(
        "replay: {} → {} ({} input, model {} {})",
        s["input"].as_str().unwrap_or(""),
        s["output"].as_str().unwrap_or(""),
        s["layout"].as_str().unwrap_or(""),
        s["model"]["name"].as_str().unwrap_or(""),
        &s["model"]["hash"].as_str().unwrap_or("")
            [..12.min(s["model"]["hash"].as_str().unwrap_or("").len())],
    );
    say!(
        "  {} messages ({} agent states); {} agents, {} predicted, {} never predicted (short history)",
        s["messages"], s["agent_messages"], s["agents"], s["agents_predicted"], s["agents_never_predicted"]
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
    fn horizons_are_whole_seconds() {
        assert_eq!(horizon_steps(0.1, 30), vec![9, 19, 29]);
        assert_eq!(horizon_steps(0.4, 12), vec![2, 4, 7, 9]);
        assert_eq!(horizon_steps(0.2, 3), Vec::<usize>::new());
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
