//! Bad input to every route, systematically: malformed, oversized and
//! out-of-range bodies, odd path segments, query strings, tokens and
//! methods on the REST routes, and bad messages on the two WebSockets.
//!
//! Each bad request must get a 4xx with the one JSON error shape
//! (`{"error": {"code", "message"}}`), never a 5xx or a dropped connection;
//! each bad socket message an error message on a socket that stays open.
//! Around the whole barrage the database is dumped and must not change, and
//! after it the server must be healthy, still serve valid requests, and have
//! logged no panic.
//!
//! The routes come from the server itself: the OpenAPI document it serves
//! and the router's source. A route this file does not cover fails
//! `every_route_of_the_server_is_covered`.

use std::collections::BTreeSet;
use std::time::Duration;

use base64::Engine;
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use teachbot::service::routes::PAGE_FILES;
use teachbot_e2e::floorplans::two_rooms_png;
use teachbot_e2e::server::{TestServer, TestSession};
use teachbot_e2e::workspace_root;
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

const WAIT: Duration = Duration::from_secs(30);

/// Every (method, API route) this file sends bad input to, as the OpenAPI
/// document and the router spell them; the page's files (GET only) come
/// from the server's own table, `routes::PAGE_FILES`.
const COVERED_API_ROUTES: [(&str, &str); 21] = [
    ("GET", "/healthz"),
    ("GET", "/metrics"),
    ("GET", "/api/openapi.json"),
    ("GET", "/api/server"),
    ("GET", "/api/worlds"),
    ("POST", "/api/worlds"),
    ("POST", "/api/worlds/preview"),
    ("DELETE", "/api/worlds/{name}"),
    ("GET", "/api/vocabularies/{language}"),
    ("POST", "/api/sessions"),
    ("GET", "/api/sessions/{id}"),
    ("POST", "/api/sessions/{id}/episodes"),
    ("GET", "/api/sessions/{id}/episodes"),
    ("POST", "/api/sessions/{id}/episodes/current/stop"),
    ("GET", "/api/sessions/{id}/episodes/{n}/steps"),
    ("GET", "/api/sessions/{id}/policy"),
    ("GET", "/api/sessions/{id}/states/{state}"),
    ("POST", "/api/sessions/{id}/utterances"),
    ("GET", "/api/sessions/{id}/ws"),
    ("GET", "/api/sessions/{id}/listen"),
    ("POST", "/api/sessions/{id}/audio"),
];

/// Every (method, route) this file covers: the API routes and the page's files.
fn covered_routes() -> BTreeSet<(String, String)> {
    COVERED_API_ROUTES
        .iter()
        .map(|(method, path)| (method.to_string(), path.to_string()))
        .chain(
            PAGE_FILES
                .iter()
                .map(|file| ("GET".to_string(), file.path.to_string())),
        )
        .collect()
}

/// Routes of the router that the OpenAPI document leaves out on purpose:
/// the Prometheus text and the document itself (and the page's files).
/// They take no input but their method, query and body.
const UNDOCUMENTED_API_ROUTES: [&str; 2] = ["/metrics", "/api/openapi.json"];

fn is_documented(path: &str) -> bool {
    !UNDOCUMENTED_API_ROUTES.contains(&path) && !PAGE_FILES.iter().any(|file| file.path == path)
}

/// The methods probed on every route; each one a route does not serve must
/// be a JSON 405.
const METHODS: [&str; 6] = ["GET", "POST", "PUT", "DELETE", "PATCH", "OPTIONS"];

/// The server's JSON body limit (axum's `DefaultBodyLimit`, 2 MB), which
/// every JSON endpoint has.
const JSON_BODY_LIMIT_BYTES: usize = 2 << 20;
/// The worlds' own limit (`world_routes::MAX_WORLD_BODY_BYTES`): a 4 MB PNG
/// in base64 and 64 KiB more.
const WORLD_BODY_LIMIT_BYTES: usize = (4 << 20) / 3 * 4 + (64 << 10);
/// `POST /audio`'s own limit (`audio_file::MAX_WAV_BYTES`).
const WAV_LIMIT_BYTES: usize = 16 << 20;
/// The `/ws` limits (`ws::MAX_CLIENT_MESSAGE_BYTES`, `MAX_SOCKET_MESSAGE_BYTES`).
const WS_MESSAGE_LIMIT_BYTES: usize = 8 << 10;
const WS_SOCKET_LIMIT_BYTES: usize = 64 << 10;
/// `/listen`'s frame limit (`listen::MAX_FRAME_BYTES`).
const LISTEN_FRAME_LIMIT_BYTES: usize = 1 << 20;

/// The route templates of `router()`, read from its source: every string
/// literal that opens a `.route(` call in `server/src/service/mod.rs`.
fn router_routes() -> BTreeSet<String> {
    let source = std::fs::read_to_string(workspace_root().join("server/src/service/mod.rs"))
        .expect("the router's source");
    // Each `.route("...")` with its path written out, and the page's files,
    // which the router routes from their table in a loop.
    assert!(
        source.contains("for file in routes::PAGE_FILES"),
        "the router no longer serves the page from routes::PAGE_FILES"
    );
    source
        .split(".route(")
        .skip(1)
        .filter_map(|call| {
            let argument = call.trim_start();
            let rest = argument.strip_prefix('"')?;
            let length = rest.find('"')?;
            Some(rest[..length].to_string())
        })
        .chain(PAGE_FILES.iter().map(|file| file.path.to_string()))
        .collect()
}

/// Sends requests, checks each answer, and keeps every failure so one run
/// reports them all.
struct Barrage {
    http: reqwest::Client,
    base_url: String,
    sent: usize,
    failures: Vec<String>,
}

/// What a request must get.
#[derive(Clone, Copy, Debug)]
enum Expect {
    /// A 4xx JSON error with this status, and this code if given.
    Error(u16, Option<&'static str>),
    /// Any 4xx JSON error.
    AnyError,
    /// An answer (status below 500, connection kept), for requests whose bad
    /// part is rightly ignored (a body on a GET, an unknown query key).
    Answered,
}

impl Barrage {
    fn new(server: &TestServer) -> Barrage {
        Barrage {
            // A request that hangs is a failure to report, not a stalled test.
            http: reqwest::Client::builder()
                .timeout(Duration::from_secs(60))
                .build()
                .expect("an HTTP client"),
            base_url: server.base_url.clone(),
            sent: 0,
            failures: Vec::new(),
        }
    }

    fn request(&self, method: &str, path: &str) -> reqwest::RequestBuilder {
        let method = reqwest::Method::from_bytes(method.as_bytes()).expect("a method");
        self.http
            .request(method, format!("{}{path}", self.base_url))
    }

    /// Sends `request` and checks the answer against `expect`.
    async fn check(&mut self, label: &str, request: reqwest::RequestBuilder, expect: Expect) {
        self.sent += 1;
        let response = match request.send().await {
            Ok(response) => response,
            Err(error) => {
                self.failures
                    .push(format!("{label}: no answer ({error:?})"));
                return;
            }
        };
        let status = response.status().as_u16();
        let content_type = response
            .headers()
            .get("content-type")
            .and_then(|value| value.to_str().ok())
            .unwrap_or("")
            .to_string();
        let text = match response.text().await {
            Ok(text) => text,
            Err(error) => {
                self.failures
                    .push(format!("{label}: {status}, body cut off ({error:?})"));
                return;
            }
        };
        if let Err(problem) = judge(status, &content_type, &text, expect) {
            let shown: String = text.chars().take(300).collect();
            self.failures
                .push(format!("{label}: {problem} (got {status} {shown:?})"));
        }
    }

    /// A bad request with a JSON body given as bytes and a content type.
    async fn body(
        &mut self,
        label: &str,
        method: &str,
        path: &str,
        token: Option<&str>,
        content_type: Option<&str>,
        body: impl Into<reqwest::Body>,
        expect: Expect,
    ) {
        let mut request = self.request(method, path).body(body);
        if let Some(content_type) = content_type {
            request = request.header("content-type", content_type);
        }
        if let Some(token) = token {
            request = request.bearer_auth(token);
        }
        self.check(label, request, expect).await;
    }

    /// A request with a JSON body (or none).
    async fn json(
        &mut self,
        label: &str,
        method: &str,
        path: &str,
        token: Option<&str>,
        body: Option<Value>,
        expect: Expect,
    ) {
        let mut request = self.request(method, path);
        if let Some(body) = body {
            request = request.json(&body);
        }
        if let Some(token) = token {
            request = request.bearer_auth(token);
        }
        self.check(label, request, expect).await;
    }

