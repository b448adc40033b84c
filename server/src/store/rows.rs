//! Rows: the plain structs the store reads and writes, one per table.
//!
//! They hold no core types. The service converts between them and the
//! learner's types by hand, so either side can change without the other.

/// One teaching session, as created.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionRow {
    /// Primary key, chosen by the service.
    pub id: String,
    /// SHA-256 of the session's access token, hex.
    pub token_sha256: String,
    /// Name of the world the robot lives in.
    pub world: String,
    /// Language the teacher speaks.
    pub language: String,
    /// Learner and episode parameters, opaque JSON text.
    pub params_json: String,
    /// Readings per laser scan, the length of every prototype.
    pub n_beams: i64,
    /// When the session was created, RFC 3339, supplied by the caller.
    pub created_at: String,
}

/// What is known of an episode when it starts.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeStartRow {
    /// The session the episode belongs to.
    pub session_id: String,
    /// 1-based number of the episode within its session.
    pub number: i64,
    /// Trace, learning or evaluation, as the service names it.
    pub mode: String,
    /// Simulation speed relative to real time.
    pub speed: f64,
    /// Step limit of the episode.
    pub max_steps: i64,
    /// When the episode started, RFC 3339.
    pub started_at: String,
}

/// The summary of an episode that ended.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeEndRow {
    /// The session the episode belongs to.
    pub session_id: String,
    /// 1-based number of the episode within its session.
    pub number: i64,
    /// Steps taken.
    pub steps: i64,
    /// Sum of all rewards, the environment's and the teacher's.
    pub total_reward: f64,
    /// Sum of the teacher's rewards alone.
    pub user_reward: f64,
    /// Whether the robot reached the goal.
    pub reached_goal: bool,
    /// Whether the robot hit a wall.
    pub collided: bool,
    /// Why the episode ended, as the service names it.
    pub end_reason: String,
    /// Simulated time the episode took, in seconds.
    pub sim_seconds: f64,
    /// Distance the robot drove, in metres.
    pub path_length_m: f64,
    /// How many times the teacher spoke during the episode.
    pub feedback_events: i64,
    /// States created during the episode.
    pub states_created: i64,
    /// When the episode ended, RFC 3339.
    pub ended_at: String,
}

/// Where an episode is in its life.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EpisodeStatus {
    /// Started and not yet ended.
    Running,
    /// Ended, with a summary.
    Ended,
    /// Left running by a process that stopped; it will never end.
    Interrupted,
}

impl EpisodeStatus {
    /// The text stored in the `status` column.
    pub fn as_str(self) -> &'static str {
        match self {
            EpisodeStatus::Running => "running",
            EpisodeStatus::Ended => "ended",
            EpisodeStatus::Interrupted => "interrupted",
        }
    }

    /// The status stored as `text`, if it is one.
    pub fn from_text(text: &str) -> Option<EpisodeStatus> {
        match text {
            "running" => Some(EpisodeStatus::Running),
            "ended" => Some(EpisodeStatus::Ended),
            "interrupted" => Some(EpisodeStatus::Interrupted),
            _ => None,
        }
    }
}

/// An episode as stored: its start, its status and, once ended, its summary.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeRow {
    /// What was known when it started.
    pub start: EpisodeStartRow,
    /// Where it is in its life.
    pub status: EpisodeStatus,
    /// The summary; `Some` exactly when the status is `Ended`.
    pub end: Option<EpisodeEndRow>,
}

/// One control step of an episode.
#[derive(Clone, Debug, PartialEq)]
pub struct StepRow {
    /// The session the step belongs to.
    pub session_id: String,
    /// The episode the step belongs to.
    pub episode_number: i64,
    /// 0-based index of the step within its episode.
    pub step_idx: i64,
    /// Robot position, x, in metres.
    pub x_m: f64,
    /// Robot position, y, in metres.
    pub y_m: f64,
    /// Robot heading, in radians.
    pub heading_rad: f64,
    /// The state the scan matched, if the learner had one.
    pub state_id: Option<i64>,
    /// Whether the scan created that state.
    pub state_is_new: bool,
    /// The best action, if any.
    pub first_action: Option<String>,
    /// Its weight in the blend.
    pub first_weight: Option<f64>,
    /// The second-best action, if any.
    pub second_action: Option<String>,
    /// Its weight in the blend.
    pub second_weight: Option<f64>,
    /// Commanded linear velocity, in metres per second.
    pub linear_m_s: f64,
    /// Commanded angular velocity, in radians per second.
    pub angular_rad_s: f64,
    /// Reward of the step, the environment's and the teacher's.
    pub reward: f64,
    /// The teacher's part of the reward.
    pub user_reward: f64,
}

