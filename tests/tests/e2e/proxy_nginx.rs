//! The shipped nginx configuration (`docker/nginx/teachbot.conf`) run by
//! Debian's real nginx in front of two real `teachbot serve` instances: the
//! page and `/healthz` through it, spread over both; every request of one
//! session, REST and WebSocket, sent to one instance by the hash of its id,
//! and the ids spread over both; the Host passed on, so a socket opened
//! with the proxy's own `Origin` is admitted; an access log with no query
//! string in it, so no token, and an error log with none either after an
//! instance died under a socket's request; bodies as large as the server
//! takes passed on, a larger one refused by nginx in the server's JSON shape.
//!
//! Each instance has its own SQLite file, so a session answers only on the
//! instance that created it: a request routed elsewhere is a 401 (the
//! server does not say whether a session it cannot open exists), which is
//! how routing shows. Instances sharing one PostgreSQL behind this file are
//! `scale_postgres`'s.

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use anyhow::Context;
use base64::Engine;
use reqwest::Method;
use serde_json::json;
use teachbot_e2e::nginx::{AccessLine, Nginx};
use teachbot_e2e::server::{TestServer, TestSession, WsClient};
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;

const WAIT: Duration = Duration::from_secs(60);

/// Sessions created on each instance.
const SESSIONS_PER_INSTANCE: usize = 20;

