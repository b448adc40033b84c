//! Bad requests get clear JSON errors with fitting statuses, and bad socket
//! messages get an error message on a socket that stays open.

use std::time::Duration;

use serde_json::{json, Value};
use teachbot_e2e::server::{JsonResponse, TestServer, WsClient};

const WAIT: Duration = Duration::from_secs(30);

fn assert_error(response: &JsonResponse, status: u16, code: &str, mentions: &str) {
    assert_eq!(response.status, status, "{:?}", response.body);
    assert_eq!(response.body["error"]["code"], code, "{:?}", response.body);
    let message = response.body["error"]["message"].as_str().unwrap_or("");
    assert!(
        message.contains(mentions),
        "message {message:?} should mention {mentions:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_get_json_errors_with_fitting_statuses() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let client = server.client();
    let get = reqwest::Method::GET;
    let post = reqwest::Method::POST;
    let session = client
        .create_session(json!({"world": "t2"}))
        .await
        .expect("session");
    let other = client
        .create_english_session()
        .await
        .expect("another session");
    let path = format!("/api/sessions/{}", session.id);

    // Tokens: missing or wrong is 401, whether or not the session exists.
    for (id, token) in [
        (session.id.as_str(), None),
        (session.id.as_str(), Some("not-a-token")),
        ("no-such-session", None),
        ("no-such-session", Some("not-a-token")),
        (session.id.as_str(), Some(session.watch_token.as_str())),
    ] {
        let response = client
            .send(get.clone(), &format!("/api/sessions/{id}"), token, None)
            .await
            .expect("answer");
        assert_error(&response, 401, "unauthorized", "token");
    }
    // A valid token asking for another or an unknown session: 404.
    for id in [other.id.as_str(), "no-such-session"] {
        let response = client
            .send(
                get.clone(),
                &format!("/api/sessions/{id}"),
                Some(&session.token),
                None,
            )
            .await
            .expect("answer");
        assert_error(&response, 404, "not_found", "no session");
    }
    let response = client
        .send(
            get.clone(),
            &format!("{path}/episodes/7/steps"),
            Some(&session.token),
            None,
        )
        .await
        .expect("answer");
    assert_error(&response, 404, "not_found", "episode 7");
    let response = client
        .send(
            get.clone(),
            &format!("{path}/episodes/seven/steps"),
            Some(&session.token),
            None,
        )
        .await
        .expect("answer");
    assert_error(&response, 400, "invalid_episode_number", "seven");
    let response = client
        .send(get.clone(), "/api/nothing-here", None, None)
        .await
        .expect("answer");
    assert_error(&response, 404, "not_found", "path");

    // Malformed JSON and wrong fields.
    let response = client
        .send_raw("/api/sessions", None, "application/json", "{\"world\": ")
        .await
        .expect("answer");
    assert_error(&response, 400, "invalid_json", "");
    let response = client
        .send_raw("/api/sessions", None, "text/plain", "{\"world\": \"t1\"}")
        .await
        .expect("answer");
    assert_error(&response, 400, "missing_content_type", "");
    let response = client
        .send(
            post.clone(),
            "/api/sessions",
            None,
            Some(json!({"world": 1})),
        )
        .await
        .expect("answer");
    assert_error(&response, 400, "invalid_request", "world");
    let response = client
        .send(
            post.clone(),
            "/api/sessions",
            None,
            Some(json!({"world": "t1", "colour": "red"})),
        )
        .await
        .expect("answer");
    assert_error(&response, 400, "invalid_request", "colour");

    // Unknown names and out-of-range values.
    for (body, code, mentions) in [
        (json!({"world": "t9"}), "unknown_world", "t9"),
        (
            json!({"world": "t1", "language": "fr"}),
            "unknown_language",
            "fr",
        ),
        (
            json!({"world": "t1", "params": {"alpha": 3.0}}),
            "invalid_params",
            "alpha",
        ),
        (
            json!({"world": "t1", "params": {"gamma": -0.5}}),
            "invalid_params",
            "gamma",
        ),
        (
            json!({"world": "t1", "params": {"speed_of_light": 1}}),
            "invalid_params",
            "speed_of_light",
        ),
        (
            json!({"world": "t1", "params": {"actions": "jumping"}}),
            "invalid_params",
            "actions",
        ),
    ] {
        let response = client
            .send(post.clone(), "/api/sessions", None, Some(body))
            .await
            .expect("answer");
        assert_error(&response, 400, code, mentions);
    }
    let episodes = format!("{path}/episodes");
    for (body, code, mentions) in [
        (json!({"mode": "dance"}), "unknown_mode", "dance"),
        (
            json!({"mode": "learn", "speed": -1.0}),
            "invalid_speed",
            "speed",
        ),
        (
            json!({"mode": "learn", "max_steps": 0}),
            "invalid_max_steps",
            "max_steps",
        ),
        (
            json!({"mode": "learn", "max_steps": 10_000_000}),
            "invalid_max_steps",
            "max_steps",
        ),
    ] {
        let response = client
            .send(post.clone(), &episodes, Some(&session.token), Some(body))
            .await
            .expect("answer");
        assert_error(&response, 400, code, mentions);
    }
    let response = client
        .send(
            post.clone(),
            &format!("{path}/utterances"),
            Some(&session.token),
            Some(json!({"text": "  "})),
        )
        .await
        .expect("answer");
    assert_error(&response, 400, "empty_text", "empty");

    // Phase conflicts: no episode to stop; a second episode while one runs.
    let response = client.stop_episode(&session).await.expect("answer");
    assert_error(&response, 409, "conflict", "no episode");
    client
        .start_episode(&session, "learn", 1.0, 2000)
        .await
        .expect("an episode starts");
    let response = client
        .send(
            post.clone(),
            &episodes,
            Some(&session.token),
            Some(json!({"mode": "learn"})),
        )
        .await
        .expect("answer");
    assert_error(&response, 409, "conflict", "still running");
    let stopped = client.stop_episode(&session).await.expect("stop");
    assert_eq!(stopped.status, 200, "{:?}", stopped.body);
    assert_eq!(stopped.body["end_reason"], "stopped");

    // An utterance nobody understands is an answer, not an error.
    let unknown = client
        .say(&session, "qué bonito día")
        .await
        .expect("answer");
    assert_eq!(unknown["kind"], "unknown");
    assert_eq!(unknown["applied"], false);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_socket_messages_get_an_error_and_the_socket_stays_open() {
    let (server, client, session) =
        TestServer::start_fresh_with_session(&[], json!({"world": "t1", "language": "es"}))
            .await
            .expect("server and session");
    let refused = WsClient::connect(&server, &session.id, "token=wrong").await;
    assert!(refused.is_err(), "a wrong token cannot open the socket");

    let mut teacher = WsClient::connect(&server, &session.id, &format!("token={}", session.token))
        .await
        .expect("teacher socket");
    let mut watcher = WsClient::connect(
        &server,
        &session.id,
        &format!("token={}&laser_every=10", session.watch_token),
    )
    .await
    .expect("watcher socket");
    assert_eq!(
        teacher.next_json(WAIT).await.expect("hello")["can_send"],
        true
    );
    assert_eq!(
        watcher.next_json(WAIT).await.expect("hello")["can_send"],
        false
    );

    for (bad, code) in [
        ("this is not json", "invalid_message"),
        ("{\"type\": \"dance\"}", "invalid_message"),
        (
            "{\"type\": \"command\", \"action\": \"jump\"}",
            "unknown_action",
        ),
        (
            "{\"type\": \"qualifier\", \"word\": \"izquierda\"}",
            "not_a_qualifier",
        ),
        ("{\"type\": \"transcript\", \"text\": \"\"}", "empty_text"),
    ] {
        teacher.send_text(bad).await.expect("send");
        let reply = teacher
            .wait_for("error", WAIT, |_| true)
            .await
            .expect("an error message");
        assert_eq!(reply["code"], code, "{bad}: {reply}");
    }
    watcher
        .send_json(json!({"type": "transcript", "text": "avanzar"}))
        .await
        .expect("send");
    let reply = watcher
        .wait_for("error", WAIT, |_| true)
        .await
        .expect("refused");
    assert_eq!(reply["code"], "read_only");

    // The teacher's socket still works: a trace driven by socket messages,
    // seen by both sockets.
    client
        .start_episode(&session, "trace", 10.0, 2000)
        .await
        .expect("trace");
    teacher
        .send_json(json!({"type": "command", "action": "forward"}))
        .await
        .expect("send");
    let step = watcher
        .wait_for("step", WAIT, |step| {
            step["components"][0]["action"] == "forward"
        })
        .await
        .expect("the watcher sees the robot move");
    assert_eq!(
        step["laser"].as_array().map(Vec::len),
        Some(18),
        "every 10th of 180 readings"
    );
    teacher
        .send_json(json!({"type": "subscribe", "laser_every": 0}))
        .await
        .expect("send");
    teacher
        .send_json(json!({"type": "transcript", "text": "bien, a la izquierda"}))
        .await
        .expect("send");
    let heard: Value = teacher
        .wait_for("interpretation", WAIT, |m| m["action"] == "left")
        .await
        .expect("interpretation");
    assert_eq!(heard["qualifier"], "good");
    teacher
        .send_json(json!({"type": "qualifier", "word": "excelente"}))
        .await
        .expect("send");
    teacher
        .wait_for("interpretation", WAIT, |m| m["qualifier"] == "excellent")
        .await
        .expect("qualifier heard");
    let step = teacher
        .wait_for("step", WAIT, |step| {
            step["components"][0]["action"] == "left"
        })
        .await
        .expect("the robot turns");
    assert_eq!(step["laser"].as_array().map(Vec::len), Some(0));
    teacher
        .send_json(json!({"type": "command", "action": "stop"}))
        .await
        .expect("send");
    let ended = watcher
        .wait_for("episode_ended", WAIT, |_| true)
        .await
        .expect("the trace ends");
    assert_eq!(ended["end_reason"], "stopped");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_api_describes_itself_and_its_worlds() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let client = server.client();
    let document = client
        .send(reqwest::Method::GET, "/api/openapi.json", None, None)
        .await
        .expect("openapi");
    assert_eq!(document.status, 200);
    let paths = document.body["paths"].as_object().expect("paths");
    for path in [
        "/api/sessions",
        "/api/sessions/{id}",
        "/api/sessions/{id}/episodes",
        "/api/sessions/{id}/episodes/current/stop",
        "/api/sessions/{id}/episodes/{n}/steps",
        "/api/sessions/{id}/policy",
        "/api/sessions/{id}/utterances",
        "/api/sessions/{id}/ws",
        "/api/worlds",
        "/healthz",
    ] {
        assert!(paths.contains_key(path), "openapi lacks {path}");
    }
    assert!(document.body["components"]["schemas"]["EpisodeSummary"].is_object());

    let worlds = client
        .send(reqwest::Method::GET, "/api/worlds", None, None)
        .await
        .expect("worlds");
    let worlds = worlds.body.as_array().expect("a list").clone();
    let names: Vec<&str> = worlds.iter().filter_map(|w| w["name"].as_str()).collect();
    assert_eq!(names, ["t1", "t2", "t3", "t4"]);
    for world in &worlds {
        assert!(
            world["walls"].as_array().is_some_and(|w| w.len() > 4),
            "{}",
            world["name"]
        );
        assert!(world["goal_radius_m"].as_f64().unwrap_or(0.0) > 0.0);
    }
}
