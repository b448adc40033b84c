//! One teaching session: a tokio task that owns the session's world, robot
//! and learner. Requests reach it over an `mpsc` channel; what the robot does
//! goes out on a `broadcast` channel that never waits for a slow listener.
//!
//! Invariant: only this task touches the session's learner and episode, so
//! no lock guards them. Every step row, episode and state reaches the store
//! through the batching writer, in order; an episode's end is announced only
//! after it has committed.
//!
//! While the writer waits out a storage fault (a full disk, a read-only
//! file), the task ends its running episode at once (`storage_unavailable`),
//! and refuses new episodes and teaching with a 503 naming the cause, so
//! what waits in memory to be stored stays small; the ended episode is
//! stored, and announced, once the storage is back.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tokio::sync::{broadcast, mpsc, oneshot, watch, Notify};
use tokio::time::Instant;

use crate::episode::{
    apply_teaching, finish_episode, halt_robot, start_episode, step_episode, Episode, EpisodeEnd,
    EpisodeMode, EpisodeParams,
};
use crate::experiment::run::fnv1a;
use crate::interpret::{
    interpret, interpret_heard, CommandWord, HeardWord, Interpretation, InterpretationKind, Phase,
    Vocabulary,
};
use crate::learn::{Action, FeedbackTiming, Learner, TeachingEvent};
use crate::service::clock::{now_rfc3339, unix_ms_now};
use crate::service::convert::{end_reason_name, state_rows, state_wires, step_row, step_wire};
use crate::service::error::ApiError;
use crate::service::metrics::Metrics;
use crate::service::params::SessionParams;
use crate::service::wire::{
    EpisodeSummary, GuessWire, InterpretationWire, LiveStep, PolicyWire, ServerMessage,
    SessionStatus,
};
use crate::sim::World;
use crate::store::{
    EpisodeEndRow, EpisodeStartRow, SessionRow, StepRow, StorageFault, UtteranceRow, WriteCommand,
    WriterHandle,
};

/// The end reason of an episode the session ended because the database
/// stopped taking writes.
pub const STORAGE_UNAVAILABLE_END: &str = "storage_unavailable";

/// Steps run back to back at speed 0 before the task looks at its mailbox again.
const FAST_BURST_STEPS: u32 = 256;
/// At speed 0 the live view gets a step at most this often (a person cannot
/// watch 60,000 steps a second, and a socket cannot carry them).
const FAST_LIVE_INTERVAL: Duration = Duration::from_millis(50);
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

/// Seconds from the onset of a short spoken word to its arrival, in the
/// frame of the learner's delay distribution (median 0.9 s from the moment
/// judged to the word's arrival): about 0.3 s to say "bad" or "left". A
/// spoken word is placed by its onset plus this, so the recognizer's own
/// latency (endpointing, decoding) does not make it later.
const SPOKEN_WORD_S: f64 = 0.3;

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

