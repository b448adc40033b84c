//! The REST handlers. Each checks the token, then asks the session's task or
//! reads the store; none touches a learner itself.

use std::sync::Arc;

use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::IntoResponse;

use crate::episode::EpisodeMode;
use crate::service::auth::bearer_token;
use crate::service::convert::{episode_summary, step_wire, world_wire};
use crate::service::error::{ApiError, ApiJson, ApiPath, ErrorBody};
use crate::service::registry::Registry;
use crate::service::session::{SessionCommand, SessionHandle, UtteranceSource};
use crate::service::wire::{
    CreateSessionRequest, DatabaseHealth, DefaultMaxStepsWire, EpisodeSummary, Health,
    InterpretationWire, LanguageWire, LimitsWire, PolicyWire, RobotWire, ServerWire,
    SessionCreated, SessionStatus, StartEpisodeRequest, StateWire, StepWire, UtteranceRequest,
    VocabularyEntryWire, VocabularyWire, WorldWire,
};
use crate::worlds::step_limits::{LEARN_STEPS, TRACE_STEPS};

/// Shared state of every handler.
pub type AppState = Arc<Registry>;

/// Longest episode a request may ask for: 100,000 steps of 0.25 s (almost 7 hours).
pub const MAX_EPISODE_STEPS: i64 = 100_000;
/// The modes an episode starts in, as requests name them.
pub const EPISODE_MODE_NAMES: [&str; 3] = ["trace", "learn", "evaluate"];
/// Fastest real-time multiple; beyond it, ask for speed 0.
pub const MAX_SPEED: f64 = 1000.0;
/// Longest transcript accepted, in characters (Unicode scalar values, what
/// JSON Schema's `maxLength` counts).
pub const MAX_UTTERANCE_CHARS: usize = 2000;

async fn authorized(
    registry: &Registry,
    id: &str,
    headers: &HeaderMap,
) -> Result<SessionHandle, ApiError> {
    registry.authorize(id, bearer_token(headers)).await
}

/// One file of the teaching page, built into the binary.
pub struct PageFile {
    /// Where it is served.
    pub path: &'static str,
    /// Its `Content-Type`.
    pub content_type: &'static str,
    /// Its text, from `web/`.
    pub text: &'static str,
}

const HTML: &str = "text/html; charset=utf-8";
const JAVASCRIPT: &str = "text/javascript; charset=utf-8";
const CSS: &str = "text/css; charset=utf-8";

/// Every file of the teaching page: the one list the router serves them
/// from, so a module added to `web/` is served by adding its line here.
pub const PAGE_FILES: &[PageFile] = &[
    PageFile {
        path: "/",
        content_type: HTML,
        text: include_str!("../../../web/index.html"),
    },
    PageFile {
        path: "/style.css",
        content_type: CSS,
        text: include_str!("../../../web/style.css"),
    },
    PageFile {
        path: "/app.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/app.js"),
    },
    // The AudioWorklet that downsamples the microphone to 16 kHz.
    PageFile {
        path: "/mic-worklet.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/mic-worklet.js"),
    },
    PageFile {
        path: "/modules/api.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/api.js"),
    },
    PageFile {
        path: "/modules/first-view.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/first-view.js"),
    },
    PageFile {
        path: "/modules/socket.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/socket.js"),
    },
    PageFile {
        path: "/modules/canvas.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/canvas.js"),
    },
    PageFile {
        path: "/modules/charts.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/charts.js"),
    },
    PageFile {
        path: "/modules/mic.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/mic.js"),
    },
    PageFile {
        path: "/modules/controls.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/controls.js"),
    },
    PageFile {
        path: "/modules/trail.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/trail.js"),
    },
    PageFile {
        path: "/modules/describe.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/describe.js"),
    },
    PageFile {
        path: "/modules/new-world.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/new-world.js"),
    },
    PageFile {
        path: "/modules/placing.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/placing.js"),
    },
    PageFile {
        path: "/modules/latest-only.js",
        content_type: JAVASCRIPT,
        text: include_str!("../../../web/modules/latest-only.js"),
    },
];

/// Serves one [`PAGE_FILES`] entry.
pub fn page_file_answer(file: &'static PageFile) -> impl IntoResponse {
    (
        [(axum::http::header::CONTENT_TYPE, file.content_type)],
        file.text,
    )
}

