//! Decoding loops, one decoder per mode, the agents of a mode batched into one matrix product
//! per layer and step, split into tasks (whole modes, or row blocks of a mode) that the thread
//! policy runs in parallel; see [`run`] for the order.
//!
//! - independent: `[enc; 0]` at every step, so the first layer's input gates are the constant
//!   gates computed once; later layers take the whole horizon in one product. The reverse
//!   direction of a bidirectional decoder really runs backwards over the horizon.
//! - interactive family (interactive, forced, hypothetical): one step at a time with carried
//!   hidden state; at step t each agent's input is `[enc; pos_enc_t; ego_t]` where `pos_enc_t`
//!   re-encodes the neighbours' latest positions through the same attention weights, and only
//!   the `[pos_enc_t; ego_t]` columns are multiplied per step.
//!
//! What is fed back as positions is by default each agent's own raw network mean of the
//! previous step (the reference feeds the residual after `y_mean` was removed back as if it
//! were a position; reproduced because trained weights expect it), or what `FeedBuffers` (workspace.rs) fix.
//! With a prior (either), the predicted position in the agent's point of view, `base + mean`
//! (see [`crate::prior`]; `base` precomputed per prediction, a second one for the modes without
//! the scene-flow prior's speed trend), is fed back instead.

use crate::attention::{position_feature, PositionInputs};
use crate::config::{ModelConfig, Prior};
use crate::prior::{mode_base_offset, mode_split};
use crate::weights::ModelParams;
use crate::workspace::{zeroed, FeedBuffers, Task, Threads, Workspace};

struct Shared<'a> {
    p: &'a ModelParams,
    cfg: &'a ModelConfig,
    enc: &'a [f32],
    pos: PositionInputs<'a>,
    feeds: &'a FeedBuffers,
    /// For models with a prior: `base[n, t]` at `n * fut_steps + t` after mode k's
    /// [`mode_base_offset`].
    prior_base: Option<&'a [[f64; 2]]>,
    /// `rows`, and `(modes, plain_modes)` for the offsets.
    rows: usize,
    split: (usize, usize),
}

impl Shared<'_> {
    /// What mode k's interactive rollout feeds back for agent n after `step` from its raw outputs.
    fn fed_back(&self, k: usize, n: usize, step: usize, raw: &[f32]) -> [f32; 2] {
        match self.prior_base {
            None => [raw[0], raw[1]],
            Some(base) => {
                let steps = self.cfg.fut_steps;
                let at = mode_base_offset(base.len(), self.rows * steps, self.split, k);
                let b = base[at + n * steps + step];
                [(b[0] + raw[0] as f64) as f32, (b[1] + raw[1] as f64) as f32]
            }
        }
    }
}

/// Copy direction `d` of a `rows × width` state into row block `t` of a sequence buffer.
fn store_direction(
    h: &[f32],
    seq: &mut [f32],
    t: usize,
    rows: usize,
    width: usize,
    d: usize,
    hs: usize,
) {
    for r in 0..rows {
        let o = (t * rows + r) * width + d * hs;
        seq[o..o + hs].copy_from_slice(&h[r * width + d * hs..r * width + (d + 1) * hs]);
    }
}

