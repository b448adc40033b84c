//! `GET /api/sessions/{id}/listen`: streamed microphone audio, in the
//! protocol of alphacep's vosk-server so its clients work unchanged. A first
//! text message `{"config": {"sample_rate": 16000}}`, then binary frames of
//! s16le mono PCM, each answered with `{"partial": "..."}` or, at the end of
//! an utterance, `{"text", "result": [{"word", "start", "end", "conf"}]}`
//! plus our `"interpretation"` (the final text is applied to the session as
//! an utterance). `{"eof": 1}` answers the last result and closes;
//! `{"reset": 1}` ends the utterance and keeps listening (push-to-talk).
//!
//! Decoding runs on a blocking thread, one recognizer per stream, so a slow
//! stream never stalls the runtime. Bad input gets `{"error": {"code",
//! "message"}}` and the stream goes on.

use std::sync::Arc;
use std::time::Instant;

use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use serde::Deserialize;
use serde_json::{json, Value};
use tokio::sync::mpsc;

use crate::service::auth::bearer_token;
use crate::service::error::{not_a_websocket, ApiError, ApiPath, ApiQuery};
use crate::service::metrics::Metrics;
use crate::service::registry::SessionLimits;
use crate::service::routes::AppState;
use crate::service::session::HeardUtterance;
use crate::service::session::{SessionCommand, SessionHandle, UtteranceSource};
use crate::speech::audio::{samples_from_le_bytes, StreamResampler};
use crate::speech::{Engine, FinalResult, ListenMode, Recognition, Recognizer};

/// Largest audio frame accepted, bytes: 1 MiB, 32 s at 16 kHz. Larger frames
/// get an error and are dropped; the socket itself takes up to 16 MiB so a
/// too-large frame is answered rather than cutting the connection.
pub const MAX_FRAME_BYTES: usize = 1 << 20;
const MAX_SOCKET_MESSAGE_BYTES: usize = 16 << 20;

/// Query of the listen URL.
#[derive(Debug, Deserialize)]
pub struct ListenQuery {
    /// The session token (or use the Authorization header).
    pub token: Option<String>,
}

/// Upgrades to the audio stream of a session whose language has an engine.
#[utoipa::path(get, path = "/api/sessions/{id}/listen",
    params(("id" = String, Path)),
    security(("token_query" = []), ("bearer" = [])),
    responses((status = 101, description = "switching to the vosk-server WebSocket protocol"),
        (status = 400, body = crate::service::error::ErrorBody, description = "not a WebSocket upgrade, or a bad query"),
        (status = 401, body = crate::service::error::ErrorBody),
        (status = 403, body = crate::service::error::ErrorBody, description = "a page of another origin"),
        (status = 409, body = crate::service::error::ErrorBody, description = "no speech engine for the session's language")))]
pub async fn session_listen(
    State(registry): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(query): ApiQuery<ListenQuery>,
    headers: HeaderMap,
    upgrade: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    super::ws::check_socket_origin(&registry, &headers)?;
    let token = query.token.as_deref().or_else(|| bearer_token(&headers));
    let session = registry.authorize(&id, token).await?;
    let status = session.request(SessionCommand::Status).await?;
    let Some(engine) = registry.voice().engine(&status.language) else {
        return Err(ApiError::Conflict(format!(
            "voice is unavailable for language {:?} on this server; send transcripts instead",
            status.language
        )));
    };
    let phrases = registry.grammar_phrases(&status.language);
    // Checked after the token and the session, so a plain GET learns as much
    // as an upgrade would.
    let upgrade = upgrade.map_err(not_a_websocket)?;
    Ok(upgrade
        .max_message_size(MAX_SOCKET_MESSAGE_BYTES)
        .max_frame_size(MAX_SOCKET_MESSAGE_BYTES)
        .on_upgrade(move |socket| {
            let metrics = registry.metrics().clone();
            let limits = registry.limits();
            async move {
                let open = metrics.listen_stream_opened();
                run_listen(socket, session, engine, phrases, metrics, limits).await;
                drop(open);
            }
        }))
}

/// A request to a stream's decoder thread.
enum DecodeRequest {
    Audio(Vec<i16>),
    Finish,
}

/// The decoder thread's answer to one request.
enum DecodeReply {
    Recognized(Recognition),
    Failed(String),
}

