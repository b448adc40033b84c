//! The voice channel as a person meets it: real recordings of people who say
//! no command (`../shared/speech/`, from CMU PocketSphinx's test data) must
//! teach nothing, and a result the recognizer is not
//! sure of must apply nothing and say so on `/listen` and the live socket.
//! Real server, real PocketSphinx with Debian's English model, real audio.

use std::path::PathBuf;
use std::time::Duration;

use serde_json::Value;
use teachbot::speech::audio::samples_to_le_bytes;
use teachbot::speech::wav::read_wav;
use teachbot_e2e::listen::{first_uncertain_result, open_listen, spoken, stream, RATE_HZ};
use teachbot_e2e::server::{TestServer, TestSession, WsClient};
use teachbot_e2e::workspace_root;

const WAIT: Duration = Duration::from_secs(60);

/// The shared folder of real recordings, beside the project's checkout (CI
/// lays a copy of `shared/` there too).
fn real_speech_dir() -> PathBuf {
    let dir = workspace_root().join("../shared/speech");
    assert!(
        dir.is_dir(),
        "the real recordings of people are expected in {} (the shared/ folder beside the checkout)",
        dir.display()
    );
    dir
}

/// Every recording of the shared folder: its name, rate and s16le bytes.
fn real_recordings() -> Vec<(String, u32, Vec<u8>)> {
    let mut recordings: Vec<(String, u32, Vec<u8>)> = std::fs::read_dir(real_speech_dir())
        .expect("read the recordings folder")
        .filter_map(Result::ok)
        .map(|entry| entry.path())
        .filter(|path| path.extension().is_some_and(|ext| ext == "wav"))
        .map(|path| {
            let bytes = std::fs::read(&path).expect("read a recording");
            let wav = read_wav(&bytes).expect("a 16-bit PCM WAV");
            assert_eq!(wav.channels, 1, "{} is mono", path.display());
            let name = path
                .file_name()
                .map(|name| name.to_string_lossy().into_owned())
                .unwrap_or_default();
            (name, wav.sample_rate_hz, samples_to_le_bytes(&wav.samples))
        })
        .collect();
    recordings.sort();
    assert!(
        recordings.len() >= 7,
        "seven recordings ship in shared/speech"
    );
    recordings
}

/// What the finals taught: every action and qualifier applied.
fn taught(finals: &[Value]) -> Vec<String> {
    finals
        .iter()
        .filter_map(|result| result.get("interpretation"))
        .flat_map(|interpretation| {
            ["action", "qualifier"]
                .into_iter()
                .filter_map(|key| interpretation[key].as_str().map(str::to_owned))
        })
        .collect()
}

