//! A real `teachbot serve` process on port 0 with its own database, and thin
//! HTTP and WebSocket clients for it (one method per endpoint).

use std::io::Write;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;

use anyhow::{anyhow, bail, Context};
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

use crate::{teachbot_binary, workspace_root};

/// A running server process.
pub struct TestServer {
    child: Child,
    /// `http://127.0.0.1:PORT`.
    pub base_url: String,
    /// The database file it uses.
    pub db_path: PathBuf,
    /// The folder of a server started with [`TestServer::start_fresh`],
    /// removed once the server is gone.
    _temp_dir: Option<tempfile::TempDir>,
    /// Every line the server wrote, stdout (its log) and stderr (where a
    /// panic is reported) interleaved as they were read.
    log: Arc<Mutex<Vec<String>>>,
}

impl TestServer {
    /// Starts `teachbot serve` on port 0 with a new database in a folder of
    /// its own and more command-line arguments (`--admin-key K`, say); the
    /// folder goes with the server.
    pub async fn start_fresh(extra_args: &[&str]) -> anyhow::Result<TestServer> {
        let dir = tempfile::tempdir().context("temp dir")?;
        let mut server =
            TestServer::start_with_args(&dir.path().join("teachbot.db"), "127.0.0.1:0", extra_args)
                .await?;
        server._temp_dir = Some(dir);
        Ok(server)
    }

    /// [`TestServer::start_fresh`], a client for it and a session created
    /// with `body` (the `POST /api/sessions` JSON): the set-up most tests
    /// begin with, written once.
    pub async fn start_fresh_with_session(
        extra_args: &[&str],
        body: Value,
    ) -> anyhow::Result<(TestServer, TestClient, TestSession)> {
        let server = TestServer::start_fresh(extra_args).await?;
        let client = server.client();
        let session = client.create_session(body).await?;
        Ok((server, client, session))
    }

    /// [`TestServer::start_fresh_with_session`] with an English session in
    /// world `t1`, the session most tests teach in.
    pub async fn start_fresh_with_english_session(
        extra_args: &[&str],
    ) -> anyhow::Result<(TestServer, TestClient, TestSession)> {
        TestServer::start_fresh_with_session(extra_args, json!({"world": "t1", "language": "en"}))
            .await
    }

    /// Starts `teachbot serve` on port 0 with the database at `db_path` and
    /// waits until it says where it listens and answers `/healthz`.
    pub async fn start(db_path: &Path) -> anyhow::Result<TestServer> {
        TestServer::start_at(db_path, "127.0.0.1:0").await
    }

    /// Starts `teachbot serve` on `addr` (for example the port a killed
    /// server had, so its clients can reconnect) with the database at `db_path`.
    pub async fn start_at(db_path: &Path, addr: &str) -> anyhow::Result<TestServer> {
        TestServer::start_with_args(db_path, addr, &[]).await
    }

    /// Starts `teachbot serve` on `addr` with the database at `db_path` and
    /// more command-line arguments (`--admin-key K`, say).
    pub async fn start_with_args(
        db_path: &Path,
        addr: &str,
        extra_args: &[&str],
    ) -> anyhow::Result<TestServer> {
        TestServer::start_wrapped(&[], db_path, addr, extra_args).await
    }

    /// [`TestServer::start_with_args`], run by a wrapper command that execs
    /// the server in its place (`nsenter -t PID -m --`, which runs it in
    /// another process's mount namespace): the process started, and killed
    /// by [`TestServer::kill_9`], is the server itself. `db_path` is the path
    /// the server sees.
    pub async fn start_wrapped(
        wrapper: &[&str],
        db_path: &Path,
        addr: &str,
        extra_args: &[&str],
    ) -> anyhow::Result<TestServer> {
        TestServer::start_process(wrapper, db_path, addr, extra_args, "teachbot=warn").await
    }