/// Opens `/api/sessions/{id}/{endpoint}?{query}` through the proxy, with an
/// `Origin` header if given (as a browser's page would send).
async fn connect_socket(
    nginx: &Nginx,
    session_id: &str,
    endpoint: &str,
    query: &str,
    origin: Option<&str>,
) -> anyhow::Result<WsClient> {
    let url = format!(
        "{}/api/sessions/{session_id}/{endpoint}?{query}",
        nginx.ws_base()
    );
    let mut request = url.into_client_request().context("socket request")?;
    if let Some(origin) = origin {
        request
            .headers_mut()
            .insert("origin", HeaderValue::from_str(origin).context("origin")?);
    }
    let (socket, _) = tokio_tungstenite::connect_async(request)
        .await
        .context("open the socket through nginx")?;
    Ok(WsClient::from_socket(socket))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_shipped_nginx_config_keeps_each_session_on_one_instance_and_logs_no_query() {
    let mut first = TestServer::start_fresh(&[])
        .await
        .expect("first instance starts");
    let mut second = TestServer::start_fresh(&[])
        .await
        .expect("second instance starts");
    let nginx = Nginx::start(&[first.addr(), second.addr()])
        .await
        .expect("nginx starts with the shipped config");
    let proxy = nginx.client();

    // (a) The page and /healthz through the proxy, spread over both
    // instances.
    let page = reqwest::get(format!("{}/", nginx.base_url))
        .await
        .expect("the page through nginx");
    assert_eq!(page.status(), 200);
    assert!(page
        .headers()
        .get("content-type")
        .and_then(|value| value.to_str().ok())
        .unwrap_or_default()
        .starts_with("text/html"));
    assert!(page.text().await.expect("page text").contains("<html"));
    for _ in 0..4 {
        let health = proxy
            .expect(Method::GET, "/healthz", None, None, 200)
            .await
            .expect("/healthz through nginx");
        assert_eq!(health["status"], "ok", "{health}");
    }
    proxy
        .expect(Method::GET, "/api/server", None, None, 200)
        .await
        .expect("/api/server through nginx");
    nginx.wait_for_line(|line| line.uri == "/api/server").await;
    let spread: BTreeSet<String> = nginx
        .access_log()
        .into_iter()
        .filter(|line| line.uri == "/healthz" || line.uri == "/")
        .map(|line| line.upstream)
        .collect();
    assert_eq!(
        spread,
        BTreeSet::from([first.addr().to_string(), second.addr().to_string()]),
        "requests that belong to no session go to every instance"
    );

    // (b) Sessions created directly on each instance, then asked for
    // through the proxy: each id always reaches one instance; it answers
    // 200 there if that instance has it, 401 if not.
    let mut owners: BTreeMap<String, (String, TestSession)> = BTreeMap::new();
    for server in [&first, &second] {
        let client = server.client();
        for _ in 0..SESSIONS_PER_INSTANCE {
            let session = client
                .create_english_session()
                .await
                .expect("session created on an instance");
            owners.insert(session.id.clone(), (server.addr().to_string(), session));
        }
    }
    let mut answers: BTreeMap<String, Vec<u16>> = BTreeMap::new();
    for (id, (_, session)) in &owners {
        // The episodes request last: nginx logs a request after answering
        // it, so the wait below for the last session's episodes line is a
        // wait for the last line of all.
        for path in [
            format!("/api/sessions/{id}"),
            format!("/api/sessions/{id}"),
            format!("/api/sessions/{id}/episodes"),
        ] {
            let answer = proxy
                .send(Method::GET, &path, Some(&session.token), None)
                .await
                .expect("an answer through nginx");
            answers.entry(id.clone()).or_default().push(answer.status);
        }
    }
    let last_id = owners.keys().last().expect("sessions").clone();
    nginx
        .wait_for_line(|line| line.session == last_id && line.uri.ends_with("/episodes"))
        .await;
    let log = nginx.access_log();
    let mut landed: BTreeMap<String, String> = BTreeMap::new();
    for (id, (owner, _)) in &owners {
        let lines: Vec<&AccessLine> = log.iter().filter(|line| &line.session == id).collect();
        assert_eq!(lines.len(), 3, "three requests of {id}: {lines:#?}");
        let upstreams: BTreeSet<&str> = lines.iter().map(|line| line.upstream.as_str()).collect();
        assert_eq!(upstreams.len(), 1, "{id} went to one instance: {lines:#?}");
        let upstream = lines[0].upstream.clone();
        let expected = if &upstream == owner { 200 } else { 401 };
        assert_eq!(
            answers[id],
            vec![expected; 3],
            "{id} lives on {owner} and went to {upstream}"
        );
        landed.insert(id.clone(), upstream);
    }
    for server in [&first, &second] {
        let ids_there = landed
            .values()
            .filter(|upstream| upstream.as_str() == server.addr())
            .count();
        assert!(
            ids_there > 0,
            "no id of {} went to {}: {landed:?}",
            owners.len(),
            server.addr()
        );
    }

    // A session the hash sends to the instance that has it, taught through
    // the proxy: REST and its live socket, opened as the page would, with
    // the proxy's own address as its Origin (the server admits it because
    // nginx passes the Host on).
    let (id, (owner, session)) = owners
        .iter()
        .find(|(id, (owner, _))| &landed[*id] == owner)
        .map(|(id, (owner, session))| (id.clone(), (owner.clone(), session.clone())))
        .expect("a session routed to its own instance");
    let mut socket = connect_socket(
        &nginx,
        &id,
        "ws",
        &format!("token={}", session.token),
        Some(&nginx.base_url),
    )
    .await
    .expect("the socket opens through nginx with the proxy's Origin");
    let hello = socket.next_json(WAIT).await.expect("hello");
    assert_eq!(hello["type"], "hello", "{hello}");
    assert_eq!(hello["can_send"], true, "{hello}");
    assert_eq!(hello["session"]["phase"], "idle", "{hello}");
    proxy
        .start_episode(&session, "learn", 10.0, 200)
        .await
        .expect("an episode started through nginx");
    let step = socket
        .wait_for("step", WAIT, |step| step["episode"] == 1)
        .await
        .expect("live steps through nginx");
    assert_eq!(step["type"], "step");
    let interpretation = proxy
        .say(&session, "forward")
        .await
        .expect("an utterance through nginx");
    assert_eq!(interpretation["kind"], "command", "{interpretation}");
    // A query string on a REST call, which the log must not keep either.
    let with_query = proxy
        .send(
            Method::GET,
            &format!("/api/sessions/{id}?probe=secret-query-value"),
            Some(&session.token),
            None,
        )
        .await
        .expect("a status with a query through nginx");
    assert_eq!(with_query.status, 200, "{}", with_query.body);
    proxy
        .wait_until_idle(&session, WAIT)
        .await
        .expect("the episode ends");
    drop(socket);
    // The other socket, /listen, goes to the same instance (whether this
    // machine's recognizer serves English or not: upgraded, or refused
    // by the server with 409).
    let listen = connect_socket(
        &nginx,
        &id,
        "listen",
        &format!("token={}", session.token),
        None,
    )
    .await;
    drop(listen);
    let socket_line = nginx
        .wait_for_line(|line| line.uri == format!("/api/sessions/{id}/ws"))
        .await;
    assert_eq!(socket_line.status, 101, "{}", socket_line.raw);
    let listen_line = nginx
        .wait_for_line(|line| line.uri == format!("/api/sessions/{id}/listen"))
        .await;
    assert!(
        [101, 409].contains(&listen_line.status),
        "{}",
        listen_line.raw
    );
    let log = nginx.access_log();
    let session_lines: Vec<&AccessLine> = log.iter().filter(|line| line.session == id).collect();
    // Three from the routing above, the socket, the episode, the
    // utterance, the status with a query, at least one poll until idle,
    // and /listen.
    assert!(session_lines.len() >= 9, "{session_lines:#?}");
    for line in &session_lines {
        assert_eq!(line.upstream, owner, "{}", line.raw);
    }
    for (method, suffix) in [("POST", "/episodes"), ("POST", "/utterances")] {
        assert!(
            session_lines.iter().any(|line| line.method == method
                && line.uri.ends_with(suffix)
                && line.status < 300),
            "{method} {suffix} through nginx: {session_lines:#?}"
        );
    }

    // (d) Bodies as large as the server takes pass the proxy and get the
    // server's own answer. A 5.2 MB world upload: under the route's limit,
    // its floorplan under 4 MiB and not a PNG, which the server says in
    // its JSON.
    let floorplan = base64::engine::general_purpose::STANDARD.encode(vec![0x42_u8; 3_900_000]);
    let upload = json!({
        "name": "large",
        "floorplan_png_base64": floorplan,
        "size_m": [12.0, 6.0],
        "start": {"x": -3.0, "y": 0.0, "heading_deg": 0.0},
        "goal": {"x": 3.0, "y": 0.0, "radius_m": 0.5},
    });
    let uploaded = proxy
        .send(Method::POST, "/api/worlds", None, Some(upload))
        .await
        .expect("a world upload through nginx");
    assert_eq!(uploaded.status, 400, "{}", uploaded.body);
    assert_eq!(
        uploaded.body["error"]["code"], "floorplan_not_png",
        "{}",
        uploaded.body
    );
    let upload_line = nginx
        .wait_for_line(|line| line.method == "POST" && line.uri == "/api/worlds")
        .await;
    assert!(
        upload_line.request_length > 5_000_000,
        "{}",
        upload_line.raw
    );
    assert_eq!(upload_line.upstream_status, "400", "{}", upload_line.raw);
    // A WAV body of exactly 16 MiB, the server's own limit, reaches the
    // server, which reads it and answers in its JSON (over a minute long,
    // or no recognizer for English on this machine).
    let mut wav = wav_header(16 << 20);
    wav.resize(16 << 20, 0);
    let audio_path = format!("/api/sessions/{id}/audio");
    let heard = proxy
        .send_raw(&audio_path, Some(&session.token), "audio/wav", wav)
        .await
        .expect("a 16 MiB WAV through nginx");
    assert!(
        [400, 409].contains(&heard.status),
        "{} {}",
        heard.status,
        heard.body
    );
    assert!(heard.body["error"]["code"].is_string(), "{}", heard.body);
    let audio_line = nginx
        .wait_for_line(|line| line.uri == audio_path && line.request_length > 16 << 20)
        .await;
    assert_eq!(audio_line.upstream, owner, "{}", audio_line.raw);
    assert_eq!(
        audio_line.upstream_status,
        heard.status.to_string(),
        "{}",
        audio_line.raw
    );
    // One byte more is nginx's refusal, in the server's error shape, and
    // never reaches an instance.
    let mut too_large = wav_header((16 << 20) + 1);
    too_large.resize((16 << 20) + 1, 0);
    let refused = proxy
        .send_raw(&audio_path, Some(&session.token), "audio/wav", too_large)
        .await
        .expect("an answer to a body over the limit");
    assert_eq!(refused.status, 413, "{}", refused.body);
    assert_eq!(
        refused.body["error"]["code"], "payload_too_large",
        "{}",
        refused.body
    );
    let refused_line = nginx
        .wait_for_line(|line| line.uri == audio_path && line.status == 413)
        .await;
    assert_eq!(refused_line.upstream, "-", "{}", refused_line.raw);

    // An instance dies; a socket's request for one of its sessions, hashed
    // to it, goes on to the other (which has no such session: 401). nginx's error log would
    // quote that request with its token at level `error`; the shipped
    // config keeps it out.
    let dead = second.addr().to_string();
    second.kill_9().expect("the second instance killed");
    let (orphan_id, (_, orphan)) = owners
        .iter()
        .find(|(other, (owner, _))| **other != id && landed[*other] == dead && *owner == dead)
        .expect("another session of the second instance hashed to it");
    let orphan_socket = connect_socket(
        &nginx,
        orphan_id,
        "ws",
        &format!("token={}", orphan.token),
        None,
    )
    .await;
    assert!(
        orphan_socket.is_err(),
        "no instance has {orphan_id} any more"
    );
    let retried = nginx
        .wait_for_line(|line| line.uri == format!("/api/sessions/{orphan_id}/ws"))
        .await;
    assert_eq!(
        retried.upstream,
        format!("{dead}, {}", first.addr()),
        "{}",
        retried.raw
    );
    assert_eq!(retried.upstream_status, "502, 401", "{}", retried.raw);

    // No instance left: nginx's own failure, in the server's error shape.
    first.kill_9().expect("the first instance killed");
    let nobody = proxy
        .send(Method::GET, "/healthz", None, None)
        .await
        .expect("an answer with no instance");
    assert_eq!(nobody.status, 503, "{}", nobody.body);
    assert_eq!(
        nobody.body["error"]["code"], "unavailable",
        "{}",
        nobody.body
    );

    // (c) No query string anywhere in the access log: no token, no probe,
    // no `?` at all; and no token in the error logs.
    let access_text = nginx.read("teachbot-access.log");
    assert!(!access_text.is_empty());
    for forbidden in [
        "token=",
        "?",
        "secret-query-value",
        session.token.as_str(),
        orphan.token.as_str(),
    ] {
        assert!(
            !access_text.contains(forbidden),
            "the access log has {forbidden:?}:\n{access_text}"
        );
    }
    let error_text = nginx.error_logs();
    for forbidden in ["token=", session.token.as_str(), orphan.token.as_str()] {
        assert!(
            !error_text.contains(forbidden),
            "an error log has {forbidden:?}:\n{error_text}"
        );
    }
}

/// A 44-byte header of a 16 kHz mono 16-bit PCM WAV whose file is
/// `file_bytes` long.
fn wav_header(file_bytes: u32) -> Vec<u8> {
    let data_bytes = file_bytes - 44;
    let mut header = Vec::with_capacity(file_bytes as usize);
    header.extend_from_slice(b"RIFF");
    header.extend_from_slice(&(file_bytes - 8).to_le_bytes());
    header.extend_from_slice(b"WAVEfmt ");
    header.extend_from_slice(&16_u32.to_le_bytes());
    header.extend_from_slice(&1_u16.to_le_bytes()); // PCM
    header.extend_from_slice(&1_u16.to_le_bytes()); // mono
    header.extend_from_slice(&16_000_u32.to_le_bytes());
    header.extend_from_slice(&32_000_u32.to_le_bytes()); // bytes a second
    header.extend_from_slice(&2_u16.to_le_bytes()); // bytes a frame
    header.extend_from_slice(&16_u16.to_le_bytes()); // bits a sample
    header.extend_from_slice(b"data");
    header.extend_from_slice(&data_bytes.to_le_bytes());
    header
}
