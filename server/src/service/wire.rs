//! The JSON of the REST API and the WebSocket, separate from the core types
//! and converted by hand, so the core can change without breaking clients.
//!
//! The client's messages serialize as well as parse, so that the fuzz target
//! (`crate::fuzz_entry::json_messages`) can hold every accepted message to a
//! round trip, and programs in Rust can build them.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use utoipa::ToSchema;

/// `POST /api/sessions`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateSessionRequest {
    /// A built-in world: t1, t2, t3 or t4.
    pub world: String,
    /// The teacher's language: `es` (default) or `en`.
    #[serde(default)]
    pub language: Option<String>,
    /// Optional learner parameters, e.g. `{"alpha": 0.3, "actions": "discrete"}`.
    #[serde(default)]
    #[schema(value_type = Option<Object>)]
    pub params: Option<Map<String, Value>>,
}

/// A session as created: the token is shown only here.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct SessionCreated {
    /// Session id.
    pub id: String,
    /// The secret for `Authorization: Bearer <token>`. Keep it: it is not shown again.
    pub token: String,
    /// A token that lets a WebSocket watch the session without speaking to it.
    pub watch_token: String,
    /// World name.
    pub world: String,
    /// Language.
    pub language: String,
    /// The parameters given.
    #[schema(value_type = Object)]
    pub params: Map<String, Value>,
    /// The speech engine for this language (`vosk`, `pocketsphinx`), or
    /// null: voice is unavailable and the session takes transcripts only.
    pub voice: Option<String>,
    /// RFC 3339 creation time.
    pub created_at: String,
}

/// `GET /api/sessions/{id}`.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct SessionStatus {
    /// Session id.
    pub id: String,
    /// World name.
    pub world: String,
    /// Language.
    pub language: String,
    /// `idle`, `trace`, `learn` or `evaluate`.
    pub phase: String,
    /// The running episode, if any.
    pub current_episode: Option<EpisodeSummary>,
    /// States stored.
    pub states: usize,
    /// Episodes started so far (the running one included).
    pub episodes: i64,
    /// The speech engine for this session's language, or null (transcripts only).
    pub voice: Option<String>,
    /// RFC 3339 creation time.
    pub created_at: String,
}

/// `POST /api/sessions/{id}/episodes`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct StartEpisodeRequest {
    /// `trace`, `learn` or `evaluate`.
    pub mode: String,
    /// Multiple of real time; 0 runs as fast as the CPU allows. Default 1.
    #[serde(default)]
    pub speed: Option<f64>,
    /// Step limit (0.25 s steps). Default by mode: `limits.default_max_steps`
    /// of `GET /api/server`.
    #[serde(default, deserialize_with = "whole_number")]
    pub max_steps: Option<i64>,
}

/// An optional integer written `7` or `7.0`: JSON Schema counts both as the
/// integer 7 (and the API document says `integer`), so the server must take
/// both; `7.5`, or a number past `i64`, is refused as before.
fn whole_number<'de, D>(deserializer: D) -> Result<Option<i64>, D::Error>
where
    D: serde::Deserializer<'de>,
{
    use serde::de::Error;
    // 2^63: the first float past i64::MAX (i64::MAX itself rounds up to it).
    const PAST_I64: f64 = 9_223_372_036_854_775_808.0;
    let Some(number) = Option::<serde_json::Number>::deserialize(deserializer)? else {
        return Ok(None);
    };
    if let Some(whole) = number.as_i64() {
        return Ok(Some(whole));
    }
    match number.as_f64() {
        Some(float)
            if number.is_f64()
                && float.fract() == 0.0
                && (-PAST_I64..PAST_I64).contains(&float) =>
        {
            Ok(Some(float as i64))
        }
        _ => Err(D::Error::custom(format!(
            "invalid value: {number}, expected a whole number within i64"
        ))),
    }
}

/// One episode, running or ended.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct EpisodeSummary {
    /// 1-based number within the session.
    pub number: i64,
    /// `trace`, `learn` or `evaluate`.
    pub mode: String,
    /// `running`, `ended`, or `interrupted` (the server stopped during it).
    pub status: String,
    /// Speed it runs at.
    pub speed: f64,
    /// Its step limit.
    pub max_steps: i64,
    /// Steps taken.
    pub steps: i64,
    /// Sum of rewards, task and user.
    pub total_reward: f64,
    /// Sum of the teacher's rewards.
    pub user_reward: f64,
    /// Ended in the goal.
    pub reached_goal: bool,
    /// Ended by touching a wall.
    pub collided: bool,
    /// `reached_goal`, `collided`, `step_limit`, `stopped`, `teacher_lost` (the
    /// teacher's connection dropped during a trace; absent while running).
    pub end_reason: Option<String>,
    /// Simulated seconds.
    pub sim_seconds: f64,
    /// Distance driven, metres.
    pub path_length_m: f64,
    /// Teaching events applied.
    pub feedback_events: i64,
    /// States created during it.
    pub states_created: i64,
    /// RFC 3339 start time.
    pub started_at: String,
    /// RFC 3339 end time.
    pub ended_at: Option<String>,
}

