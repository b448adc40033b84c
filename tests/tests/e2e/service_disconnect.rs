//! The trace's watchdog: a teacher whose connection drops mid-trace leaves a
//! robot that halts at once, and a trace that ends cleanly (`teacher_lost`)
//! if no teacher is back within the grace period; back in time, the trace
//! goes on. Reconnecting resumes the session either way.

use std::time::Duration;

use serde_json::{json, Value};
use teachbot_e2e::server::{TestClient, TestServer, TestSession, WsClient};

const WAIT: Duration = Duration::from_secs(30);

/// The running episode's step count, or `None` when nothing runs.
async fn running_steps(client: &TestClient, session: &TestSession) -> Option<i64> {
    let status = client.status(session).await.expect("status");
    status["current_episode"]["steps"].as_i64()
}

/// Opens a teacher socket, starts a real-time trace and drives forward
/// until a few steps are taken.
async fn trace_going_forward(server: &TestServer, session: &TestSession) -> WsClient {
    let client = server.client();
    let mut socket = WsClient::connect(server, &session.id, &format!("token={}", session.token))
        .await
        .expect("socket");
    socket.next_json(WAIT).await.expect("hello");
    client
        .start_episode(session, "trace", 1.0, 4000)
        .await
        .expect("trace");
    socket
        .send_json(json!({"type": "command", "action": "forward"}))
        .await
        .expect("forward");
    let deadline = tokio::time::Instant::now() + WAIT;
    while running_steps(&client, session).await.unwrap_or(0) < 4 {
        assert!(
            tokio::time::Instant::now() < deadline,
            "the trace does not move"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    socket
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lost_teacher_halts_the_robot_and_ends_the_trace_cleanly() {
    let (server, client, session) = TestServer::start_fresh_with_english_session(&[])
        .await
        .expect("server and session");
    let socket = trace_going_forward(&server, &session).await;

    // The page goes away without a word.
    drop(socket);
    tokio::time::sleep(Duration::from_millis(300)).await;
    let halted_at = running_steps(&client, &session)
        .await
        .expect("still a trace");
    tokio::time::sleep(Duration::from_millis(1000)).await;
    assert_eq!(
        running_steps(&client, &session).await,
        Some(halted_at),
        "the robot halts while the teacher is gone"
    );

    // After the grace period the trace is over, its steps on record.
    let status = client.wait_until_idle(&session, WAIT).await.expect("idle");
    assert_eq!(status["episodes"], 1, "{status}");
    let episodes = client.episodes(&session).await.expect("episodes");
    assert_eq!(episodes[0]["status"], "ended", "{episodes:?}");
    assert_eq!(episodes[0]["end_reason"], "teacher_lost", "{episodes:?}");
    assert_eq!(
        episodes[0]["steps"].as_i64(),
        Some(halted_at),
        "{episodes:?}"
    );
    let steps = client.steps(&session, 1).await.expect("steps");
    assert_eq!(steps.len() as i64, halted_at);

    // The teacher comes back: the session goes on with a new trace.
    let mut socket = trace_going_forward(&server, &session).await;
    let hello_or_step: Value = socket.next_json(WAIT).await.expect("live message");
    assert!(hello_or_step["type"].is_string(), "{hello_or_step}");
    let status = client.status(&session).await.expect("status");
    assert_eq!(status["current_episode"]["number"], 2, "{status}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_teacher_back_within_the_grace_period_keeps_the_trace() {
    let (server, client, session) = TestServer::start_fresh_with_english_session(&[])
        .await
        .expect("server and session");
    let socket = trace_going_forward(&server, &session).await;
    drop(socket);
    tokio::time::sleep(Duration::from_millis(500)).await;
    let mut socket = WsClient::connect(&server, &session.id, &format!("token={}", session.token))
        .await
        .expect("reconnect");
    socket.next_json(WAIT).await.expect("hello");
    let halted_at = running_steps(&client, &session)
        .await
        .expect("still a trace");
    // Past the grace period the trace is still on, the robot waiting.
    tokio::time::sleep(Duration::from_millis(2500)).await;
    assert_eq!(running_steps(&client, &session).await, Some(halted_at));
    // The next command moves it again.
    socket
        .send_json(json!({"type": "command", "action": "left"}))
        .await
        .expect("left");
    let deadline = tokio::time::Instant::now() + WAIT;
    while running_steps(&client, &session).await.unwrap_or(0) <= halted_at {
        assert!(
            tokio::time::Instant::now() < deadline,
            "the trace does not go on"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    // A trace over REST alone has no connection to lose: the watchdog
    // leaves it be.
    drop(socket);
    let stopped = client.stop_episode(&session).await.expect("stop");
    assert_eq!(stopped.status, 200, "{:?}", stopped.body);
    client
        .start_episode(&session, "trace", 1.0, 4000)
        .await
        .expect("REST trace");
    client.say(&session, "go forward").await.expect("forward");
    tokio::time::sleep(Duration::from_millis(3000)).await;
    let status = client.status(&session).await.expect("status");
    assert_eq!(status["phase"], "trace", "{status}");
    assert!(
        status["current_episode"]["steps"].as_i64().unwrap_or(0) > 4,
        "{status}"
    );
}
