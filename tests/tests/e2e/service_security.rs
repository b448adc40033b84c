//! The server's access rules, end to end: the optional admin key guards
//! session creation (checked before the body, compared in constant time);
//! the WebSocket upgrades refuse other sites' pages by their `Origin`; and no
//! client input names a file on the server (a `/listen` config naming a
//! model is refused, on a socket that stays open).

use std::time::Duration;

use serde_json::{json, Value};
use teachbot_e2e::server::{TestServer, WsClient};
use tokio_tungstenite::tungstenite;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

const WAIT: Duration = Duration::from_secs(30);

/// `POST /api/sessions` with an optional admin key and a raw body.
async fn create(server: &TestServer, admin_key: Option<&str>, body: &str) -> (u16, Value) {
    let mut request = reqwest::Client::new()
        .post(format!("{}/api/sessions", server.base_url))
        .header("content-type", "application/json")
        .body(body.to_string());
    if let Some(key) = admin_key {
        request = request.header("x-admin-key", key);
    }
    let response = request.send().await.expect("answer");
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or(Value::Null))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_admin_key_guards_session_creation() {
    let server = TestServer::start_fresh(&["--admin-key", "s3cret-key"])
        .await
        .expect("server starts");
    let health: Value = reqwest::get(format!("{}/healthz", server.base_url))
        .await
        .expect("healthz")
        .json()
        .await
        .expect("json");
    assert_eq!(health["admin_key_required"], true, "{health}");

    let good_body = r#"{"world": "t1", "language": "en"}"#;
    for (key, body) in [
        (None, good_body),
        (Some("wrong"), good_body),
        (Some(""), good_body),
        (Some("s3cret-key-and-more"), good_body),
        // The key is checked first: a bad body without it says nothing about the body.
        (None, "{not json"),
    ] {
        let (status, answer) = create(&server, key, body).await;
        assert_eq!(status, 401, "{key:?} {body}: {answer}");
        assert_eq!(answer["error"]["code"], "admin_key_required", "{answer}");
    }
    // With the key, the body is looked at.
    let (status, answer) = create(&server, Some("s3cret-key"), r#"{"world": "t9"}"#).await;
    assert_eq!(status, 400, "{answer}");
    let (status, created) = create(&server, Some("s3cret-key"), good_body).await;
    assert_eq!(status, 201, "{created}");

    // The refused requests left nothing behind: the one session is there and
    // its token (not the admin key) opens it.
    let client = server.client();
    let id = created["id"].as_str().expect("id");
    let token = created["token"].as_str().expect("token");
    let status = client
        .send(
            reqwest::Method::GET,
            &format!("/api/sessions/{id}"),
            Some(token),
            None,
        )
        .await
        .expect("status");
    assert_eq!(status.status, 200, "{:?}", status.body);
    let with_admin_key = client
        .send(
            reqwest::Method::GET,
            &format!("/api/sessions/{id}"),
            Some("s3cret-key"),
            None,
        )
        .await
        .expect("status");
    assert_eq!(
        with_admin_key.status, 401,
        "the admin key is no session token"
    );
}

/// Opens `/api/sessions/{id}/{endpoint}` with an optional `Origin`; the
/// HTTP status and JSON body when the upgrade is refused.
async fn open_socket(
    server: &TestServer,
    id: &str,
    endpoint: &str,
    token: &str,
    origin: Option<&str>,
) -> Result<WsClient, (u16, Value)> {
    let url = format!(
        "{}/api/sessions/{id}/{endpoint}?token={token}",
        server.ws_base()
    );
    let mut request = url.into_client_request().expect("request");
    if let Some(origin) = origin {
        request
            .headers_mut()
            .insert("origin", origin.parse().expect("header"));
    }
    match tokio_tungstenite::connect_async(request).await {
        Ok((socket, _)) => Ok(WsClient::from_socket(socket)),
        Err(tungstenite::Error::Http(response)) => {
            let status = response.status().as_u16();
            let body = response
                .body()
                .as_ref()
                .and_then(|bytes| serde_json::from_slice(bytes).ok())
                .unwrap_or(Value::Null);
            Err((status, body))
        }
        Err(other) => panic!("unexpected socket error {other}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sockets_refuse_other_sites_pages() {
    let server = TestServer::start_fresh(&["--allowed-origin", "https://Teach.Example.org"])
        .await
        .expect("server starts");
    let session = server
        .client()
        .create_english_session()
        .await
        .expect("session");
    let own_origin = server.base_url.clone();
    for endpoint in ["ws", "listen"] {
        for origin in ["http://evil.example", "http://127.0.0.1:1", "null"] {
            let refused = open_socket(&server, &session.id, endpoint, &session.token, Some(origin))
                .await
                .err()
                .unwrap_or_else(|| panic!("{endpoint} opened from {origin}"));
            assert_eq!(refused.0, 403, "{endpoint} {origin}: {refused:?}");
            assert_eq!(refused.1["error"]["code"], "forbidden", "{refused:?}");
        }
        for origin in [
            None,
            Some(own_origin.as_str()),
            Some("https://teach.example.org"),
        ] {
            let mut socket = open_socket(&server, &session.id, endpoint, &session.token, origin)
                .await
                .unwrap_or_else(|refused| panic!("{endpoint} {origin:?} refused: {refused:?}"));
            if endpoint == "ws" {
                let first = socket.next_json(WAIT).await.expect("first message");
                assert_eq!(first["type"], "hello", "{first}");
                // The hello's status names the engine, as GET does.
                assert_eq!(first["session"]["voice"], "pocketsphinx", "{first}");
            }
        }
    }
    // The origin is checked before the token: a foreign page learns nothing.
    let refused = open_socket(
        &server,
        &session.id,
        "ws",
        "not-a-token",
        Some("http://evil.example"),
    )
    .await
    .err()
    .expect("refused");
    assert_eq!(refused.0, 403, "{refused:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_listen_config_cannot_name_a_model_or_file() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let session = server
        .client()
        .create_english_session()
        .await
        .expect("session");
    let mut listen = open_socket(&server, &session.id, "listen", &session.token, None)
        .await
        .expect("listen opens");
    for config in [
        json!({"config": {"sample_rate": 16000, "model": "/etc"}}),
        json!({"config": {"sample_rate": 16000, "grammar_file": "../../secrets"}}),
    ] {
        listen.send_json(config.clone()).await.expect("send");
        let answer = listen.next_json(WAIT).await.expect("answer");
        assert_eq!(
            answer["error"]["code"], "unsupported_config",
            "{config}: {answer}"
        );
    }
    // The socket stayed open: a proper config and the end of the stream work.
    listen
        .send_json(json!({"config": {"sample_rate": 16000}}))
        .await
        .expect("config");
    listen.send_json(json!({"eof": 1})).await.expect("eof");
    let last = listen.next_json(WAIT).await.expect("final");
    assert!(last.get("text").is_some(), "{last}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn no_token_reaches_the_log_even_at_trace_level() {
    // Every crate at trace: request spans, hyper, the sockets, sqlx.
    let server = TestServer::start_fresh_logging("trace", &[])
        .await
        .expect("server starts");
    let client = server.client();
    let session = client.create_english_session().await.expect("session");
    client
        .start_episode(&session, "trace", 4.0, 2000)
        .await
        .expect("trace starts");
    client.say(&session, "forward").await.expect("a command");
    client.status(&session).await.expect("status");
    client.policy(&session).await.expect("policy");
    // Both sockets carry their token in the query, as browsers must.
    let mut teacher = open_socket(&server, &session.id, "ws", &session.token, None)
        .await
        .expect("ws opens");
    teacher.next_json(WAIT).await.expect("a first message");
    let mut watcher = open_socket(&server, &session.id, "ws", &session.watch_token, None)
        .await
        .expect("watch socket opens");
    watcher.next_json(WAIT).await.expect("a first message");
    let mut listen = open_socket(&server, &session.id, "listen", &session.token, None)
        .await
        .expect("listen opens");
    listen
        .send_json(json!({"config": {"sample_rate": 16000}}))
        .await
        .expect("config");
    listen.send_json(json!({"eof": 1})).await.expect("eof");
    listen.next_json(WAIT).await.expect("final");
    client.stop_episode(&session).await.expect("stop");
    drop((teacher, watcher, listen));
    tokio::time::sleep(Duration::from_millis(500)).await;

    let lines = server.log_lines();
    // The requests were logged, by their path...
    let listen_path = format!("/api/sessions/{}/listen", session.id);
    assert!(
        lines.iter().any(|line| line.contains(&listen_path)),
        "no log line names {listen_path}: is the log at trace level?\n{}",
        lines.join("\n")
    );
    // ...and no secret with them.
    for secret in [&session.token, &session.watch_token] {
        let leaks: Vec<&String> = lines
            .iter()
            .filter(|line| line.contains(secret.as_str()))
            .collect();
        assert!(leaks.is_empty(), "a token in the log:\n{leaks:#?}");
    }
}