/// One weighted component of an action.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct ComponentWire {
    /// `forward`, `backward`, `left` or `right`.
    pub action: String,
    /// Its weight in the blend (1 for a single action).
    pub weight: f64,
}

/// One logged step.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct StepWire {
    /// Step number within the episode, from 0.
    pub step_idx: i64,
    /// Pose after the step: x, metres.
    pub x_m: f64,
    /// Pose after the step: y, metres.
    pub y_m: f64,
    /// Pose after the step: heading, radians.
    pub heading_rad: f64,
    /// Matched state (absent: none).
    pub state_id: Option<i64>,
    /// The state was created by this step's scan.
    pub state_is_new: bool,
    /// The one or two component actions and their weights.
    pub components: Vec<ComponentWire>,
    /// Linear velocity sent, m/s.
    pub linear_m_s: f64,
    /// Angular velocity sent, rad/s.
    pub angular_rad_s: f64,
    /// Task reward R_RL.
    pub reward: f64,
    /// The teacher's reward R_U on this step.
    pub user_reward: f64,
}

/// Q-values of one state.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct QValuesWire {
    /// Q(s, forward).
    pub forward: f64,
    /// Q(s, backward).
    pub backward: f64,
    /// Q(s, left).
    pub left: f64,
    /// Q(s, right).
    pub right: f64,
}

/// One stored state.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct StateWire {
    /// State id.
    pub id: i64,
    /// The prototype laser scan, metres, beam 0 on the right.
    pub prototype: Vec<f32>,
    /// Its Q-values.
    pub q: QValuesWire,
}

/// `GET /api/sessions/{id}/policy`.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct PolicyWire {
    /// Every state, by id.
    pub states: Vec<StateWire>,
}

/// `POST /api/sessions/{id}/utterances`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UtteranceRequest {
    /// What the teacher said, as text.
    pub text: String,
}

/// The kinds an utterance can be understood as, for the OpenAPI document:
/// on the wire [`InterpretationWire::kind`] is their name as a string, the
/// interpreter's `InterpretationKind::name`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum InterpretationKindWire {
    /// A command (an action or stop), perhaps with a qualifier.
    Command,
    /// A qualifier alone.
    Qualifier,
    /// "forget that": the last teaching event is undone (`applied` says
    /// whether there was one), and a command said after it applies.
    Forget,
    /// No word of interest.
    Unknown,
    /// Words of interest heard with too little confidence: nothing applied,
    /// see `guess`.
    Uncertain,
}

/// How an utterance was understood and what it did.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct InterpretationWire {
    /// The text as received.
    pub text: String,
    /// `command`, `qualifier`, `forget` ("forget that": the last teaching
    /// event undone, then any command said after it), `unknown`, or
    /// `uncertain` (words of interest heard with too little confidence:
    /// nothing applied, see `guess`).
    #[schema(value_type = InterpretationKindWire)]
    pub kind: String,
    /// The words of interest found.
    pub words: Vec<String>,
    /// The user reward R_U, for a qualifier.
    pub reward: Option<f64>,
    /// `forward`, `backward`, `left`, `right` or `stop`, for a command.
    pub action: Option<String>,
    /// The qualifier's name, if any.
    pub qualifier: Option<String>,
    /// Whether it changed the running episode (for `forget`: whether there
    /// was something to undo, or a command after it).
    pub applied: bool,
    /// The episode it was applied to.
    pub episode: Option<i64>,
    /// For an `uncertain` utterance only: what it would have meant.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub guess: Option<GuessWire>,
}

/// What an uncertain utterance would have meant, had the recognizer been sure.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct GuessWire {
    /// `command`, `qualifier` or `forget`.
    pub kind: String,
    /// The command it would have been.
    pub action: Option<String>,
    /// The qualifier it would have been.
    pub qualifier: Option<String>,
    /// The lowest confidence among its words of interest, in [0, 1].
    pub confidence: f64,
}

/// A language's vocabulary, grouped by meaning.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct VocabularyWire {
    /// Language code.
    pub language: String,
    /// One entry per meaning, in the file's order.
    pub entries: Vec<VocabularyEntryWire>,
}

/// The phrases of one meaning.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct VocabularyEntryWire {
    /// `forward` ... `stop`, `excellent` ... `goal`, or `forget`.
    pub meaning: String,
    /// Its phrases, the first the most common.
    pub phrases: Vec<String>,
    /// R_U, for a qualifier.
    pub reward: Option<f64>,
}

