//! `/listen` as vosk-server's clients use it: open a stream with a config,
//! send s16le frames, end the utterance, collect the final results. And the
//! one search the voice tests share: a phrase the recognizer hears without
//! enough confidence to act on.

use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use teachbot::interpret::Vocabulary;
use teachbot::speech::audio::samples_to_le_bytes;
use teachbot::speech::synthesis::{synthesize, with_noise_floor, SpokenVoice};

use crate::server::{TestServer, TestSession, WsClient};

const WAIT: Duration = Duration::from_secs(60);

/// The rate spoken test audio is made at.
pub const RATE_HZ: u32 = 16_000;

/// `text` said by espeak-ng's `voice` at `words_per_minute`, with 0.4 s of a
/// quiet room's noise on each side, as s16le at 16 kHz.
pub fn spoken(voice: &str, words_per_minute: u32, text: &str) -> Vec<u8> {
    let voice = SpokenVoice {
        espeak_voice: voice.to_owned(),
        words_per_minute,
        pitch: 50,
    };
    let speech = synthesize(&voice, text, RATE_HZ).expect("espeak-ng and sox");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    samples_to_le_bytes(&with_noise_floor(
        &speech,
        (RATE_HZ as usize * 2) / 5,
        15,
        &mut rng,
    ))
}

/// Opens `/listen` for `session` with `listen_mode` (`push_to_talk` or
/// `continuous`) at `rate_hz`.
pub async fn open_listen(
    server: &TestServer,
    session: &TestSession,
    rate_hz: u32,
    listen_mode: &str,
) -> WsClient {
    let mut listen = WsClient::connect_path(
        server,
        &session.id,
        "listen",
        &format!("token={}", session.token),
    )
    .await
    .expect("listen socket");
    listen
        .send_json(json!({"config": {"sample_rate": rate_hz, "listen_mode": listen_mode}}))
        .await
        .expect("config");
    listen
}

/// Streams `audio` in frames of `frame_bytes`, then ends the utterance with
/// `end` (`reset` for push-to-talk, `eof` for a client that streamed
/// continuously). Returns the answer to every frame, none of them an error,
/// and the last result, which must be a final one.
pub async fn stream_answers(
    listen: &mut WsClient,
    audio: &[u8],
    frame_bytes: usize,
    end: &str,
) -> (Vec<Value>, Value) {
    let mut answers = Vec::new();
    for frame in audio.chunks(frame_bytes) {
        listen.send_binary(frame.to_vec()).await.expect("frame");
        let answer = listen.next_json(WAIT).await.expect("an answer per frame");
        assert!(answer.get("error").is_none(), "{answer}");
        answers.push(answer);
    }
    listen.send_json(json!({ end: 1 })).await.expect("end");
    let last = listen.next_json(WAIT).await.expect("the last result");
    assert!(last.get("text").is_some(), "{last}");
    (answers, last)
}

/// Streams `audio` in 0.2 s frames as vosk-server's `test.py` does, then
/// ends the utterance with `end` (`reset` for push-to-talk, `eof` for a
/// client that streamed continuously); every final result, in order.
pub async fn stream(listen: &mut WsClient, audio: &[u8], rate_hz: u32, end: &str) -> Vec<Value> {
    let frame_bytes = (rate_hz / 5 * 2) as usize;
    let (answers, last) = stream_answers(listen, audio, frame_bytes, end).await;
    let mut finals: Vec<Value> = answers
        .into_iter()
        .filter(|answer| answer.get("text").is_some())
        .collect();
    finals.push(last);
    finals
}

/// The first final result whose interpretation is `uncertain`, listening
/// continuously to an English session: the vocabulary said by a few voices
/// until one phrase comes through with too little confidence to act on
/// (`teachbot speech-report` counts how often that happens).
pub async fn first_uncertain_result(server: &TestServer, session: &TestSession) -> Option<Value> {
    let vocabulary = Vocabulary::builtin("en").expect("the English vocabulary");
    for (voice, words_per_minute) in [("en-gb", 130), ("en-us", 150), ("en-us+klatt3", 175)] {
        for phrase in vocabulary.grammar_phrases() {
            let mut listen = open_listen(server, session, RATE_HZ, "continuous").await;
            let audio = spoken(voice, words_per_minute, &phrase);
            let finals = stream(&mut listen, &audio, RATE_HZ, "eof").await;
            if let Some(found) = finals
                .into_iter()
                .find(|result| result["interpretation"]["kind"] == "uncertain")
            {
                return Some(found);
            }
        }
    }
    None
}
