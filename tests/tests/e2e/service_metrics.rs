//! `/metrics` counts what the server does: sessions, steps, episodes,
//! utterances by source, open sockets and recognition latency, in
//! Prometheus's text format.

use std::time::Duration;

use serde_json::json;
use teachbot_e2e::server::{metric_sample, TestServer, WsClient};
use teachbot_e2e::speech::spoken_wav;

const WAIT: Duration = Duration::from_secs(30);

/// The value of the sample `name` (with its labels) in an exposition.
fn sample(text: &str, name: &str) -> f64 {
    metric_sample(text, name).unwrap_or_else(|| panic!("no sample {name} in\n{text}"))
}

async fn scrape(server: &TestServer) -> String {
    let response = reqwest::get(format!("{}/metrics", server.base_url))
        .await
        .expect("GET /metrics");
    assert_eq!(response.status().as_u16(), 200);
    let content_type = response
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default()
        .to_string();
    assert!(
        content_type.starts_with("text/plain; version=0.0.4"),
        "{content_type}"
    );
    response.text().await.expect("body")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_count_sessions_steps_episodes_utterances_sockets_and_recognition() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let empty = scrape(&server).await;
    assert_eq!(sample(&empty, "teachbot_sessions"), 0.0);
    assert_eq!(sample(&empty, "teachbot_steps_total"), 0.0);

    let client = server.client();
    let session = client.create_english_session().await.expect("session");
    client
        .create_session(json!({"world": "t2"}))
        .await
        .expect("second session");
    let mut socket = WsClient::connect(&server, &session.id, &format!("token={}", session.token))
        .await
        .expect("socket");
    socket.next_json(WAIT).await.expect("hello");

    client
        .start_episode(&session, "trace", 1.0, 2400)
        .await
        .expect("trace");
    client
        .say(&session, "go forward")
        .await
        .expect("rest utterance");
    socket
        .send_json(json!({"type": "transcript", "text": "turn left"}))
        .await
        .expect("ws utterance");
    let wav = spoken_wav("en", "turn right", 16_000, 1).expect("speech");
    let heard = client
        .send_raw(
            &format!("/api/sessions/{}/audio", session.id),
            Some(&session.token),
            "audio/wav",
            wav,
        )
        .await
        .expect("audio");
    assert_eq!(heard.status, 200, "{:?}", heard.body);
    let stopped = client.stop_episode(&session).await.expect("stop");
    assert_eq!(stopped.status, 200, "{:?}", stopped.body);
    let episodes = client.episodes(&session).await.expect("episodes");
    let steps = episodes[0]["steps"].as_f64().expect("steps");
    assert!(steps > 0.0, "{episodes:?}");

    let text = scrape(&server).await;
    assert_eq!(sample(&text, "teachbot_sessions"), 2.0);
    assert_eq!(sample(&text, "teachbot_sessions_loaded"), 1.0);
    assert_eq!(sample(&text, "teachbot_episodes_running"), 0.0);
    assert_eq!(sample(&text, "teachbot_episodes_ended_total"), 1.0);
    assert_eq!(sample(&text, "teachbot_steps_total"), steps);
    assert_eq!(
        sample(&text, "teachbot_utterances_total{source=\"rest\"}"),
        1.0
    );
    assert_eq!(
        sample(&text, "teachbot_utterances_total{source=\"ws\"}"),
        1.0
    );
    assert!(
        sample(&text, "teachbot_utterances_total{source=\"speech\"}") >= 1.0,
        "{text}"
    );
    assert_eq!(sample(&text, "teachbot_live_sockets"), 1.0);
    let decodes = sample(&text, "teachbot_recognition_seconds_count");
    assert!(decodes >= 10.0, "one call per 0.1 s of audio: {decodes}");
    assert_eq!(
        sample(&text, "teachbot_recognition_seconds_bucket{le=\"+Inf\"}"),
        decodes
    );
    assert!(sample(&text, "teachbot_recognition_seconds_sum") > 0.0);

    drop(socket);
    let deadline = tokio::time::Instant::now() + WAIT;
    loop {
        let text = scrape(&server).await;
        if sample(&text, "teachbot_live_sockets") == 0.0 {
            break;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "the closed socket is still counted"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}