/// A server, and an English session in a running trace: the phase in which
/// every command would move the robot and "stop" would end the trace.
async fn english_session_in_a_trace() -> (TestServer, TestSession) {
    let (server, client, session) = TestServer::start_fresh_with_english_session(&[])
        .await
        .expect("server and session");
    let status = client.status(&session).await.expect("status");
    assert_eq!(status["voice"], "pocketsphinx", "{status}");
    client
        .start_episode(&session, "trace", 1.0, 100_000)
        .await
        .expect("trace");
    (server, session)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_recordings_of_people_teach_nothing_with_push_to_talk_or_listening_on() {
    let (server, session) = english_session_in_a_trace().await;
    let client = server.client();
    let mut heard_anything = false;
    for (mode, end) in [("push_to_talk", "reset"), ("continuous", "eof")] {
        for (name, rate_hz, audio) in real_recordings() {
            let mut listen = open_listen(&server, &session, rate_hz, mode).await;
            let finals = stream(&mut listen, &audio, rate_hz, end).await;
            let texts: Vec<&str> = finals.iter().filter_map(|f| f["text"].as_str()).collect();
            heard_anything |= texts.iter().any(|text| !text.is_empty());
            assert_eq!(
                taught(&finals),
                Vec::<String>::new(),
                "{mode}: {name} holds no command, yet taught something; heard {texts:?}: {finals:?}"
            );
            for interpretation in finals.iter().filter_map(|f| f.get("interpretation")) {
                assert_eq!(
                    interpretation["applied"], false,
                    "{mode} {name}: {interpretation}"
                );
            }
        }
    }
    assert!(
        heard_anything,
        "the recognizer heard words in the recordings (it was listening)"
    );
    // Nothing ended the trace: no "stop" was heard.
    let status = client.status(&session).await.expect("status");
    assert_eq!(status["phase"], "trace", "{status}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_uncertain_result_applies_nothing_and_says_so_on_listen_and_the_live_socket() {
    let (server, session) = english_session_in_a_trace().await;
    let mut live = WsClient::connect(&server, &session.id, &format!("token={}", session.token))
        .await
        .expect("live socket");
    let uncertain = first_uncertain_result(&server, &session).await;
    let result = uncertain.expect("some phrase is heard without enough confidence");
    let interpretation = &result["interpretation"];
    assert_eq!(interpretation["applied"], false, "{result}");
    for key in ["action", "qualifier", "reward"] {
        assert!(interpretation[key].is_null(), "{key}: {result}");
    }
    let guess = &interpretation["guess"];
    assert!(
        guess["action"].is_string() || guess["qualifier"].is_string(),
        "the best guess is given: {result}"
    );
    let confidence = guess["confidence"]
        .as_f64()
        .expect("the guess's confidence");
    assert!((0.0..1.0).contains(&confidence), "{result}");
    // The words' confidences on /listen are the recognizer's, not 1.
    assert!(
        result["result"]
            .as_array()
            .is_some_and(|words| words.iter().any(|w| w["conf"].as_f64() < Some(1.0))),
        "{result}"
    );
    let shown = live
        .wait_for("interpretation", WAIT, |m| m["kind"] == "uncertain")
        .await
        .expect("the live socket shows the uncertain result");
    assert_eq!(shown["applied"], false, "{shown}");
    assert_eq!(shown["guess"], interpretation["guess"], "{shown}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn go_forward_ten_meters_in_several_voices_never_drives_backward() {
    // Issue 16's first report: "go forward ten meters" was heard as "go
    // forward reverse", and the robot drove backward. Whatever is heard,
    // nothing but forward may be applied. (That forward itself is applied
    // is the goal, not reached yet: docs/speech.md.)
    let (server, session) = english_session_in_a_trace().await;
    let mut outcomes = Vec::new();
    for (voice, words_per_minute) in [
        ("en-us", 150),
        ("en-us+klatt", 150),
        ("en-us+klatt3", 175),
        ("en-gb", 130),
    ] {
        let audio = spoken(voice, words_per_minute, "go forward ten meters");
        let mut listen = open_listen(&server, &session, RATE_HZ, "push_to_talk").await;
        let finals = stream(&mut listen, &audio, RATE_HZ, "reset").await;
        let applied: Vec<String> = finals
            .iter()
            .filter_map(|f| f.get("interpretation"))
            .filter(|interpretation| interpretation["applied"] == true)
            .flat_map(|interpretation| {
                ["action", "qualifier"]
                    .into_iter()
                    .filter_map(|key| interpretation[key].as_str().map(str::to_owned))
                    .collect::<Vec<_>>()
            })
            .collect();
        let texts: Vec<String> = finals
            .iter()
            .filter_map(|f| f["text"].as_str().map(str::to_owned))
            .collect();
        outcomes.push((voice, applied, texts));
    }
    println!("go forward ten meters: {outcomes:?}");
    for (voice, applied, texts) in &outcomes {
        assert!(
            applied.iter().all(|taught| taught == "forward"),
            "{voice}: heard {texts:?}, applied {applied:?}; all: {outcomes:?}"
        );
    }
}