/// A language's vocabulary: every meaning with its phrases and reward, for
/// the page's quick buttons.
#[utoipa::path(get, path = "/api/vocabularies/{language}", params(("language" = String, Path)),
    responses((status = 200, body = VocabularyWire), (status = 404, body = ErrorBody)))]
pub async fn get_vocabulary(
    State(registry): State<AppState>,
    ApiPath(language): ApiPath<String>,
) -> Result<ApiJson<VocabularyWire>, ApiError> {
    let vocabulary = registry
        .vocabulary(&language)
        .ok_or_else(|| ApiError::NotFound(format!("no vocabulary for language {language:?}")))?;
    let mut entries: Vec<VocabularyEntryWire> = Vec::new();
    for phrase in vocabulary.phrases() {
        let meaning = phrase.meaning.name();
        let reward = match phrase.meaning {
            crate::interpret::Meaning::Qualifier(qualifier) => {
                Some(phrase.reward.unwrap_or(qualifier.reward()))
            }
            crate::interpret::Meaning::Command(_) | crate::interpret::Meaning::Forget => None,
        };
        match entries.iter_mut().find(|entry| entry.meaning == meaning) {
            Some(entry) => entry.phrases.push(phrase.text.clone()),
            None => entries.push(VocabularyEntryWire {
                meaning: meaning.to_string(),
                phrases: vec![phrase.text.clone()],
                reward,
            }),
        }
    }
    Ok(ApiJson(VocabularyWire {
        language: vocabulary.language().to_string(),
        entries,
    }))
}

/// What a client needs to know of this server before it makes a session:
/// its languages and which have voice, the robot, the limits of requests.
#[utoipa::path(get, path = "/api/server", responses((status = 200, body = ServerWire)))]
pub async fn server_description(State(registry): State<AppState>) -> ApiJson<ServerWire> {
    let sim = crate::sim::SimParams::default();
    let languages = registry
        .languages()
        .into_iter()
        .map(|code| LanguageWire {
            name: registry
                .vocabulary(&code)
                .map_or_else(|| code.clone(), |vocabulary| vocabulary.name().to_string()),
            voice: registry.voice().engine_name(&code).map(str::to_string),
            code,
        })
        .collect();
    ApiJson(ServerWire {
        languages,
        robot: RobotWire {
            length_m: sim.robot.length_m,
            width_m: sim.robot.width_m,
            laser_beams: sim.laser.n_beams,
            laser_field_of_view_deg: sim.laser.fov_rad.to_degrees(),
            laser_max_range_m: sim.laser.max_range_m,
            step_s: sim.control_step_s,
        },
        limits: LimitsWire {
            max_episode_steps: MAX_EPISODE_STEPS,
            default_max_steps: DefaultMaxStepsWire {
                trace: default_max_steps(EpisodeMode::Trace),
                learn: default_max_steps(EpisodeMode::Learn),
                evaluate: default_max_steps(EpisodeMode::Evaluate),
            },
            max_speed: MAX_SPEED,
            max_utterance_chars: MAX_UTTERANCE_CHARS,
        },
        admin_key_required: registry.access_policy().requires_admin_key(),
    })
}

/// The step limit of an episode whose request gives none, in a world whose
/// route is no longer than the built-in ones' (a longer one gets more: see
/// [`crate::worlds::step_limits`]). A trace goes at a person's pace, a word
/// every few seconds, so it gets the most time (1,000 simulated seconds);
/// learning and evaluation get the paper's ten simulated minutes.
pub fn default_max_steps(mode: EpisodeMode) -> i64 {
    match mode {
        EpisodeMode::Trace => TRACE_STEPS,
        EpisodeMode::Learn | EpisodeMode::Evaluate => LEARN_STEPS,
    }
}

/// How long `/healthz` waits for the database's answer before it says the
/// database is not reachable.
const HEALTH_DATABASE_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(2);

/// Answers once the server is ready, with its database's state. Always 200
/// while the server answers: a database that went away is waited out, not a
/// reason to restart the instance (docs/operations.md).
#[utoipa::path(get, path = "/healthz", responses((status = 200, body = Health)))]
pub async fn healthz(State(registry): State<AppState>) -> ApiJson<Health> {
    let store = registry.store();
    let reachable = tokio::time::timeout(HEALTH_DATABASE_TIMEOUT, store.reachable())
        .await
        .unwrap_or(false);
    ApiJson(Health {
        status: "ok".into(),
        admin_key_required: registry.access_policy().requires_admin_key(),
        database: DatabaseHealth {
            backend: store.backend().name().into(),
            reachable,
            storage_fault: registry.storage_fault().map(|fault| fault.name().into()),
        },
    })
}

