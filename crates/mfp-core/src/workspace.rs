//! Reusable buffers, so that a steady-state prediction (same number of agents and edges as a
//! previous call) allocates nothing, and the thread policy that runs the rollout tasks.

#[cfg(feature = "parallel")]
use rayon::prelude::*;

use crate::nn::mlp::MlpScratch;
use crate::pov::{EdgeGeometry, Frame};
use crate::scene::Neighbors;

/// How rollout tasks are run (only `Sequential` without the `parallel` feature).
pub enum Threads {
    /// On the calling thread only: no pool, for hard real-time callers that own their threads.
    Sequential,
    /// On rayon's global pool.
    #[cfg(feature = "parallel")]
    Global,
    /// On a pool owned by this workspace (shared by the handles a prediction enters it with).
    #[cfg(feature = "parallel")]
    Pool(std::sync::Arc<rayon::ThreadPool>),
}

impl Threads {
    fn count(&self) -> usize {
        match self {
            Threads::Sequential => 1,
            #[cfg(feature = "parallel")]
            Threads::Global => rayon::current_num_threads(),
            #[cfg(feature = "parallel")]
            Threads::Pool(p) => p.current_num_threads(),
        }
    }

    /// Run `f` inside the pool (entered once per prediction: every entry from outside a pool
    /// queues one job on rayon's injector, whose storage grows in blocks of 63 jobs). The
    /// global pool is entered the same way (a scope runs its body on a pool thread), so the
    /// per-step synchronisations inside `f` stay among pool threads instead of each one
    /// queuing a job from outside and parking the caller.
    pub(crate) fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match self {
            #[cfg(feature = "parallel")]
            Threads::Pool(p) => p.install(f),
            #[cfg(feature = "parallel")]
            Threads::Global => rayon::scope(|_| f()),
            Threads::Sequential => f(),
        }
    }

    /// A handle on the same threads, so that a whole prediction runs inside one
    /// [`install`](Self::install) while the workspace is borrowed mutably (no allocation: the
    /// pool is shared).
    pub(crate) fn entry(&self) -> Threads {
        match self {
            Threads::Sequential => Threads::Sequential,
            #[cfg(feature = "parallel")]
            Threads::Global => Threads::Global,
            #[cfg(feature = "parallel")]
            Threads::Pool(p) => Threads::Pool(p.clone()),
        }
    }

    /// Run `f` on every task (inside [`install`](Self::install)); which thread runs which task
    /// never changes a result, since tasks write disjoint rows and each row's arithmetic is fixed.
    pub(crate) fn for_each<T: Send, F: Fn(&mut T) + Sync + Send>(&self, tasks: &mut [T], f: F) {
        match self {
            Threads::Sequential => tasks.iter_mut().for_each(f),
            #[cfg(feature = "parallel")]
            _ => tasks.par_iter_mut().for_each(f),
        }
    }
}

/// One unit of rollout work: a block of agents' rows in one mode.
#[derive(Default)]
pub(crate) struct Task {
    pub mode: usize,
    pub row0: usize,
    pub rows: usize,
    /// Per layer `rows × (directions · hidden)`.
    pub hidden: Vec<f32>,
    pub gi_const: Vec<f32>,
    pub gi: Vec<f32>,
    pub gh: Vec<f32>,
    /// `[pos_enc; ego]` rows of the decoder input.
    pub dyn_x: Vec<f32>,
    pub pos_agg: Vec<f32>,
    pub pos: Vec<f32>,
    pub mlp: MlpScratch,
    /// Independent rollout: layer outputs over the whole horizon, `T·rows × width`, two buffers.
    pub seq_a: Vec<f32>,
    pub seq_b: Vec<f32>,
    /// `T × rows × 5` raw outputs.
    pub raw: Vec<f32>,
    /// `T × rows × dec_nbr_enc_size`.
    pub pos_hist: Vec<f32>,
    /// Previous-step means of the mode's agents when the task holds all of them.
    pub own_prev: Vec<[f32; 2]>,
}

/// What the interactive rollout feeds back instead of predictions, per agent and step.
#[derive(Default)]
pub(crate) struct FeedBuffers {
    pub q_fixed: Vec<bool>,
    pub q: Vec<[f32; 2]>,
    pub ego_fixed: Vec<bool>,
    pub ego: Vec<[f32; 2]>,
}