/// Everything a session task starts from.
pub struct SessionSetup {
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
    /// The store's writer.
    pub writer: WriterHandle,
    /// The server's counters.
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

struct SessionTask {
    row: SessionRow,
    world: Arc<World>,
    params: SessionParams,
    vocabulary: Arc<Vocabulary>,
    learner: Learner,
    state_created_in: Vec<i64>,
    episodes_started: i64,
    writer: WriterHandle,
    metrics: Arc<Metrics>,
    voice: Option<String>,
    rng: ChaCha8Rng,
    events: broadcast::Sender<Arc<ServerMessage>>,
    teachers: Arc<TeacherPresence>,
    running: Option<RunningEpisode>,
    /// The storage fault the watchers were last told of, so each is told once.
    announced_fault: Option<StorageFault>,
}

/// Starts a session's task and returns its handle.
pub fn spawn_session(setup: SessionSetup) -> SessionHandle {
    let (commands, mailbox) = mpsc::channel(64);
    let (events, _) = broadcast::channel(BROADCAST_CAPACITY);
    let teachers = Arc::new(TeacherPresence::default());
    // Each restart continues with fresh randomness that still depends only on
    // the seed, the session and how far it had come.
    let rng_seed = setup.params.seed
        ^ fnv1a(&setup.row.id)
        ^ (setup.episodes_started as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let task = SessionTask {
        row: setup.row,
        world: setup.world,
        params: setup.params,
        vocabulary: setup.vocabulary,
        learner: setup.learner,
        state_created_in: setup.state_created_in,
        episodes_started: setup.episodes_started,
        writer: setup.writer,
        metrics: setup.metrics,
        voice: setup.voice,
        rng: ChaCha8Rng::seed_from_u64(rng_seed),
        events: events.clone(),
        teachers: teachers.clone(),
        running: None,
        announced_fault: None,
    };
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

/// When a word was heard, seconds on the episode's clock `now_s`: now, or for
/// a spoken word its onset `onset_ago_s` wall seconds ago (the episode's clock
/// runs `speed` times the wall's; 0 is as fast as it can, where the word is
/// placed now) plus [`SPOKEN_WORD_S`], never later than now.
fn heard_at_on_episode_clock(now_s: f64, speed: f64, onset_ago_s: Option<f64>) -> f64 {
    match onset_ago_s {
        Some(ago_s) if speed > 0.0 => (now_s - ago_s * speed + SPOKEN_WORD_S * speed).min(now_s),
        _ => now_s,
    }
}

fn kind_name(kind: &InterpretationKind) -> &'static str {
    match kind {
        InterpretationKind::Command => "command",
        InterpretationKind::Qualifier => "qualifier",
        InterpretationKind::Forget => "forget",
        InterpretationKind::Unknown => "unknown",
        InterpretationKind::Uncertain => "uncertain",
    }
}

impl SessionTask {
    async fn run(mut self, mut mailbox: mpsc::Receiver<SessionCommand>) {
        let teachers = self.teachers.clone();
        let mut storage = self.writer.storage_fault_changes();
        let mut writer_running = true;
        loop {
            let next_step_at = self
                .running
                .as_ref()
                .filter(|running| !running.waiting_for_first_command)
                .map(|running| running.next_step_at);
            let teacher_lost_deadline = self
                .running
                .as_ref()
                .and_then(|running| running.teacher_lost_deadline);
            tokio::select! {
                command = mailbox.recv() => match command {
                    Some(command) => self.handle(command).await,
                    None => break,
                },
                _ = teachers.changed.notified() => self.teacher_presence_changed(),
                changed = storage.changed(), if writer_running => match changed {
                    Ok(()) => {
                        let fault = *storage.borrow_and_update();
                        match fault {
                            Some(fault) => self.storage_failed(fault).await,
                            None => self.announced_fault = None,
                        }
                    }
                    Err(_) => writer_running = false,
                },
                _ = tokio::time::sleep_until(teacher_lost_deadline.unwrap_or_else(Instant::now)),
                    if teacher_lost_deadline.is_some() => self.teacher_lost().await,
                _ = tokio::time::sleep_until(next_step_at.unwrap_or_else(Instant::now)),
                    if next_step_at.is_some() => self.advance().await,
            }
        }
        // Every handle is gone (the server is stopping): what has been
        // written stays; a running episode is marked interrupted at the next start.
        if let Some(running) = self.running.take() {
            if let Some(row) = running.pending_row {
                let _ = self.writer.send(WriteCommand::Step(row)).await;
            }
        }
    }

    /// The watchdog: during a trace that had a teacher, losing the last
    /// connection halts the robot now and sets a deadline; a teacher back in
    /// time clears it (the robot waits for the next command).
    fn teacher_presence_changed(&mut self) {
        let connected = self.teachers.connections.load(Ordering::SeqCst) > 0;
        let Some(running) = self.running.as_mut() else {
            return;
        };
        if running.episode.params.mode != EpisodeMode::Trace {
            return;
        }
        if connected {
            running.teacher_seen = true;
            running.teacher_lost_deadline = None;
        } else if running.teacher_seen && running.teacher_lost_deadline.is_none() {
            halt_robot(&mut running.episode);
            running.waiting_for_first_command = true;
            running.teacher_lost_deadline = Some(Instant::now() + TEACHER_LOST_GRACE);
            tracing::warn!(session = %self.row.id, "teacher connection lost during a trace: robot halted");
        }
    }

    /// The writer cannot store: say so to every watcher and end the running
    /// episode now, so that no more steps pile up in memory. The episode is
    /// kept by the writer and stored once the storage is back.
    async fn storage_failed(&mut self, fault: StorageFault) {
        let running = self.running.as_ref().map(|running| running.number);
        let message = match running {
            Some(number) => format!(
                "{}: episode {number} was ended and is kept in memory until it can be stored; \
                 no new episode can start until then",
                fault.describe()
            ),
            None => format!(
                "{}: no new episode can start until it can be stored again",
                fault.describe()
            ),
        };
        if self.announced_fault != Some(fault) || running.is_some() {
            self.announced_fault = Some(fault);
            self.broadcast(ServerMessage::Error {
                code: "storage_unavailable".into(),
                message,
            });
        }
        if running.is_some() {
            tracing::warn!(
                session = %self.row.id,
                cause = fault.name(),
                "storage unavailable: running episode ended",
            );
            if let Err(error) = self
                .end_episode_because(Some(STORAGE_UNAVAILABLE_END))
                .await
            {
                tracing::warn!(%error, session = %self.row.id, "episode end waits for the storage");
            }
        }
    }

    /// Refuses work that would have to be stored while the writer waits out
    /// a storage fault.
    fn refuse_while_storage_fails(&self) -> Result<(), ApiError> {
        match self.writer.storage_fault() {
            Some(fault) => Err(ApiError::storage_unavailable(fault)),
            None => Ok(()),
        }
    }

    /// The grace period is over: end the trace if no teacher came back.
    async fn teacher_lost(&mut self) {
        let connected = self.teachers.connections.load(Ordering::SeqCst) > 0;
        let Some(running) = self.running.as_mut() else {
            return;
        };
        running.teacher_lost_deadline = None;
        if connected {
            return;
        }
        running.episode.ended = Some(EpisodeEnd::TeacherLost);
        tracing::warn!(session = %self.row.id, "teacher did not come back: trace ended");
        self.end_episode_logged().await;
    }

    fn phase(&self) -> Phase {
        phase_of(self.running.as_ref().map(|r| r.episode.params.mode))
    }

    fn broadcast(&self, message: ServerMessage) {
        broadcast_to(&self.events, message);
    }

    async fn handle(&mut self, command: SessionCommand) {
        match command {
            SessionCommand::Status(reply) => {
                let _ = reply.send(self.status());
            }
            SessionCommand::StartEpisode {
                mode,
                speed,
                max_steps,
                reply,
            } => {
                let _ = reply.send(self.start(mode, speed, max_steps).await);
            }
            SessionCommand::StopEpisode(reply) => {
                let result = match self.running.as_mut() {
                    None => Err(ApiError::Conflict("no episode is running".into())),
                    Some(running) => {
                        stop_now(&mut self.learner, &mut running.episode);
                        self.end_episode().await
                    }
                };
                let _ = reply.send(result);
            }
            SessionCommand::Utterance {
                text,
                source,
                heard,
                reply,
            } => {
                let interpretation = match &heard {
                    Some(heard) => interpret_heard(
                        &self.vocabulary,
                        &text,
                        &heard.words,
                        self.phase(),
                        heard.min_confidence,
                    ),
                    None => interpret(&self.vocabulary, &text, self.phase()),
                };
                let onset_ago_s = heard.as_ref().and_then(|heard| heard.onset_ago_s);
                let _ = reply.send(
                    self.apply_interpretation(text, interpretation, source, onset_ago_s)
                        .await,
                );
            }
            SessionCommand::Command {
                action,
                source,
                reply,
            } => {
                let phase = self.phase();
                let word = action.map_or("stop", Action::name).to_string();
                let event = match action {
                    Some(action) => TeachingEvent::Command {
                        action,
                        qualifier: None,
                    },
                    None => TeachingEvent::Stop,
                };
                let interpretation = Interpretation {
                    kind: InterpretationKind::Command,
                    words: vec![word.clone()],
                    action: Some(action.map_or(CommandWord::Stop, CommandWord::Action)),
                    qualifier: None,
                    reward: None,
                    events: if matches!(phase, Phase::Idle) {
                        Vec::new()
                    } else {
                        vec![event]
                    },
                    guess: None,
                };
                let _ = reply.send(
                    self.apply_interpretation(word, interpretation, source, None)
                        .await,
                );
            }
            SessionCommand::Qualifier {
                word,
                source,
                reply,
            } => {
                let interpretation = interpret(&self.vocabulary, &word, self.phase());
                let result = if interpretation.kind == InterpretationKind::Qualifier {
                    self.apply_interpretation(word, interpretation, source, None)
                        .await
                } else {
                    Err(ApiError::bad_request(
                        "not_a_qualifier",
                        format!(
                            "{word:?} is not a qualifier in language {:?}",
                            self.vocabulary.language()
                        ),
                    ))
                };
                let _ = reply.send(result);
            }
            SessionCommand::Policy(reply) => {
                let _ = reply.send(PolicyWire {
                    states: state_wires(&self.learner),
                });
            }
        }
    }

    fn status(&self) -> SessionStatus {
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
            reached_goal: episode.ended == Some(crate::episode::EpisodeEnd::ReachedGoal),
            collided: episode.ended == Some(crate::episode::EpisodeEnd::Collided),
            end_reason: episode.ended.map(|end| end_reason_name(end).to_string()),
            sim_seconds: f64::from(episode.step_idx) * f64::from(self.params.sim.control_step_s),
            path_length_m: f64::from(totals.path_length_m),
            feedback_events: i64::from(totals.feedback_events),
            states_created: i64::from(totals.states_created),
            started_at: running.started_at.clone(),
            ended_at: None,
        }
    }

    async fn start(
        &mut self,
        mode: EpisodeMode,
        speed: f64,
        max_steps: u32,
    ) -> Result<EpisodeSummary, ApiError> {
        if let Some(running) = &self.running {
            return Err(ApiError::Conflict(format!(
                "episode {} is still running; stop it first",
                running.number
            )));
        }
        // Refused before it starts: an episode that could not be stored
        // would only grow what waits in memory.
        self.refuse_while_storage_fails()?;
        let number = self.episodes_started + 1;
        let params = EpisodeParams {
            max_steps,
            max_hold_steps: self.params.max_hold_steps,
            ..EpisodeParams::for_mode(mode)
        };
        let episode = start_episode(&self.params.sim, params, self.world.start);
        let started_at = now_rfc3339();
        self.writer
            .send(WriteCommand::StartEpisode(EpisodeStartRow {
                session_id: self.row.id.clone(),
                number,
                mode: mode.name().to_string(),
                speed,
                max_steps: i64::from(max_steps),
                started_at: started_at.clone(),
            }))
            .await
            .map_err(|error| ApiError::Internal(format!("writer: {error}")))?;
        self.episodes_started = number;
        let running = RunningEpisode {
            number,
            speed,
            started_at,
            episode,
            pending_row: None,
            next_step_at: Instant::now(),
            waiting_for_first_command: mode == EpisodeMode::Trace,
            last_live_at: None,
            teacher_seen: mode == EpisodeMode::Trace
                && self.teachers.connections.load(Ordering::SeqCst) > 0,
            teacher_lost_deadline: None,
        };
        let summary = self.running_summary(&running);
        self.metrics.count_episode_start();
        self.running = Some(running);
        tracing::info!(session = %self.row.id, number, mode = mode.name(), speed, "episode started");
        self.broadcast(ServerMessage::EpisodeStarted(summary.clone()));
        Ok(summary)
    }

    /// Takes the steps that are due: one in real time, a burst at speed 0.
    async fn advance(&mut self) {
        let Some(speed) = self.running.as_ref().map(|r| r.speed) else {
            return;
        };
        let burst = if speed > 0.0 { 1 } else { FAST_BURST_STEPS };
        for _ in 0..burst {
            // Checked at every step, so a fast episode stops within one
            // step of the writer's first failure, not a burst later.
            if let Some(fault) = self.writer.storage_fault() {
                self.storage_failed(fault).await;
                return;
            }
            if !self.take_step().await {
                self.end_episode_logged().await;
                return;
            }
        }
        if let Some(running) = self.running.as_mut() {
            if speed > 0.0 {
                let period =
                    Duration::from_secs_f64(f64::from(self.params.sim.control_step_s) / speed);
                running.next_step_at += period;
                // After a stall (a slow disk, a busy machine) the robot does
                // not sprint to catch up; it carries on at its pace from now.
                let now = Instant::now();
                if running.next_step_at + 4 * period < now {
                    running.next_step_at = now + period;
                }
            } else {
                running.next_step_at = Instant::now();
            }
        }
    }

    /// One control step; false once the episode has ended.
    async fn take_step(&mut self) -> bool {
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
            if let Err(error) = self.writer.send(WriteCommand::Step(previous)).await {
                tracing::error!(%error, "step log writer is gone");
            }
        }
        for _ in states_before..self.learner.states.len() {
            self.state_created_in.push(running.number);
            self.metrics.count_state_created();
        }
        let ended = running.episode.ended.is_some();
        let now = Instant::now();
        let live_due = running.speed > 0.0
            || ended
            || running
                .last_live_at
                .is_none_or(|at| now.duration_since(at) >= FAST_LIVE_INTERVAL);
        if self.events.receiver_count() > 0 {
            if record.state_is_new {
                if let Some(state) = record.state {
                    broadcast_to(
                        &self.events,
                        ServerMessage::StateCreated {
                            episode: running.number,
                            step_idx: i64::from(record.step_idx),
                            state_id: state as i64,
                        },
                    );
                }
            }
            if live_due {
                running.last_live_at = Some(now);
                if let Some(row) = &running.pending_row {
                    let message = ServerMessage::Step(LiveStep {
                        episode: running.number,
                        step: step_wire(row),
                        laser: running.episode.readings().laser_m.clone(),
                        laser_every: 1,
                        taken_at_unix_ms: unix_ms_now(),
                    });
                    broadcast_to(&self.events, message);
                }
            }
        }
        !ended
    }