fn independent_task(t: &mut Task, s: &Shared<'_>) {
    let dec = &s.p.decoders[t.mode];
    let gru = &dec.gru;
    let (rows, steps, e) = (t.rows, s.cfg.fut_steps, s.cfg.enc_size());
    let (w, gw, hs) = (gru.output_size(), gru.gates_width(), gru.hidden_size());
    zeroed(&mut t.gi_const, rows * gw);
    gru.const_gates(&s.enc[t.row0 * e..], e, rows, &mut t.gi_const);
    zeroed(&mut t.gh, rows * 3 * hs);
    zeroed(&mut t.hidden, rows * w);
    zeroed(&mut t.seq_a, steps * rows * w);
    zeroed(&mut t.seq_b, steps * rows * w);
    for l in 0..gru.layers() {
        if l > 0 {
            zeroed(&mut t.gi, steps * rows * gw);
            gru.input_gates(l, &t.seq_a, w, steps * rows, &mut t.gi);
        }
        for d in 0..gru.directions() {
            t.hidden.fill(0.0);
            for i in 0..steps {
                let tt = if d == 0 { i } else { steps - 1 - i };
                let gi = if l == 0 {
                    &t.gi_const[..]
                } else {
                    &t.gi[tt * rows * gw..]
                };
                gru.recur(l, d, gi, &mut t.hidden, &mut t.gh, rows);
                store_direction(&t.hidden, &mut t.seq_b, tt, rows, w, d, hs);
            }
        }
        std::mem::swap(&mut t.seq_a, &mut t.seq_b);
    }
    zeroed(&mut t.raw, steps * rows * 5);
    dec.op.forward(&t.seq_a, steps * rows, &mut t.raw);
}

fn start_stepwise(t: &mut Task, s: &Shared<'_>) {
    let gru = &s.p.decoders[t.mode].gru;
    let (rows, steps, e) = (t.rows, s.cfg.fut_steps, s.cfg.enc_size());
    let (w, gw, hs) = (gru.output_size(), gru.gates_width(), gru.hidden_size());
    let pe = s.cfg.dec_nbr_enc_size;
    zeroed(&mut t.gi_const, rows * gw);
    gru.const_gates(&s.enc[t.row0 * e..], e, rows, &mut t.gi_const);
    zeroed(&mut t.gi, rows * gw);
    zeroed(&mut t.gh, rows * 3 * hs);
    zeroed(&mut t.hidden, gru.layers() * rows * w);
    zeroed(&mut t.dyn_x, rows * (pe + 2));
    zeroed(&mut t.pos_agg, rows * 2 * s.cfg.num_slots);
    zeroed(&mut t.pos, rows * pe);
    zeroed(&mut t.raw, steps * rows * 5);
    zeroed(&mut t.pos_hist, steps * rows * pe);
}

/// One step for the task's rows; `prev` holds the previous step's means of all `N` agents of
/// the task's mode.
fn step_task(t: &mut Task, step: usize, s: &Shared<'_>, prev: &[[f32; 2]]) {
    let dec = &s.p.decoders[t.mode];
    let gru = &dec.gru;
    let (rows, steps, pe) = (t.rows, s.cfg.fut_steps, s.cfg.dec_nbr_enc_size);
    let (w, gw) = (gru.output_size(), gru.gates_width());
    let f = s.feeds;
    let q = |m: usize| {
        if f.q_fixed[m] {
            f.q[m * steps + step]
        } else {
            prev[m]
        }
    };
    position_feature(
        &s.p.attention,
        s.cfg,
        &s.pos,
        q,
        t.row0,
        rows,
        &mut t.pos_agg,
        &mut t.pos,
        &mut t.mlp,
    );
    for i in 0..rows {
        let n = t.row0 + i;
        let ego = if f.ego_fixed[n] {
            f.ego[n * steps + step]
        } else {
            prev[n]
        };
        let row = &mut t.dyn_x[i * (pe + 2)..(i + 1) * (pe + 2)];
        row[..pe].copy_from_slice(&t.pos[i * pe..(i + 1) * pe]);
        row[pe..].copy_from_slice(&ego);
    }
    t.gi.copy_from_slice(&t.gi_const);
    gru.add_dyn_gates(&t.dyn_x, pe + 2, rows, &mut t.gi);
    for l in 0..gru.layers() {
        let (before, rest) = t.hidden.split_at_mut(l * rows * w);
        let h = &mut rest[..rows * w];
        if l > 0 {
            gru.input_gates(
                l,
                &before[(l - 1) * rows * w..],
                w,
                rows,
                &mut t.gi[..rows * gw],
            );
        }
        for d in 0..gru.directions() {
            gru.recur(l, d, &t.gi, h, &mut t.gh, rows);
        }
    }
    let last = (gru.layers() - 1) * rows * w;
    dec.op.forward(
        &t.hidden[last..last + rows * w],
        rows,
        &mut t.raw[step * rows * 5..(step + 1) * rows * 5],
    );
    t.pos_hist[step * rows * pe..(step + 1) * rows * pe].copy_from_slice(&t.pos);
}

