//! One teaching session: a tokio task that owns the session's world, robot
//! and learner. Requests reach it over an `mpsc` channel; what the robot does
//! goes out on a `broadcast` channel that never waits for a slow listener.
//!
//! The task is a synchronous core inside a thin async shell (the "sans-IO"
//! style): read in this order,
//! - `core.rs` (+ `core/`): `SessionCore`, the world,
//!   learner and episode. Each input is a method call that returns an
//!   `Outcome`: effects as data, no tokio, no sqlx, no clock; unit tests
//!   drive it in `core/tests.rs`.
//! - `effect.rs`: the effects (writes, broadcasts, an episode end to commit,
//!   the reply) and `Outside`, what the shell saw when it called the core.
//! - `task.rs`: the shell's loop: the mailbox, the pacing timer, the
//!   watchdog's timer, teacher connections and the writer's health.
//! - `persist.rs`: the shell carrying out effects against the writer and
//!   the broadcast channel, and waiting for an episode's end to commit.
//!
//! Invariant: only this task touches the session's learner and episode, so
//! no lock guards them. Every step row, episode and state reaches the store
//! through the batching writer, in order; an episode's end is announced only
//! after it has committed (the core cannot ask for that announcement: it is
//! held inside the end's commit, see `effect.rs`).
//!
//! While the writer waits out a storage fault (a full disk, a read-only
//! file), the task ends its running episode at once (`storage_unavailable`),
//! and refuses new episodes and teaching with a 503 naming the cause, so
//! what waits in memory to be stored stays small; the ended episode is
//! stored, and announced, once the storage is back.

mod core;
mod effect;
mod persist;
mod task;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{broadcast, mpsc, oneshot, Notify};
use tokio::time::Instant;

use crate::episode::EpisodeMode;
use crate::interpret::HeardWord;
use crate::learn::Action;
use crate::service::error::ApiError;
use crate::service::wire::{
    EpisodeSummary, InterpretationWire, PolicyWire, ServerMessage, SessionStatus, StateWire,
};
use crate::store::WriterHandle;

pub use self::core::CoreSetup;
use self::core::SessionCore;
use self::task::SessionTask;

/// The end reason of an episode the session ended because the database
/// stopped taking writes.
pub const STORAGE_UNAVAILABLE_END: &str = "storage_unavailable";

/// Messages a watcher may fall behind by before it is dropped.
pub const BROADCAST_CAPACITY: usize = 1024;

/// What a speech recognizer heard, and how sure it must be to apply it.
#[derive(Clone, Debug, PartialEq)]
pub struct HeardUtterance {
    /// The recognized words with their confidences.
    pub words: Vec<HeardWord>,
    /// The confidence below which words of interest are not applied.
    pub min_confidence: f64,
    /// How long before the result reached the session its first word
    /// began, wall seconds, from the recognizer's word times in the audio
    /// stream (`None` when the stream's clock does not give it, as for a
    /// file decoded faster than it plays).
    pub onset_ago_s: Option<f64>,
}

/// Where an utterance came from, as stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UtteranceSource {
    /// `POST /utterances`.
    Rest,
    /// A WebSocket message.
    WebSocket,
    /// The speech recognizer.
    Speech,
}

impl UtteranceSource {
    /// Every source, in a fixed order (the metrics count by it).
    pub const ALL: [UtteranceSource; 3] = [
        UtteranceSource::Rest,
        UtteranceSource::WebSocket,
        UtteranceSource::Speech,
    ];

    /// The name stored with an utterance and used as a metrics label.
    pub fn name(self) -> &'static str {
        match self {
            UtteranceSource::Rest => "rest",
            UtteranceSource::WebSocket => "ws",
            UtteranceSource::Speech => "speech",
        }
    }
}

/// A request to a session's task.
pub enum SessionCommand {
    /// Phase, current episode, counts.
    Status(oneshot::Sender<SessionStatus>),
    /// Start an episode.
    StartEpisode {
        /// Trace, learn or evaluate.
        mode: EpisodeMode,
        /// Multiple of real time; 0 as fast as possible.
        speed: f64,
        /// Step limit.
        max_steps: u32,
        /// The new episode.
        reply: oneshot::Sender<Result<EpisodeSummary, ApiError>>,
    },
    /// Stop the running episode.
    StopEpisode(oneshot::Sender<Result<EpisodeSummary, ApiError>>),
    /// A transcript of the teacher's words.
    Utterance {
        /// The text.
        text: String,
        /// Where it came from.
        source: UtteranceSource,
        /// For speech, the words as recognized with their confidences and
        /// the confidence the words of interest need to be applied; `None`
        /// for typed text, which is taken at its word.
        heard: Option<HeardUtterance>,
        /// Its interpretation.
        reply: oneshot::Sender<Result<InterpretationWire, ApiError>>,
    },
    /// An action command given directly (a button, not words).
    Command {
        /// The action, or `None` for stop.
        action: Option<Action>,
        /// Where it came from.
        source: UtteranceSource,
        /// What was applied.
        reply: oneshot::Sender<Result<InterpretationWire, ApiError>>,
    },
    /// A qualifier word given directly.
    Qualifier {
        /// The word, in the session's language.
        word: String,
        /// Where it came from.
        source: UtteranceSource,
        /// What was applied.
        reply: oneshot::Sender<Result<InterpretationWire, ApiError>>,
    },
    /// The states and Q-values.
    Policy(oneshot::Sender<PolicyWire>),
    /// One state and its Q-values, or None if there is no such state.
    State {
        /// The state's id.
        state_id: u64,
        /// The state, if the learner has it.
        reply: oneshot::Sender<Option<StateWire>>,
    },
}

