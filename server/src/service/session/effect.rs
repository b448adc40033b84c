//! What the session's core asks the world to do, as data: rows to write,
//! messages to broadcast, an episode's end to commit, and the answer to the
//! requester. The core returns them; the shell (`task.rs`, `persist.rs`)
//! carries them out in order.
//!
//! Invariant: an episode's end is broadcast only after it has committed. No
//! [`Broadcast`] can say that an episode ended: the `episode_ended` message
//! exists only inside an [`EndCommit`], and [`HeldEnd::release`] gives it out
//! only for the writer's `Ok` for that commit. A caller who forgets to wait
//! for the commit has no message to send.

use std::time::Instant;

use crate::service::error::ApiError;
use crate::service::wire::{EpisodeSummary, InterpretationWire, LiveStep, ServerMessage};
use crate::store::{
    EpisodeEndRow, EpisodeStartRow, StateTableChange, StepRow, StorageFault, UtteranceRow,
};

/// What the shell sees around the core, read just before it calls the core:
/// the core reads no clock and asks nobody, so a test can set every input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Outside {
    /// Now, on the monotonic clock (pacing and the watchdog's deadline).
    pub now: Instant,
    /// Now, on the wall clock, milliseconds since the Unix epoch (the times
    /// stored with rows and sent with live steps).
    pub unix_ms: f64,
    /// The storage fault the writer is waiting out, `None` while writes
    /// succeed.
    pub storage_fault: Option<StorageFault>,
    /// Whether at least one teacher connection is open.
    pub teacher_connected: bool,
    /// Whether anybody watches the live messages.
    pub watched: bool,
}

/// A write for the store's writer, queued in the order given.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Write {
    /// An episode started.
    StartEpisode(EpisodeStartRow),
    /// A step, once the next step began (a qualifier said in between has
    /// joined it).
    Step(StepRow),
    /// Something the teacher said.
    Utterance(UtteranceRow),
}

/// A message for every watcher of the session. It has no variant for an
/// episode's end, which only [`HeldEnd::release`] gives out.
#[derive(Clone, Debug)]
pub(crate) enum Broadcast {
    /// An episode started.
    EpisodeStarted(EpisodeSummary),
    /// A step, for the live view.
    Step(LiveStep),
    /// The learner created a state.
    StateCreated {
        /// Episode number.
        episode: i64,
        /// Step at which it was created.
        step_idx: i64,
        /// The new state's id.
        state_id: i64,
    },
    /// An utterance was interpreted.
    Interpretation(InterpretationWire),
    /// The storage stopped taking writes; the message says what that ended
    /// and refuses.
    StorageUnavailable(String),
}

impl Broadcast {
    /// The message as it goes on the wire.
    pub(crate) fn into_message(self) -> ServerMessage {
        match self {
            Broadcast::EpisodeStarted(summary) => ServerMessage::EpisodeStarted(summary),
            Broadcast::Step(step) => ServerMessage::Step(step),
            Broadcast::StateCreated {
                episode,
                step_idx,
                state_id,
            } => ServerMessage::StateCreated {
                episode,
                step_idx,
                state_id,
            },
            Broadcast::Interpretation(wire) => ServerMessage::Interpretation(wire),
            Broadcast::StorageUnavailable(message) => ServerMessage::Error {
                code: "storage_unavailable".into(),
                message,
            },
        }
    }
}

/// One thing to do, in order with the others of its [`Outcome`].
#[derive(Clone, Debug)]
pub(crate) enum Effect {
    /// Queue a write.
    Write(Write),
    /// Send to every watcher now (it never waits for them).
    Broadcast(Broadcast),
}

/// An ended episode to commit in one transaction: its summary row and what
/// it changed in the session's state table, with its `episode_ended` announcement held
/// back until the commit succeeds. The episode's last step row comes before
/// it among the outcome's effects, so the writer takes it into the same
/// transaction.
#[derive(Debug)]
pub(crate) struct EndCommit {
    end: EpisodeEndRow,
    states: StateTableChange,
    held: HeldEnd,
}

impl EndCommit {
    /// The commit of `end` and `states`; `summary` is announced once it holds.
    pub(super) fn new(
        end: EpisodeEndRow,
        states: StateTableChange,
        summary: EpisodeSummary,
    ) -> Self {
        EndCommit {
            end,
            states,
            held: HeldEnd { summary },
        }
    }

    /// The episode's summary row.
    #[cfg(test)]
    pub(crate) fn end_row(&self) -> &EpisodeEndRow {
        &self.end
    }

    /// What the end changes in the session's state table.
    #[cfg(test)]
    pub(crate) fn states(&self) -> &StateTableChange {
        &self.states
    }

    /// The rows for the writer, and the announcement that waits for their
    /// commit.
    pub(crate) fn into_parts(self) -> (EpisodeEndRow, StateTableChange, HeldEnd) {
        (self.end, self.states, self.held)
    }
}

/// An episode's end, waiting for its commit to be announced.
#[derive(Debug)]
pub(crate) struct HeldEnd {
    summary: EpisodeSummary,
}

impl HeldEnd {
    /// What will be announced (for the log; it is not an announcement).
    pub(crate) fn summary(&self) -> &EpisodeSummary {
        &self.summary
    }

    /// The `episode_ended` message, given the writer's answer for this
    /// episode's commit: only `Ok` releases it; an error is handed back.
    pub(crate) fn release<E>(self, committed: Result<(), E>) -> Result<ServerMessage, E> {
        committed.map(|()| ServerMessage::EpisodeEnded(self.summary))
    }
}

/// What the core decided, for the shell to carry out: first `effects` in
/// order, then `end` if an episode ended, then `reply` to the requester
/// (replaced by the error if `end` could not commit).
#[must_use = "a core's outcome does nothing until the shell carries it out"]
#[derive(Debug)]
pub(crate) struct Outcome<T> {
    /// Writes and broadcasts, in order.
    pub effects: Vec<Effect>,
    /// The end of the episode this ended, committed after `effects`.
    pub end: Option<EndCommit>,
    /// The answer for whoever asked.
    pub reply: Result<T, ApiError>,
}

/// Effects gathered while the core handles one input.
#[derive(Debug, Default)]
pub(super) struct Effects {
    effects: Vec<Effect>,
    end: Option<EndCommit>,
}

impl Effects {
    /// Queues a write.
    pub(super) fn write(&mut self, write: Write) {
        self.debug_assert_before_end();
        self.effects.push(Effect::Write(write));
    }

    /// Broadcasts a message.
    pub(super) fn broadcast(&mut self, message: Broadcast) {
        self.debug_assert_before_end();
        self.effects.push(Effect::Broadcast(message));
    }

    /// Commits an episode's end after every effect so far. An input ends at
    /// most one episode (only one runs), and nothing follows its end.
    pub(super) fn commit_end(&mut self, end: EndCommit) {
        debug_assert!(self.end.is_none(), "one input ended two episodes");
        self.end = Some(end);
    }

    /// The outcome, with the answer for the requester.
    pub(super) fn reply<T>(self, reply: Result<T, ApiError>) -> Outcome<T> {
        Outcome {
            effects: self.effects,
            end: self.end,
            reply,
        }
    }

    fn debug_assert_before_end(&self) {
        debug_assert!(
            self.end.is_none(),
            "an effect after an episode's end would run after its commit"
        );
    }
}