    /// [`TestServer::start_fresh`] with `RUST_LOG` set to `rust_log`
    /// (`trace`, say) instead of the quiet `teachbot=warn`.
    pub async fn start_fresh_logging(
        rust_log: &str,
        extra_args: &[&str],
    ) -> anyhow::Result<TestServer> {
        let dir = tempfile::tempdir().context("temp dir")?;
        let db_path = dir.path().join("teachbot.db");
        let mut server =
            TestServer::start_process(&[], &db_path, "127.0.0.1:0", extra_args, rust_log).await?;
        server._temp_dir = Some(dir);
        Ok(server)
    }

    /// Starts `teachbot serve` on port 0 with the database at `database_url`
    /// (`postgres://...`, say) and more command-line arguments. Its
    /// `db_path` is empty: the SQLite-only helpers do not apply.
    pub async fn start_on_database(
        database_url: &str,
        extra_args: &[&str],
    ) -> anyhow::Result<TestServer> {
        TestServer::start_on_database_at(database_url, "127.0.0.1:0", extra_args).await
    }

    /// [`TestServer::start_on_database`] listening on `addr` (the port of a
    /// killed instance, say, so the proxy in front finds it again).
    pub async fn start_on_database_at(
        database_url: &str,
        addr: &str,
        extra_args: &[&str],
    ) -> anyhow::Result<TestServer> {
        TestServer::start_process_on(
            &[],
            database_url,
            Path::new(""),
            addr,
            extra_args,
            "teachbot=warn",
        )
        .await
    }

    async fn start_process(
        wrapper: &[&str],
        db_path: &Path,
        addr: &str,
        extra_args: &[&str],
        rust_log: &str,
    ) -> anyhow::Result<TestServer> {
        let database_url = format!("sqlite://{}", db_path.display());
        TestServer::start_process_on(wrapper, &database_url, db_path, addr, extra_args, rust_log)
            .await
    }

