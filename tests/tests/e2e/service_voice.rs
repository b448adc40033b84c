//! The voice channel end to end: espeak-ng speaks the vocabulary, the audio
//! streams over `/listen` in 0.1 s frames (vosk-server's protocol), the real
//! recognizer (PocketSphinx for English, Vosk with the Korean model for
//! Korean) hears it, and the robot acts on what was heard.

use std::time::Duration;

use serde_json::{json, Value};
use teachbot_e2e::server::{TestClient, TestServer, TestSession, WsClient};
use teachbot_e2e::speech::{silence, spoken_wav, synthesize, white_noise};
use teachbot_e2e::workspace_root;

const WAIT: Duration = Duration::from_secs(60);
const RATE_HZ: u32 = 16_000;

/// Every (phrase, meaning) of a vocabulary file.
fn vocabulary_phrases(language: &str) -> Vec<(String, String)> {
    let path = workspace_root().join(format!("server/vocab/{language}.toml"));
    let text = std::fs::read_to_string(&path).expect("vocabulary file");
    let file: toml::Value = toml::from_str(&text).expect("vocabulary TOML");
    let mut phrases = Vec::new();
    for entry in file["entry"].as_array().expect("entries") {
        let meaning = entry["meaning"].as_str().expect("meaning").to_string();
        for phrase in entry["phrases"].as_array().expect("phrases") {
            phrases.push((phrase.as_str().expect("text").to_string(), meaning.clone()));
        }
    }
    phrases
}

/// The meaning an interpretation found: "forget" (alone), the command's
/// action or the qualifier.
fn heard_meaning(interpretation: &Value) -> Option<String> {
    if interpretation["kind"] == "forget" && interpretation["action"].is_null() {
        return Some("forget".to_string());
    }
    interpretation["action"]
        .as_str()
        .or_else(|| interpretation["qualifier"].as_str())
        .map(str::to_string)
}

/// `/listen` for a push-to-talk client: every test here ends utterances
/// with `reset`.
async fn open_listen(server: &TestServer, session: &TestSession, rate_hz: u32) -> WsClient {
    teachbot_e2e::listen::open_listen(server, session, rate_hz, "push_to_talk").await
}

/// Streams `audio` in 0.1 s frames and ends the utterance with `reset`
/// (push-to-talk, as the config says); returns every final result, the last one included.
async fn speak(listen: &mut WsClient, audio: &[u8], rate_hz: u32) -> Vec<Value> {
    let frame_bytes = (rate_hz / 10 * 2) as usize;
    let (answers, last) =
        teachbot_e2e::listen::stream_answers(listen, audio, frame_bytes, "reset").await;
    let mut finals = Vec::new();
    // Every answer that is not a final result is a partial one.
    for answer in answers {
        if answer.get("text").is_some() {
            finals.push(answer);
        } else {
            assert!(answer.get("partial").is_some(), "{answer}");
        }
    }
    finals.push(last);
    finals
}