/// A task holding all `rows` agents of its mode runs the whole interactive horizon: its
/// agents interact only with each other (modes are independent rollouts), so it needs nobody
/// else's means and its decoder's weights stay in this core's cache for all steps.
fn whole_mode_task(t: &mut Task, s: &Shared<'_>, rows: usize) {
    start_stepwise(t, s);
    let mut own = std::mem::take(&mut t.own_prev);
    own.clear();
    own.resize(rows, [0.0; 2]);
    for step in 0..s.cfg.fut_steps {
        step_task(t, step, s, &own);
        for (i, o) in own.iter_mut().enumerate() {
            // The task holds all rows: row i is agent i.
            *o = s.fed_back(t.mode, i, step, &t.raw[(step * rows + i) * 5..]);
        }
    }
    t.own_prev = own;
}

/// Row blocks of the split modes need everyone's previous means of their mode: the blocks of
/// all split modes advance together, one synchronisation of the pool per step.
fn row_block_tasks(
    threads: &Threads,
    tasks: &mut [Task],
    s: &Shared<'_>,
    prev: &mut [[f32; 2]],
    rows: usize,
) {
    threads.for_each(tasks, |t| start_stepwise(t, s));
    for step in 0..s.cfg.fut_steps {
        let prev_read: &[[f32; 2]] = prev;
        threads.for_each(tasks, |t| {
            let k = t.mode;
            step_task(t, step, s, &prev_read[k * rows..(k + 1) * rows])
        });
        for t in tasks.iter() {
            for i in 0..t.rows {
                let n = t.row0 + i;
                prev[t.mode * rows + n] =
                    s.fed_back(t.mode, n, step, &t.raw[(step * t.rows + i) * 5..]);
            }
        }
    }
}

/// Run the rollout for the `rows` agents whose encodings are in `ws.enc`; `stepwise` selects
/// the interactive family (with `ws.feeds`), otherwise independent.
///
/// Execution order of the interactive family with several threads: first the whole-mode tasks
/// in parallel (each on one thread for the whole horizon), then the modes left over when the
/// modes do not divide evenly among the threads, split into row blocks that synchronise per
/// step. Every row's arithmetic is the same in either kind of task (row blocks are multiples of
/// 4 rows), so the order changes no bit.
pub fn run(p: &ModelParams, cfg: &ModelConfig, ws: &mut Workspace, rows: usize, stepwise: bool) {
    let whole = ws.plan_tasks(cfg.modes, rows, stepwise);
    let Workspace {
        threads,
        tasks,
        enc,
        atten,
        neighbors,
        geometry,
        feeds,
        prev,
        prior_base,
        ..
    } = ws;
    prev.clear();
    prev.resize(cfg.modes * rows, [0.0; 2]);
    let s = Shared {
        p,
        cfg,
        rows,
        split: mode_split(cfg),
        enc,
        pos: PositionInputs {
            atten,
            neighbors,
            geometry,
        },
        feeds,
        prior_base: match cfg.prior {
            Prior::None => None,
            Prior::ConstantVelocity | Prior::ConstantTurnRate | Prior::SceneFlow => {
                Some(prior_base)
            }
        },
    };
    let threads: &Threads = threads;
    threads.install(|| {
        if !stepwise {
            threads.for_each(tasks, |t| independent_task(t, &s));
            return;
        }
        let (whole_tasks, block_tasks) = tasks.split_at_mut(whole);
        threads.for_each(whole_tasks, |t| whole_mode_task(t, &s, rows));
        if !block_tasks.is_empty() {
            row_block_tasks(threads, block_tasks, &s, prev, rows);
        }
    });
}