/// Starts the decoder thread of one stream.
fn spawn_decoder(
    engine: Arc<dyn Engine>,
    phrases: Vec<String>,
    metrics: Arc<Metrics>,
) -> (mpsc::Sender<DecodeRequest>, mpsc::Receiver<DecodeReply>) {
    let (requests, mut request_box) = mpsc::channel::<DecodeRequest>(4);
    let (replies, reply_box) = mpsc::channel::<DecodeReply>(4);
    tokio::task::spawn_blocking(move || {
        let mut recognizer: Box<dyn Recognizer> = match engine.recognizer(&phrases) {
            Ok(recognizer) => recognizer,
            Err(error) => {
                // Every request of this stream is answered with the failure.
                while request_box.blocking_recv().is_some() {
                    if replies
                        .blocking_send(DecodeReply::Failed(error.to_string()))
                        .is_err()
                    {
                        break;
                    }
                }
                return;
            }
        };
        while let Some(request) = request_box.blocking_recv() {
            let started = std::time::Instant::now();
            let reply = match request {
                DecodeRequest::Audio(samples) => {
                    recognizer.accept(&samples).map(DecodeReply::Recognized)
                }
                DecodeRequest::Finish => recognizer
                    .finish()
                    .map(|result| DecodeReply::Recognized(Recognition::Final(result))),
            };
            metrics.observe_recognition(started.elapsed());
            let reply = reply.unwrap_or_else(|error| DecodeReply::Failed(error.to_string()));
            if replies.blocking_send(reply).is_err() {
                break;
            }
        }
    });
    (requests, reply_box)
}

fn error_json(code: &str, message: impl Into<String>) -> Value {
    json!({"error": {"code": code, "message": message.into()}})
}

/// The vosk-server JSON of a final result.
pub(crate) fn final_json(result: &FinalResult) -> Value {
    json!({
        "text": result.text,
        "result": result.words.iter().map(|word| json!({
            "word": word.word,
            "start": word.start_s,
            "end": word.end_s,
            "conf": word.confidence,
        })).collect::<Vec<_>>(),
    })
}

/// What one client message asks for.
pub(crate) enum ListenAction {
    /// A config: the sample rate, and the listen mode if it names one.
    Configure(u32, Option<ListenMode>),
    Audio(Vec<u8>),
    EndUtterance {
        close: bool,
    },
    Ignore,
}

/// How fast one stream may send audio: a bucket holding `burst_s` seconds of
/// audio, refilled at `speed` times real time. A microphone sends at 1x; the
/// limit stops one client from taking a core with recordings sent as fast
/// as the network allows. `speed` 0 lets everything through.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AudioPace {
    speed: f64,
    burst_s: f64,
    allowance_s: f64,
    last: Instant,
}

impl AudioPace {
    /// A full bucket at `now`.
    pub fn new(speed: f64, burst_s: f64, now: Instant) -> AudioPace {
        AudioPace {
            speed,
            burst_s,
            allowance_s: burst_s,
            last: now,
        }
    }

    /// Whether a frame of `audio_s` seconds may be decoded at `now`; if so
    /// it is taken from the bucket.
    pub fn admit(&mut self, audio_s: f64, now: Instant) -> bool {
        if self.speed <= 0.0 {
            return true;
        }
        let elapsed_s = now.saturating_duration_since(self.last).as_secs_f64();
        self.allowance_s = (self.allowance_s + self.speed * elapsed_s).min(self.burst_s);
        self.last = now;
        // The tolerance keeps sums of frame lengths from failing on rounding.
        if audio_s <= self.allowance_s + 1e-9 {
            self.allowance_s = (self.allowance_s - audio_s).max(0.0);
            true
        } else {
            false
        }
    }
}

/// Config keys that are accepted: vosk-server's `sample_rate`, two of its
/// keys that change nothing here (results always carry word times and one
/// alternative), and teachbot's `listen_mode` (`push_to_talk` or
/// `continuous`, the default: how sure the recognizer must be).
pub(crate) const HARMLESS_CONFIG_KEYS: [&str; 4] =
    ["sample_rate", "words", "max_alternatives", "listen_mode"];

