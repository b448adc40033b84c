//! Steps and their pacing: when the next step is due (real time times the
//! episode's speed, or as fast as possible), what one step writes, and which
//! steps the live view gets (all of them in real time, one per
//! [`FAST_LIVE_INTERVAL`] at speed 0).

use std::time::{Duration, Instant};

use crate::episode::step_episode;
use crate::service::convert::{step_row, step_wire};
use crate::service::wire::LiveStep;

use super::super::effect::{Broadcast, Effects, Outcome, Outside, Write};
use super::SessionCore;

/// Steps run back to back at speed 0 before the shell looks at its mailbox
/// again.
pub(crate) const FAST_BURST_STEPS: u32 = 256;
/// At speed 0 the live view gets a step at most this often (a person cannot
/// watch 60,000 steps a second, and a socket cannot carry them).
pub(crate) const FAST_LIVE_INTERVAL: Duration = Duration::from_millis(50);
/// How many periods late a real-time episode may fall before it stops
/// trying to catch up.
const MAX_CATCH_UP_PERIODS: u32 = 4;

impl SessionCore {
    /// When the next step is due: `None` while no episode runs and while a
    /// trace waits for a command.
    pub(crate) fn next_step_at(&self) -> Option<Instant> {
        self.running
            .as_ref()
            .filter(|running| !running.waiting_for_first_command)
            .map(|running| running.next_step_at)
    }

    /// Whether a step is due at `now`.
    pub(crate) fn step_is_due(&self, now: Instant) -> bool {
        self.next_step_at().is_some_and(|at| at <= now)
    }

    /// How many due steps the shell may take before it looks at its mailbox
    /// again: one in real time, a burst at speed 0.
    pub(crate) fn steps_per_turn(&self) -> u32 {
        match &self.running {
            Some(running) if running.speed > 0.0 => 1,
            _ => FAST_BURST_STEPS,
        }
    }

    /// Takes one control step and schedules the next. If the storage has
    /// failed it takes none and ends the episode instead, so that a fast
    /// episode stops within one step of the writer's first failure. The end
    /// of an episode (the goal, a collision, the step limit) asks for its
    /// commit.
    pub(crate) fn step(&mut self, outside: &Outside) -> Outcome<()> {
        let mut effects = Effects::default();
        if let Some(fault) = outside.storage_fault {
            self.storage_failed(fault, outside, &mut effects);
            return effects.reply(Ok(()));
        }
        if !self.take_step(outside, &mut effects) {
            let ended = self.end_episode(None, outside, &mut effects);
            return effects.reply(ended.map(|_| ()));
        }
        self.schedule_next_step(outside.now);
        effects.reply(Ok(()))
    }

    /// In real time the next step is one period (the control step over the
    /// speed) after the last was due; after a stall (a slow disk, a busy
    /// machine) the robot does not sprint to catch up but carries on at its
    /// pace from now. At speed 0 it is due at once.
    fn schedule_next_step(&mut self, now: Instant) {
        let control_step_s = f64::from(self.params.sim.control_step_s);
        let Some(running) = self.running.as_mut() else {
            return;
        };
        if running.speed > 0.0 {
            let period = Duration::from_secs_f64(control_step_s / running.speed);
            running.next_step_at += period;
            if running.next_step_at + MAX_CATCH_UP_PERIODS * period < now {
                running.next_step_at = now + period;
            }
        } else {
            running.next_step_at = now;
        }
    }

    /// One control step; false once the episode has ended.
    fn take_step(&mut self, outside: &Outside, effects: &mut Effects) -> bool {
        let Some(running) = self.running.as_mut() else {
            return false;
        };
        let user_reward_before = running.episode.totals.user_reward;
        let states_before = self.learner.states.len();
        let Some(record) = step_episode(
            &self.params.sim,
            &self.world,
            &mut self.learner,
            &mut running.episode,
            &mut self.rng,
        ) else {
            return false;
        };
        self.metrics.count_step();
        let mut row = step_row(&self.row.id, running.number, &record);
        row.user_reward = running.episode.totals.user_reward - user_reward_before;
        if let Some(previous) = running.pending_row.replace(row) {
            effects.write(Write::Step(previous));
        }
        for _ in states_before..self.learner.states.len() {
            self.state_created_in.push(running.number);
            self.metrics.count_state_created();
        }
        let ended = running.episode.ended.is_some();
        let now = outside.now;
        let live_due = running.speed > 0.0
            || ended
            || running
                .last_live_at
                .is_none_or(|at| now.duration_since(at) >= FAST_LIVE_INTERVAL);
        // Nothing is built for nobody; the live clock starts with the first
        // watcher's first step.
        if outside.watched {
            if record.state_is_new {
                if let Some(state) = record.state {
                    effects.broadcast(Broadcast::StateCreated {
                        episode: running.number,
                        step_idx: i64::from(record.step_idx),
                        state_id: state as i64,
                    });
                }
            }
            if live_due {
                running.last_live_at = Some(now);
                if let Some(row) = &running.pending_row {
                    effects.broadcast(Broadcast::Step(LiveStep {
                        episode: running.number,
                        step: step_wire(row),
                        laser: running.episode.readings().laser_m.clone(),
                        laser_every: 1,
                        taken_at_unix_ms: outside.unix_ms,
                    }));
                }
            }
        }
        !ended
    }
}