/// A world sessions may use, for drawing.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct WorldWire {
    /// Name.
    pub name: String,
    /// Where it came from: `builtin` (t1-t4), `folder` (`--world-dir`) or
    /// `uploaded` (`POST /api/worlds`; only these can be deleted).
    pub origin: String,
    /// The step limit of its episodes when a request gives none: longer
    /// for a world whose route is longer than the built-in ones.
    pub default_max_steps: DefaultMaxStepsWire,
    /// One line on the task (empty when its world file gives none).
    pub description: String,
    /// Wall segments `[x1, y1, x2, y2]`, metres.
    pub walls: Vec<[f32; 4]>,
    /// Start pose `[x m, y m, heading degrees]`.
    pub start: [f32; 3],
    /// Goal centre `[x, y]`, metres.
    pub goal_center: [f32; 2],
    /// Goal radius, metres.
    pub goal_radius_m: f32,
    /// Lower-left corner of the walls' bounding box.
    pub bounds_min: [f32; 2],
    /// Upper-right corner of the walls' bounding box.
    pub bounds_max: [f32; 2],
}

/// `GET /api/server`: what a client needs to know of this server before it
/// makes a session, so that nothing of it is written into a client twice.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct ServerWire {
    /// Every language sessions may use, with whether it has voice here.
    pub languages: Vec<LanguageWire>,
    /// The simulated robot every session drives.
    pub robot: RobotWire,
    /// The limits of requests.
    pub limits: LimitsWire,
    /// Whether creating a session needs the admin key (header `X-Admin-Key`).
    pub admin_key_required: bool,
}

/// The database, as `GET /healthz` sees it.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct DatabaseHealth {
    /// `sqlite` or `postgres`.
    #[schema(example = "sqlite")]
    pub backend: String,
    /// Whether it answered a trivial statement just now (within 2 s).
    pub reachable: bool,
    /// Why writes are held in memory and retried (`disk_full`, `read_only`,
    /// `io_error`, `unreachable`), or null while they succeed.
    pub storage_fault: Option<String>,
}

/// One language a session may use.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct LanguageWire {
    /// Its code, as `language` of `POST /api/sessions` takes it.
    pub code: String,
    /// Its name in itself ("Español").
    pub name: String,
    /// The speech engine that hears it on this server, or null: its
    /// sessions then take transcripts and buttons only.
    pub voice: Option<String>,
}

/// The simulated robot's body and laser.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct RobotWire {
    /// Footprint length along the heading, metres.
    pub length_m: f32,
    /// Footprint width across the heading, metres.
    pub width_m: f32,
    /// Readings per laser scan.
    pub laser_beams: usize,
    /// The laser's field of view, degrees, centred on the heading; beam 0
    /// on the right.
    pub laser_field_of_view_deg: f32,
    /// The laser's longest reading, metres.
    pub laser_max_range_m: f32,
    /// Simulated seconds per step.
    pub step_s: f32,
}

/// The limits of requests, and the step limit each episode mode gets when
/// a request gives none.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct LimitsWire {
    /// Largest `max_steps` of `POST /api/sessions/{id}/episodes`.
    pub max_episode_steps: i64,
    /// The step limit of an episode whose request gives none, by mode.
    pub default_max_steps: DefaultMaxStepsWire,
    /// Fastest `speed` (a multiple of real time; 0 is as fast as possible).
    pub max_speed: f64,
    /// Longest transcript, in characters.
    pub max_utterance_chars: usize,
}

/// The step limit of an episode whose request gives none.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct DefaultMaxStepsWire {
    /// A trace, driven at a person's pace.
    pub trace: i64,
    /// A learning episode.
    pub learn: i64,
    /// An evaluation.
    pub evaluate: i64,
}

/// `GET /healthz`.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct Health {
    /// Always `ok` when the server answers.
    pub status: String,
    /// Whether creating a session needs the admin key (header `X-Admin-Key`).
    pub admin_key_required: bool,
    /// The database this instance stores in.
    pub database: DatabaseHealth,
}

/// A message from a WebSocket client.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMessage {
    /// A transcript of what the teacher said.
    Transcript {
        /// The text.
        text: String,
    },
    /// An action command: forward, backward, left, right or stop.
    Command {
        /// The action.
        action: String,
    },
    /// A qualifier word in the session's language ("bien", "good").
    Qualifier {
        /// The word.
        word: String,
    },
    /// Laser readings in step messages: every n-th (0: none).
    Subscribe {
        /// Keep every n-th reading.
        laser_every: usize,
    },
}