/// What a text message of a `/listen` stream asks for, or the error JSON to
/// answer it with.
pub(crate) fn parse_text_message(text: &str) -> Result<ListenAction, Value> {
    let message: Value = serde_json::from_str(text).map_err(|error| {
        error_json("invalid_message", format!("not JSON ({error}); expected {{\"config\": ...}}, {{\"eof\": 1}} or {{\"reset\": 1}}"))
    })?;
    if let Some(config) = message.get("config") {
        // vosk-server lets a client name the model folder; here the server
        // alone chooses models and files. Keys its clients commonly send
        // and that change nothing here are let through.
        if let Some(fields) = config.as_object() {
            let unsupported: Vec<&str> = fields
                .keys()
                .map(String::as_str)
                .filter(|key| !HARMLESS_CONFIG_KEYS.contains(key))
                .collect();
            if !unsupported.is_empty() {
                return Err(error_json(
                    "unsupported_config",
                    format!(
                        "config keys {unsupported:?} are not supported: the server chooses the model and files; send {{\"config\": {{\"sample_rate\": 16000}}}}"
                    ),
                ));
            }
        }
        let rate = config.get("sample_rate").and_then(Value::as_f64).ok_or_else(|| {
            error_json("invalid_config", "config needs a numeric sample_rate, e.g. {\"config\": {\"sample_rate\": 16000}}")
        })?;
        if !(rate.is_finite() && rate.fract() == 0.0 && rate > 0.0 && rate <= f64::from(u32::MAX)) {
            return Err(error_json(
                "invalid_config",
                format!("sample_rate {rate} is not a whole number of Hz"),
            ));
        }
        let mode =
            match config.get("listen_mode") {
                None => None,
                Some(name) => Some(name.as_str().and_then(ListenMode::from_name).ok_or_else(
                    || {
                        error_json(
                            "invalid_config",
                            format!(
                                "listen_mode {name} is neither \"push_to_talk\" nor \"continuous\""
                            ),
                        )
                    },
                )?),
            };
        return Ok(ListenAction::Configure(rate as u32, mode));
    }
    if message.get("eof").is_some() {
        return Ok(ListenAction::EndUtterance { close: true });
    }
    if message.get("reset").is_some() {
        return Ok(ListenAction::EndUtterance { close: false });
    }
    Err(error_json(
        "invalid_message",
        "expected {\"config\": ...}, {\"eof\": 1} or {\"reset\": 1}",
    ))
}

async fn run_listen(
    mut socket: WebSocket,
    session: SessionHandle,
    engine: Arc<dyn Engine>,
    phrases: Vec<String>,
    metrics: Arc<Metrics>,
    limits: SessionLimits,
) {
    // Speaking to the robot is being there: the trace's watchdog counts it.
    let _teacher = session.teacher_connected();
    // vosk-server's clients stream continuously, so that is the default.
    let mut mode = ListenMode::Continuous;
    let (requests, mut replies) = spawn_decoder(Arc::clone(&engine), phrases, metrics);
    let mut resampler: Option<(StreamResampler, u32)> = None;
    let mut clock = StreamClock::default();
    let mut pace = AudioPace::new(
        limits.audio_speed_limit,
        limits.audio_burst_s,
        Instant::now(),
    );
    while let Some(Ok(message)) = socket.recv().await {
        let action = match message {
            Message::Text(text) => parse_text_message(text.as_str()),
            Message::Binary(bytes) => Ok(ListenAction::Audio(bytes.to_vec())),
            Message::Close(_) => break,
            _ => Ok(ListenAction::Ignore),
        };
        let (answer, close) = match action {
            Err(error) => (Some(error), false),
            Ok(ListenAction::Ignore) => (None, false),
            Ok(ListenAction::Configure(rate, new_mode)) => match StreamResampler::new(rate) {
                Ok(new) => {
                    resampler = Some((new, rate));
                    mode = new_mode.unwrap_or(mode);
                    (None, false)
                }
                Err(error) => (
                    Some(error_json("invalid_sample_rate", error.to_string())),
                    false,
                ),
            },
            Ok(ListenAction::Audio(bytes)) => {
                let answer = match (&mut resampler, bytes.len()) {
                    (None, _) => error_json(
                        "no_config",
                        "send {\"config\": {\"sample_rate\": 16000}} before the audio",
                    ),
                    (Some(_), len) if len > MAX_FRAME_BYTES => error_json(
                        "frame_too_large",
                        format!("a frame of {len} bytes is over the {MAX_FRAME_BYTES}-byte limit; send 0.1 to 0.2 s per frame"),
                    ),
                    (Some((_, rate)), len)
                        if !pace.admit(len as f64 / 2.0 / f64::from(*rate), Instant::now()) =>
                    {
                        error_json(
                            "audio_too_fast",
                            format!(
                                "audio arrives faster than {}x real time; this frame was dropped, send at the microphone's pace",
                                limits.audio_speed_limit
                            ),
                        )
                    }
                    (Some((resampler, _)), _) => match samples_from_le_bytes(&bytes) {
                        Err(error) => error_json("invalid_audio", error.to_string()),
                        Ok(samples) => {
                            let samples = resampler.process(&samples);
                            clock.fed(samples.len() as f64 / f64::from(crate::speech::SAMPLE_RATE_HZ));
                            decode(&requests, &mut replies, &session, engine.min_confidence(mode), DecodeRequest::Audio(samples), &mut clock).await
                        }
                    },
                };
                (Some(answer), false)
            }
            Ok(ListenAction::EndUtterance { close }) => {
                let answer = decode(
                    &requests,
                    &mut replies,
                    &session,
                    engine.min_confidence(mode),
                    DecodeRequest::Finish,
                    &mut clock,
                )
                .await;
                (Some(answer), close)
            }
        };
        if let Some(answer) = answer {
            if socket
                .send(Message::Text(answer.to_string().into()))
                .await
                .is_err()
            {
                break;
            }
        }
        if close {
            let _ = socket.send(Message::Close(None)).await;
            break;
        }
    }
}

