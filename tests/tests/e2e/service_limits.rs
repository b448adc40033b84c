//! The limits that protect the server's memory: idle sessions leave memory
//! and come back from the database whole on their next use; at most so many
//! sessions are loaded (the least recently used idle one makes room, 503
//! when all are busy); at most so many are stored.

use std::time::Duration;

use serde_json::{json, Value};
use teachbot_e2e::server::TestServer;

const WAIT: Duration = Duration::from_secs(60);

async fn loaded_sessions(server: &TestServer) -> f64 {
    server
        .metric("teachbot_sessions_loaded")
        .await
        .expect("teachbot_sessions_loaded")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idle_session_leaves_memory_and_comes_back_whole() {
    let (server, client, session) =
        TestServer::start_fresh_with_english_session(&["--idle-evict-secs", "0.5"])
            .await
            .expect("server and session");
    client
        .start_episode(&session, "learn", 0.0, 300)
        .await
        .expect("learn");
    client.wait_until_idle(&session, WAIT).await.expect("idle");
    let policy_before = client.policy(&session).await.expect("policy");
    let episodes_before = client.episodes(&session).await.expect("episodes");
    assert_eq!(loaded_sessions(&server).await, 1.0);

    let deadline = tokio::time::Instant::now() + WAIT;
    while loaded_sessions(&server).await > 0.0 {
        assert!(
            tokio::time::Instant::now() < deadline,
            "the idle session stays in memory"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    // Its next use loads it from the database, learner and all.
    let policy_after = client.policy(&session).await.expect("policy");
    assert_eq!(policy_after, policy_before);
    assert_eq!(
        client.episodes(&session).await.expect("episodes"),
        episodes_before
    );
    assert_eq!(loaded_sessions(&server).await, 1.0);
    let second = client
        .start_episode(&session, "learn", 0.0, 300)
        .await
        .expect("learn again");
    assert_eq!(second["number"], 2, "{second}");
    client.wait_until_idle(&session, WAIT).await.expect("idle");
}

/// `GET /api/sessions/{id}`, retried while the server answers 503 (no room
/// yet), within a bound.
async fn status_once_loaded(
    client: &teachbot_e2e::server::TestClient,
    session: &teachbot_e2e::server::TestSession,
) -> Value {
    let deadline = tokio::time::Instant::now() + WAIT;
    loop {
        let answer = client
            .send(
                reqwest::Method::GET,
                &format!("/api/sessions/{}", session.id),
                Some(&session.token),
                None,
            )
            .await
            .expect("answer");
        match answer.status {
            200 => return answer.body,
            503 => assert!(tokio::time::Instant::now() < deadline, "never loaded"),
            other => panic!("unexpected {other}: {:?}", answer.body),
        }
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_loaded_sessions_are_bounded_and_busy_ones_are_never_evicted() {
    let server =
        TestServer::start_fresh(&["--max-loaded-sessions", "1", "--idle-evict-secs", "3600"])
            .await
            .expect("server starts");
    let client = server.client();
    let first = client.create_english_session().await.expect("first");
    let second = client
        .create_session(json!({"world": "t2", "language": "en"}))
        .await
        .expect("second");
    // The first is busy with a real-time episode.
    client
        .start_episode(&first, "learn", 1.0, 2400)
        .await
        .expect("learn");
    let refused = client
        .send(
            reqwest::Method::GET,
            &format!("/api/sessions/{}", second.id),
            Some(&second.token),
            None,
        )
        .await
        .expect("answer");
    assert_eq!(refused.status, 503, "{:?}", refused.body);
    assert_eq!(
        refused.body["error"]["code"], "unavailable",
        "{:?}",
        refused.body
    );
    let still: Value = client.status(&first).await.expect("first status");
    assert_eq!(
        still["phase"], "learn",
        "the busy session was not evicted: {still}"
    );

    // Idle (and past the few seconds a just-used session is kept), the first
    // makes room for the second, and back.
    let stopped = client.stop_episode(&first).await.expect("stop");
    assert_eq!(stopped.status, 200, "{:?}", stopped.body);
    let status = status_once_loaded(&client, &second).await;
    assert_eq!(status["world"], "t2");
    assert_eq!(loaded_sessions(&server).await, 1.0);
    let status = status_once_loaded(&client, &first).await;
    assert_eq!(status["episodes"], 1, "{status}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_stored_sessions_are_bounded() {
    let server = TestServer::start_fresh(&["--max-sessions", "2"])
        .await
        .expect("server starts");
    let client = server.client();
    for _ in 0..2 {
        client
            .create_session(json!({"world": "t1"}))
            .await
            .expect("session");
    }
    let refused = client
        .post_session(json!({"world": "t1"}))
        .await
        .expect("answer");
    assert_eq!(refused.status, 503, "{:?}", refused.body);
    assert_eq!(refused.body["error"]["code"], "unavailable");
    assert_eq!(
        server.metric("teachbot_sessions").await.expect("metric"),
        2.0
    );
}