/// A step as streamed live.
#[derive(Clone, Debug, Serialize)]
pub struct LiveStep {
    /// Episode number.
    pub episode: i64,
    /// The step.
    #[serde(flatten)]
    pub step: StepWire,
    /// Laser readings, every `laser_every`-th (empty when not requested).
    pub laser: Vec<f32>,
    /// Which readings `laser` keeps.
    pub laser_every: usize,
    /// When the server took the step, milliseconds since the Unix epoch (so
    /// a client on the same clock can tell how late the message reached it).
    pub taken_at_unix_ms: f64,
}

/// A message from the server on the WebSocket.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMessage {
    /// Sent once on connecting.
    Hello {
        /// The session.
        session: SessionStatus,
        /// Whether this socket may send (it holds the token).
        can_send: bool,
    },
    /// One control step.
    Step(LiveStep),
    /// A state was created.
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
    /// An episode started.
    EpisodeStarted(EpisodeSummary),
    /// An episode ended (its summary is committed to the database).
    EpisodeEnded(EpisodeSummary),
    /// A client message was refused; the socket stays open.
    Error {
        /// Machine-readable code.
        code: String,
        /// What was wrong.
        message: String,
    },
}

/// `POST /api/worlds`: a floorplan PNG with its size, start and goal, or a
/// world file's TOML text (`world_toml`, alone).
#[derive(Clone, Debug, Default, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UploadWorldRequest {
    /// The name sessions will use: 1 to 40 of a-z, 0-9, '-', '_', starting
    /// with a letter or digit.
    #[serde(default)]
    pub name: Option<String>,
    /// One line on the task.
    #[serde(default)]
    pub description: Option<String>,
    /// The floorplan, a PNG in base64: dark pixels are walls.
    #[serde(default)]
    pub floorplan_png_base64: Option<String>,
    /// Width and height the image covers, metres (1 to 150 each).
    #[serde(default)]
    pub size_m: Option<[f32; 2]>,
    /// Where each episode starts; origin at the image's centre, y up.
    #[serde(default)]
    pub start: Option<StartWire>,
    /// Where the robot must go.
    #[serde(default)]
    pub goal: Option<GoalWire>,
    /// Instead of the floorplan: a world file's text (walls as segments; its
    /// `name` key names the world).
    #[serde(default)]
    pub world_toml: Option<String>,
}

/// `POST /api/worlds/preview`: a floorplan with an optional start and goal.
#[derive(Clone, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PreviewWorldRequest {
    /// The floorplan, a PNG in base64.
    pub floorplan_png_base64: String,
    /// Width and height the image covers, metres.
    pub size_m: [f32; 2],
    /// A start to check and scan from.
    #[serde(default)]
    pub start: Option<StartWire>,
    /// A goal to plan to.
    #[serde(default)]
    pub goal: Option<GoalWire>,
}

/// A start pose on a floorplan.
#[derive(Clone, Copy, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct StartWire {
    /// Metres right of the image's centre.
    pub x: f32,
    /// Metres above the image's centre.
    pub y: f32,
    /// Degrees counter-clockwise from +x.
    pub heading_deg: f32,
}

/// A goal region on a floorplan.
#[derive(Clone, Copy, Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct GoalWire {
    /// Metres right of the image's centre.
    pub x: f32,
    /// Metres above the image's centre.
    pub y: f32,
    /// Radius, metres.
    pub radius_m: f32,
}

/// What a floorplan would be: its walls, the first reason an upload of this
/// placement would be refused, the laser scan at the start and the route.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct WorldPreviewWire {
    /// Wall segments `[x1, y1, x2, y2]`, metres.
    pub walls: Vec<[f32; 4]>,
    /// Lower-left corner of the walls' bounding box.
    pub bounds_min: [f32; 2],
    /// Upper-right corner of the walls' bounding box.
    pub bounds_max: [f32; 2],
    /// Why `POST /api/worlds` would refuse this placement (its code and
    /// message), or null when it would take it (a name aside).
    pub problem: Option<crate::service::error::ErrorDetail>,
    /// The noise-free laser scan at the start, when the start is inside.
    pub laser: Option<LaserPreviewWire>,
    /// The simulated teacher's route from start to goal, `[x, y]` corners,
    /// when the goal is reachable.
    pub route: Option<Vec<[f32; 2]>>,
    /// The route's length, metres.
    pub route_length_m: Option<f32>,
}

/// A laser scan at a pose.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct LaserPreviewWire {
    /// One range per beam, metres: beam 0 to the robot's right, the last to
    /// its left, evenly over the field of view.
    pub ranges_m: Vec<f32>,
    /// Field of view, degrees, centred on the heading.
    pub field_of_view_deg: f32,
    /// Longest range.
    pub max_range_m: f32,
    /// How far ahead of the robot's centre the laser sits, metres.
    pub mount_offset_m: f32,
}
