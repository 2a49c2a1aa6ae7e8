//! Predictions of different ticks in parallel, outputs in tick order.
//!
//! The tracker is sequential (each tick's histories depend on every earlier message), but
//! once it has produced a tick's scene the prediction and its JSON encoding depend on nothing
//! else. So the reading thread hands each tick to a worker as a [`TickJob`] and keeps going;
//! everything the output receives (copied input messages and tick outputs) waits in one queue
//! in the order the sequential replay wrote it, and leaves it in that order once its tick is
//! done. At most `window` ticks are in flight, which bounds memory. With one thread there are
//! no workers: each job runs where it is submitted, the same code on the same data, so the
//! output is bitwise the same for any thread count.
//!
//! Scoring goes the same way: the reading thread looks the observed futures up in the
//! tracker, a worker computes the likelihoods and the Monte-Carlo HDR levels (most of a
//! replay's time besides predicting), and the sums are added in the sequential order.

use std::collections::{HashMap, VecDeque};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use mfp_core::online::SceneAt;
use mfp_core::{HdrSampler, Model, Prediction, Rollout, Workspace};

use crate::agent_type::AgentType;
use crate::error::{CliError, CliResult};
use crate::mcap_in::Msg;
use crate::score::{evaluate, Evaluated, Horizons, Observed, Pending};
use crate::viz::{self, Deletions, TickView};

/// What a model's ticks share, read by every worker.
pub struct TickCtx<'a> {
    pub model: &'a Model,
    /// The classes the model predicts, as messages name them.
    pub model_classes: Vec<&'static str>,
    pub ellipse_steps: Vec<usize>,
    pub lifetime_ns: u64,
    /// Scene entity prefix (`vehicle/` when several models share the scene topic).
    pub prefix: String,
    pub independent: bool,
    pub frame_id: &'a str,
    pub covariances: bool,
    pub scene: bool,
    pub horizons: Horizons,
}

impl TickCtx<'_> {
    fn rollout_name(&self) -> &'static str {
        if self.independent {
            "independent"
        } else {
            "interactive"
        }
    }
}

/// One tick of one model: its scene as the tracker made it, what to publish, and (once run)
/// the prediction and its encoded messages.
pub struct TickJob {
    pub slot: usize,
    pub tick: u64,
    pub time: u64,
    pub at: SceneAt,
    /// The model's own agents (rows of `at.scene`) and their classes.
    pub own: Vec<(usize, AgentType)>,
    /// The latest `type` label of each own agent.
    pub labels: Vec<Option<String>>,
    /// Entity ids the scene update deletes (several models only), as the job was encoded.
    pub delete: Option<Vec<String>>,
    /// Whether the ROS 2 output is written for this tick (collected at once, see `Driver`).
    pub ros2: bool,
    pub pred: Prediction,
    pub ok: bool,
    pub predict_secs: f64,
    pub predictions_json: String,
    pub scene_json: Option<String>,
}

impl TickJob {
    pub fn rows(&self) -> Vec<usize> {
        self.own.iter().map(|&(n, _)| n).collect()
    }

    /// The view the output encoders read; `rows` and `classes` as [`TickJob::rows`] and the
    /// own agents' class names.
    pub fn view<'v>(
        &'v self,
        ctx: &'v TickCtx<'_>,
        rows: &'v [usize],
        classes: &'v [&'static str],
        delete: &'v Option<Vec<String>>,
    ) -> TickView<'v> {
        TickView {
            time_ns: self.time,
            tick: self.tick,
            model: ctx.model,
            model_classes: &ctx.model_classes,
            rollout: ctx.rollout_name(),
            frame_id: ctx.frame_id,
            scene: &self.at.scene,
            ids: &self.at.ids,
            rows,
            types: &self.labels,
            classes,
            pred: &self.pred,
            ellipse_steps: &ctx.ellipse_steps,
            lifetime_ns: ctx.lifetime_ns,
            entity_prefix: &ctx.prefix,
            delete: match delete {
                Some(ids) => Deletions::Ids(ids),
                None => Deletions::All,
            },
        }
    }

    /// Encode the tick's messages with `delete` as the scene update's deletions.
    pub fn encode(&mut self, ctx: &TickCtx<'_>, delete: Option<Vec<String>>) {
        let rows = self.rows();
        let classes: Vec<&'static str> = self.own.iter().map(|(_, c)| c.name()).collect();
        let view = self.view(ctx, &rows, &classes, &delete);
        let pj = viz::predictions_json_with(&view, ctx.covariances);
        let sj = ctx.scene.then(|| viz::scene_update_json(&view));
        (self.predictions_json, self.scene_json) = (pj, sj);
        self.delete = delete;
    }

    /// Predict (timed) and, when that worked, encode.
    fn run(&mut self, ctx: &TickCtx<'_>, ws: &mut Workspace) {
        let rollout = if ctx.independent {
            Rollout::Independent
        } else {
            Rollout::Interactive
        };
        let t0 = Instant::now();
        let r = ctx
            .model
            .predict_into(ws, &self.at.scene, rollout, &mut self.pred);
        self.predict_secs = t0.elapsed().as_secs_f64();
        self.ok = r.is_ok();
        if self.ok {
            let delete = self.delete.take();
            self.encode(ctx, delete);
        }
    }
}

/// A prediction whose future is in, to be scored.
pub struct ScoreJob {
    pub slot: usize,
    pub pending: Pending,
    pub observed: Observed,
    pub evaluated: Option<Evaluated>,
}