/// One state of a session's learner: its scans and its Q-values.
#[derive(Clone, Debug, PartialEq)]
pub struct StateRow {
    /// The session the state belongs to.
    pub session_id: String,
    /// 0-based index of the state in the learner's table.
    pub state_id: i64,
    /// The scan that created the state.
    pub prototype: Vec<f32>,
    /// Per-beam running mean, for representations that keep one.
    pub mean: Option<Vec<f32>>,
    /// Per-beam sum of squared deviations, for representations that keep one.
    pub sq_dev: Option<Vec<f32>>,
    /// Scans merged into the state.
    pub count: i64,
    /// Q-values, in the order forward, backward, left, right.
    pub q: [f64; 4],
    /// The episode during which the state was created.
    pub created_in_episode: i64,
}

/// What an episode's end changes in its session's state table: the table's
/// length after it, and the rows that are new or changed since the last end
/// that committed. Unchanged rows are not sent, so an episode that touched a
/// few states of a large table writes a few rows (the writer's queue is the
/// one instance's ceiling: docs/performance.md).
#[derive(Clone, Debug, PartialEq)]
pub struct StateTableChange {
    /// How many states the session has after the end: ids `0..n_states`.
    /// Stored states with an id from `n_states` on are deleted.
    pub n_states: i64,
    /// The new and changed states, in increasing id order, each below
    /// `n_states`. Every id the table lacked must be among them.
    pub changed: Vec<StateRow>,
}

impl StateTableChange {
    /// The whole table, every row sent: what a first end, or one after a
    /// failed end, writes.
    pub fn whole(states: Vec<StateRow>) -> StateTableChange {
        StateTableChange {
            n_states: i64::try_from(states.len()).unwrap_or(i64::MAX),
            changed: states,
        }
    }
}

/// A row of a session's log that the writer batches with others into one
/// transaction: a step, or something the teacher said.
#[derive(Clone, Debug, PartialEq)]
pub enum LogRow {
    /// A control step.
    Step(StepRow),
    /// An utterance.
    Utterance(UtteranceRow),
}

impl LogRow {
    /// The session the row belongs to.
    pub fn session_id(&self) -> &str {
        match self {
            LogRow::Step(row) => &row.session_id,
            LogRow::Utterance(row) => &row.session_id,
        }
    }
}

/// One thing the teacher said, typed or spoken.
#[derive(Clone, Debug, PartialEq)]
pub struct UtteranceRow {
    /// The session it was said in.
    pub session_id: String,
    /// The episode it was said in, if one was running.
    pub episode_number: Option<i64>,
    /// The step it was said at, if an episode was running.
    pub step_idx: Option<i64>,
    /// The words as heard or typed.
    pub text: String,
    /// Where it came from: `"rest"`, `"ws"` or `"speech"`.
    pub source: String,
    /// What the interpreter made of it, as the service names it.
    pub kind: String,
    /// The interpreted words, opaque JSON text.
    pub words_json: String,
    /// The action it commanded, if any.
    pub action: Option<String>,
    /// The reward it gave, if any.
    pub reward: Option<f64>,
    /// When it was said, RFC 3339.
    pub created_at: String,
}

/// A world a person uploaded, as it was uploaded: the service rebuilds its
/// walls from it at every start.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldRow {
    /// Primary key: the name sessions use.
    pub name: String,
    /// SHA-256 (hex) of everything that makes the world but its name.
    pub content_sha256: String,
    /// One line on the task (may be empty).
    pub description: String,
    /// What the world is made of.
    pub source: WorldSourceRow,
    /// When it was uploaded, RFC 3339.
    pub created_at: String,
}

/// The two kinds of upload.
#[derive(Clone, Debug, PartialEq)]
pub enum WorldSourceRow {
    /// A floorplan PNG with its size, start and goal.
    Floorplan {
        /// The PNG's bytes.
        png: Vec<u8>,
        /// Width and height, metres.
        size_m: [f64; 2],
        /// Start x, y (metres) and heading (degrees).
        start: [f64; 3],
        /// Goal x, y and radius, metres.
        goal: [f64; 3],
    },
    /// A world file's TOML text (segments; no bitmap file).
    Toml(String),
}

/// What storing an uploaded world did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WorldInsert {
    /// The world is new and now stored.
    Inserted,
    /// A world of that name and the same content was stored already.
    AlreadyStored,
    /// Another world holds the name; nothing was stored.
    NameTaken,
}

/// What deleting an uploaded world did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WorldDelete {
    /// It is gone.
    Deleted,
    /// No uploaded world has that name.
    NotFound,
    /// This many sessions use it; nothing was deleted.
    InUse(i64),
}
