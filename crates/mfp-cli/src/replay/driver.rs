//! The tick driver: feeds every model's tracker with the log's agent states in log order,
//! processes each model's ticks in time order across the models, scores predictions once
//! their future is in, and writes everything to the output in the sequential order (the
//! predictions themselves run in the [`Pipeline`]).

use mfp_core::online::ObserveError;

use super::pipeline::{Job, Pipeline, Ready, ScoreJob, TickCtx, TickJob};
use super::read::decode_states;
use super::shared::Shared;
use super::slot::Slot;
use crate::agent_type::AgentType;
use crate::error::CliResult;
use crate::mcap_in::Msg;
use crate::mcap_out::McapSink;
use crate::messages::AgentState;
use crate::score::{accumulate, observe, Pending, PendingAgent};

pub struct Driver<'a, 'c> {
    pub slots: Vec<Slot<'a>>,
    pub sh: Shared<'a>,
    pub ctx: &'c [TickCtx<'c>],
    pub pipe: Pipeline,
}

impl Driver<'_, '_> {
    /// Copy one input message to the output, after everything the sequential replay wrote
    /// before it.
    pub fn copy(&mut self, m: Msg) -> CliResult<()> {
        self.collect_ready()?;
        if self.pipe.is_empty() {
            self.sh.out.copy(m)
        } else {
            self.pipe.push_copy(m);
            Ok(())
        }
    }

    /// Write what has finished at the front of the queue.
    fn collect_ready(&mut self) -> CliResult<()> {
        while let Some(r) = self.pipe.pop(false)? {
            self.write(r)?;
        }
        Ok(())
    }

    /// Write the front of the queue, waiting for its tick if it still runs; false when empty.
    fn collect_one(&mut self) -> CliResult<bool> {
        match self.pipe.pop(true)? {
            Some(r) => self.write(r).map(|()| true),
            None => Ok(false),
        }
    }

    /// Wait for and write everything in flight.
    pub fn drain(&mut self) -> CliResult<()> {
        while self.collect_one()? {}
        Ok(())
    }

    fn write(&mut self, r: Ready) -> CliResult<()> {
        match r {
            Ready::Copy(m) => self.sh.out.copy(m),
            Ready::Done(Job::Tick(job)) => self.write_tick(*job),
            Ready::Done(Job::Score(job)) => {
                let (sh, slot) = (&mut self.sh, &self.slots[job.slot]);
                accumulate(
                    &job.pending,
                    &job.observed,
                    job.evaluated.as_ref(),
                    &mut sh.metrics,
                    &slot.horizons,
                );
                Ok(())
            }
        }
    }

    /// One tick's outputs, its counts and its pending scores, as the sequential replay had
    /// them right after predicting it.
    fn write_tick(&mut self, mut job: TickJob) -> CliResult<()> {
        let (sh, slot, ctx) = (&mut self.sh, &mut self.slots[job.slot], &self.ctx[job.slot]);
        slot.in_flight.pop_front();
        slot.predict_secs += job.predict_secs;
        if !job.ok {
            sh.skips.add("tick: prediction failed");
            return Ok(());
        }
        // An earlier tick of this model failed after this one was encoded: its deletions
        // assumed that tick's entities, so encode again with the ones really published.
        if sh.multi && job.delete.as_ref() != Some(&slot.entities) {
            job.encode(ctx, Some(slot.entities.clone()));
        }
        slot.predicted_ticks += 1;
        slot.agent_predictions += job.own.len() as u64;
        for &(n, _) in &job.own {
            if !sh.predicted.contains(&job.at.ids[n]) {
                sh.predicted.insert(job.at.ids[n].clone());
            }
        }
        let pj = std::mem::take(&mut job.predictions_json);
        sh.written.predictions += pj.len() as u64;
        sh.out.write_owned(sh.pred_ch, job.time, pj.into_bytes())?;
        if let (Some(scene_ch), Some(sj)) = (sh.scene_ch, job.scene_json.take()) {
            sh.written.scene += sj.len() as u64;
            sh.out.write_owned(scene_ch, job.time, sj.into_bytes())?;
        }
        if job.ros2 {
            let rows = job.rows();
            let classes: Vec<&'static str> = job.own.iter().map(|(_, c)| c.name()).collect();
            let view = job.view(ctx, &rows, &classes, &job.delete);
            sh.ros2.write_tick(&mut sh.out, &view)?;
        }
        if sh.multi {
            slot.entities = job
                .own
                .iter()
                .map(|&(n, _)| crate::viz::entity_id(&ctx.prefix, &job.at.ids[n]))
                .collect();
        }
        let h = slot.model.config().hist_steps;
        let agents = job
            .own
            .iter()
            .map(|&(n, class)| {
                let a = &job.at.scene.agents[n];
                let p = a.history[h - 1];
                let v = if h >= 2 {
                    p - a.history[h - 2]
                } else {
                    p * 0.0
                };
                PendingAgent {
                    row: n,
                    id: job.at.ids[n].clone(),
                    class,
                    cv: ([p.x, p.y], [v.x, v.y]),
                }
            })
            .collect();
        slot.pending.push_back(Pending {
            tick: job.tick,
            pred: job.pred,
            agents,
        });
        Ok(())
    }