/// Work for a thread: a tick to predict or a prediction to score.
pub enum Job {
    Tick(Box<TickJob>),
    Score(Box<ScoreJob>),
}

impl Job {
    fn run(&mut self, ctx: &[TickCtx<'_>], ws: &mut [Workspace], hdr: &mut HdrSampler) {
        match self {
            Job::Tick(j) => j.run(&ctx[j.slot], &mut ws[j.slot]),
            Job::Score(j) => {
                j.evaluated = evaluate(&j.pending, &j.observed, &ctx[j.slot].horizons, hdr)
            }
        }
    }
}

/// What leaves the queue next, in output order.
pub enum Ready {
    Copy(Msg),
    Done(Job),
}

enum Entry {
    Copy(Msg),
    Job(u64),
}

type Work = (u64, Job);

/// The queue of outputs and the workers' channels.
pub struct Pipeline {
    queue: VecDeque<Entry>,
    done: HashMap<u64, Job>,
    next_seq: u64,
    in_flight: usize,
    window: usize,
    /// `None`: one thread, jobs run inline with these workspaces (one per model).
    workers: Option<(Sender<Work>, Receiver<Work>)>,
    inline_ws: Vec<Workspace>,
    inline_hdr: HdrSampler,
}

impl Pipeline {
    /// A pipeline of `threads` workers (1: inline), spawned in `scope`, for `ctx`'s models,
    /// scoring with copies of `hdr`.
    pub fn start<'scope, 'env>(
        threads: usize,
        ctx: &'env [TickCtx<'env>],
        hdr: &HdrSampler,
        scope: &'scope std::thread::Scope<'scope, 'env>,
    ) -> Pipeline {
        if threads <= 1 {
            return Pipeline {
                queue: VecDeque::new(),
                done: HashMap::new(),
                next_seq: 0,
                in_flight: 0,
                window: 1,
                workers: None,
                inline_ws: ctx.iter().map(|_| Workspace::with_threads(1)).collect(),
                inline_hdr: hdr.clone(),
            };
        }
        let (job_tx, job_rx) = channel::<Work>();
        let (done_tx, done_rx) = channel::<Work>();
        let job_rx = Arc::new(Mutex::new(job_rx));
        for _ in 0..threads {
            let (job_rx, done_tx, mut hdr) = (job_rx.clone(), done_tx.clone(), hdr.clone());
            scope.spawn(move || {
                let mut ws: Vec<Workspace> =
                    ctx.iter().map(|_| Workspace::with_threads(1)).collect();
                loop {
                    let next = match job_rx.lock() {
                        Ok(rx) => rx.recv(),
                        Err(_) => return,
                    };
                    let Ok((seq, mut job)) = next else { return };
                    job.run(ctx, &mut ws, &mut hdr);
                    if done_tx.send((seq, job)).is_err() {
                        return;
                    }
                }
            });
        }
        Pipeline {
            queue: VecDeque::new(),
            done: HashMap::new(),
            next_seq: 0,
            in_flight: 0,
            window: 2 * threads,
            workers: Some((job_tx, done_rx)),
            inline_ws: Vec::new(),
            inline_hdr: hdr.clone(),
        }
    }

    /// Nothing waits: a copied message can go straight to the output.
    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }

    /// Whether a new job must wait for the oldest one to leave first.
    pub fn is_full(&self) -> bool {
        self.in_flight >= self.window
    }

    /// An input message to copy once everything before it has been written.
    pub fn push_copy(&mut self, m: Msg) {
        self.queue.push_back(Entry::Copy(m));
    }

    /// Run `job` (on a worker, or here with one thread).
    pub fn submit(&mut self, ctx: &[TickCtx<'_>], mut job: Job) -> CliResult<()> {
        let seq = self.next_seq;
        self.next_seq += 1;
        self.queue.push_back(Entry::Job(seq));
        self.in_flight += 1;
        match &self.workers {
            None => {
                job.run(ctx, &mut self.inline_ws, &mut self.inline_hdr);
                self.done.insert(seq, job);
            }
            Some((tx, _)) => tx
                .send((seq, job))
                .map_err(|_| CliError("replay: a prediction worker stopped".into()))?,
        }
        Ok(())
    }

    /// The next output in order: `None` when the queue is empty, or when its front tick is
    /// still running and `wait` is false.
    pub fn pop(&mut self, wait: bool) -> CliResult<Option<Ready>> {
        let seq = match self.queue.front() {
            None => return Ok(None),
            Some(Entry::Job(seq)) => *seq,
            Some(Entry::Copy(_)) => {
                return Ok(match self.queue.pop_front() {
                    Some(Entry::Copy(m)) => Some(Ready::Copy(m)),
                    _ => None,
                })
            }
        };
        while !self.done.contains_key(&seq) {
            let Some((_, rx)) = &self.workers else {
                return Err(CliError("replay: a tick was lost".into()));
            };
            let got = if wait {
                rx.recv().ok()
            } else {
                match rx.try_recv() {
                    Ok(w) => Some(w),
                    Err(std::sync::mpsc::TryRecvError::Empty) => return Ok(None),
                    Err(_) => None,
                }
            };
            let Some((s, job)) = got else {
                return Err(CliError("replay: a prediction worker stopped".into()));
            };
            self.done.insert(s, job);
        }
        self.queue.pop_front();
        self.in_flight -= 1;
        Ok(self.done.remove(&seq).map(Ready::Done))
    }
}