    /// A request with this `Authorization` header value, raw.
    async fn authorization(
        &mut self,
        label: &str,
        method: &str,
        path: &str,
        value: &[u8],
        body: Option<&Value>,
        expect: Expect,
    ) {
        let header = reqwest::header::HeaderValue::from_bytes(value).expect("a header value");
        let mut request = self.request(method, path).header("authorization", header);
        if let Some(body) = body {
            request = request.json(body);
        }
        self.check(label, request, expect).await;
    }
}

/// Whether an answer is what `expect` asks for.
fn judge(status: u16, content_type: &str, text: &str, expect: Expect) -> Result<(), String> {
    if status >= 500 {
        return Err("a server error".into());
    }
    if let Expect::Answered = expect {
        return Ok(());
    }
    if !(400..500).contains(&status) {
        return Err("not a 4xx".into());
    }
    if let Expect::Error(wanted, _) = expect {
        if status != wanted {
            return Err(format!("expected status {wanted}"));
        }
    }
    if !content_type.starts_with("application/json") {
        return Err(format!("content type {content_type:?}, not JSON"));
    }
    let body: Value = serde_json::from_str(text).map_err(|_| "the body is not JSON")?;
    let shape_ok = body.as_object().is_some_and(|object| object.len() == 1)
        && body["error"]
            .as_object()
            .is_some_and(|error| error.len() == 2)
        && body["error"]["code"]
            .as_str()
            .is_some_and(|code| !code.is_empty())
        && body["error"]["message"]
            .as_str()
            .is_some_and(|message| !message.is_empty());
    if !shape_ok {
        return Err("not the {\"error\": {\"code\", \"message\"}} shape".into());
    }
    if let Expect::Error(_, Some(code)) = expect {
        if body["error"]["code"] != code {
            return Err(format!("expected code {code:?}"));
        }
    }
    Ok(())
}

/// A WAV file's bytes: a `fmt ` chunk of these fields, then `data`.
fn wav(format_tag: u16, channels: u16, rate_hz: u32, bits: u16, data: &[u8]) -> Vec<u8> {
    let mut bytes = Vec::new();
    bytes.extend_from_slice(b"RIFF");
    bytes.extend_from_slice(&(36 + data.len() as u32).to_le_bytes());
    bytes.extend_from_slice(b"WAVEfmt ");
    bytes.extend_from_slice(&16u32.to_le_bytes());
    bytes.extend_from_slice(&format_tag.to_le_bytes());
    bytes.extend_from_slice(&channels.to_le_bytes());
    bytes.extend_from_slice(&rate_hz.to_le_bytes());
    let block = u32::from(channels) * u32::from(bits / 8);
    bytes.extend_from_slice(&(rate_hz.wrapping_mul(block)).to_le_bytes());
    bytes.extend_from_slice(&(block as u16).to_le_bytes());
    bytes.extend_from_slice(&bits.to_le_bytes());
    bytes.extend_from_slice(b"data");
    bytes.extend_from_slice(&(data.len() as u32).to_le_bytes());
    bytes.extend_from_slice(data);
    bytes
}

/// Bodies no JSON endpoint takes, made from one it takes (`valid`):
/// (label, content type, bytes, code).
fn malformed_json_bodies(
    valid: &str,
) -> Vec<(&'static str, Option<&'static str>, Vec<u8>, &'static str)> {
    let json_type = Some("application/json");
    let half = valid.len() / 2;
    vec![
        ("not JSON", json_type, b"hello".to_vec(), "invalid_json"),
        ("an empty body", json_type, Vec::new(), "invalid_json"),
        (
            "half of it",
            json_type,
            valid.as_bytes()[..half].to_vec(),
            "invalid_json",
        ),
        (
            "all but its last byte",
            json_type,
            valid.as_bytes()[..valid.len() - 1].to_vec(),
            "invalid_json",
        ),
        (
            "trailing garbage",
            json_type,
            format!("{valid} x").into_bytes(),
            "invalid_json",
        ),
        (
            "it twice",
            json_type,
            format!("{valid}{valid}").into_bytes(),
            "invalid_json",
        ),
        (
            "a byte-order mark",
            json_type,
            [b"\xef\xbb\xbf".as_slice(), valid.as_bytes()].concat(),
            "invalid_json",
        ),
        (
            "a key of invalid UTF-8",
            json_type,
            b"{\"\xff\xfe\": 1}".to_vec(),
            "invalid_json",
        ),
        (
            "a lone surrogate",
            json_type,
            b"{\"\\ud800\": 1}".to_vec(),
            "invalid_json",
        ),
        ("NaN", json_type, b"NaN".to_vec(), "invalid_json"),
        (
            "single quotes",
            json_type,
            b"{'a': 1}".to_vec(),
            "invalid_json",
        ),
        (
            "a comment",
            json_type,
            b"{/* x */}".to_vec(),
            "invalid_json",
        ),
        (
            "arrays nested 100,000 deep",
            json_type,
            "[".repeat(100_000).into_bytes(),
            "invalid_request",
        ),
        ("a JSON array", json_type, b"[]".to_vec(), "invalid_request"),
        (
            "a JSON string",
            json_type,
            b"\"t1\"".to_vec(),
            "invalid_request",
        ),
        (
            "a JSON number",
            json_type,
            b"42".to_vec(),
            "invalid_request",
        ),
        ("JSON null", json_type, b"null".to_vec(), "invalid_request"),
        (
            "an empty object",
            json_type,
            b"{}".to_vec(),
            "invalid_request",
        ),
        (
            "no content type",
            None,
            valid.as_bytes().to_vec(),
            "missing_content_type",
        ),
        (
            "text/plain",
            Some("text/plain"),
            valid.as_bytes().to_vec(),
            "missing_content_type",
        ),
        (
            "a form",
            Some("application/x-www-form-urlencoded"),
            b"world=t1".to_vec(),
            "missing_content_type",
        ),
        (
            "multipart",
            Some("multipart/form-data; boundary=x"),
            b"--x--".to_vec(),
            "missing_content_type",
        ),
        (
            "a content type that is not one",
            Some("json"),
            valid.as_bytes().to_vec(),
            "missing_content_type",
        ),
    ]
}

/// A string of `n` bytes.
fn long(n: usize) -> String {
    "a".repeat(n)
}

/// Body of the right shape over the JSON limit: a string field of 3 MB.
fn oversized_json(field: &str) -> Vec<u8> {
    oversized_json_over(field, JSON_BODY_LIMIT_BYTES)
}

/// Body of the right shape a megabyte over `limit`.
fn oversized_json_over(field: &str, limit: usize) -> Vec<u8> {
    format!("{{\"{field}\": \"{}\"}}", long(limit + (1 << 20))).into_bytes()
}

/// A socket of the test's own, to send any frame (a ping, raw bytes).
type Socket = WebSocketStream<MaybeTlsStream<TcpStream>>;

async fn open_socket(server: &TestServer, id: &str, endpoint: &str, token: &str) -> Socket {
    let url = format!(
        "{}/api/sessions/{id}/{endpoint}?token={token}",
        server.ws_base()
    );
    tokio_tungstenite::connect_async(url)
        .await
        .unwrap_or_else(|error| panic!("{endpoint} opens: {error}"))
        .0
}

/// The next JSON text message, skipping pongs and other frames.
async fn next_json(socket: &mut Socket) -> Result<Value, String> {
    loop {
        let message = tokio::time::timeout(WAIT, socket.next())
            .await
            .map_err(|_| "no message in time".to_string())?
            .ok_or("the socket closed")?
            .map_err(|error| format!("socket error {error}"))?;
        match message {
            Message::Text(text) => {
                return serde_json::from_str(text.as_str()).map_err(|_| format!("not JSON: {text}"))
            }
            Message::Close(frame) => return Err(format!("the socket closed: {frame:?}")),
            _ => continue,
        }
    }
}

/// Sends a ping and waits for its pong: the socket is open and read.
async fn ping(socket: &mut Socket, payload: &str) -> Result<(), String> {
    socket
        .send(Message::Ping(payload.as_bytes().to_vec().into()))
        .await
        .map_err(|error| format!("ping not sent: {error}"))?;
    loop {
        let message = tokio::time::timeout(WAIT, socket.next())
            .await
            .map_err(|_| "no pong in time".to_string())?
            .ok_or("the socket closed")?
            .map_err(|error| format!("socket error {error}"))?;
        match message {
            Message::Pong(data) if data.as_ref() == payload.as_bytes() => return Ok(()),
            Message::Close(frame) => return Err(format!("the socket closed: {frame:?}")),
            _ => continue,
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_route_of_the_server_is_covered() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let document: Value = reqwest::get(format!("{}/api/openapi.json", server.base_url))
        .await
        .expect("openapi")
        .json()
        .await
        .expect("openapi is JSON");
    let mut documented = BTreeSet::new();
    for (path, item) in document["paths"].as_object().expect("paths") {
        for method in item.as_object().expect("a path item").keys() {
            documented.insert((method.to_uppercase(), path.clone()));
        }
    }
    let covered = covered_routes();
    let covered_documented: BTreeSet<(String, String)> = covered
        .iter()
        .filter(|(_, path)| is_documented(path))
        .cloned()
        .collect();
    assert_eq!(
        documented, covered_documented,
        "the OpenAPI document's operations and the ones this file covers differ"
    );
    let routed = router_routes();
    let covered_paths: BTreeSet<String> = covered.iter().map(|(_, path)| path.clone()).collect();
    assert_eq!(
        routed, covered_paths,
        "the router's routes and the ones this file covers differ"
    );

    // The methods too, from the live router: every method a route is not
    // covered for must be refused with a JSON 405, so a route that gains a
    // method fails here.
    let mut barrage = Barrage::new(&server);
    for path in &covered_paths {
        let concrete = path
            .replace("{id}", "some-session")
            .replace("{n}", "1")
            .replace("{state}", "0")
            .replace("{language}", "es");
        for method in METHODS {
            if covered.contains(&(method.to_string(), path.clone())) {
                continue;
            }
            barrage
                .check(
                    &format!("{method} {concrete}"),
                    barrage.request(method, &concrete),
                    Expect::Error(405, Some("method_not_allowed")),
                )
                .await;
        }
    }
    assert!(
        barrage.failures.is_empty(),
        "{} of {} requests failed:\n{}",
        barrage.failures.len(),
        barrage.sent,
        barrage.failures.join("\n")
    );
    assert!(
        server.panic_lines().is_empty(),
        "{:?}",
        server.panic_lines()
    );
}

/// The database once everything sent so far is stored: the writer keeps
/// log rows (steps and utterances) up to `max_delay` to batch them, so an
/// utterance answered a moment ago, or a bad row wrongly taken, may not be
/// in the file yet. Two dumps that far apart and equal show nothing was
/// still waiting.
async fn settled_dump(server: &TestServer) -> Vec<String> {
    let apart = teachbot::store::WriterParams::default().max_delay * 2;
    let deadline = tokio::time::Instant::now() + WAIT;
    let mut last = server.database_dump().await.expect("dump");
    loop {
        tokio::time::sleep(apart).await;
        let dump = server.database_dump().await.expect("dump");
        if dump == last {
            return dump;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "the database never settled"
        );
        last = dump;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_to_every_route_gets_a_json_4xx_and_changes_nothing() {
    // Session a (Spanish) has an episode, states and utterances stored;
    // session b (English, which has a speech engine here) takes the audio.
    let (server, client, a) =
        TestServer::start_fresh_with_session(&[], json!({"world": "t1", "language": "es"}))
            .await
            .expect("server and session a");
    let b = client
        .create_session(json!({"world": "t2", "language": "en"}))
        .await
        .expect("session b");
    client.say(&a, "avanzar").await.expect("an utterance");
    client
        .start_episode(&a, "learn", 0.0, 120)
        .await
        .expect("an episode");
    client.wait_until_idle(&a, WAIT).await.expect("idle");
    client.say(&a, "muy bien").await.expect("an utterance");
    client.wait_until_idle(&b, WAIT).await.expect("idle");
    let before = settled_dump(&server).await;
    assert!(
        before.iter().any(|line| line.starts_with("steps: ")),
        "the fixture stored steps"
    );

    // The sockets are opened before the barrage and used after it, to show
    // they stayed open.
    let mut teacher = open_socket(&server, &a.id, "ws", &a.token).await;
    let mut watcher = open_socket(&server, &a.id, "ws", &a.watch_token).await;
    let mut listen = open_socket(&server, &b.id, "listen", &b.token).await;
    for socket in [&mut teacher, &mut watcher] {
        let hello = next_json(socket).await.expect("hello");
        assert_eq!(hello["type"], "hello", "{hello}");
    }

    let mut barrage = Barrage::new(&server);
    http_barrage(&mut barrage, &a, &b).await;
    let mut socket_failures = Vec::new();
    let socket_messages = ws_barrage(&mut teacher, &mut watcher, &mut socket_failures).await
        + listen_barrage(&mut listen, &mut socket_failures).await;

    // Nothing the barrage sent was stored.
    client.wait_until_idle(&a, WAIT).await.expect("idle");
    client.wait_until_idle(&b, WAIT).await.expect("idle");
    let after = settled_dump(&server).await;
    let removed: Vec<&String> = before.iter().filter(|line| !after.contains(line)).collect();
    let added: Vec<&String> = after.iter().filter(|line| !before.contains(line)).collect();
    assert!(
        removed.is_empty() && added.is_empty(),
        "the bad input changed the database: removed {removed:#?}, added {added:#?}"
    );

    assert!(
        barrage.failures.is_empty() && socket_failures.is_empty(),
        "{} of {} requests and {} of {socket_messages} socket messages failed:\n{}\n{}",
        barrage.failures.len(),
        barrage.sent,
        socket_failures.len(),
        barrage.failures.join("\n"),
        socket_failures.join("\n")
    );
    eprintln!(
        "{} bad requests and {socket_messages} bad socket messages answered as they should be",
        barrage.sent
    );

    // The server is healthy and its sockets and routes still work.
    let health = client
        .send(reqwest::Method::GET, "/healthz", None, None)
        .await
        .expect("healthz");
    assert_eq!(health.status, 200, "{:?}", health.body);
    assert_eq!(health.body["status"], "ok");
    teacher
        .send(Message::Text(
            json!({"type": "transcript", "text": "a la izquierda"})
                .to_string()
                .into(),
        ))
        .await
        .expect("send");
    let heard = loop {
        let message = next_json(&mut watcher).await.expect("the watcher hears");
        if message["type"] == "interpretation" {
            break message;
        }
    };
    assert_eq!(heard["action"], "left", "{heard}");
    listen
        .send(Message::Text(
            json!({"config": {"sample_rate": 16000}}).to_string().into(),
        ))
        .await
        .expect("config");
    listen
        .send(Message::Text(json!({"eof": 1}).to_string().into()))
        .await
        .expect("eof");
    let last = next_json(&mut listen).await.expect("the final result");
    assert!(last.get("text").is_some(), "{last}");
    let created = client
        .create_session(json!({"world": "t3", "language": "en", "params": {"alpha": 0.5}}))
        .await
        .expect("a session is still created");
    client.status(&created).await.expect("and answers");
    client.say(&a, "bien").await.expect("an utterance is taken");
    assert!(
        server.panic_lines().is_empty(),
        "the server panicked:\n{}",
        server.panic_lines().join("\n")
    );
}

/// Uploads `POST /api/worlds` refuses, each with its code: a change of a
/// valid one (`valid`), or a world file's text.
fn upload_world_bodies(valid: &Value) -> Vec<(String, Value, &'static str)> {
    let with = |change: &dyn Fn(&mut Value)| {
        let mut body = valid.clone();
        change(&mut body);
        body
    };
    let cases: Vec<(&str, Value, &'static str)> = vec![
        (
            "an unknown field",
            with(&|b| b["colour"] = json!("blue")),
            "invalid_request",
        ),
        (
            "a number for the name",
            with(&|b| b["name"] = json!(7)),
            "invalid_request",
        ),
        (
            "a name with a space",
            with(&|b| b["name"] = json!("two rooms")),
            "invalid_world_name",
        ),
        (
            "a built-in world's name",
            with(&|b| b["name"] = json!("t2")),
            "world_name_taken",
        ),
        (
            "no floorplan",
            with(&|b| b["floorplan_png_base64"] = Value::Null),
            "missing_field",
        ),
        (
            "no start",
            with(&|b| b["start"] = Value::Null),
            "missing_field",
        ),
        (
            "base64 with a space inside",
            with(&|b| b["floorplan_png_base64"] = json!("iVBO Rw0K")),
            "invalid_base64",
        ),
        (
            "a JPEG",
            with(&|b| b["floorplan_png_base64"] = json!("/9j/4AAQSkZJRgABAQ==")),
            "floorplan_not_png",
        ),
        (
            "a negative size",
            with(&|b| b["size_m"] = json!([-12.0, 6.0])),
            "invalid_world_size",
        ),
        (
            "a size of 1e39",
            with(&|b| b["size_m"] = json!([1e39, 6.0])),
            "invalid_world_size",
        ),
        (
            "a start beyond the image",
            with(&|b| b["start"]["x"] = json!(100.0)),
            "start_outside",
        ),
        (
            "a goal beyond the image",
            with(&|b| b["goal"]["x"] = json!(-100.0)),
            "goal_outside",
        ),
        (
            "a negative goal radius",
            with(&|b| b["goal"]["radius_m"] = json!(-1.0)),
            "invalid_coordinates",
        ),
        (
            "a start in the middle wall",
            with(&|b| b["start"] = json!({"x": 0.0, "y": -2.0, "heading_deg": 0.0})),
            "start_in_wall",
        ),
        (
            "a goal in the middle wall",
            with(&|b| b["goal"] = json!({"x": 0.0, "y": 2.0, "radius_m": 0.3})),
            "goal_in_wall",
        ),
        (
            "world_toml beside a floorplan",
            with(&|b| b["world_toml"] = json!("name = \"x\"")),
            "mixed_world_sources",
        ),
        (
            "a world file that is not TOML",
            json!({"world_toml": "walls = [[0, 0"}),
            "invalid_world_file",
        ),
        (
            "a world file naming a bitmap",
            json!({"world_toml": "name = \"x\"\n[floorplan]\nbitmap = \"/etc/hostname\"\nsize = [5.0, 5.0]\n[start]\npose = [0.0, 0.0, 0.0]\n[goal]\ncenter = [1.0, 1.0]\nradius = 0.5\n"}),
            "invalid_world_file",
        ),
        (
            "a world file over 1 MB",
            json!({"world_toml": long((1 << 20) + 1)}),
            "world_file_too_large",
        ),
    ];
    cases
        .into_iter()
        .map(|(what, body, code)| (what.to_string(), body, code))
        .collect()
}

/// Every bad request to the REST routes.
async fn http_barrage(barrage: &mut Barrage, a: &TestSession, b: &TestSession) {
    let session = format!("/api/sessions/{}", a.id);
    let token = Some(a.token.as_str());
    let valid_episode = json!({"mode": "learn", "speed": 0.0, "max_steps": 10});
    let valid_utterance = json!({"text": "avanzar"});

    // Tokens, on every session route: missing, wrong, malformed, the watch
    // token (which opens no REST route), another session's (404), and a
    // valid one on an unknown session (404).
    let session_routes: Vec<(&str, String, Option<Value>)> = vec![
        ("GET", session.clone(), None),
        (
            "POST",
            format!("{session}/episodes"),
            Some(valid_episode.clone()),
        ),
        ("GET", format!("{session}/episodes"), None),
        ("POST", format!("{session}/episodes/current/stop"), None),
        ("GET", format!("{session}/episodes/1/steps"), None),
        ("GET", format!("{session}/policy"), None),
        ("GET", format!("{session}/states/0"), None),
        (
            "POST",
            format!("{session}/utterances"),
            Some(valid_utterance.clone()),
        ),
        ("GET", format!("{session}/ws"), None),
        ("GET", format!("{session}/listen"), None),
        ("POST", format!("{session}/audio"), None),
    ];
    let long_token = format!("Bearer {}", long(32 << 10));
    let watch = format!("Bearer {}", a.watch_token);
    for (method, path, body) in &session_routes {
        let body = body.as_ref();
        for (what, value) in [
            ("no scheme", a.token.as_bytes()),
            ("an empty bearer", b"Bearer ".as_slice()),
            ("a wrong token", b"Bearer not-a-token".as_slice()),
            ("basic auth", b"Basic dXNlcjpwYXNz".as_slice()),
            ("bytes that are not text", b"Bearer \xff\xfe\x80".as_slice()),
            ("a 32 KiB token", long_token.as_bytes()),
        ] {
            barrage
                .authorization(
                    &format!("{method} {path} with {what}"),
                    method,
                    path,
                    value,
                    body,
                    Expect::Error(401, Some("unauthorized")),
                )
                .await;
        }
        barrage
            .json(
                &format!("{method} {path} without a token"),
                method,
                path,
                None,
                body.cloned(),
                Expect::Error(401, Some("unauthorized")),
            )
            .await;
        if !path.ends_with("/ws") {
            barrage
                .authorization(
                    &format!("{method} {path} with the watch token"),
                    method,
                    path,
                    watch.as_bytes(),
                    body,
                    Expect::Error(401, Some("unauthorized")),
                )
                .await;
        }
        barrage
            .json(
                &format!("{method} {path} with another session's token"),
                method,
                path,
                Some(&b.token),
                body.cloned(),
                Expect::Error(404, Some("not_found")),
            )
            .await;
        let unknown = path.replace(&a.id, "no-such-session");
        barrage
            .json(
                &format!("{method} {unknown} with a valid token"),
                method,
                &unknown,
                token,
                body.cloned(),
                Expect::Error(404, Some("not_found")),
            )
            .await;
    }

    // Odd path segments: the session id, the episode number, the language.
    let odd_ids = [
        ("%FF", Some(400)),
        ("%C3%28", Some(400)),
        ("%ED%A0%80", Some(400)),
        ("%00", None),
        ("%2F..%2F..%2Fetc%2Fpasswd", None),
        ("%20", None),
        ("%E2%80%AE%F0%9F%A4%96", None),
        ("'%3B%20DROP%20TABLE%20sessions%3B--", None),
        ("null", None),
    ];
    let huge_id = long(16 << 10);
    for (id, status) in odd_ids
        .iter()
        .map(|(id, status)| (id.to_string(), *status))
        .chain([(huge_id, None)])
    {
        let shown: String = id.chars().take(40).collect();
        for (method, suffix) in [
            ("GET", ""),
            ("GET", "/episodes"),
            ("GET", "/episodes/1/steps"),
            ("GET", "/policy"),
            ("GET", "/states/0"),
            ("POST", "/episodes/current/stop"),
            ("GET", "/ws"),
            ("GET", "/listen"),
            ("POST", "/audio"),
        ] {
            let path = format!("/api/sessions/{id}{suffix}");
            // A segment that decodes is a session id nobody has: the token
            // opens another session (404), none opens nothing (401).
            for (token, wanted) in [
                (token, status.unwrap_or(404)),
                (None, status.unwrap_or(401)),
            ] {
                barrage
                    .json(
                        &format!(
                            "{method} /api/sessions/{shown}{suffix} token {}",
                            token.is_some()
                        ),
                        method,
                        &path,
                        token,
                        None,
                        Expect::Error(wanted, None),
                    )
                    .await;
            }
        }
        for (method, suffix, body) in [
            ("POST", "/episodes", &valid_episode),
            ("POST", "/utterances", &valid_utterance),
        ] {
            barrage
                .json(
                    &format!("{method} /api/sessions/{shown}{suffix}"),
                    method,
                    &format!("/api/sessions/{id}{suffix}"),
                    token,
                    Some(body.clone()),
                    Expect::Error(status.unwrap_or(404), None),
                )
                .await;
        }
    }
    for (number, status, code) in [
        ("0", 404, "not_found"),
        ("-1", 404, "not_found"),
        ("2", 404, "not_found"),
        ("9223372036854775807", 404, "not_found"),
        ("-9223372036854775808", 404, "not_found"),
        ("9223372036854775808", 400, "invalid_episode_number"),
        (
            "99999999999999999999999999999",
            400,
            "invalid_episode_number",
        ),
        ("1e3", 400, "invalid_episode_number"),
        ("1.0", 400, "invalid_episode_number"),
        ("0x1", 400, "invalid_episode_number"),
        ("NaN", 400, "invalid_episode_number"),
        ("%201", 400, "invalid_episode_number"),
        ("current", 400, "invalid_episode_number"),
        ("%FF", 400, "invalid_path"),
    ] {
        barrage
            .json(
                &format!("steps of episode {number}"),
                "GET",
                &format!("{session}/episodes/{number}/steps"),
                token,
                None,
                Expect::Error(status, Some(code)),
            )
            .await;
    }
    // Session a has learned a few states, never a million.
    for (state, status, code) in [
        ("1000000", 404, "not_found"),
        ("18446744073709551615", 404, "not_found"),
        ("18446744073709551616", 400, "invalid_state_id"),
        ("-1", 400, "invalid_state_id"),
        ("1.0", 400, "invalid_state_id"),
        ("1e3", 400, "invalid_state_id"),
        ("0x1", 400, "invalid_state_id"),
        ("%201", 400, "invalid_state_id"),
        ("current", 400, "invalid_state_id"),
        ("%FF", 400, "invalid_path"),
    ] {
        barrage
            .json(
                &format!("state {state}"),
                "GET",
                &format!("{session}/states/{state}"),
                token,
                None,
                Expect::Error(status, Some(code)),
            )
            .await;
    }
    let long_language = long(16 << 10);
    for (language, status) in [
        ("xx", 404),
        ("ES", 404),
        ("es%00", 404),
        ("..%2F..%2Fvocab%2Fes", 404),
        ("%FF", 400),
        (long_language.as_str(), 404),
    ] {
        let shown: String = language.chars().take(40).collect();
        barrage
            .json(
                &format!("vocabulary {shown}"),
                "GET",
                &format!("/api/vocabularies/{language}"),
                None,
                None,
                Expect::Error(status, None),
            )
            .await;
    }
    let long_path = format!("/{}", long(32 << 10));
    for path in [
        "/api",
        "/api/",
        "/api/sessions/",
        "/api/sessions//episodes",
        "/healthz/",
        "//healthz",
        "/api/sessions/x/unknown",
        "/api/sessions/x/episodes/1/steps/more",
        "/%FF",
        "/api/vocabularies/",
        long_path.as_str(),
    ] {
        let shown: String = path.chars().take(40).collect();
        barrage
            .json(
                &format!("GET {shown}"),
                "GET",
                path,
                token,
                None,
                Expect::Error(404, Some("not_found")),
            )
            .await;
    }

    // Bodies: every malformed body on every JSON endpoint, then each
    // endpoint's wrong fields and out-of-range values.
    let small_floorplan = base64::engine::general_purpose::STANDARD.encode(two_rooms_png(true));
    let valid_preview = json!({"floorplan_png_base64": small_floorplan, "size_m": [12.0, 6.0]});
    let valid_world = json!({
        "name": "rooms",
        "floorplan_png_base64": small_floorplan,
        "size_m": [12.0, 6.0],
        "start": {"x": -3.0, "y": 0.0, "heading_deg": 0.0},
        "goal": {"x": 3.0, "y": 0.0, "radius_m": 0.5},
    });
    // (path, token, a body it takes, the code of `{}`, its body limit)
    let json_endpoints = [
        (
            "/api/sessions".to_string(),
            None,
            json!({"world": "t1", "language": "en"}),
            "invalid_request",
            JSON_BODY_LIMIT_BYTES,
        ),
        (
            format!("{session}/episodes"),
            token,
            valid_episode.clone(),
            "invalid_request",
            JSON_BODY_LIMIT_BYTES,
        ),
        (
            format!("{session}/utterances"),
            token,
            valid_utterance.clone(),
            "invalid_request",
            JSON_BODY_LIMIT_BYTES,
        ),
        // Every field of an upload is optional to serde (a world file's
        // text comes alone), so `{}` misses one.
        (
            "/api/worlds".to_string(),
            None,
            valid_world.clone(),
            "missing_field",
            WORLD_BODY_LIMIT_BYTES,
        ),
        (
            "/api/worlds/preview".to_string(),
            None,
            valid_preview.clone(),
            "invalid_request",
            WORLD_BODY_LIMIT_BYTES,
        ),
    ];
    for (path, token, valid, empty_object_code, limit) in &json_endpoints {
        for (what, content_type, bytes, code) in malformed_json_bodies(&valid.to_string()) {
            let code = if what == "an empty object" {
                empty_object_code
            } else {
                code
            };
            barrage
                .body(
                    &format!("POST {path} with {what}"),
                    "POST",
                    path,
                    *token,
                    content_type,
                    bytes,
                    Expect::Error(400, Some(code)),
                )
                .await;
        }
        let field = if path.ends_with("utterances") {
            "text"
        } else if path.ends_with("episodes") {
            "mode"
        } else if path.contains("/api/worlds") {
            "floorplan_png_base64"
        } else {
            "world"
        };
        barrage
            .body(
                &format!("POST {path} over its limit"),
                "POST",
                path,
                *token,
                Some("application/json"),
                oversized_json_over(field, *limit),
                Expect::Error(413, Some("payload_too_large")),
            )
            .await;
    }
    for (what, body, code) in upload_world_bodies(&valid_world) {
        barrage
            .json(
                &format!("upload a world with {what}"),
                "POST",
                "/api/worlds",
                None,
                Some(body),
                Expect::Error(400, Some(code)),
            )
            .await;
    }
    for (what, body, code) in [
        (
            "no size",
            json!({"floorplan_png_base64": small_floorplan}),
            "invalid_request",
        ),
        (
            "a size of one number",
            json!({"floorplan_png_base64": small_floorplan, "size_m": [12.0]}),
            "invalid_request",
        ),
        (
            "a start without heading",
            json!({"floorplan_png_base64": small_floorplan, "size_m": [12.0, 6.0], "start": {"x": 0.0, "y": 0.0}}),
            "invalid_request",
        ),
        (
            "a name (a preview has none)",
            json!({"floorplan_png_base64": small_floorplan, "size_m": [12.0, 6.0], "name": "rooms"}),
            "invalid_request",
        ),
        (
            "a GIF",
            json!({"floorplan_png_base64": "R0lGODlhAQABAAAAACw=", "size_m": [12.0, 6.0]}),
            "floorplan_not_png",
        ),
        (
            "a size of 200 m",
            json!({"floorplan_png_base64": small_floorplan, "size_m": [200.0, 6.0]}),
            "invalid_world_size",
        ),
    ] {
        barrage
            .json(
                &format!("preview a world with {what}"),
                "POST",
                "/api/worlds/preview",
                None,
                Some(body),
                Expect::Error(400, Some(code)),
            )
            .await;
    }
    let long_world = long(16 << 10);
    for (name, status, code) in [
        ("t1", 409, "world_read_only"),
        ("rooms", 404, "not_found"),
        ("T1", 404, "not_found"),
        ("..%2Ft1", 404, "not_found"),
        ("%FF", 400, "invalid_path"),
        (long_world.as_str(), 404, "not_found"),
    ] {
        let shown: String = name.chars().take(40).collect();
        barrage
            .json(
                &format!("delete world {shown}"),
                "DELETE",
                &format!("/api/worlds/{name}"),
                None,
                None,
                Expect::Error(status, Some(code)),
            )
            .await;
    }
    // Deep nesting where the body is read as free JSON (params): serde's
    // recursion limit answers, the stack does not overflow.
    let deep_params = format!(
        "{{\"world\": \"t1\", \"params\": {{\"alpha\": {}{}}}}}",
        "[".repeat(100_000),
        "]".repeat(100_000)
    );
    barrage
        .body(
            "create a session with params nested 100,000 deep",
            "POST",
            "/api/sessions",
            None,
            Some("application/json"),
            deep_params,
            Expect::Error(400, Some("invalid_json")),
        )
        .await;
    for (what, body, code) in create_session_bodies() {
        barrage
            .json(
                &format!("create a session with {what}"),
                "POST",
                "/api/sessions",
                None,
                Some(body),
                Expect::Error(400, Some(code)),
            )
            .await;
    }
    for (what, body, code) in start_episode_bodies() {
        barrage
            .json(
                &format!("start an episode with {what}"),
                "POST",
                &format!("{session}/episodes"),
                token,
                Some(body),
                Expect::Error(400, Some(code)),
            )
            .await;
    }
    for (what, body, code) in utterance_bodies() {
        barrage
            .json(
                &format!("an utterance with {what}"),
                "POST",
                &format!("{session}/utterances"),
                token,
                Some(body),
                Expect::Error(400, Some(code)),
            )
            .await;
    }
    // No episode runs: stopping is a conflict, whatever the body says.
    for (content_type, bytes) in [
        (None, Vec::new()),
        (Some("application/json"), b"{\"force\": true}".to_vec()),
        (Some("text/plain"), b"\xff\x00garbage".to_vec()),
    ] {
        barrage
            .body(
                "stop with no episode running",
                "POST",
                &format!("{session}/episodes/current/stop"),
                token,
                content_type,
                bytes,
                Expect::Error(409, Some("conflict")),
            )
            .await;
    }

    // Bodies and query strings where none belong: ignored, but answered,
    // the connection kept even when the body is over any limit.
    let page_files = PAGE_FILES.iter().map(|file| file.path.to_string());
    let read_only_routes: Vec<String> = page_files
        .chain([
            "/healthz".to_string(),
            "/metrics".to_string(),
            "/api/openapi.json".to_string(),
            "/api/server".to_string(),
            "/api/worlds".to_string(),
            "/api/vocabularies/es".to_string(),
            session.clone(),
            format!("{session}/episodes"),
            format!("{session}/episodes/1/steps"),
            format!("{session}/policy"),
            format!("{session}/states/0"),
        ])
        .collect();
    for path in &read_only_routes {
        for (what, bytes) in [
            ("a JSON body", b"{\"world\": \"t9\"}".to_vec()),
            ("a 3 MB body", oversized_json("x")),
        ] {
            barrage
                .body(
                    &format!("GET {path} with {what}"),
                    "GET",
                    path,
                    token,
                    Some("application/json"),
                    bytes,
                    Expect::Answered,
                )
                .await;
        }
        barrage
            .json(
                &format!("GET {path} with an odd query"),
                "GET",
                &format!("{path}?%FF=%FF&&=&a=1&a=2&laser_every=-1"),
                token,
                None,
                Expect::Answered,
            )
            .await;
    }
    // The sockets' query strings, and plain GETs that are no upgrade.
    for endpoint in ["ws", "listen"] {
        let (id, token) = if endpoint == "ws" {
            (&a.id, &a.token)
        } else {
            (&b.id, &b.token)
        };
        let base = format!("/api/sessions/{id}/{endpoint}");
        let mut queries: Vec<(String, u16, &str)> = vec![
            (format!("token={token}"), 400, "not_a_websocket"),
            ("token=".to_string(), 401, "unauthorized"),
            ("token=%FF".to_string(), 401, "unauthorized"),
            (format!("token={}", long(16 << 10)), 401, "unauthorized"),
            (format!("token={token}&token={token}"), 400, "invalid_query"),
        ];
        if endpoint == "ws" {
            for every in [
                "-1",
                "abc",
                "1.5",
                "1e3",
                "99999999999999999999999",
                "%FF",
                "",
            ] {
                queries.push((
                    format!("token={token}&laser_every={every}"),
                    400,
                    "invalid_query",
                ));
            }
        }
        for (query, status, code) in queries {
            let shown: String = query.chars().take(60).collect();
            barrage
                .json(
                    &format!("GET {endpoint}?{shown}"),
                    "GET",
                    &format!("{base}?{query}"),
                    None,
                    None,
                    Expect::Error(status, Some(code)),
                )
                .await;
        }
    }
    // Session a's language has no speech engine on this server when vosk's
    // Spanish model is absent; either way its audio and listen routes
    // answer with a JSON 4xx to a non-upgrade.
    barrage
        .json(
            "GET listen of a session as a plain request",
            "GET",
            &format!("{session}/listen"),
            token,
            None,
            Expect::AnyError,
        )
        .await;

    // Audio that is no WAV this server reads, and one over the limit.
    let audio = format!("/api/sessions/{}/audio", b.id);
    let silence = vec![0u8; 3200];
    let mut truncated = wav(1, 1, 16000, 16, &silence);
    truncated.truncate(30);
    let mut short_data = wav(1, 1, 16000, 16, &silence);
    short_data.truncate(100);
    let mut extensible_float = wav(0xFFFE, 1, 16000, 16, &silence);
    extensible_float[20..22].copy_from_slice(&0xFFFEu16.to_le_bytes());
    let audio_bodies: Vec<(&str, Vec<u8>, u16, &str)> = vec![
        ("an empty body", Vec::new(), 400, "invalid_wav"),
        ("text", b"hello".to_vec(), 400, "invalid_wav"),
        (
            "JSON",
            b"{\"text\": \"avanzar\"}".to_vec(),
            400,
            "invalid_wav",
        ),
        ("RIFF alone", b"RIFF".to_vec(), 400, "invalid_wav"),
        ("a truncated header", truncated, 400, "invalid_wav"),
        ("truncated samples", short_data, 400, "invalid_wav"),
        (
            "8-bit samples",
            wav(1, 1, 16000, 8, &silence),
            400,
            "invalid_wav",
        ),
        (
            "32-bit samples",
            wav(1, 1, 16000, 32, &silence),
            400,
            "invalid_wav",
        ),
        (
            "float samples",
            wav(3, 1, 16000, 32, &silence),
            400,
            "invalid_wav",
        ),
        (
            "an extensible header cut short",
            extensible_float,
            400,
            "invalid_wav",
        ),
        (
            "zero channels",
            wav(1, 0, 16000, 16, &silence),
            400,
            "invalid_wav",
        ),
        (
            "a zero rate",
            wav(1, 1, 0, 16, &silence),
            400,
            "invalid_wav",
        ),
        (
            "a rate of 1 Hz",
            wav(1, 1, 1, 16, &silence),
            400,
            "invalid_sample_rate",
        ),
        (
            "a rate of 4 GHz",
            wav(1, 1, 4_000_000_000, 16, &silence),
            400,
            "invalid_sample_rate",
        ),
        ("no samples", wav(1, 1, 16000, 16, &[]), 400, "empty_audio"),
        (
            "65535 channels of nothing",
            wav(1, 65535, 16000, 16, &[]),
            400,
            "empty_audio",
        ),
        (
            "61 s of silence",
            wav(1, 1, 8000, 16, &vec![0u8; 61 * 8000 * 2]),
            400,
            "audio_too_long",
        ),
        (
            "16 MiB and a byte",
            wav(1, 1, 16000, 16, &vec![0u8; WAV_LIMIT_BYTES]),
            413,
            "payload_too_large",
        ),
    ];
    for (what, bytes, status, code) in audio_bodies {
        barrage
            .body(
                &format!("audio with {what}"),
                "POST",
                &audio,
                Some(&b.token),
                Some("audio/wav"),
                bytes,
                Expect::Error(status, Some(code)),
            )
            .await;
    }
}

/// `POST /api/sessions` bodies of the wrong shape or out of range.
fn create_session_bodies() -> Vec<(String, Value, &'static str)> {
    let mut bodies: Vec<(String, Value, &'static str)> = vec![
        (
            "no world".into(),
            json!({"language": "es"}),
            "invalid_request",
        ),
        (
            "a numeric world".into(),
            json!({"world": 1}),
            "invalid_request",
        ),
        (
            "a null world".into(),
            json!({"world": null}),
            "invalid_request",
        ),
        (
            "a list of worlds".into(),
            json!({"world": ["t1"]}),
            "invalid_request",
        ),
        (
            "an unknown field".into(),
            json!({"world": "t1", "colour": "red"}),
            "invalid_request",
        ),
        (
            "a numeric language".into(),
            json!({"world": "t1", "language": 5}),
            "invalid_request",
        ),
        (
            "params as a list".into(),
            json!({"world": "t1", "params": [1]}),
            "invalid_request",
        ),
        (
            "params as a string".into(),
            json!({"world": "t1", "params": "alpha=0.5"}),
            "invalid_request",
        ),
        (
            "an empty world".into(),
            json!({"world": ""}),
            "unknown_world",
        ),
        ("world t9".into(), json!({"world": "t9"}), "unknown_world"),
        ("world T1".into(), json!({"world": "T1"}), "unknown_world"),
        (
            "a world path".into(),
            json!({"world": "server/worlds/t1.toml"}),
            "unknown_world",
        ),
        (
            "a world /etc/passwd".into(),
            json!({"world": "/etc/passwd"}),
            "unknown_world",
        ),
        (
            "a world ../t1".into(),
            json!({"world": "../t1"}),
            "unknown_world",
        ),
        (
            "a 100 KB world".into(),
            json!({"world": long(100_000)}),
            "unknown_world",
        ),
        (
            "language fr".into(),
            json!({"world": "t1", "language": "fr"}),
            "unknown_language",
        ),
        (
            "language ES".into(),
            json!({"world": "t1", "language": "ES"}),
            "unknown_language",
        ),
        (
            "an empty language".into(),
            json!({"world": "t1", "language": ""}),
            "unknown_language",
        ),
        (
            "a language path".into(),
            json!({"world": "t1", "language": "../vocab/es"}),
            "unknown_language",
        ),
    ];
    // Out of range, of the wrong type, or no session parameter at all.
    let bad_params: Vec<(&str, Value)> = vec![
        ("alpha", json!(-0.1)),
        ("alpha", json!(0)),
        ("alpha", json!(1.0000001)),
        ("alpha", json!(1e300)),
        ("alpha", json!(1e-400)),
        ("alpha", json!("NaN")),
        ("alpha", json!("inf")),
        ("alpha", json!("-inf")),
        ("alpha", json!("1e999")),
        ("alpha", json!("0.5=0.7")),
        ("alpha", json!("0.5; DROP TABLE")),
        ("alpha", json!(true)),
        ("alpha", json!(null)),
        ("alpha", json!([0.5])),
        ("alpha", json!({"value": 0.5})),
        ("gamma", json!(-0.5)),
        ("gamma", json!(2)),
        ("lambda", json!(-1)),
        ("lambda", json!(1.5)),
        ("epsilon", json!(-0.01)),
        ("epsilon", json!(1.01)),
        ("epsilon", json!("nan")),
        ("threshold", json!(0)),
        ("threshold", json!(1.5)),
        ("threshold", json!(-1)),
        ("nearest_reading_tolerance", json!(-1)),
        ("nearest_reading_tolerance", json!(1e9)),
        ("similar_q_tolerance", json!(-1)),
        ("similar_q_tolerance", json!(1e7)),
        ("near_wall_m", json!(-1)),
        ("near_wall_m", json!(11)),
        ("laser_noise_m", json!(-0.1)),
        ("laser_noise_m", json!(100)),
        ("max_hold_steps", json!(0)),
        ("max_hold_steps", json!(-1)),
        ("max_hold_steps", json!(1e7)),
        ("commanded_reward", json!(1e7)),
        ("new_state_bonus", json!(-1e7)),
        ("states", json!("bayes")),
        ("blend", json!("average")),
        ("scan_transform", json!("sqrt")),
        ("replacing_traces", json!("yes")),
        ("replacing_traces", json!(1)),
        ("inherit_q_from_nearest", json!("maybe")),
        ("actions", json!("teleport")),
        ("actions", json!(1)),
        ("seed", json!(-1)),
        ("seed", json!(1.5)),
        ("seed", json!("7")),
        ("seed", json!(1e20)),
        ("seed", json!(18446744073709551616.0)),
        ("feedback_fraction", json!(0.5)),
        ("traces", json!(3)),
        ("max_steps", json!(100)),
        ("evaluations", json!(2)),
        ("speed_of_light", json!(1)),
        ("", json!(1)),
        ("alpha=0.3", json!(1)),
    ];
    for (key, value) in bad_params {
        let shown: String = format!("{key}={value}").chars().take(40).collect();
        bodies.push((
            format!("params {shown}"),
            json!({"world": "t1", "params": {key: value}}),
            "invalid_params",
        ));
    }
    let long_key = long(10_000);
    bodies.push((
        "a 10 KB params key".into(),
        json!({"world": "t1", "params": {long_key: 1}}),
        "invalid_params",
    ));
    bodies.push((
        "one bad param among good ones".into(),
        json!({"world": "t1", "params": {"alpha": 0.5, "gamma": 0.9, "epsilon": 2}}),
        "invalid_params",
    ));
    bodies
}

/// `POST /episodes` bodies of the wrong shape or out of range.
fn start_episode_bodies() -> Vec<(String, Value, &'static str)> {
    let mut bodies: Vec<(String, Value, &'static str)> = vec![
        ("no mode".into(), json!({"speed": 1.0}), "invalid_request"),
        (
            "a numeric mode".into(),
            json!({"mode": 1}),
            "invalid_request",
        ),
        (
            "a null mode".into(),
            json!({"mode": null}),
            "invalid_request",
        ),
        (
            "a list of modes".into(),
            json!({"mode": ["learn"]}),
            "invalid_request",
        ),
        (
            "an unknown field".into(),
            json!({"mode": "learn", "seed": 1}),
            "invalid_request",
        ),
        ("an empty mode".into(), json!({"mode": ""}), "unknown_mode"),
        (
            "mode dance".into(),
            json!({"mode": "dance"}),
            "unknown_mode",
        ),
        (
            "mode LEARN".into(),
            json!({"mode": "LEARN"}),
            "unknown_mode",
        ),
        (
            "mode ' learn'".into(),
            json!({"mode": " learn"}),
            "unknown_mode",
        ),
        (
            "a 100 KB mode".into(),
            json!({"mode": long(100_000)}),
            "unknown_mode",
        ),
    ];
    for speed in [
        json!("fast"),
        json!("NaN"),
        json!(true),
        json!([1]),
        json!({}),
    ] {
        bodies.push((
            format!("speed {speed}"),
            json!({"mode": "learn", "speed": speed}),
            "invalid_request",
        ));
    }
    for speed in [-1.0, -1e-300, 1000.0001, 1e308, f64::MAX] {
        bodies.push((
            format!("speed {speed}"),
            json!({"mode": "learn", "speed": speed}),
            "invalid_speed",
        ));
    }
    for max_steps in [
        json!(2.5),
        json!(1e20),
        json!("100"),
        json!(true),
        json!(9223372036854775808u64),
        json!(18446744073709551615u64),
    ] {
        bodies.push((
            format!("max_steps {max_steps}"),
            json!({"mode": "learn", "max_steps": max_steps}),
            "invalid_request",
        ));
    }
    for max_steps in [0i64, -1, 100_001, i64::MAX, i64::MIN] {
        bodies.push((
            format!("max_steps {max_steps}"),
            json!({"mode": "learn", "max_steps": max_steps}),
            "invalid_max_steps",
        ));
    }
    bodies
}

/// `POST /utterances` bodies of the wrong shape or out of range.
fn utterance_bodies() -> Vec<(String, Value, &'static str)> {
    vec![
        ("no text".into(), json!({}), "invalid_request"),
        (
            "a numeric text".into(),
            json!({"text": 1}),
            "invalid_request",
        ),
        (
            "a null text".into(),
            json!({"text": null}),
            "invalid_request",
        ),
        (
            "a list of texts".into(),
            json!({"text": ["avanzar"]}),
            "invalid_request",
        ),
        (
            "an unknown field".into(),
            json!({"text": "avanzar", "lang": "es"}),
            "invalid_request",
        ),
        ("an empty text".into(), json!({"text": ""}), "empty_text"),
        ("blanks".into(), json!({"text": " \t\n "}), "empty_text"),
        (
            "2,001 letters".into(),
            json!({"text": long(2001)}),
            "text_too_long",
        ),
        (
            "2,001 two-byte letters".into(),
            json!({"text": "ñ".repeat(2001)}),
            "text_too_long",
        ),
    ]
}

/// Bad messages on the live socket; returns how many were sent.
async fn ws_barrage(
    teacher: &mut Socket,
    watcher: &mut Socket,
    failures: &mut Vec<String>,
) -> usize {
    let too_long_text = json!({"type": "transcript", "text": long(2001)}).to_string();
    let over_message_limit =
        json!({"type": "transcript", "text": long(WS_MESSAGE_LIMIT_BYTES)}).to_string();
    let near_socket_limit =
        json!({"type": "transcript", "text": long(WS_SOCKET_LIMIT_BYTES - 100)}).to_string();
    let deep = format!("{}{}", "[".repeat(4000), "]".repeat(4000));
    let texts: Vec<(&str, String, &str)> = vec![
        ("not JSON", "this is not json".into(), "invalid_message"),
        ("an empty message", String::new(), "invalid_message"),
        (
            "truncated JSON",
            "{\"type\": \"transcript\", \"text\": \"avanzar\"".into(),
            "invalid_message",
        ),
        ("a JSON array", "[]".into(), "invalid_message"),
        ("JSON null", "null".into(), "invalid_message"),
        ("a JSON number", "42".into(), "invalid_message"),
        ("a JSON string", "\"transcript\"".into(), "invalid_message"),
        ("arrays nested 4,000 deep", deep, "invalid_message"),
        (
            "no type",
            "{\"text\": \"avanzar\"}".into(),
            "invalid_message",
        ),
        ("a numeric type", "{\"type\": 5}".into(), "invalid_message"),
        (
            "an unknown type",
            "{\"type\": \"dance\"}".into(),
            "invalid_message",
        ),
        (
            "type Transcript",
            "{\"type\": \"Transcript\", \"text\": \"x\"}".into(),
            "invalid_message",
        ),
        (
            "a transcript without text",
            "{\"type\": \"transcript\"}".into(),
            "invalid_message",
        ),
        (
            "a numeric transcript",
            "{\"type\": \"transcript\", \"text\": 5}".into(),
            "invalid_message",
        ),
        (
            "an unknown field",
            "{\"type\": \"transcript\", \"text\": \"avanzar\", \"loud\": true}".into(),
            "invalid_message",
        ),
        (
            "an empty transcript",
            "{\"type\": \"transcript\", \"text\": \"\"}".into(),
            "empty_text",
        ),
        (
            "a blank transcript",
            "{\"type\": \"transcript\", \"text\": \"  \"}".into(),
            "empty_text",
        ),
        ("a 2,001-letter transcript", too_long_text, "text_too_long"),
        (
            "a message over 8 KiB",
            over_message_limit,
            "message_too_large",
        ),
        (
            "a message of almost 64 KiB",
            near_socket_limit,
            "message_too_large",
        ),
        (
            "action jump",
            "{\"type\": \"command\", \"action\": \"jump\"}".into(),
            "unknown_action",
        ),
        (
            "action FORWARD",
            "{\"type\": \"command\", \"action\": \"FORWARD\"}".into(),
            "unknown_action",
        ),
        (
            "an empty action",
            "{\"type\": \"command\", \"action\": \"\"}".into(),
            "unknown_action",
        ),
        (
            "a null action",
            "{\"type\": \"command\", \"action\": null}".into(),
            "invalid_message",
        ),
        (
            "a command without action",
            "{\"type\": \"command\"}".into(),
            "invalid_message",
        ),
        (
            "a command as qualifier",
            "{\"type\": \"qualifier\", \"word\": \"izquierda\"}".into(),
            "not_a_qualifier",
        ),
        (
            "an empty qualifier",
            "{\"type\": \"qualifier\", \"word\": \"\"}".into(),
            "empty_text",
        ),
        (
            "a numeric qualifier",
            "{\"type\": \"qualifier\", \"word\": 7}".into(),
            "invalid_message",
        ),
        (
            "laser_every -1",
            "{\"type\": \"subscribe\", \"laser_every\": -1}".into(),
            "invalid_message",
        ),
        (
            "laser_every 1.5",
            "{\"type\": \"subscribe\", \"laser_every\": 1.5}".into(),
            "invalid_message",
        ),
        (
            "laser_every all",
            "{\"type\": \"subscribe\", \"laser_every\": \"all\"}".into(),
            "invalid_message",
        ),
        (
            "laser_every 1e30",
            "{\"type\": \"subscribe\", \"laser_every\": 1e30}".into(),
            "invalid_message",
        ),
        (
            "laser_every 2^64",
            "{\"type\": \"subscribe\", \"laser_every\": 18446744073709551616}".into(),
            "invalid_message",
        ),
        (
            "subscribe without laser_every",
            "{\"type\": \"subscribe\"}".into(),
            "invalid_message",
        ),
    ];
    let mut sent = 0;
    for (what, text, code) in texts {
        sent += 1;
        let outcome = async {
            teacher
                .send(Message::Text(text.into()))
                .await
                .map_err(|error| format!("not sent: {error}"))?;
            expect_ws_error(teacher, code).await?;
            ping(teacher, what).await
        }
        .await;
        if let Err(problem) = outcome {
            failures.push(format!("/ws {what}: {problem}"));
            return sent;
        }
    }
    for (what, bytes) in [
        ("a binary frame", vec![0u8, 1, 2, 3]),
        ("an empty binary frame", Vec::new()),
        (
            "JSON as binary",
            b"{\"type\": \"transcript\", \"text\": \"avanzar\"}".to_vec(),
        ),
        (
            "a binary frame over 8 KiB",
            vec![7u8; WS_MESSAGE_LIMIT_BYTES * 2],
        ),
    ] {
        sent += 1;
        let outcome = async {
            teacher
                .send(Message::Binary(bytes.into()))
                .await
                .map_err(|error| format!("not sent: {error}"))?;
            expect_ws_error(teacher, "unsupported_message").await?;
            ping(teacher, what).await
        }
        .await;
        if let Err(problem) = outcome {
            failures.push(format!("/ws {what}: {problem}"));
            return sent;
        }
    }
    // The watch token only watches: a valid message is refused, and stored nowhere.
    for text in [
        json!({"type": "transcript", "text": "avanzar"}),
        json!({"type": "command", "action": "left"}),
        json!({"type": "qualifier", "word": "bien"}),
    ] {
        sent += 1;
        let outcome = async {
            watcher
                .send(Message::Text(text.to_string().into()))
                .await
                .map_err(|error| format!("not sent: {error}"))?;
            expect_ws_error(watcher, "read_only").await?;
            ping(watcher, "watch").await
        }
        .await;
        if let Err(problem) = outcome {
            failures.push(format!("/ws watcher {text}: {problem}"));
            return sent;
        }
    }
    sent
}

/// Reads until the socket's next `error` message and checks its code.
async fn expect_ws_error(socket: &mut Socket, code: &str) -> Result<(), String> {
    loop {
        let message = next_json(socket).await?;
        if message["type"] == "error" {
            if message["code"] != code || !message["message"].is_string() {
                return Err(format!("expected an error {code}, got {message}"));
            }
            return Ok(());
        }
    }
}

/// A message to `/listen`.
enum ListenFrame {
    Text(String),
    Binary(Vec<u8>),
}

/// Sends `frame`, expects an error `code`, then checks the socket still
/// answers a valid message.
async fn listen_expect(
    listen: &mut Socket,
    what: &str,
    frame: ListenFrame,
    code: &str,
) -> Result<(), String> {
    let message = match frame {
        ListenFrame::Text(text) => Message::Text(text.into()),
        ListenFrame::Binary(bytes) => Message::Binary(bytes.into()),
    };
    listen
        .send(message)
        .await
        .map_err(|error| format!("not sent: {error}"))?;
    let answer = next_json(listen).await?;
    if answer["error"]["code"] != code || !answer["error"]["message"].is_string() {
        return Err(format!("expected an error {code}, got {answer}"));
    }
    // A valid message still gets its answer: the end of an utterance
    // (empty, so nothing is applied to the session).
    listen
        .send(Message::Text(json!({"reset": 1}).to_string().into()))
        .await
        .map_err(|error| format!("reset not sent: {error}"))?;
    let reset = next_json(listen).await?;
    if reset["text"] != "" {
        return Err(format!("expected an empty final result, got {reset}"));
    }
    ping(listen, what).await
}

/// Bad messages on the audio socket; returns how many were sent.
async fn listen_barrage(listen: &mut Socket, failures: &mut Vec<String>) -> usize {
    let config = |value: Value| ListenFrame::Text(json!({"config": value}).to_string());
    let frames: Vec<(&str, ListenFrame, &str)> = vec![
        (
            "audio before the config",
            ListenFrame::Binary(vec![0u8; 320]),
            "no_config",
        ),
        (
            "odd audio before the config",
            ListenFrame::Binary(vec![1u8, 2, 3]),
            "no_config",
        ),
        (
            "not JSON",
            ListenFrame::Text("this is not json".into()),
            "invalid_message",
        ),
        (
            "an empty message",
            ListenFrame::Text(String::new()),
            "invalid_message",
        ),
        (
            "truncated JSON",
            ListenFrame::Text("{\"config\": {\"sample_rate\": 16".into()),
            "invalid_message",
        ),
        (
            "a JSON array",
            ListenFrame::Text("[]".into()),
            "invalid_message",
        ),
        (
            "JSON null",
            ListenFrame::Text("null".into()),
            "invalid_message",
        ),
        (
            "an empty object",
            ListenFrame::Text("{}".into()),
            "invalid_message",
        ),
        (
            "an unknown message",
            ListenFrame::Text("{\"partial\": 1}".into()),
            "invalid_message",
        ),
        ("a numeric config", config(json!(5)), "invalid_config"),
        ("an empty config", config(json!({})), "invalid_config"),
        (
            "a rate as text",
            config(json!({"sample_rate": "16000"})),
            "invalid_config",
        ),
        (
            "a negative rate",
            config(json!({"sample_rate": -16000})),
            "invalid_config",
        ),
        (
            "a zero rate",
            config(json!({"sample_rate": 0})),
            "invalid_config",
        ),
        (
            "a fractional rate",
            config(json!({"sample_rate": 16000.5})),
            "invalid_config",
        ),
        (
            "a rate of 1e30",
            config(json!({"sample_rate": 1e30})),
            "invalid_config",
        ),
        (
            "a rate of 7999 Hz",
            config(json!({"sample_rate": 7999})),
            "invalid_sample_rate",
        ),
        (
            "a rate of 48001 Hz",
            config(json!({"sample_rate": 48001})),
            "invalid_sample_rate",
        ),
        (
            "a rate of 2^32-1 Hz",
            config(json!({"sample_rate": 4294967295u32})),
            "invalid_sample_rate",
        ),
        (
            "a config naming a model",
            config(json!({"sample_rate": 16000, "model": "/etc"})),
            "unsupported_config",
        ),
        (
            "a config with an unknown key",
            config(json!({"sample_rate": 16000, "volume": 11})),
            "unsupported_config",
        ),
    ];
    let mut sent = 0;
    for (what, frame, code) in frames {
        sent += 1;
        if let Err(problem) = listen_expect(listen, what, frame, code).await {
            failures.push(format!("/listen {what}: {problem}"));
            return sent;
        }
    }
    // With a rate set, audio that cannot be samples, and a frame over the limit.
    sent += 1;
    if let Err(problem) = async {
        listen
            .send(Message::Text(
                json!({"config": {"sample_rate": 16000}}).to_string().into(),
            ))
            .await
            .map_err(|error| format!("not sent: {error}"))?;
        ping(listen, "configured").await
    }
    .await
    {
        failures.push(format!("/listen config: {problem}"));
        return sent;
    }
    for (what, bytes, code) in [
        ("an odd-length frame", vec![1u8, 2, 3], "invalid_audio"),
        (
            "a frame over 1 MiB",
            vec![0u8; LISTEN_FRAME_LIMIT_BYTES + 2],
            "frame_too_large",
        ),
    ] {
        sent += 1;
        if let Err(problem) = listen_expect(listen, what, ListenFrame::Binary(bytes), code).await {
            failures.push(format!("/listen {what}: {problem}"));
            return sent;
        }
    }
    sent
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_socket_message_the_protocol_refuses_is_answered_before_the_socket_closes() {
    let (server, client, session) =
        TestServer::start_fresh_with_session(&[], json!({"world": "t1", "language": "es"}))
            .await
            .expect("server and session");
    let mut socket = open_socket(&server, &session.id, "ws", &session.token).await;
    assert_eq!(
        next_json(&mut socket).await.expect("hello")["type"],
        "hello"
    );
    let huge = json!({"type": "transcript", "text": long(WS_SOCKET_LIMIT_BYTES + 1)});
    socket
        .send(Message::Text(huge.to_string().into()))
        .await
        .expect("sent");
    // Told why, then closed with a close frame rather than a dropped
    // connection.
    let told = expect_ws_error(&mut socket, "unreadable_message").await;
    assert!(told.is_ok(), "{told:?}");
    let closing = tokio::time::timeout(WAIT, socket.next())
        .await
        .expect("the close in time");
    assert!(
        matches!(closing, Some(Ok(Message::Close(Some(_))))),
        "expected a close frame, got {closing:?}"
    );
    // The server and the session are fine.
    client.status(&session).await.expect("the session answers");
    let mut again = open_socket(&server, &session.id, "ws", &session.token).await;
    assert_eq!(next_json(&mut again).await.expect("hello")["type"], "hello");
    assert!(
        server.panic_lines().is_empty(),
        "{:?}",
        server.panic_lines()
    );
}
