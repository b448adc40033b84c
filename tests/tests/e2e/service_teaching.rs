//! A person's teaching session end to end: the real server on port 0 with a
//! temporary database, driven over HTTP and the WebSocket as a client would.

use std::time::Duration;

use serde_json::{json, Value};
use teachbot_e2e::server::{TestClient, TestServer, TestSession, WsClient};

const WAIT: Duration = Duration::from_secs(60);

/// Says `text` and checks how it was understood.
async fn say_expecting(
    client: &TestClient,
    session: &TestSession,
    text: &str,
    kind: &str,
    action: Option<&str>,
) -> Value {
    let interpretation = client.say(session, text).await.expect("utterance accepted");
    assert_eq!(interpretation["kind"], kind, "{text:?}: {interpretation}");
    if let Some(action) = action {
        assert_eq!(
            interpretation["action"], action,
            "{text:?}: {interpretation}"
        );
    }
    interpretation
}

/// A trace by transcripts, then learning episodes with qualifiers, in one language.
async fn teach_a_session(language: &str, trace: &[(&str, &str)], end_word: &str, praise: &str) {
    let (server, client, session) =
        TestServer::start_fresh_with_session(&[], json!({"world": "t1", "language": language}))
            .await
            .expect("server and session created");
    let mut socket = WsClient::connect(&server, &session.id, &format!("token={}", session.token))
        .await
        .expect("socket");
    let hello = socket.next_json(WAIT).await.expect("hello");
    assert_eq!(hello["type"], "hello");
    assert_eq!(hello["can_send"], true);
    assert_eq!(hello["session"]["phase"], "idle");

    // A trace: the robot waits for the first command, then keeps doing the
    // last one until the end word.
    let started = client
        .start_episode(&session, "trace", 10.0, 4000)
        .await
        .expect("trace starts");
    assert_eq!(started["number"], 1);
    assert_eq!(started["mode"], "trace");
    for (text, action) in trace {
        let interpretation = say_expecting(&client, &session, text, "command", Some(action)).await;
        assert_eq!(interpretation["applied"], true, "{interpretation}");
        socket
            .wait_for("step", WAIT, |step| {
                step["components"][0]["action"] == *action
            })
            .await
            .expect("the robot does what it was told");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let stop = say_expecting(&client, &session, end_word, "command", Some("stop")).await;
    assert_eq!(stop["applied"], true);
    let ended = socket
        .wait_for("episode_ended", WAIT, |_| true)
        .await
        .expect("the trace ends");
    assert_eq!(ended["number"], 1);
    let status = client.wait_until_idle(&session, WAIT).await.expect("idle");
    assert!(status["states"].as_u64().unwrap_or(0) > 0, "{status}");

    let episodes = client.episodes(&session).await.expect("episodes");
    assert_eq!(episodes.len(), 1);
    let trace_episode = &episodes[0];
    assert_eq!(trace_episode["mode"], "trace");
    assert_eq!(trace_episode["status"], "ended");
    let trace_steps = trace_episode["steps"].as_i64().expect("steps");
    assert!(trace_steps > 0, "{trace_episode}");
    assert!(trace_episode["feedback_events"].as_i64().unwrap_or(0) >= trace.len() as i64);
    let logged = client.steps(&session, 1).await.expect("step log");
    assert_eq!(logged.len() as i64, trace_steps, "every step is logged");
    for (_, action) in trace {
        assert!(
            logged
                .iter()
                .any(|step| step["components"][0]["action"] == *action),
            "the log shows {action}"
        );
    }
    let states_after_trace = client.policy(&session).await.expect("policy")["states"]
        .as_array()
        .map_or(0, Vec::len);
    assert!(states_after_trace > 0);

    // Learning: a slow episode that hears a qualifier, then fast ones.
    client
        .start_episode(&session, "learn", 20.0, 400)
        .await
        .expect("learning starts");
    socket
        .wait_for("step", WAIT, |step| step["episode"] == 2)
        .await
        .expect("learning steps stream");
    let qualifier = say_expecting(&client, &session, praise, "qualifier", None).await;
    assert!(
        qualifier["reward"].as_f64().unwrap_or(0.0) > 0.0,
        "{qualifier}"
    );
    assert_eq!(qualifier["applied"], true, "{qualifier}");
    client.stop_episode(&session).await.expect("stop");
    for _ in 0..3 {
        client
            .start_episode(&session, "learn", 0.0, 600)
            .await
            .expect("fast learning starts");
        client.wait_until_idle(&session, WAIT).await.expect("idle");
    }
    let episodes = client.episodes(&session).await.expect("episodes");
    assert_eq!(episodes.len(), 5);
    assert!(
        episodes.iter().all(|e| e["status"] == "ended"),
        "{episodes:?}"
    );
    assert!(episodes[1]["user_reward"].as_f64().unwrap_or(0.0) > 0.0);
    let learned_steps = client.steps(&session, 2).await.expect("step log");
    assert!(
        learned_steps
            .iter()
            .any(|step| step["user_reward"].as_f64().unwrap_or(0.0) > 0.0),
        "the qualifier's reward is on a logged step"
    );
    let policy = client.policy(&session).await.expect("policy");
    let states = policy["states"].as_array().expect("states");
    assert!(states.len() > states_after_trace, "the policy grows");
    assert!(
        states.iter().any(|state| {
            ["forward", "backward", "left", "right"]
                .iter()
                .any(|a| state["q"][a].as_f64().unwrap_or(0.0) != 0.0)
        }),
        "learning moved some Q-values"
    );
    assert_eq!(states[0]["prototype"].as_array().map(Vec::len), Some(180));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_spanish_teacher_gives_a_trace_and_qualifiers_by_transcript() {
    teach_a_session(
        "es",
        &[
            ("avanzar", "forward"),
            ("ahora gira a la izquierda", "left"),
            ("hacia adelante", "forward"),
        ],
        "fin",
        "muy bien",
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_english_teacher_gives_a_trace_and_qualifiers_by_transcript() {
    teach_a_session(
        "en",
        &[
            ("go forward", "forward"),
            ("now turn left please", "left"),
            ("forward", "forward"),
        ],
        "end",
        "very good",
    )
    .await;
}