impl FeedBuffers {
    pub fn reset(&mut self, rows: usize, steps: usize) {
        self.q_fixed.clear();
        self.q_fixed.resize(rows, false);
        self.ego_fixed.clear();
        self.ego_fixed.resize(rows, false);
        self.q.clear();
        self.q.resize(rows * steps, [0.0; 2]);
        self.ego.clear();
        self.ego.resize(rows * steps, [0.0; 2]);
    }
}

/// Buffers of one prediction. Create once per thread of the caller and pass to
/// [`Model::predict_into`](crate::Model::predict_into).
pub struct Workspace {
    pub(crate) threads: Threads,
    pub(crate) neighbors: Neighbors,
    pub(crate) frames: Vec<Frame>,
    pub(crate) headings: Vec<f64>,
    /// Per agent the constant-velocity prior's velocity per step in its point of view (zeros
    /// without a prior).
    pub(crate) prior_velocity: Vec<[f64; 2]>,
    /// Per agent the constant-turn-rate prior's turn per step (zeros with any other prior).
    pub(crate) prior_turn_rate: Vec<f64>,
    /// `[N, fut_steps]` the scene-flow prior's world paths (empty without that prior or a
    /// memory), filled by the encoder, which sees the scene's memory.
    pub(crate) prior_flow: Vec<[f64; 2]>,
    /// `[N, fut_steps]` every agent's `base` path (empty without a prior), filled once per
    /// prediction for the rollout's feedback and the means.
    pub(crate) prior_base: Vec<[f64; 2]>,
    pub(crate) local: Vec<f32>,
    /// History encoder blocks (one per thread).
    pub(crate) history: Vec<HistoryBlock>,
    pub(crate) raw_enc: Vec<f32>,
    pub(crate) hist_enc: Vec<f32>,
    pub(crate) geometry: Vec<EdgeGeometry>,
    pub(crate) key_pre: Vec<f32>,
    pub(crate) key_hid: Vec<f32>,
    pub(crate) keys: Vec<f32>,
    pub(crate) atten: Vec<f32>,
    pub(crate) agg: Vec<f32>,
    pub(crate) nbr_atten_enc: Vec<f32>,
    pub(crate) mlp: MlpScratch,
    /// `[N, 64]` raster-context features (models with `use_context`).
    pub(crate) context_enc: Vec<f32>,
    pub(crate) context_tasks: Vec<ContextTask>,
    pub(crate) enc: Vec<f32>,
    pub(crate) mode_logits: Vec<f32>,
    pub(crate) feeds: FeedBuffers,
    /// `K × N` previous-step means fed back by the interactive rollout.
    pub(crate) prev: Vec<[f32; 2]>,
    pub(crate) tasks: Vec<Task>,
}

impl Default for Workspace {
    fn default() -> Self {
        Workspace::with_threads(0)
    }
}

impl Workspace {
    /// `threads`: 0 = rayon's global pool, 1 = the calling thread only, n = an own pool of n.
    /// Without the `parallel` feature every count means the calling thread.
    pub fn with_threads(threads: usize) -> Self {
        let threads = match threads {
            1 => Threads::Sequential,
            #[cfg(feature = "parallel")]
            0 => Threads::Global,
            #[cfg(feature = "parallel")]
            n => rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map(|p| Threads::Pool(std::sync::Arc::new(p)))
                .unwrap_or(Threads::Global),
            #[cfg(not(feature = "parallel"))]
            _ => Threads::Sequential,
        };
        Workspace {
            threads,
            neighbors: Neighbors {
                offsets: Vec::new(),
                index: Vec::new(),
            },
            frames: Vec::new(),
            headings: Vec::new(),
            prior_velocity: Vec::new(),
            prior_turn_rate: Vec::new(),
            prior_flow: Vec::new(),
            prior_base: Vec::new(),
            local: Vec::new(),
            history: Vec::new(),
            raw_enc: Vec::new(),
            hist_enc: Vec::new(),
            geometry: Vec::new(),
            key_pre: Vec::new(),
            key_hid: Vec::new(),
            keys: Vec::new(),
            atten: Vec::new(),
            agg: Vec::new(),
            nbr_atten_enc: Vec::new(),
            mlp: MlpScratch::default(),
            context_enc: Vec::new(),
            context_tasks: Vec::new(),
            enc: Vec::new(),
            mode_logits: Vec::new(),
            feeds: FeedBuffers::default(),
            prev: Vec::new(),
            tasks: Vec::new(),
        }
    }

