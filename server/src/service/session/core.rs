//! The session's core: its world, robot, learner and running episode, as a
//! plain struct. Each input (a request, a due step, a teacher's connection
//! coming or going, the storage failing) is one synchronous method call that
//! changes the state and returns an [`Outcome`]: the rows to write, the
//! messages to broadcast, the episode end to commit, the reply. No tokio, no
//! sqlx, no clock: the time and what the shell sees come in as [`Outside`].
//!
//! The parts, one concept a file: `teaching.rs` (utterances, commands and
//! qualifiers), `stepping.rs` (steps, pacing, live sampling), `watchdog.rs`
//! (a trace that loses its teacher) and `storage_fault.rs` (what the session
//! does while the storage refuses writes).

mod stepping;
mod storage_fault;
mod teaching;
mod watchdog;

#[cfg(test)]
mod tests;

use std::sync::Arc;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::episode::{
    apply_teaching, finish_episode, start_episode, Episode, EpisodeEnd, EpisodeMode, EpisodeParams,
};
use crate::experiment::run::fnv1a;
use crate::interpret::{Phase, Vocabulary};
use crate::learn::{FeedbackTiming, Learner, TeachingEvent};
use crate::service::clock::rfc3339_from_unix_ms;
use crate::service::convert::{
    end_reason_name, state_marks, state_table_change, state_wire, state_wires, StoredStateMark,
};
use crate::service::error::ApiError;
use crate::service::metrics::Metrics;
use crate::service::params::SessionParams;
use crate::service::wire::{EpisodeSummary, PolicyWire, SessionStatus, StateWire};
use crate::sim::World;
use crate::store::{EpisodeEndRow, EpisodeStartRow, SessionRow, StepRow, StorageFault};

use super::effect::{Broadcast, Effect, Effects, EndCommit, Outcome, Outside, Write};

/// Everything the core starts from.
pub struct CoreSetup {
    /// The stored session.
    pub row: SessionRow,
    /// Its world.
    pub world: Arc<World>,
    /// Its robot and learner parameters.
    pub params: SessionParams,
    /// The vocabulary of its language.
    pub vocabulary: Arc<Vocabulary>,
    /// Its learner, fresh or rebuilt from the store.
    pub learner: Learner,
    /// For each state, the episode that created it.
    pub state_created_in: Vec<i64>,
    /// Episodes started before (interrupted ones included).
    pub episodes_started: i64,
    /// The server's counters (lock-free; counting is not IO).
    pub metrics: Arc<Metrics>,
    /// The speech engine that serves its language, if any.
    pub voice: Option<String>,
}

/// The episode in progress.
struct RunningEpisode {
    number: i64,
    speed: f64,
    started_at: String,
    episode: Episode,
    /// The last step taken; it is written once the next step begins, so a
    /// qualifier said in between joins it (as Eq. 10 adds R_U to that step).
    pending_row: Option<StepRow>,
    next_step_at: Instant,
    /// A trace waits, without taking steps, for its first command.
    waiting_for_first_command: bool,
    last_live_at: Option<Instant>,
    /// A teacher was connected during this trace, so the watchdog is armed
    /// (a trace given over REST alone has no connection to lose).
    teacher_seen: bool,
    /// The watchdog's deadline: the trace ends then unless a teacher is back.
    teacher_lost_deadline: Option<Instant>,
}

/// A session's world, learner and episode, driven by method calls.
pub(crate) struct SessionCore {
    row: SessionRow,
    world: Arc<World>,
    params: SessionParams,
    vocabulary: Arc<Vocabulary>,
    learner: Learner,
    state_created_in: Vec<i64>,
    /// The state table as the store holds it, as far as this session knows
    /// (see `StoredStateMark`): an episode's end writes only what differs.
    stored_states: Vec<StoredStateMark>,
    episodes_started: i64,
    metrics: Arc<Metrics>,
    voice: Option<String>,
    rng: ChaCha8Rng,
    running: Option<RunningEpisode>,
    /// The storage fault the watchers were last told of, so each is told once.
    announced_fault: Option<StorageFault>,
}