/// The audio a stream has fed the decoder, to tell how long ago a word began.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StreamClock {
    /// Seconds of audio since the stream began.
    pub stream_s: f64,
    /// Seconds of audio since the last final result (or the stream's start).
    pub since_last_final_s: f64,
}

impl StreamClock {
    /// `seconds` more audio went to the decoder.
    pub fn fed(&mut self, seconds: f64) {
        self.stream_s += seconds;
        self.since_last_final_s += seconds;
    }

    /// A final result came back: the next utterance starts here.
    pub fn utterance_ended(&mut self) {
        self.since_last_final_s = 0.0;
    }

    /// How long before the audio's end a word that began at `start_s`
    /// began, seconds; the audio arrives at the microphone's pace, so that
    /// is how long ago it was spoken. Engines count word times from the
    /// stream's start (PocketSphinx) or from the utterance's: a word of
    /// this utterance began after the last final result, so its time tells
    /// which. `None` when it fits neither.
    pub fn onset_ago_s(&self, start_s: f64) -> Option<f64> {
        let utterance_start_s = self.stream_s - self.since_last_final_s;
        if start_s >= utterance_start_s - 0.05 && start_s <= self.stream_s {
            Some(self.stream_s - start_s)
        } else if (0.0..=self.since_last_final_s).contains(&start_s) {
            Some(self.since_last_final_s - start_s)
        } else {
            None
        }
    }
}

/// Sends one request to the decoder and turns its reply into the answer;
/// a final result with words is applied to the session first.
async fn decode(
    requests: &mpsc::Sender<DecodeRequest>,
    replies: &mut mpsc::Receiver<DecodeReply>,
    session: &SessionHandle,
    min_confidence: f64,
    request: DecodeRequest,
    clock: &mut StreamClock,
) -> Value {
    if requests.send(request).await.is_err() {
        return error_json("decoder_stopped", "the decoder of this stream has stopped");
    }
    match replies.recv().await {
        None => error_json("decoder_stopped", "the decoder of this stream has stopped"),
        Some(DecodeReply::Failed(reason)) => error_json("decode_failed", reason),
        Some(DecodeReply::Recognized(Recognition::Partial(text))) => json!({"partial": text}),
        Some(DecodeReply::Recognized(Recognition::Final(result))) => {
            let mut answer = final_json(&result);
            let onset_ago_s = result
                .words
                .first()
                .and_then(|w| clock.onset_ago_s(w.start_s));
            clock.utterance_ended();
            if !result.text.trim().is_empty() {
                answer["interpretation"] =
                    apply_final_result(session, &result, min_confidence, onset_ago_s).await;
            }
            answer
        }
    }
}