/// `GET /metrics`: Prometheus's text format.
pub async fn metrics(State(registry): State<AppState>) -> impl IntoResponse {
    let gauges = registry.session_gauges().await;
    (
        [(
            axum::http::header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        registry.metrics().render(gauges),
    )
}

/// Creates a session: a robot in a world with a fresh learner.
#[utoipa::path(post, path = "/api/sessions", request_body = CreateSessionRequest,
    params(("X-Admin-Key" = Option<String>, Header, description = "the server's admin key, when it has one")),
    responses((status = 201, body = SessionCreated), (status = 400, body = ErrorBody), (status = 401, body = ErrorBody),
        (status = 503, body = ErrorBody, description = "the server holds its most sessions, or its database takes no writes")))]
pub async fn create_session(
    State(registry): State<AppState>,
    headers: HeaderMap,
    request: Result<ApiJson<CreateSessionRequest>, ApiError>,
) -> Result<(StatusCode, ApiJson<SessionCreated>), ApiError> {
    // The key is checked before the body, so a stranger learns nothing of
    // what a valid request looks like.
    if !registry.access_policy().admits_session_creation(&headers) {
        return Err(ApiError::AdminKeyRequired);
    }
    let ApiJson(request) = request?;
    let created = registry.create(request).await?;
    Ok((StatusCode::CREATED, ApiJson(created)))
}