    async fn end_episode_logged(&mut self) {
        if let Err(error) = self.end_episode().await {
            tracing::error!(%error, session = %self.row.id, "could not end episode");
        }
    }

    /// Completes the running episode's update and commits it: its last
    /// steps, its summary and the whole state table in one transaction.
    async fn end_episode(&mut self) -> Result<EpisodeSummary, ApiError> {
        self.end_episode_because(None).await
    }

    /// `end_episode`, with `reason` as the stored end reason instead of the
    /// episode's own. If the storage fails before the end has committed, the
    /// answer is a 503 at once (the session must not hang on the disk): the
    /// writer keeps the end and stores it when it can, and only then is
    /// `episode_ended` broadcast.
    async fn end_episode_because(
        &mut self,
        reason: Option<&'static str>,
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
        let ended_at = now_rfc3339();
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
            self.writer
                .send(WriteCommand::Step(row))
                .await
                .map_err(|error| ApiError::Internal(format!("writer: {error}")))?;
        }
        let states = state_rows(&self.row.id, &self.learner, &self.state_created_in);
        let (done, mut committed) = oneshot::channel();
        self.writer
            .send(WriteCommand::FinishEpisode { end, states, done })
            .await
            .map_err(|error| ApiError::Internal(format!("writer: {error}")))?;
        let mut storage = self.writer.storage_fault_changes();
        let outcome = tokio::select! {
            biased;
            committed = &mut committed => Ok(committed),
            fault = storage_failing(&mut storage) => Err(fault),
        };
        let committed = match outcome {
            Ok(committed) => committed,
            Err(fault) => {
                self.announce_when_stored(committed, summary.clone());
                return Err(ApiError::StorageUnavailable(format!(
                    "{}: episode {} has ended and is kept in memory until it can be stored; \
                     its end is announced then",
                    fault.describe(),
                    running.number
                )));
            }
        };
        match committed {
            Ok(Ok(())) => {}
            Ok(Err(error)) => return Err(ApiError::Internal(format!("finish episode: {error}"))),
            Err(_) => return Err(ApiError::Internal("writer dropped an episode".into())),
        }
        tracing::info!(
            session = %self.row.id,
            number = running.number,
            steps = summary.steps,
            end = summary.end_reason.as_deref().unwrap_or(""),
            states = self.learner.states.len(),
            "episode ended"
        );
        self.broadcast(ServerMessage::EpisodeEnded(summary.clone()));
        Ok(summary)
    }

    /// Waits, off the session's task, for an episode's end that the storage
    /// held up, and announces it once it has committed.
    fn announce_when_stored(
        &self,
        committed: oneshot::Receiver<Result<(), crate::store::StoreError>>,
        summary: EpisodeSummary,
    ) {
        let events = self.events.clone();
        let session = self.row.id.clone();
        tokio::spawn(async move {
            match committed.await {
                Ok(Ok(())) => {
                    tracing::info!(
                        session = %session,
                        number = summary.number,
                        "episode stored once the storage was back"
                    );
                    broadcast_to(&events, ServerMessage::EpisodeEnded(summary));
                }
                Ok(Err(error)) => tracing::error!(
                    %error,
                    session = %session,
                    number = summary.number,
                    "could not store an episode's end"
                ),
                Err(_) => tracing::error!(
                    session = %session,
                    number = summary.number,
                    "the writer dropped an episode's end"
                ),
            }
        });
    }

    /// Applies an interpretation's events to the running episode, stores the
    /// utterance and tells the watchers.
    async fn apply_interpretation(
        &mut self,
        text: String,
        interpretation: Interpretation,
        source: UtteranceSource,
        onset_ago_s: Option<f64>,
    ) -> Result<InterpretationWire, ApiError> {
        // Nothing is applied that could not be stored with it.
        self.refuse_while_storage_fails()?;
        self.metrics.count_utterance(source);
        let mut applied = false;
        let mut ends_episode = false;
        let episode_number = self.running.as_ref().map(|r| r.number);
        let step_idx = self.running.as_ref().map(|r| i64::from(r.episode.step_idx));
        if let Some(running) = self.running.as_mut() {
            for event in &interpretation.events {
                // The credit rule places the moment a word is about from when
                // it was heard: a typed word or a button now, a spoken word
                // at its onset in the audio, mapped onto the episode's clock.
                let timing = FeedbackTiming::Heard {
                    heard_at_s: heard_at_on_episode_clock(
                        running.episode.clock_s(),
                        running.speed,
                        onset_ago_s,
                    ),
                };
                let outcome =
                    apply_teaching(&mut self.learner, &mut running.episode, event, timing);
                if let Some(row) = running.pending_row.as_mut() {
                    row.user_reward += outcome.reward_applied;
                }
                if outcome.action_applied.is_some() {
                    running.waiting_for_first_command = false;
                    // A command takes effect at once, not at the next tick.
                    running.next_step_at = running.next_step_at.min(Instant::now());
                }
                applied |= outcome.reward_applied != 0.0
                    || outcome.action_applied.is_some()
                    || outcome.ended_episode
                    || outcome.forgot;
                ends_episode |= outcome.ended_episode;
            }
        }
        let wire = InterpretationWire {
            text: text.clone(),
            kind: kind_name(&interpretation.kind).to_string(),
            words: interpretation.words.clone(),
            reward: interpretation.reward,
            action: interpretation.action.map(|word| word.name().to_string()),
            qualifier: interpretation.qualifier.map(|q| q.name().to_string()),
            applied,
            episode: episode_number,
            guess: interpretation.guess.as_ref().map(|guess| GuessWire {
                kind: kind_name(&guess.kind).to_string(),
                action: guess.action.map(|word| word.name().to_string()),
                qualifier: guess.qualifier.map(|q| q.name().to_string()),
                confidence: guess.confidence,
            }),
        };
        self.writer
            .send(WriteCommand::Utterance(UtteranceRow {
                session_id: self.row.id.clone(),
                episode_number,
                step_idx,
                text,
                source: source.name().to_string(),
                kind: wire.kind.clone(),
                words_json: serde_json::to_string(&wire.words).unwrap_or_else(|_| "[]".into()),
                action: wire.action.clone(),
                reward: wire.reward,
                created_at: now_rfc3339(),
            }))
            .await
            .map_err(|error| ApiError::Internal(format!("writer: {error}")))?;
        self.broadcast(ServerMessage::Interpretation(wire.clone()));
        if ends_episode {
            self.end_episode().await?;
        }
        Ok(wire)
    }
}

/// Resolves with the storage fault once the writer reports one (at once if
/// it already does); never, if the writer has stopped.
async fn storage_failing(storage: &mut watch::Receiver<Option<StorageFault>>) -> StorageFault {
    loop {
        if let Some(fault) = *storage.borrow_and_update() {
            return fault;
        }
        if storage.changed().await.is_err() {
            std::future::pending::<()>().await;
        }
    }
}