/// Speaks every phrase of `language`'s vocabulary to an idle session and
/// returns the share whose meaning was heard right.
async fn vocabulary_accuracy(
    client: &TestClient,
    server: &TestServer,
    language: &str,
    engine: &str,
) -> f64 {
    let session = client
        .create_session(json!({"world": "t1", "language": language}))
        .await
        .expect("session");
    let status = client.status(&session).await.expect("status");
    assert_eq!(status["voice"], engine, "{status}");
    let mut listen = open_listen(server, &session, RATE_HZ).await;
    let phrases = vocabulary_phrases(language);
    let mut right = 0;
    let mut misses = Vec::new();
    for (phrase, meaning) in &phrases {
        let audio = synthesize(language, phrase, RATE_HZ, 0.3).expect("speech");
        let finals = speak(&mut listen, &audio, RATE_HZ).await;
        let heard: Vec<String> = finals
            .iter()
            .filter_map(|f| f.get("interpretation").and_then(heard_meaning))
            .collect();
        if heard.last() == Some(meaning) {
            right += 1;
        } else {
            let texts: Vec<&str> = finals.iter().filter_map(|f| f["text"].as_str()).collect();
            misses.push(format!("{phrase:?} ({meaning}) heard as {texts:?}"));
        }
    }
    let accuracy = right as f64 / phrases.len() as f64;
    println!(
        "{engine} ({language}): {right} of {} phrases heard right ({:.1}%); misses: {misses:?}",
        phrases.len(),
        accuracy * 100.0
    );
    accuracy
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_whole_vocabulary_is_heard_through_listen_in_every_language() {
    let dir = tempfile::tempdir().expect("temp dir");
    // The whole vocabulary goes through one stream as fast as it is
    // synthesized, faster than any microphone: no pace limit here.
    let server = TestServer::start_with_args(
        &dir.path().join("teachbot.db"),
        "127.0.0.1:0",
        &["--max-audio-speed", "0"],
    )
    .await
    .expect("server starts");
    let client = server.client();
    let english = vocabulary_accuracy(&client, &server, "en", "pocketsphinx").await;
    let spanish = vocabulary_accuracy(&client, &server, "es", "pocketsphinx").await;
    let korean = vocabulary_accuracy(&client, &server, "ko", "vosk").await;
    assert!(
        english >= 0.9,
        "PocketSphinx heard {:.1}% of the English vocabulary",
        english * 100.0
    );
    // Spanish's goal is 90% too (issue 16), not reached yet: 86% when this
    // was written (docs/speech.md). This floor keeps what it has.
    assert!(
        spanish >= 0.8,
        "PocketSphinx heard {:.1}% of the Spanish vocabulary",
        spanish * 100.0
    );
    assert!(
        korean >= 0.9,
        "Vosk heard {:.1}% of the Korean vocabulary",
        korean * 100.0
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_spoken_command_moves_the_robot_in_english_spanish_and_korean() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let client = server.client();
    for (language, engine, command, action, rate_hz) in [
        ("en", "pocketsphinx", "turn left", "left", 44_100),
        ("es", "pocketsphinx", "gira a la izquierda", "left", 16_000),
        ("ko", "vosk", "왼쪽", "left", 16_000),
    ] {
        let session = client
            .create_session(json!({"world": "t1", "language": language}))
            .await
            .expect("session");
        // The session names the engine that serves its language.
        assert_eq!(
            client.status(&session).await.expect("status")["voice"],
            engine,
            "{language}"
        );
        let mut live = WsClient::connect(&server, &session.id, &format!("token={}", session.token))
            .await
            .expect("live socket");
        client
            .start_episode(&session, "trace", 10.0, 4000)
            .await
            .expect("trace");
        let mut listen = open_listen(&server, &session, rate_hz).await;
        let audio = synthesize(language, command, rate_hz, 0.3).expect("speech");
        let finals = speak(&mut listen, &audio, rate_hz).await;
        let applied = finals
            .iter()
            .filter_map(|f| f.get("interpretation"))
            .find(|i| i["action"] == action)
            .unwrap_or_else(|| panic!("{language}: {command:?} not heard: {finals:?}"));
        assert_eq!(applied["applied"], true, "{applied}");
        let interpretation = live
            .wait_for("interpretation", WAIT, |m| m["action"] == action)
            .await
            .expect("the live socket shows what was heard");
        assert_eq!(interpretation["episode"], 1);
        live.wait_for("step", WAIT, |step| {
            step["components"][0]["action"] == action
        })
        .await
        .expect("the robot does it");
        listen.send_json(json!({"eof": 1})).await.expect("eof");
        let last = listen.next_json(WAIT).await.expect("last result");
        assert!(last.get("text").is_some(), "{last}");
        assert!(listen.is_closed(WAIT).await, "eof closes the stream");
        client.stop_episode(&session).await.expect("stop");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_audio_gets_clear_errors_and_the_stream_goes_on() {
    let (server, client, session) = TestServer::start_fresh_with_english_session(&[])
        .await
        .expect("server and session");
    let mut listen = WsClient::connect_path(
        &server,
        &session.id,
        "listen",
        &format!("token={}", session.token),
    )
    .await
    .expect("listen socket");
    let expect_error = |answer: Value, code: &str| {
        assert_eq!(answer["error"]["code"], code, "{answer}");
        assert!(answer["error"]["message"]
            .as_str()
            .is_some_and(|m| !m.is_empty()));
    };

    listen
        .send_binary(silence(RATE_HZ, 0.1))
        .await
        .expect("frame");
    expect_error(listen.next_json(WAIT).await.expect("answer"), "no_config");
    for rate in [4_000, 96_000] {
        listen
            .send_json(json!({"config": {"sample_rate": rate}}))
            .await
            .expect("config");
        expect_error(
            listen.next_json(WAIT).await.expect("answer"),
            "invalid_sample_rate",
        );
    }
    listen.send_text("{\"config\": {}}").await.expect("config");
    expect_error(
        listen.next_json(WAIT).await.expect("answer"),
        "invalid_config",
    );
    listen.send_text("not json").await.expect("text");
    expect_error(
        listen.next_json(WAIT).await.expect("answer"),
        "invalid_message",
    );

    listen
        .send_json(json!({"config": {"sample_rate": RATE_HZ}}))
        .await
        .expect("config");
    listen.send_binary(vec![0; 3201]).await.expect("odd frame");
    expect_error(
        listen.next_json(WAIT).await.expect("answer"),
        "invalid_audio",
    );
    listen
        .send_binary(vec![0; 10 * 1024 * 1024])
        .await
        .expect("10 MB frame");
    expect_error(
        listen.next_json(WAIT).await.expect("answer"),
        "frame_too_large",
    );

    // Silence and noise are heard as nothing, not as commands.
    for audio in [silence(RATE_HZ, 1.5), white_noise(RATE_HZ, 1.5, 3000)] {
        let finals = speak(&mut listen, &audio, RATE_HZ).await;
        for result in &finals {
            let command = result
                .get("interpretation")
                .and_then(|i| i["action"].as_str());
            assert_eq!(command, None, "{result}");
        }
    }

    // After all that the same stream still hears a command.
    let audio = synthesize("en", "stop", RATE_HZ, 0.3).expect("speech");
    let finals = speak(&mut listen, &audio, RATE_HZ).await;
    assert!(
        finals.iter().any(|f| f
            .get("interpretation")
            .is_some_and(|i| i["action"] == "stop")),
        "{finals:?}"
    );
    let status = client.status(&session).await.expect("the session goes on");
    assert_eq!(status["phase"], "idle");

    // A flood far faster than a microphone: past the 10 s burst, frames are
    // dropped with an error at 10x real time, and the stream goes on.
    let mut flood = open_listen(&server, &session, RATE_HZ).await;
    let frame = silence(RATE_HZ, 0.1);
    let mut too_fast = 0;
    for _ in 0..200 {
        flood.send_binary(frame.clone()).await.expect("frame");
        let answer = flood.next_json(WAIT).await.expect("answer");
        if answer["error"]["code"] == "audio_too_fast" {
            too_fast += 1;
        }
    }
    assert!(
        too_fast >= 50,
        "20 s of audio in a moment: {too_fast} frames dropped"
    );
    flood.send_json(json!({"eof": 1})).await.expect("eof");
    let last = flood.next_json(WAIT).await.expect("final");
    assert!(last.get("text").is_some(), "{last}");

    // A language with no engine (Vosk only, and no Spanish Vosk model):
    // voice is unavailable, transcripts still work.
    let vosk_only = TestServer::start_fresh(&["--recognizer", "vosk"])
        .await
        .expect("server starts");
    let server = &vosk_only;
    let client = server.client();
    let spanish = client
        .create_session(json!({"world": "t1", "language": "es"}))
        .await
        .expect("session");
    assert_eq!(
        client.status(&spanish).await.expect("status")["voice"],
        Value::Null
    );
    let refused = WsClient::connect_path(
        server,
        &spanish.id,
        "listen",
        &format!("token={}", spanish.token),
    )
    .await;
    assert!(refused.is_err(), "no engine for es: the upgrade is refused");
    let response = client
        .send(
            reqwest::Method::GET,
            &format!("/api/sessions/{}/listen", spanish.id),
            Some(&spanish.token),
            None,
        )
        .await
        .expect("answer");
    assert_eq!(response.status, 409, "{:?}", response.body);
    let heard = client.say(&spanish, "avanzar").await.expect("transcript");
    assert_eq!(heard["action"], "forward");
}

/// Where the chunk `id` starts in a WAV file.
fn chunk_offset(wav: &[u8], id: &[u8; 4]) -> usize {
    wav.windows(4)
        .position(|window| window == id)
        .unwrap_or_else(|| panic!("no {id:?} chunk"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recorded_wav_is_heard_and_broken_files_get_clear_errors() {
    // The server must outlive the test's requests, though none names it.
    let (_server, client, session) = TestServer::start_fresh_with_english_session(&[])
        .await
        .expect("server and session");
    let path = format!("/api/sessions/{}/audio", session.id);
    let post = |body: Vec<u8>| client.send_raw(&path, Some(&session.token), "audio/wav", body);

    // A stereo 44.1 kHz recording, as a phone or a desktop recorder makes it,
    // commands the robot during a trace.
    client
        .start_episode(&session, "trace", 10.0, 4000)
        .await
        .expect("trace");
    let wav = spoken_wav("en", "turn right", 44_100, 2).expect("a WAV");
    let heard = post(wav.clone()).await.expect("answer");
    assert_eq!(heard.status, 200, "{:?}", heard.body);
    assert_eq!(heard.body["sample_rate"], 44_100);
    assert_eq!(heard.body["channels"], 2);
    let results = heard.body["results"].as_array().expect("results");
    let applied = results
        .iter()
        .find(|r| r["interpretation"]["action"] == "right")
        .unwrap_or_else(|| panic!("\"turn right\" not heard: {results:?}"));
    assert_eq!(applied["interpretation"]["applied"], true, "{applied}");
    assert!(applied["result"][0]["word"].is_string(), "{applied}");
    client.stop_episode(&session).await.expect("stop");

    // Broken files: each a 400 with its own code and a message; the session
    // and the endpoint go on.
    let expect_refused = |response: teachbot_e2e::server::JsonResponse, status: u16, code: &str| {
        assert_eq!(response.status, status, "{:?}", response.body);
        assert_eq!(response.body["error"]["code"], code, "{:?}", response.body);
        assert!(response.body["error"]["message"]
            .as_str()
            .is_some_and(|m| !m.is_empty()));
    };
    let truncated = wav[..wav.len() / 2].to_vec();
    let response = post(truncated).await.expect("answer");
    expect_refused(response.clone(), 400, "invalid_wav");
    assert!(
        response.body["error"]["message"]
            .as_str()
            .is_some_and(|m| m.contains("truncated")),
        "{:?}",
        response.body
    );
    expect_refused(
        post(b"not a wav at all".to_vec()).await.expect("answer"),
        400,
        "invalid_wav",
    );
    expect_refused(
        post(wav[..40].to_vec()).await.expect("answer"),
        400,
        "invalid_wav",
    );
    let fmt = chunk_offset(&wav, b"fmt ");
    let mut float_wav = wav.clone();
    float_wav[fmt + 8] = 3; // format tag: IEEE float
    expect_refused(post(float_wav).await.expect("answer"), 400, "invalid_wav");
    let mut slow_wav = spoken_wav("en", "stop", 16_000, 1).expect("a WAV");
    let fmt = chunk_offset(&slow_wav, b"fmt ");
    slow_wav[fmt + 12..fmt + 16].copy_from_slice(&4_000u32.to_le_bytes());
    expect_refused(
        post(slow_wav).await.expect("answer"),
        400,
        "invalid_sample_rate",
    );
    expect_refused(post(Vec::new()).await.expect("answer"), 400, "invalid_wav");
    let mut huge = wav.clone();
    huge.resize(20 << 20, 0);
    expect_refused(post(huge).await.expect("answer"), 413, "payload_too_large");

    // Silence is heard as nothing.
    let mut quiet = spoken_wav("en", "stop", 16_000, 1).expect("a WAV");
    let data = chunk_offset(&quiet, b"data");
    quiet[data + 8..].fill(0);
    let response = post(quiet).await.expect("answer");
    assert_eq!(response.status, 200, "{:?}", response.body);
    for result in response.body["results"].as_array().expect("results") {
        assert_eq!(result["interpretation"]["action"], Value::Null, "{result}");
    }

    // After all that, the same session still hears a recording.
    let again = post(spoken_wav("en", "stop", 16_000, 1).expect("a WAV"))
        .await
        .expect("answer");
    assert_eq!(again.status, 200, "{:?}", again.body);
    assert!(
        again.body["results"]
            .as_array()
            .is_some_and(|r| r.iter().any(|r| r["interpretation"]["action"] == "stop")),
        "{:?}",
        again.body
    );
    let status = client.status(&session).await.expect("the session goes on");
    assert_eq!(status["phase"], "idle");
}