impl SessionCore {
    /// The core of a session, as stored.
    pub(crate) fn new(setup: CoreSetup) -> SessionCore {
        // Each restart continues with fresh randomness that still depends only
        // on the seed, the session and how far it had come.
        let rng_seed = setup.params.seed
            ^ fnv1a(&setup.row.id)
            ^ (setup.episodes_started as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        // The learner was rebuilt from the stored table (or is new, as the
        // empty table is), so what it holds is what the store holds.
        let stored_states = state_marks(&setup.learner, &setup.state_created_in);
        SessionCore {
            stored_states,
            row: setup.row,
            world: setup.world,
            params: setup.params,
            vocabulary: setup.vocabulary,
            learner: setup.learner,
            state_created_in: setup.state_created_in,
            episodes_started: setup.episodes_started,
            metrics: setup.metrics,
            voice: setup.voice,
            rng: ChaCha8Rng::seed_from_u64(rng_seed),
            running: None,
            announced_fault: None,
        }
    }

    /// An episode's end did not commit (refused for its data: a storage
    /// fault is retried until it commits). The store may hold less than
    /// `stored_states` says, so the next end writes the whole table.
    pub(crate) fn end_not_committed(&mut self) {
        self.stored_states.clear();
    }

    /// The session's id.
    pub(crate) fn id(&self) -> &str {
        &self.row.id
    }

    /// Phase, current episode, counts.
    pub(crate) fn status(&self) -> SessionStatus {
        SessionStatus {
            id: self.row.id.clone(),
            world: self.row.world.clone(),
            language: self.row.language.clone(),
            phase: match self.phase() {
                Phase::Idle => "idle",
                Phase::Trace => "trace",
                Phase::Learn => "learn",
                Phase::Evaluate => "evaluate",
            }
            .to_string(),
            current_episode: self.running.as_ref().map(|r| self.running_summary(r)),
            states: self.learner.states.len(),
            episodes: self.episodes_started,
            voice: self.voice.clone(),
            created_at: self.row.created_at.clone(),
        }
    }

    /// The states and Q-values.
    pub(crate) fn policy(&self) -> PolicyWire {
        PolicyWire {
            states: state_wires(&self.learner),
        }
    }

    /// One state with its Q-values, if the learner has made it: what a page
    /// showing the robot's current state needs, without every other state.
    pub(crate) fn state(&self, state_id: u64) -> Option<StateWire> {
        let state = usize::try_from(state_id).ok()?;
        (state < self.learner.states.len()).then(|| state_wire(&self.learner, state))
    }

    /// Starts an episode: refused while one runs, and while the storage
    /// refuses writes (an episode that could not be stored would only grow
    /// what waits in memory).
    pub(crate) fn start_episode(
        &mut self,
        mode: EpisodeMode,
        speed: f64,
        max_steps: u32,
        outside: &Outside,
    ) -> Outcome<EpisodeSummary> {
        let mut effects = Effects::default();
        let reply = self.start(mode, speed, max_steps, outside, &mut effects);
        effects.reply(reply)
    }

    fn start(
        &mut self,
        mode: EpisodeMode,
        speed: f64,
        max_steps: u32,
        outside: &Outside,
        effects: &mut Effects,
    ) -> Result<EpisodeSummary, ApiError> {
        if let Some(running) = &self.running {
            return Err(ApiError::Conflict(format!(
                "episode {} is still running; stop it first",
                running.number
            )));
        }
        refuse_while_storage_fails(outside)?;
        let number = self.episodes_started + 1;
        let params = EpisodeParams {
            max_steps,
            max_hold_steps: self.params.max_hold_steps,
            ..EpisodeParams::for_mode(mode)
        };
        let episode = start_episode(&self.params.sim, params, self.world.start);
        let started_at = rfc3339_at(outside);
        effects.write(Write::StartEpisode(EpisodeStartRow {
            session_id: self.row.id.clone(),
            number,
            mode: mode.name().to_string(),
            speed,
            max_steps: i64::from(max_steps),
            started_at: started_at.clone(),
        }));
        self.episodes_started = number;
        let running = RunningEpisode {
            number,
            speed,
            started_at,
            episode,
            pending_row: None,
            next_step_at: outside.now,
            waiting_for_first_command: mode == EpisodeMode::Trace,
            last_live_at: None,
            teacher_seen: mode == EpisodeMode::Trace && outside.teacher_connected,
            teacher_lost_deadline: None,
        };
        let summary = self.running_summary(&running);
        self.metrics.count_episode_start();
        self.running = Some(running);
        tracing::info!(session = %self.row.id, number, mode = mode.name(), speed, "episode started");
        effects.broadcast(Broadcast::EpisodeStarted(summary.clone()));
        Ok(summary)
    }

    /// Stops the running episode, as the teacher's "stop" would; the reply
    /// is its summary, given once its end has committed.
    pub(crate) fn stop_episode(&mut self, outside: &Outside) -> Outcome<EpisodeSummary> {
        let mut effects = Effects::default();
        let reply = match self.running.as_mut() {
            None => Err(ApiError::Conflict("no episode is running".into())),
            Some(running) => {
                stop_now(&mut self.learner, &mut running.episode);
                self.end_episode(None, outside, &mut effects)
            }
        };
        effects.reply(reply)
    }

    /// What is left when the shell stops (every handle is gone, the server
    /// is stopping): the running episode's last step, to be written; the
    /// episode is marked interrupted at the next start.
    pub(crate) fn shut_down(&mut self) -> Vec<Effect> {
        let mut effects = Vec::new();
        if let Some(running) = self.running.take() {
            if let Some(row) = running.pending_row {
                effects.push(Effect::Write(Write::Step(row)));
            }
        }
        effects
    }

    fn phase(&self) -> Phase {
        phase_of(self.running.as_ref().map(|r| r.episode.params.mode))
    }

    fn running_summary(&self, running: &RunningEpisode) -> EpisodeSummary {
        let episode = &running.episode;
        let totals = &episode.totals;
        EpisodeSummary {
            number: running.number,
            mode: episode.params.mode.name().to_string(),
            status: if episode.ended.is_some() {
                "ended"
            } else {
                "running"
            }
            .to_string(),
            speed: running.speed,
            max_steps: i64::from(episode.params.max_steps),
            steps: i64::from(episode.step_idx),
            total_reward: totals.total_reward,
            user_reward: totals.user_reward,
            reached_goal: episode.ended == Some(EpisodeEnd::ReachedGoal),
            collided: episode.ended == Some(EpisodeEnd::Collided),
            end_reason: episode.ended.map(|end| end_reason_name(end).to_string()),
            sim_seconds: f64::from(episode.step_idx) * f64::from(self.params.sim.control_step_s),
            path_length_m: f64::from(totals.path_length_m),
            feedback_events: i64::from(totals.feedback_events),
            states_created: i64::from(totals.states_created),
            started_at: running.started_at.clone(),
            ended_at: None,
        }
    }

    /// Ends the running episode: completes its last update and asks for the
    /// commit of its last step, its summary (with `reason` as the stored end
    /// reason instead of the episode's own) and the whole state table in one
    /// transaction. The summary returned is announced by the shell only once
    /// that commit has succeeded (see [`EndCommit`]).
    fn end_episode(
        &mut self,
        reason: Option<&'static str>,
        outside: &Outside,
        effects: &mut Effects,
    ) -> Result<EpisodeSummary, ApiError> {
        let Some(mut running) = self.running.take() else {
            return Err(ApiError::Conflict("no episode is running".into()));
        };
        self.metrics.count_episode_end();
        if running.episode.ended.is_none() {
            stop_now(&mut self.learner, &mut running.episode);
        }
        finish_episode(
            &self.params.sim,
            &self.world,
            &mut self.learner,
            &mut running.episode,
            &mut self.rng,
        );
        let mut summary = self.running_summary(&running);
        let ended_at = rfc3339_at(outside);
        summary.ended_at = Some(ended_at.clone());
        summary.status = "ended".into();
        if let Some(reason) = reason {
            summary.end_reason = Some(reason.to_string());
        }
        let end = EpisodeEndRow {
            session_id: self.row.id.clone(),
            number: running.number,
            steps: summary.steps,
            total_reward: summary.total_reward,
            user_reward: summary.user_reward,
            reached_goal: summary.reached_goal,
            collided: summary.collided,
            end_reason: summary
                .end_reason
                .clone()
                .unwrap_or_else(|| "stopped".into()),
            sim_seconds: summary.sim_seconds,
            path_length_m: summary.path_length_m,
            feedback_events: summary.feedback_events,
            states_created: summary.states_created,
            ended_at,
        };
        if let Some(row) = running.pending_row.take() {
            effects.write(Write::Step(row));
        }
        let states = state_table_change(
            &self.row.id,
            &self.learner,
            &self.state_created_in,
            &mut self.stored_states,
        );
        effects.commit_end(EndCommit::new(end, states, summary.clone()));
        Ok(summary)
    }
}

/// Refuses work that would have to be stored while the writer waits out a
/// storage fault.
fn refuse_while_storage_fails(outside: &Outside) -> Result<(), ApiError> {
    match outside.storage_fault {
        Some(fault) => Err(ApiError::storage_unavailable(fault)),
        None => Ok(()),
    }
}

/// The wall-clock time of `outside`, as stored.
fn rfc3339_at(outside: &Outside) -> String {
    rfc3339_from_unix_ms(outside.unix_ms as i64)
}

/// The interpreter's phase for an episode mode.
fn phase_of(mode: Option<EpisodeMode>) -> Phase {
    match mode {
        None => Phase::Idle,
        Some(EpisodeMode::Trace) => Phase::Trace,
        Some(EpisodeMode::Learn) => Phase::Learn,
        Some(EpisodeMode::Evaluate) => Phase::Evaluate,
    }
}

/// Ends the episode now, as a teacher's "stop" would.
fn stop_now(learner: &mut Learner, episode: &mut Episode) {
    let now = FeedbackTiming::About {
        moment_s: episode.clock_s(),
    };
    apply_teaching(learner, episode, &TeachingEvent::Stop, now);
}