/// Phase, current episode and counts of a session.
#[utoipa::path(get, path = "/api/sessions/{id}", params(("id" = String, Path)),
    security(("bearer" = [])),
    responses((status = 200, body = SessionStatus), (status = 401, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn get_session(
    State(registry): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
) -> Result<ApiJson<SessionStatus>, ApiError> {
    let session = authorized(&registry, &id, &headers).await?;
    let status = session.request(SessionCommand::Status).await?;
    Ok(ApiJson(status))
}

/// Starts an episode: `trace`, `learn` or `evaluate`.
#[utoipa::path(post, path = "/api/sessions/{id}/episodes", params(("id" = String, Path)),
    security(("bearer" = [])), request_body = StartEpisodeRequest,
    responses((status = 201, body = EpisodeSummary), (status = 400, body = ErrorBody),
        (status = 401, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn start_episode(
    State(registry): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
    ApiJson(request): ApiJson<StartEpisodeRequest>,
) -> Result<(StatusCode, ApiJson<EpisodeSummary>), ApiError> {
    let session = authorized(&registry, &id, &headers).await?;
    let mode = match request.mode.as_str() {
        "trace" => EpisodeMode::Trace,
        "learn" => EpisodeMode::Learn,
        "evaluate" => EpisodeMode::Evaluate,
        other => {
            return Err(ApiError::bad_request(
                "unknown_mode",
                format!(
                    "unknown mode {other:?}; modes: {}",
                    EPISODE_MODE_NAMES.join(", ")
                ),
            ))
        }
    };
    let speed = request.speed.unwrap_or(1.0);
    if !(speed.is_finite() && (0.0..=MAX_SPEED).contains(&speed)) {
        return Err(ApiError::bad_request(
            "invalid_speed",
            format!("speed must be between 0 (as fast as possible) and {MAX_SPEED}, got {speed}"),
        ));
    }
    let max_steps = match request.max_steps {
        Some(max_steps) => max_steps,
        None => registry.default_max_steps(&id, mode).await,
    };
    if !(1..=MAX_EPISODE_STEPS).contains(&max_steps) {
        return Err(ApiError::bad_request(
            "invalid_max_steps",
            format!("max_steps must be between 1 and {MAX_EPISODE_STEPS}, got {max_steps}"),
        ));
    }
    let summary = session
        .request(|reply| SessionCommand::StartEpisode {
            mode,
            speed,
            max_steps: max_steps as u32,
            reply,
        })
        .await??;
    Ok((StatusCode::CREATED, ApiJson(summary)))
}

/// Stops the running episode; answers with its summary once it is stored.
#[utoipa::path(post, path = "/api/sessions/{id}/episodes/current/stop", params(("id" = String, Path)),
    security(("bearer" = [])),
    responses((status = 200, body = EpisodeSummary), (status = 401, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn stop_episode(
    State(registry): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
) -> Result<ApiJson<EpisodeSummary>, ApiError> {
    let session = authorized(&registry, &id, &headers).await?;
    Ok(ApiJson(
        session.request(SessionCommand::StopEpisode).await??,
    ))
}

/// Every episode of the session, as stored.
#[utoipa::path(get, path = "/api/sessions/{id}/episodes", params(("id" = String, Path)),
    security(("bearer" = [])),
    responses((status = 200, body = [EpisodeSummary]), (status = 401, body = ErrorBody)))]
pub async fn list_episodes(
    State(registry): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
) -> Result<ApiJson<Vec<EpisodeSummary>>, ApiError> {
    authorized(&registry, &id, &headers).await?;
    let rows = registry.store().episodes(&id).await?;
    Ok(ApiJson(rows.iter().map(episode_summary).collect()))
}

/// The step log of one episode, as stored (a running episode's latest steps
/// appear as they are written, a fraction of a second late).
#[utoipa::path(get, path = "/api/sessions/{id}/episodes/{n}/steps",
    params(("id" = String, Path), ("n" = i64, Path, description = "the episode's number, from 1")), security(("bearer" = [])),
    responses((status = 200, body = [StepWire]), (status = 400, body = ErrorBody, description = "`n` is not an integer"),
        (status = 401, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn episode_steps(
    State(registry): State<AppState>,
    ApiPath((id, number)): ApiPath<(String, String)>,
    headers: HeaderMap,
) -> Result<ApiJson<Vec<StepWire>>, ApiError> {
    authorized(&registry, &id, &headers).await?;
    let number: i64 = number.parse().map_err(|_| {
        ApiError::bad_request(
            "invalid_episode_number",
            format!("episode number must be an integer, got {number:?}"),
        )
    })?;
    let episodes = registry.store().episodes(&id).await?;
    if !episodes
        .iter()
        .any(|episode| episode.start.number == number)
    {
        return Err(ApiError::NotFound(format!("no episode {number}")));
    }
    let rows = registry.store().steps(&id, number).await?;
    Ok(ApiJson(rows.iter().map(step_wire).collect()))
}

/// The stored states with their prototype scans and Q-values.
#[utoipa::path(get, path = "/api/sessions/{id}/policy", params(("id" = String, Path)),
    security(("bearer" = [])),
    responses((status = 200, body = PolicyWire), (status = 401, body = ErrorBody)))]
pub async fn policy(
    State(registry): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
) -> Result<ApiJson<PolicyWire>, ApiError> {
    let session = authorized(&registry, &id, &headers).await?;
    Ok(ApiJson(session.request(SessionCommand::Policy).await?))
}

/// One state with its Q-values: what a client showing the robot's current
/// state needs, without every other state's scan.
#[utoipa::path(get, path = "/api/sessions/{id}/states/{state}",
    params(("id" = String, Path), ("state" = u64, Path, description = "the state's id, as steps report it")),
    security(("bearer" = [])),
    responses((status = 200, body = StateWire), (status = 400, body = ErrorBody, description = "`state` is not a whole number"),
        (status = 401, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn get_state(
    State(registry): State<AppState>,
    ApiPath((id, state)): ApiPath<(String, String)>,
    headers: HeaderMap,
) -> Result<ApiJson<StateWire>, ApiError> {
    let session = authorized(&registry, &id, &headers).await?;
    let state_id: u64 = state.parse().map_err(|_| {
        ApiError::bad_request(
            "invalid_state_id",
            format!("a state id is a whole number from 0, got {state:?}"),
        )
    })?;
    session
        .request(|reply| SessionCommand::State { state_id, reply })
        .await?
        .map(ApiJson)
        .ok_or_else(|| ApiError::NotFound(format!("no state {state_id}")))
}

/// A transcript of the teacher's words: interpreted and applied to the running episode.
#[utoipa::path(post, path = "/api/sessions/{id}/utterances", params(("id" = String, Path)),
    security(("bearer" = [])), request_body = UtteranceRequest,
    responses((status = 200, body = InterpretationWire), (status = 400, body = ErrorBody), (status = 401, body = ErrorBody)))]
pub async fn post_utterance(
    State(registry): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
    ApiJson(request): ApiJson<UtteranceRequest>,
) -> Result<ApiJson<InterpretationWire>, ApiError> {
    let session = authorized(&registry, &id, &headers).await?;
    check_utterance(&request.text)?;
    let interpretation = session
        .request(|reply| SessionCommand::Utterance {
            text: request.text,
            source: UtteranceSource::Rest,
            heard: None,
            reply,
        })
        .await??;
    Ok(ApiJson(interpretation))
}

/// The characters a transcript may not consist of alone: Unicode's
/// White_Space, which `char::is_whitespace` tests (a unit test holds them
/// equal), as ranges, so the API document's pattern for a transcript is the
/// same set in any regular-expression dialect.
pub const BLANK_RANGES: [(char, char); 10] = [
    ('\t', '\r'),
    (' ', ' '),
    ('\u{85}', '\u{85}'),
    ('\u{A0}', '\u{A0}'),
    ('\u{1680}', '\u{1680}'),
    ('\u{2000}', '\u{200A}'),
    ('\u{2028}', '\u{2029}'),
    ('\u{202F}', '\u{202F}'),
    ('\u{205F}', '\u{205F}'),
    ('\u{3000}', '\u{3000}'),
];

/// The pattern of a transcript with at least one character that is not a
/// blank, in `\uXXXX` escapes that ECMA-262 and Python read alike.
pub fn not_only_blanks_pattern() -> String {
    let escaped = |c: char| format!("\\u{:04X}", c as u32);
    let ranges: String = BLANK_RANGES
        .iter()
        .map(|&(first, last)| {
            if first == last {
                escaped(first)
            } else {
                format!("{}-{}", escaped(first), escaped(last))
            }
        })
        .collect();
    format!("[^{ranges}]")
}

fn is_blank(text: &str) -> bool {
    text.chars().all(char::is_whitespace)
}

/// Refuses empty or oversized transcripts.
pub fn check_utterance(text: &str) -> Result<(), ApiError> {
    if is_blank(text) {
        return Err(ApiError::bad_request("empty_text", "text is empty"));
    }
    // Characters, not bytes: what the API document's `maxLength` counts.
    let characters = text.chars().count();
    if characters > MAX_UTTERANCE_CHARS {
        return Err(ApiError::bad_request(
            "text_too_long",
            format!("text is {characters} characters; at most {MAX_UTTERANCE_CHARS}"),
        ));
    }
    Ok(())
}

/// The worlds sessions may use (built in, then `--world-dir`'s), with
/// walls, start and goal, for drawing.
#[utoipa::path(get, path = "/api/worlds", responses((status = 200, body = [WorldWire])))]
pub async fn list_worlds(State(registry): State<AppState>) -> ApiJson<Vec<WorldWire>> {
    ApiJson(registry.worlds().await.iter().map(world_wire).collect())
}

/// The OpenAPI document of this server: the worlds and languages it offers
/// are the only ones its schemas allow.
pub async fn openapi_document(State(registry): State<AppState>) -> ApiJson<serde_json::Value> {
    ApiJson(crate::service::openapi::openapi_document(
        &registry.server_offer().await,
    ))
}

/// Any other path.
pub async fn not_found() -> ApiError {
    ApiError::NotFound("no such path".into())
}

/// A known path with the wrong method.
pub async fn method_not_allowed() -> ApiError {
    ApiError::MethodNotAllowed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_blank_ranges_are_the_characters_is_whitespace_takes() {
        for code in 0..=0x10FFFF_u32 {
            let Some(character) = char::from_u32(code) else {
                continue;
            };
            let in_ranges = BLANK_RANGES
                .iter()
                .any(|&(first, last)| (first..=last).contains(&character));
            assert_eq!(in_ranges, character.is_whitespace(), "U+{code:04X}");
        }
        assert!(not_only_blanks_pattern().starts_with("[^\\u0009-\\u000D\\u0020"));
    }

    #[test]
    fn a_transcript_is_limited_in_characters_not_bytes() {
        assert!(check_utterance(&"ñ".repeat(MAX_UTTERANCE_CHARS)).is_ok());
        assert!(check_utterance(&"ñ".repeat(MAX_UTTERANCE_CHARS + 1)).is_err());
        assert!(check_utterance(" \t\u{3000}").is_err());
        assert!(check_utterance("\u{FEFF}").is_ok());
    }
}
