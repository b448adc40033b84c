//! `POST /api/sessions/{id}/audio`: a recorded utterance as a WAV file, for
//! programs and for teachers who record rather than stream. The file is
//! decoded with a fresh recognizer off the runtime, and every final result is
//! applied to the session exactly as one heard over `/listen`.

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::State;
use axum::http::HeaderMap;
use serde::Serialize;
use utoipa::ToSchema;

use crate::service::auth::bearer_token;
use crate::service::error::{ApiError, ApiJson, ApiPath, ErrorBody};
use crate::service::listen::{apply_final_result, final_json};
use crate::service::routes::AppState;
use crate::service::session::SessionCommand;
use crate::speech::audio::StreamResampler;
use crate::speech::wav::read_wav;
use crate::speech::{FinalResult, ListenMode, Recognition, SAMPLE_RATE_HZ};

/// Largest WAV body accepted: 16 MiB (over 8 minutes of 16 kHz mono).
pub const MAX_WAV_BYTES: usize = 16 << 20;

/// Largest body read at all. Bodies between [`MAX_WAV_BYTES`] and this are
/// read whole and answered with a 413: a server that answers before the
/// body is read closes the connection under a client still sending, which
/// then sees a broken pipe instead of the error.
pub const MAX_READ_BYTES: usize = 64 << 20;

/// Longest recording accepted, seconds: a teacher's utterance is a few
/// seconds; a minute leaves room for a sequence of them without letting one
/// request hold a decoder for long.
pub const MAX_AUDIO_SECONDS: f64 = 60.0;

/// Samples fed to the recognizer per call: 0.1 s, as a streaming client sends.
const FEED_SAMPLES: usize = (SAMPLE_RATE_HZ / 10) as usize;

/// What a recording was heard as.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct AudioRecognitionWire {
    /// The file's own rate, Hz.
    pub sample_rate: u32,
    /// The file's channels (mixed down to mono).
    pub channels: u16,
    /// Length of the recording, seconds.
    pub duration_s: f64,
    /// Every final result in order, in vosk-server's shape (`text`,
    /// `result`) with the `interpretation` applied to the session.
    #[schema(value_type = Vec<Object>)]
    pub results: Vec<serde_json::Value>,
}

/// A WAV recording of the teacher (16-bit PCM, 8 to 48 kHz, any channels):
/// recognized, interpreted and applied to the running episode.
#[utoipa::path(post, path = "/api/sessions/{id}/audio", params(("id" = String, Path)),
    security(("bearer" = [])), request_body(content = Vec<u8>, content_type = "audio/wav"),
    responses((status = 200, body = AudioRecognitionWire),
        (status = 400, body = ErrorBody, description = "not a WAV this server reads, or out of range"),
        (status = 401, body = ErrorBody),
        (status = 409, body = ErrorBody, description = "no speech engine for the session's language"),
        (status = 413, body = ErrorBody)))]
pub async fn post_audio(
    State(registry): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<ApiJson<AudioRecognitionWire>, ApiError> {
    let session = registry.authorize(&id, bearer_token(&headers)).await?;
    let status = session.request(SessionCommand::Status).await?;
    let Some(engine) = registry.voice().engine(&status.language) else {
        return Err(ApiError::Conflict(format!(
            "voice is unavailable for language {:?} on this server; send transcripts instead",
            status.language
        )));
    };
    let too_large =
        || ApiError::PayloadTooLarge(format!("a WAV file may have at most {MAX_WAV_BYTES} bytes"));
    let body = body.map_err(|rejection| {
        if rejection.status() == axum::http::StatusCode::PAYLOAD_TOO_LARGE {
            too_large()
        } else {
            ApiError::bad_request("invalid_body", rejection.body_text())
        }
    })?;
    if body.len() > MAX_WAV_BYTES {
        return Err(too_large());
    }
    let wav =
        read_wav(&body).map_err(|error| ApiError::bad_request("invalid_wav", error.to_string()))?;
    let mut resampler = StreamResampler::new(wav.sample_rate_hz)
        .map_err(|error| ApiError::bad_request("invalid_sample_rate", error.to_string()))?;
    let duration_s = wav.samples.len() as f64 / f64::from(wav.sample_rate_hz);
    if duration_s > MAX_AUDIO_SECONDS {
        return Err(ApiError::bad_request(
            "audio_too_long",
            format!("the recording lasts {duration_s:.1} s; at most {MAX_AUDIO_SECONDS} s"),
        ));
    }
    if wav.samples.is_empty() {
        return Err(ApiError::bad_request(
            "empty_audio",
            "the WAV file holds no samples",
        ));
    }
    let samples = resampler.process(&wav.samples);
    let phrases = registry.grammar_phrases(&status.language);
    let metrics = registry.metrics().clone();
    // A recording sent on purpose is a person talking to the robot, as with
    // the button held.
    let min_confidence = engine.min_confidence(ListenMode::PushToTalk);
    let finals = tokio::task::spawn_blocking(move || -> Result<Vec<FinalResult>, String> {
        let mut recognizer = engine.recognizer(&phrases).map_err(|e| e.to_string())?;
        let mut finals = Vec::new();
        for chunk in samples.chunks(FEED_SAMPLES) {
            let started = std::time::Instant::now();
            let recognition = recognizer.accept(chunk).map_err(|e| e.to_string())?;
            metrics.observe_recognition(started.elapsed());
            if let Recognition::Final(result) = recognition {
                finals.push(result);
            }
        }
        let started = std::time::Instant::now();
        finals.push(recognizer.finish().map_err(|e| e.to_string())?);
        metrics.observe_recognition(started.elapsed());
        Ok(finals)
    })
    .await
    .map_err(|error| ApiError::Internal(format!("decoder task: {error}")))?
    .map_err(|reason| ApiError::Internal(format!("decoding: {reason}")))?;
    let mut results = Vec::new();
    for result in finals
        .iter()
        .filter(|result| !result.text.trim().is_empty())
    {
        let mut answer = final_json(result);
        answer["interpretation"] = apply_final_result(&session, result, min_confidence, None).await;
        results.push(answer);
    }
    Ok(ApiJson(AudioRecognitionWire {
        sample_rate: wav.sample_rate_hz,
        channels: wav.channels,
        duration_s,
        results,
    }))
}