/// Applies a recognized final result to the session as an utterance whose
/// words of interest need `min_confidence`, and returns its interpretation's
/// JSON (or the error's, if the session refused).
pub(crate) async fn apply_final_result(
    session: &SessionHandle,
    result: &FinalResult,
    min_confidence: f64,
    onset_ago_s: Option<f64>,
) -> Value {
    let heard = HeardUtterance {
        words: result.heard_words(),
        min_confidence,
        onset_ago_s,
    };
    let interpretation = session
        .request(|reply| SessionCommand::Utterance {
            text: result.text.clone(),
            source: UtteranceSource::Speech,
            heard: Some(heard),
            reply,
        })
        .await;
    match interpretation {
        Ok(Ok(wire)) => serde_json::to_value(wire).unwrap_or(Value::Null),
        Ok(Err(error)) | Err(error) => error_json(error.code(), error.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_words_onset_is_read_on_the_streams_clock_or_the_utterances() {
        let mut clock = StreamClock::default();
        clock.fed(5.0);
        clock.utterance_ended();
        clock.fed(2.0);
        // Stream time: the word began at 5.8 s of a 7 s stream.
        assert!((clock.onset_ago_s(5.8).unwrap() - 1.2).abs() < 1e-12);
        // Utterance time: 0.8 s into the 2 s since the last result.
        assert!((clock.onset_ago_s(0.8).unwrap() - 1.2).abs() < 1e-12);
        // Neither: before this utterance in stream time, past its length.
        assert_eq!(clock.onset_ago_s(3.0), None);
    }

    fn code_of(text: &str) -> Option<String> {
        parse_text_message(text)
            .err()
            .and_then(|error| error["error"]["code"].as_str().map(str::to_string))
    }

    #[test]
    fn the_audio_pace_lets_a_burst_through_then_real_time_times_the_speed() {
        let start = Instant::now();
        let at = |s: f64| start + std::time::Duration::from_secs_f64(s);
        let mut pace = AudioPace::new(4.0, 2.0, start);
        // The 2 s burst goes at once, the next frame does not.
        for _ in 0..20 {
            assert!(pace.admit(0.1, start));
        }
        assert!(!pace.admit(0.1, start));
        // 0.1 s later, 0.4 s of audio more.
        assert!(pace.admit(0.4, at(0.1)));
        assert!(!pace.admit(0.05, at(0.1)));
        // The bucket never holds more than the burst.
        assert!(pace.admit(2.0, at(100.0)));
        assert!(!pace.admit(0.1, at(100.0)));
        // 0 is no limit.
        let mut free = AudioPace::new(0.0, 0.0, start);
        assert!(free.admit(1000.0, start));
    }

    #[test]
    fn a_config_sets_the_rate_and_may_not_name_files() {
        assert!(matches!(
            parse_text_message(r#"{"config": {"sample_rate": 16000}}"#),
            Ok(ListenAction::Configure(16000, None))
        ));
        assert!(matches!(
            parse_text_message(
                r#"{"config": {"sample_rate": 8000, "words": 1, "max_alternatives": 0}}"#
            ),
            Ok(ListenAction::Configure(8000, None))
        ));
        assert!(matches!(
            parse_text_message(
                r#"{"config": {"sample_rate": 16000, "listen_mode": "push_to_talk"}}"#
            ),
            Ok(ListenAction::Configure(16000, Some(ListenMode::PushToTalk)))
        ));
        assert_eq!(
            code_of(r#"{"config": {"sample_rate": 16000, "listen_mode": "loud"}}"#).as_deref(),
            Some("invalid_config")
        );
        assert_eq!(
            code_of(r#"{"config": {"sample_rate": 16000, "model": "/etc"}}"#).as_deref(),
            Some("unsupported_config")
        );
        assert_eq!(
            code_of(r#"{"config": {"sample_rate": 16000, "grammar_file": "../x"}}"#).as_deref(),
            Some("unsupported_config")
        );
        assert_eq!(
            code_of(r#"{"config": {}}"#).as_deref(),
            Some("invalid_config")
        );
        assert_eq!(
            code_of(r#"{"config": {"sample_rate": 16000.5}}"#).as_deref(),
            Some("invalid_config")
        );
        assert_eq!(code_of("nope").as_deref(), Some("invalid_message"));
        assert!(matches!(
            parse_text_message(r#"{"reset": 1}"#),
            Ok(ListenAction::EndUtterance { close: false })
        ));
        assert!(matches!(
            parse_text_message(r#"{"eof": 1}"#),
            Ok(ListenAction::EndUtterance { close: true })
        ));
    }
}