    /// Tick `tick` of model `i`: score what has become observable, then hand the tick's
    /// prediction to the pipeline.
    fn process_tick(&mut self, i: usize, tick: u64) -> CliResult<()> {
        let fut = self.slots[i].horizons.fut_steps as u64;
        let lag = self.slots[i].score_lag;
        // Score what has become observable: the last future tick plus `score_lag` ticks, so
        // that the observation after it (arriving up to the timeout later) is in. Ticks that
        // old must have left the pipeline first.
        while self.slots[i]
            .in_flight
            .front()
            .is_some_and(|&t| t + fut + lag <= tick)
        {
            self.collect_one()?;
        }
        let slot = &mut self.slots[i];
        let time = slot.tracker.tick_time(tick);
        slot.ticks += 1;
        let at = slot.tracker.scene_at(time);
        let mut due = Vec::new();
        while let Some(p) = slot.pending.front() {
            if p.tick + fut + lag > tick {
                break;
            }
            if let Some(p) = slot.pending.pop_front() {
                due.push(p);
            }
        }
        self.score(i, due)?;
        let (sh, slot) = (&mut self.sh, &mut self.slots[i]);
        if !tick.is_multiple_of(sh.args.every) {
            return Ok(());
        }
        slot.short_history += at.skipped.short_history as u64;
        slot.stale += at.skipped.stale as u64;
        // This model's agents; the others are in the scene as neighbours only.
        let own: Vec<(usize, AgentType)> = at
            .ids
            .iter()
            .enumerate()
            .map(|(n, id)| (n, sh.class_of(id)))
            .filter(|(_, c)| slot.classes.contains(c))
            .collect();
        if own.is_empty() {
            return Ok(());
        }
        let labels = own
            .iter()
            .map(|&(n, _)| sh.labels.get(&at.ids[n]).cloned())
            .collect();
        let delete = sh.multi.then(|| {
            let prefix = &self.ctx[i].prefix;
            let next = own
                .iter()
                .map(|&(n, _)| crate::viz::entity_id(prefix, &at.ids[n]))
                .collect();
            std::mem::replace(&mut slot.entities_submitted, next)
        });
        // The ROS 2 output reads the decoder's state of this moment: write it before reading on.
        let ros2 = sh.ros2.writes_output();
        let job = Job::Tick(Box::new(TickJob {
            slot: i,
            tick,
            time,
            at,
            own,
            labels,
            delete,
            ros2,
            pred: Default::default(),
            ok: false,
            predict_secs: 0.0,
            predictions_json: String::new(),
            scene_json: None,
        }));
        self.slots[i].in_flight.push_back(tick);
        self.submit(job)?;
        if ros2 {
            self.drain()?;
        }
        self.collect_ready()
    }

    /// Process every tick of every model strictly before `time` (all messages up to a tick's
    /// time are in), in time order across the models.
    pub fn advance_to(&mut self, time: u64, inclusive: bool) -> CliResult<()> {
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
            let Some(tick) = self.slots[i].next_tick else {
                return Ok(());
            };
            self.process_tick(i, tick)?;
            self.slots[i].next_tick = Some(tick + 1);
        }
    }

    /// One `mfp.AgentStates` JSON message into the trackers.
    pub fn observe_message(&mut self, time: u64, data: &[u8]) {
        match decode_states(data) {
            Ok(agents) => self.observe_agents(time, agents),
            Err(why) => self.sh.skips.add(why),
        }
    }

    /// One message's agent states (JSON or ROS 2 alike) into the tracker.
    pub fn observe_agents(&mut self, time: u64, agents: Vec<AgentState>) {
        let sh = &mut self.sh;
        for a in agents {
            let Some(id) = a.id else {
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
                    // A model's scene memory learns from its own classes only.
                    let class = sh.class_of(&id);
                    for s in std::iter::once(&mut *first).chain(rest.iter_mut()) {
                        if s.tracker.memory().is_some() && !s.classes.contains(&class) {
                            s.tracker.exclude_from_memory(&id);
                        }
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

    fn submit(&mut self, job: Job) -> CliResult<()> {
        while self.pipe.is_full() {
            self.collect_one()?;
        }
        self.pipe.submit(self.ctx, job)
    }

    /// Score the predictions of model `i` in `due`, whose futures the tracker now holds.
    fn score(&mut self, i: usize, due: Vec<Pending>) -> CliResult<()> {
        for pending in due {
            let observed = observe(&self.slots[i].tracker, &pending);
            self.submit(Job::Score(Box::new(ScoreJob {
                slot: i,
                pending,
                observed,
                evaluated: None,
            })))?;
        }
        Ok(())
    }

    /// Everything observed is in: score what lies inside the log (and wait for all of it);
    /// returns how many agent predictions run past its end.
    pub fn finish_scores(&mut self, last_time: u64) -> CliResult<u64> {
        self.drain()?;
        let mut unscored_end = 0u64;
        for i in 0..self.slots.len() {
            let slot = &mut self.slots[i];
            let last_tick = slot.tracker.tick_at_or_before(last_time);
            let fut = slot.horizons.fut_steps as u64;
            let mut due = Vec::new();
            while let Some(p) = slot.pending.pop_front() {
                if p.tick + fut <= last_tick {
                    due.push(p);
                } else {
                    unscored_end += p.agents.len() as u64;
                }
            }
            self.score(i, due)?;
        }
        self.drain()?;
        Ok(unscored_end)
    }
}