    async fn start_process_on(
        wrapper: &[&str],
        database_url: &str,
        db_path: &Path,
        addr: &str,
        extra_args: &[&str],
        rust_log: &str,
    ) -> anyhow::Result<TestServer> {
        let binary = teachbot_binary();
        let mut command = match wrapper.split_first() {
            Some((program, wrapper_args)) => {
                let mut command = Command::new(program);
                command.args(wrapper_args).arg(&binary);
                command
            }
            None => Command::new(&binary),
        };
        let mut child = command
            .current_dir(workspace_root())
            .args(["serve", "--addr", addr, "--db", database_url])
            .args(extra_args)
            .env("RUST_LOG", rust_log)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("start {}", binary.display()))?;
        let stdout = child.stdout.take().context("server stdout")?;
        let stderr = child.stderr.take().context("server stderr")?;
        let log = Arc::new(Mutex::new(Vec::new()));
        let (lines, line_box) = mpsc::channel();
        {
            let log = log.clone();
            std::thread::spawn(move || {
                // Keeps draining after the start-up line is read, so the
                // server's later log lines never meet a closed pipe.
                for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                    if let Ok(mut log) = log.lock() {
                        log.push(line.clone());
                    }
                    let _ = lines.send(line);
                }
            });
        }
        {
            let log = log.clone();
            std::thread::spawn(move || {
                // Kept for `log_lines` and passed on to the test's own
                // stderr (past the test harness's capture, as an inherited
                // stderr was), so a failing run still shows what the server said.
                for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                    let _ = writeln!(std::io::stderr().lock(), "{line}");
                    if let Ok(mut log) = log.lock() {
                        log.push(line);
                    }
                }
            });
        }
        let base_url = loop {
            let line = match line_box.recv_timeout(Duration::from_secs(60)) {
                Ok(line) => line,
                Err(_) => {
                    let _ = child.kill();
                    bail!("the server did not say where it listens within 60 s");
                }
            };
            if let Some(rest) = line.strip_prefix("teachbot listening on ") {
                break rest.trim_end_matches('/').to_string();
            }
        };
        let server = TestServer {
            child,
            base_url,
            db_path: db_path.to_path_buf(),
            _temp_dir: None,
            log,
        };
        let health: Value = reqwest::get(format!("{}/healthz", server.base_url))
            .await
            .context("GET /healthz")?
            .json()
            .await
            .context("healthz body")?;
        if health["status"] != "ok" {
            bail!("unexpected /healthz answer {health}");
        }
        Ok(server)
    }

    /// A client for this server.
    pub fn client(&self) -> TestClient {
        TestClient {
            http: reqwest::Client::new(),
            base_url: self.base_url.clone(),
        }
    }

    /// The `/metrics` exposition.
    pub async fn metrics_text(&self) -> anyhow::Result<String> {
        reqwest::get(format!("{}/metrics", self.base_url))
            .await
            .context("GET /metrics")?
            .text()
            .await
            .context("metrics body")
    }

    /// One sample of `/metrics`, by its name with labels
    /// (`teachbot_utterances_total{source="ws"}`).
    pub async fn metric(&self, name: &str) -> anyhow::Result<f64> {
        let text = self.metrics_text().await?;
        metric_sample(&text, name).with_context(|| format!("no sample {name} in\n{text}"))
    }

    /// Every line the server has written so far, on stdout (its log) and
    /// stderr (panics), in the order they were read.
    pub fn log_lines(&self) -> Vec<String> {
        self.log.lock().map(|log| log.clone()).unwrap_or_default()
    }

    /// The lines of the server's output that report a panic (Rust's panic
    /// hook writes `thread '...' panicked at ...`).
    pub fn panic_lines(&self) -> Vec<String> {
        self.log_lines()
            .into_iter()
            .filter(|line| line.contains("panicked"))
            .collect()
    }

    /// Every row of every table of the server's database, and its schema,
    /// as text in a stable order (tables by name, rows sorted), read
    /// through a read-only connection: two dumps are equal exactly when
    /// the database holds the same data. Rows a writer has not committed
    /// yet are not seen; wait for the sessions to be idle first.
    pub async fn database_dump(&self) -> anyhow::Result<Vec<String>> {
        database_dump(&self.db_path).await
    }

    /// The server's process id (to read its memory from /proc).
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// `127.0.0.1:PORT`.
    pub fn addr(&self) -> &str {
        self.base_url.trim_start_matches("http://")
    }

    /// `ws://127.0.0.1:PORT`.
    pub fn ws_base(&self) -> String {
        self.base_url.replacen("http://", "ws://", 1)
    }

    /// Kills the process with SIGKILL, as a crash would, and waits for it.
    pub fn kill_9(&mut self) -> anyhow::Result<()> {
        let status = Command::new("kill")
            .args(["-9", &self.child.id().to_string()])
            .status()
            .context("run kill -9")?;
        if !status.success() {
            bail!("kill -9 failed: {status}");
        }
        self.child.wait().context("wait for the killed server")?;
        Ok(())
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// See [`TestServer::database_dump`]: the schema and every row of the
/// SQLite database at `db_path`, as text, tables by name and rows sorted.
pub async fn database_dump(db_path: &Path) -> anyhow::Result<Vec<String>> {
    use sqlx::{Connection, Row};
    let mut connection = open_database_read_only(db_path).await?;
    let mut dump = Vec::new();
    let schema =
        sqlx::query("SELECT type, name, coalesce(sql, '') FROM sqlite_master ORDER BY type, name")
            .fetch_all(&mut connection)
            .await
            .context("read the schema")?;
    let mut tables = Vec::new();
    for row in &schema {
        let (kind, name, sql): (String, String, String) = (row.get(0), row.get(1), row.get(2));
        if kind == "table" {
            tables.push(name.clone());
        }
        dump.push(format!("{kind} {name}: {sql}"));
    }
    for table in tables {
        let columns: Vec<String> = sqlx::query(&format!("PRAGMA table_info(\"{table}\")"))
            .fetch_all(&mut connection)
            .await
            .with_context(|| format!("columns of {table}"))?
            .iter()
            .map(|row| row.get::<String, _>("name"))
            .collect();
        // quote() renders every SQLite value (blobs as X'..', reals exactly)
        // as text, so rows compare and sort as strings.
        let select = format!(
            "SELECT {} FROM \"{table}\"",
            columns
                .iter()
                .map(|column| format!("quote(\"{column}\")"))
                .collect::<Vec<_>>()
                .join(" || ',' || ")
        );
        let mut rows: Vec<String> = sqlx::query(&select)
            .fetch_all(&mut connection)
            .await
            .with_context(|| format!("rows of {table}"))?
            .iter()
            .map(|row| format!("{table}: {}", row.get::<String, _>(0)))
            .collect();
        rows.sort();
        dump.extend(rows);
    }
    connection
        .close()
        .await
        .context("close the dump's connection")?;
    Ok(dump)
}

/// The value of the sample `name` (with its labels) in a Prometheus text
/// exposition.
pub fn metric_sample(text: &str, name: &str) -> Option<f64> {
    text.lines().find_map(|line| {
        line.strip_prefix(name)
            .and_then(|rest| rest.strip_prefix(' '))
            .and_then(|value| value.parse().ok())
    })
}

/// A response's status and JSON body.
#[derive(Clone, Debug)]
pub struct JsonResponse {
    /// HTTP status code.
    pub status: u16,
    /// Parsed body (`Null` if it was not JSON).
    pub body: Value,
}

/// An HTTP client bound to one server.
#[derive(Clone)]
pub struct TestClient {
    http: reqwest::Client,
    /// The server's base URL.
    pub base_url: String,
}

/// A session as created: id and token.
#[derive(Clone, Debug)]
pub struct TestSession {
    /// Session id.
    pub id: String,
    /// Session token.
    pub token: String,
    /// Watch token.
    pub watch_token: String,
}

impl TestClient {
    /// A client for whatever answers at `base_url` (`http://HOST:PORT`): a
    /// proxy in front of servers, say.
    pub fn new(base_url: &str) -> TestClient {
        TestClient {
            http: reqwest::Client::new(),
            base_url: base_url.trim_end_matches('/').to_string(),
        }
    }

    /// A client for `base_url` that does not follow redirects: it sees a
    /// 307 to the instance that runs a session as it is.
    pub fn without_redirects(base_url: &str) -> TestClient {
        TestClient {
            http: reqwest::Client::builder()
                .redirect(reqwest::redirect::Policy::none())
                .build()
                .expect("a reqwest client"),
            base_url: base_url.trim_end_matches('/').to_string(),
        }
    }

    /// Sends a request with an optional bearer token and JSON body.
    pub async fn send(
        &self,
        method: reqwest::Method,
        path: &str,
        token: Option<&str>,
        body: Option<Value>,
    ) -> anyhow::Result<JsonResponse> {
        let mut request = self
            .http
            .request(method, format!("{}{path}", self.base_url));
        if let Some(token) = token {
            request = request.bearer_auth(token);
        }
        if let Some(body) = body {
            request = request.json(&body);
        }
        let response = request
            .send()
            .await
            .with_context(|| format!("send {path}"))?;
        let status = response.status().as_u16();
        let text = response.text().await.context("response body")?;
        let body = serde_json::from_str(&text).unwrap_or(Value::Null);
        Ok(JsonResponse { status, body })
    }

    /// Sends raw bytes as the body with a content type.
    pub async fn send_raw(
        &self,
        path: &str,
        token: Option<&str>,
        content_type: &str,
        body: impl Into<reqwest::Body>,
    ) -> anyhow::Result<JsonResponse> {
        let mut request = self
            .http
            .post(format!("{}{path}", self.base_url))
            .header("content-type", content_type)
            .body(body);
        if let Some(token) = token {
            request = request.bearer_auth(token);
        }
        let response = request.send().await.context("send raw")?;
        let status = response.status().as_u16();
        let body = response.json().await.unwrap_or(Value::Null);
        Ok(JsonResponse { status, body })
    }

    /// Expects `expected` status and returns the body.
    pub async fn expect(
        &self,
        method: reqwest::Method,
        path: &str,
        token: Option<&str>,
        body: Option<Value>,
        expected: u16,
    ) -> anyhow::Result<Value> {
        let response = self.send(method, path, token, body).await?;
        if response.status != expected {
            bail!(
                "{path}: expected {expected}, got {} {}",
                response.status,
                response.body
            );
        }
        Ok(response.body)
    }

    /// The worlds the server's API document lets `POST /api/sessions` name.
    pub async fn document_world_names(&self) -> anyhow::Result<Vec<String>> {
        let document = self
            .expect(reqwest::Method::GET, "/api/openapi.json", None, None, 200)
            .await?;
        let offered = &document["components"]["schemas"]["CreateSessionRequest"]["properties"]
            ["world"]["enum"];
        Ok(offered
            .as_array()
            .context("the world enum")?
            .iter()
            .filter_map(|name| name.as_str().map(str::to_string))
            .collect())
    }

    /// Checks that `session`, after a restart, is in `world` with `episodes`
    /// episodes and the learner it had (`policy_before`), then learns one
    /// more episode.
    pub async fn resumes_and_learns_on(
        &self,
        session: &TestSession,
        world: &str,
        episodes: u64,
        policy_before: &Value,
    ) -> anyhow::Result<()> {
        let status = self.status(session).await?;
        anyhow::ensure!(status["world"] == world, "{status}");
        anyhow::ensure!(status["episodes"] == episodes, "{status}");
        anyhow::ensure!(
            &self.policy(session).await? == policy_before,
            "the learner is not as it was"
        );
        self.start_episode(session, "learn", 0.0, 300).await?;
        let after = self
            .wait_until_idle(session, Duration::from_secs(60))
            .await?;
        anyhow::ensure!(after["episodes"] == episodes + 1, "{after}");
        Ok(())
    }

    /// `POST /api/sessions`.
    pub async fn create_session(&self, body: Value) -> anyhow::Result<TestSession> {
        let created = self
            .expect(
                reqwest::Method::POST,
                "/api/sessions",
                None,
                Some(body),
                201,
            )
            .await?;
        let field = |name: &str| {
            created[name]
                .as_str()
                .map(str::to_string)
                .ok_or_else(|| anyhow!("no {name} in {created}"))
        };
        Ok(TestSession {
            id: field("id")?,
            token: field("token")?,
            watch_token: field("watch_token")?,
        })
    }

    /// `POST /api/sessions` with `body`, whatever the answer: for tests of
    /// a refusal, which [`TestClient::create_session`] would fail on.
    pub async fn post_session(&self, body: Value) -> anyhow::Result<JsonResponse> {
        self.send(reqwest::Method::POST, "/api/sessions", None, Some(body))
            .await
    }

    /// `POST /api/sessions` for an English session in world `t1`, the
    /// session most tests teach in.
    pub async fn create_english_session(&self) -> anyhow::Result<TestSession> {
        self.create_session(json!({"world": "t1", "language": "en"}))
            .await
    }

    /// `GET /api/sessions/{id}`.
    pub async fn status(&self, session: &TestSession) -> anyhow::Result<Value> {
        let path = format!("/api/sessions/{}", session.id);
        self.expect(reqwest::Method::GET, &path, Some(&session.token), None, 200)
            .await
    }

    /// `POST /api/sessions/{id}/episodes`.
    pub async fn start_episode(
        &self,
        session: &TestSession,
        mode: &str,
        speed: f64,
        max_steps: u32,
    ) -> anyhow::Result<Value> {
        let path = format!("/api/sessions/{}/episodes", session.id);
        let body = json!({"mode": mode, "speed": speed, "max_steps": max_steps});
        self.expect(
            reqwest::Method::POST,
            &path,
            Some(&session.token),
            Some(body),
            201,
        )
        .await
    }

    /// `POST /api/sessions/{id}/episodes/current/stop`.
    pub async fn stop_episode(&self, session: &TestSession) -> anyhow::Result<JsonResponse> {
        let path = format!("/api/sessions/{}/episodes/current/stop", session.id);
        self.send(reqwest::Method::POST, &path, Some(&session.token), None)
            .await
    }

    /// `GET /api/sessions/{id}/episodes`.
    pub async fn episodes(&self, session: &TestSession) -> anyhow::Result<Vec<Value>> {
        let path = format!("/api/sessions/{}/episodes", session.id);
        let body = self
            .expect(reqwest::Method::GET, &path, Some(&session.token), None, 200)
            .await?;
        body.as_array().cloned().context("episodes is an array")
    }

    /// `GET /api/sessions/{id}/episodes/{n}/steps`.
    pub async fn steps(&self, session: &TestSession, number: i64) -> anyhow::Result<Vec<Value>> {
        let path = format!("/api/sessions/{}/episodes/{number}/steps", session.id);
        let body = self
            .expect(reqwest::Method::GET, &path, Some(&session.token), None, 200)
            .await?;
        body.as_array().cloned().context("steps is an array")
    }

    /// `GET /api/sessions/{id}/policy`.
    pub async fn policy(&self, session: &TestSession) -> anyhow::Result<Value> {
        let path = format!("/api/sessions/{}/policy", session.id);
        self.expect(reqwest::Method::GET, &path, Some(&session.token), None, 200)
            .await
    }

    /// `POST /api/sessions/{id}/utterances`.
    pub async fn say(&self, session: &TestSession, text: &str) -> anyhow::Result<Value> {
        let path = format!("/api/sessions/{}/utterances", session.id);
        self.expect(
            reqwest::Method::POST,
            &path,
            Some(&session.token),
            Some(json!({ "text": text })),
            200,
        )
        .await
    }

    /// Polls the session until no episode runs (or `timeout` passes) and
    /// returns the last status.
    pub async fn wait_until_idle(
        &self,
        session: &TestSession,
        timeout: Duration,
    ) -> anyhow::Result<Value> {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let status = self.status(session).await?;
            if status["phase"] == "idle" {
                return Ok(status);
            }
            if tokio::time::Instant::now() > deadline {
                bail!("session still busy after {timeout:?}: {status}");
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

/// A WebSocket client of a session's live view.
pub struct WsClient {
    socket: WebSocketStream<MaybeTlsStream<TcpStream>>,
}

impl WsClient {
    /// Wraps a socket opened some other way (with extra headers, say).
    pub fn from_socket(socket: WebSocketStream<MaybeTlsStream<TcpStream>>) -> WsClient {
        WsClient { socket }
    }

    /// Connects to `/api/sessions/{id}/ws` with `query` (e.g. `token=...`).
    pub async fn connect(
        server: &TestServer,
        session_id: &str,
        query: &str,
    ) -> anyhow::Result<WsClient> {
        WsClient::connect_path(server, session_id, "ws", query).await
    }

    /// Connects to `/api/sessions/{id}/{endpoint}` with `query`.
    pub async fn connect_path(
        server: &TestServer,
        session_id: &str,
        endpoint: &str,
        query: &str,
    ) -> anyhow::Result<WsClient> {
        WsClient::connect_at(&server.ws_base(), session_id, endpoint, query).await
    }

    /// Connects to `/api/sessions/{id}/{endpoint}` with `query` on whatever
    /// answers at `ws_base` (`ws://HOST:PORT`): a proxy in front of
    /// servers, say, as [`TestClient::new`] does for REST.
    pub async fn connect_at(
        ws_base: &str,
        session_id: &str,
        endpoint: &str,
        query: &str,
    ) -> anyhow::Result<WsClient> {
        let url = format!(
            "{}/api/sessions/{session_id}/{endpoint}?{query}",
            ws_base.trim_end_matches('/')
        );
        let (socket, _) = tokio_tungstenite::connect_async(url)
            .await
            .context("connect the WebSocket")?;
        Ok(WsClient { socket })
    }

    /// Sends a JSON text message.
    pub async fn send_json(&mut self, message: Value) -> anyhow::Result<()> {
        self.socket
            .send(Message::Text(message.to_string().into()))
            .await
            .context("send on the WebSocket")
    }

    /// Sends a binary message.
    pub async fn send_binary(&mut self, bytes: Vec<u8>) -> anyhow::Result<()> {
        self.socket
            .send(Message::Binary(bytes.into()))
            .await
            .context("send on the WebSocket")
    }

    /// Whether the server has closed the socket (reads up to `timeout`).
    pub async fn is_closed(&mut self, timeout: Duration) -> bool {
        matches!(
            tokio::time::timeout(timeout, self.socket.next()).await,
            Ok(None) | Ok(Some(Err(_))) | Ok(Some(Ok(Message::Close(_))))
        )
    }

    /// Sends a raw text message.
    pub async fn send_text(&mut self, text: &str) -> anyhow::Result<()> {
        self.socket
            .send(Message::Text(text.to_string().into()))
            .await
            .context("send on the WebSocket")
    }

    /// The next JSON text message, within `timeout`.
    pub async fn next_json(&mut self, timeout: Duration) -> anyhow::Result<Value> {
        loop {
            let message = tokio::time::timeout(timeout, self.socket.next())
                .await
                .context("no WebSocket message in time")?
                .context("the WebSocket closed")?
                .context("WebSocket error")?;
            match message {
                Message::Text(text) => {
                    return serde_json::from_str(text.as_str()).context("message is not JSON")
                }
                Message::Close(frame) => bail!("the WebSocket closed: {frame:?}"),
                _ => continue,
            }
        }
    }

    /// Reads messages until one of type `kind` satisfies `accept`, within `timeout`.
    pub async fn wait_for(
        &mut self,
        kind: &str,
        timeout: Duration,
        accept: impl Fn(&Value) -> bool,
    ) -> anyhow::Result<Value> {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            if left.is_zero() {
                bail!("no {kind} message in {timeout:?}");
            }
            let message = self.next_json(left).await?;
            if message["type"] == kind && accept(&message) {
                return Ok(message);
            }
        }
    }
}

/// Opens the SQLite database at `db_path` read-only, as a checker from
/// outside the server would. A read-only connection never checkpoints or
/// deletes the write-ahead log, so a crashed server's log is still there for
/// the next server to recover.
pub async fn open_database_read_only(db_path: &Path) -> anyhow::Result<sqlx::SqliteConnection> {
    use sqlx::Connection;
    let options = sqlx::sqlite::SqliteConnectOptions::new()
        .filename(db_path)
        .read_only(true);
    sqlx::SqliteConnection::connect_with(&options)
        .await
        .with_context(|| format!("open {} read-only", db_path.display()))
}

/// What is wrong with a database file: every line of `PRAGMA
/// integrity_check` other than its lone `ok`, and every row of `PRAGMA
/// foreign_key_check` (a row that names a parent that is not there). Empty
/// when the file is sound.
pub async fn database_problems(
    connection: &mut sqlx::SqliteConnection,
) -> anyhow::Result<Vec<String>> {
    use sqlx::Row;
    let mut problems: Vec<String> = sqlx::query_scalar::<_, String>("PRAGMA integrity_check")
        .fetch_all(&mut *connection)
        .await
        .context("PRAGMA integrity_check")?
        .into_iter()
        .filter(|line| line != "ok")
        .map(|line| format!("integrity_check: {line}"))
        .collect();
    for row in sqlx::query("PRAGMA foreign_key_check")
        .fetch_all(&mut *connection)
        .await
        .context("PRAGMA foreign_key_check")?
    {
        let table: String = row.try_get(0).unwrap_or_default();
        let rowid: Option<i64> = row.try_get(1).unwrap_or_default();
        let parent: String = row.try_get(2).unwrap_or_default();
        problems.push(format!(
            "foreign_key_check: a row of {table} (rowid {rowid:?}) names a missing row of {parent}"
        ));
    }
    Ok(problems)
}