/// A handle on a running session task; cheap to clone.
#[derive(Clone)]
pub struct SessionHandle {
    commands: mpsc::Sender<SessionCommand>,
    events: broadcast::Sender<Arc<ServerMessage>>,
    teachers: Arc<TeacherPresence>,
    /// When the session was last asked anything, for idle eviction.
    last_used: Arc<std::sync::Mutex<Instant>>,
}

/// How many teacher connections (live sockets with the session token, audio
/// streams) a session has, shared by its handle and its task.
#[derive(Debug, Default)]
struct TeacherPresence {
    connections: AtomicUsize,
    changed: Notify,
}

/// Counts one teacher connection for as long as it lives.
pub struct TeacherConnection {
    teachers: Arc<TeacherPresence>,
}

impl Drop for TeacherConnection {
    fn drop(&mut self) {
        self.teachers.connections.fetch_sub(1, Ordering::SeqCst);
        self.teachers.changed.notify_one();
    }
}

/// How long a trace waits, the robot halted, for a lost teacher to come back
/// before it ends: long enough for a page reload or a network blip.
pub const TEACHER_LOST_GRACE: Duration = Duration::from_secs(2);

impl SessionHandle {
    /// Sends a request built around a reply channel and waits for the answer.
    pub async fn request<T>(
        &self,
        make: impl FnOnce(oneshot::Sender<T>) -> SessionCommand,
    ) -> Result<T, ApiError> {
        self.touch();
        self.request_quietly(make).await
    }

    /// `request` without marking the session used (the idle check's own
    /// questions must not keep it in memory).
    pub async fn request_quietly<T>(
        &self,
        make: impl FnOnce(oneshot::Sender<T>) -> SessionCommand,
    ) -> Result<T, ApiError> {
        let (reply, answer) = oneshot::channel();
        self.commands
            .send(make(reply))
            .await
            .map_err(|_| ApiError::Internal("session task has stopped".into()))?;
        answer
            .await
            .map_err(|_| ApiError::Internal("session task dropped a request".into()))
    }

    /// Starts watching the session's live messages.
    pub fn subscribe(&self) -> broadcast::Receiver<Arc<ServerMessage>> {
        self.events.subscribe()
    }

    /// Marks the session as used now.
    pub fn touch(&self) {
        if let Ok(mut last_used) = self.last_used.lock() {
            *last_used = Instant::now();
        }
    }

    /// When the session was last used.
    pub fn last_used(&self) -> Instant {
        self.last_used
            .lock()
            .map(|last_used| *last_used)
            .unwrap_or_else(|_| Instant::now())
    }

    /// Whether `other` is a handle on the same running task.
    pub fn is_same_task(&self, other: &SessionHandle) -> bool {
        Arc::ptr_eq(&self.last_used, &other.last_used)
    }

    /// Whether nobody is connected: no live socket watches it and no audio
    /// stream speaks to it.
    pub fn is_unwatched(&self) -> bool {
        self.events.receiver_count() == 0 && self.teachers.connections.load(Ordering::SeqCst) == 0
    }

    /// Counts a teacher's connection until the guard is dropped. While a trace
    /// runs with a teacher connected, losing the last connection halts the
    /// robot at once and ends the trace after [`TEACHER_LOST_GRACE`] unless a
    /// teacher is back.
    pub fn teacher_connected(&self) -> TeacherConnection {
        self.teachers.connections.fetch_add(1, Ordering::SeqCst);
        self.teachers.changed.notify_one();
        TeacherConnection {
            teachers: self.teachers.clone(),
        }
    }
}

/// Everything a session task starts from: what its core owns, and the
/// store's writer, which belongs to the shell.
pub struct SessionSetup {
    /// The session's world, learner and what else the core starts from.
    pub core: CoreSetup,
    /// The store's writer.
    pub writer: WriterHandle,
}

/// Starts a session's task and returns its handle.
pub fn spawn_session(setup: SessionSetup) -> SessionHandle {
    let (commands, mailbox) = mpsc::channel(64);
    let (events, _) = broadcast::channel(BROADCAST_CAPACITY);
    let teachers = Arc::new(TeacherPresence::default());
    let SessionSetup { core, writer } = setup;
    let core = SessionCore::new(core);
    let task = SessionTask::new(core, writer, events.clone(), teachers.clone());
    tokio::spawn(task.run(mailbox));
    SessionHandle {
        commands,
        events,
        teachers,
        last_used: Arc::new(std::sync::Mutex::new(Instant::now())),
    }
}

/// Sends to every watcher. No watcher is not an error; a lagging watcher is
/// dropped by its own reader.
fn broadcast_to(events: &broadcast::Sender<Arc<ServerMessage>>, message: ServerMessage) {
    let _ = events.send(Arc::new(message));
}