    pub fn threads(&self) -> usize {
        self.threads.count()
    }

    /// Bytes held by the buffers (capacity), for memory budgets.
    pub fn heap_bytes(&self) -> usize {
        fn f(v: &Vec<f32>) -> usize {
            v.capacity() * 4
        }
        let tasks: usize = self
            .tasks
            .iter()
            .map(|t| {
                [
                    &t.hidden,
                    &t.gi_const,
                    &t.gi,
                    &t.gh,
                    &t.dyn_x,
                    &t.pos_agg,
                    &t.pos,
                    &t.seq_a,
                    &t.seq_b,
                    &t.raw,
                    &t.pos_hist,
                ]
                .iter()
                .map(|v| f(v))
                .sum::<usize>()
                    + t.own_prev.capacity() * 8
                    + t.mlp.heap_bytes()
            })
            .sum();
        let bufs = [
            &self.local,
            &self.raw_enc,
            &self.hist_enc,
            &self.key_pre,
            &self.key_hid,
            &self.keys,
            &self.atten,
            &self.agg,
            &self.nbr_atten_enc,
            &self.enc,
            &self.mode_logits,
        ];
        tasks
            + bufs.iter().map(|v| f(v)).sum::<usize>()
            + self
                .history
                .iter()
                .map(HistoryBlock::heap_bytes)
                .sum::<usize>()
            + self.mlp.heap_bytes()
            + (self.neighbors.offsets.capacity() + self.neighbors.index.capacity()) * 8
            + self.geometry.capacity() * std::mem::size_of::<EdgeGeometry>()
            + self.frames.capacity() * std::mem::size_of::<Frame>()
            + self.prev.capacity() * 8
            + self.prior_velocity.capacity() * 16
            + self.prior_turn_rate.capacity() * 8
            + self.prior_flow.capacity() * 16
            + self.prior_base.capacity() * 16
            + self.feeds.q.capacity() * 16
    }

    /// Rows per block when `rows` independent rows are shared among the threads: one block per
    /// thread when there are at least 8 rows, multiples of 4 (the kernel's row tile, so that
    /// every row's arithmetic is that of one call over all rows); `rows` (one block) otherwise.
    pub(crate) fn row_block(&self, rows: usize) -> usize {
        let threads = self.threads.count();
        let blocks = if threads > 1 && rows >= 8 {
            threads.min(rows / 4)
        } else {
            1
        };
        (rows.div_ceil(blocks).div_ceil(4) * 4).max(1)
    }

    /// Split `rows` agents of `modes` modes into tasks and return how many of them, at the
    /// front, hold a whole mode. With one thread every task is a whole mode. With several
    /// threads and enough agents (≥ 8) the independent rollout splits every mode into row blocks
    /// (one per thread, multiples of 4, the kernel's row tile); the interactive family keeps
    /// `modes − modes % threads` whole modes (see [`crate::rollout`]: modes never interact, so a
    /// whole mode runs its horizon without synchronising and keeps its decoder in its core's
    /// cache) and splits only the remaining modes into row blocks.
    pub(crate) fn plan_tasks(&mut self, modes: usize, rows: usize, stepwise: bool) -> usize {
        let threads = self.threads.count();
        let per = self.row_block(rows);
        let whole = if per >= rows {
            modes
        } else if stepwise {
            modes - modes % threads
        } else {
            0
        };
        let mut n = 0;
        for k in 0..modes {
            let mut r0 = 0;
            while r0 < rows {
                let len = if k < whole { rows } else { per.min(rows - r0) };
                if self.tasks.len() <= n {
                    self.tasks.push(Task::default());
                }
                let t = &mut self.tasks[n];
                (t.mode, t.row0, t.rows) = (k, r0, len);
                n += 1;
                r0 += len;
            }
        }
        self.tasks.truncate(n);
        whole
    }
}

/// Make `v` exactly `n` long, reusing capacity, zero-filled.
pub(crate) fn zeroed(v: &mut Vec<f32>, n: usize) {
    v.clear();
    v.resize(n, 0.0);
}

/// Scratch and outputs of the history encoder for one block of agents (rows `row0..row0 +
/// rows`); with several threads the agents are encoded in row blocks, one per thread.
#[derive(Default)]
pub(crate) struct HistoryBlock {
    pub(crate) row0: usize,
    pub(crate) rows: usize,
    /// The block's encoder inputs, `[encoder_steps, rows, 2]`.
    pub(crate) local: Vec<f32>,
    pub(crate) emb: Vec<f32>,
    pub(crate) gi: Vec<f32>,
    pub(crate) gh: Vec<f32>,
    pub(crate) h: Vec<f32>,
    pub(crate) seq_a: Vec<f32>,
    pub(crate) seq_b: Vec<f32>,
    /// `[rows, layers·encoder_size]`.
    pub(crate) raw_enc: Vec<f32>,
    /// `[rows, dyn]`.
    pub(crate) hist_enc: Vec<f32>,
}

impl HistoryBlock {
    pub(crate) fn heap_bytes(&self) -> usize {
        [
            &self.local,
            &self.emb,
            &self.gi,
            &self.gh,
            &self.h,
            &self.seq_a,
            &self.seq_b,
            &self.raw_enc,
            &self.hist_enc,
        ]
        .iter()
        .map(|v| v.capacity() * 4)
        .sum()
    }
}

/// A block of agents whose context features one thread computes, with its own working memory.
#[derive(Debug, Default)]
pub(crate) struct ContextTask {
    pub(crate) row0: usize,
    pub(crate) rows: usize,
    pub(crate) scratch: ContextScratch,
    /// `rows × 64`.
    pub(crate) out: Vec<f32>,
}

/// Working memory of [`ContextParams::encode`](crate::context::ContextParams::encode), reused across calls.
#[derive(Debug, Default)]
pub struct ContextScratch {
    pub(crate) a: Vec<f32>,
    pub(crate) b: Vec<f32>,
    pub(crate) col: Vec<f32>,
}

#[cfg(all(test, feature = "parallel"))]
mod tests {
    use super::*;

    fn plan(threads: usize, modes: usize, rows: usize, stepwise: bool) -> (usize, Vec<[usize; 3]>) {
        let mut ws = Workspace::with_threads(threads);
        let whole = ws.plan_tasks(modes, rows, stepwise);
        let tasks = ws.tasks.iter().map(|t| [t.mode, t.row0, t.rows]).collect();
        (whole, tasks)
    }

    #[test]
    fn interactive_plans_keep_whole_modes_and_split_only_the_leftover() {
        // K = 3 on 2 threads: modes 0 and 1 whole, mode 2 in two blocks of 8.
        let (whole, tasks) = plan(2, 3, 16, true);
        assert_eq!(whole, 2);
        assert_eq!(tasks, [[0, 0, 16], [1, 0, 16], [2, 0, 8], [2, 8, 8]]);
        // 13 rows: blocks of 8 and 5 (multiples of 4 but the last).
        let (_, tasks) = plan(2, 3, 13, true);
        assert_eq!(&tasks[2..], [[2, 0, 8], [2, 8, 5]]);
        // K = 4 on 2 threads: all whole, no per-step synchronisation.
        let (whole, tasks) = plan(2, 4, 16, true);
        assert_eq!(whole, 4);
        assert!(tasks.iter().all(|t| t[2] == 16));
        // K = 2 on 3 threads: no whole mode, every mode in row blocks.
        let (whole, tasks) = plan(3, 2, 24, true);
        assert_eq!(whole, 0);
        assert_eq!(tasks.len(), 6);
        // Too few agents to split: whole modes.
        assert_eq!(plan(2, 3, 5, true).0, 3);
    }

    #[test]
    fn independent_plans_split_every_mode() {
        let (whole, tasks) = plan(2, 3, 16, false);
        assert_eq!(whole, 0);
        assert_eq!(tasks.len(), 6);
        assert_eq!(
            plan(1, 3, 16, false),
            (3, vec![[0, 0, 16], [1, 0, 16], [2, 0, 16]])
        );
    }
}
