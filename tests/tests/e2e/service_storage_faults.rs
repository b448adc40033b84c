//! A full disk and a read-only database, for real: the database lives on a
//! small tmpfs mounted in a private mount namespace (`unshare --mount`, which
//! needs root, as the test machines have), and the server runs inside that
//! namespace (`nsenter -t PID -m`). The disk is filled with a file of zeros
//! until the kernel answers ENOSPC and freed by deleting it; the file system
//! is remounted read-only and read-write with `mount -o remount`.
//!
//! Linux refuses to remount a file system read-only while a process has a
//! file on it open for writing (EBUSY), as a running server has its
//! database, so the read-only case is a server started on a database whose
//! volume came back read-only after a crash, then made writable under it.
//! The full disk happens under a running server, in the middle of learning.
//!
//! In both, clients get 503 `storage_unavailable` naming the cause (a socket
//! gets an `error` message and stays open), reads still work, the log says
//! what happened, and once the disk is writable the server recovers by
//! itself: what waited in memory is stored, nothing committed is lost, and
//! learning goes on.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context};
use serde_json::{json, Value};
use teachbot_e2e::server::{
    database_problems, open_database_read_only, JsonResponse, TestClient, TestServer, TestSession,
    WsClient,
};

const WAIT: Duration = Duration::from_secs(60);
const DB_NAME: &str = "teachbot.db";

/// A private mount namespace with a small tmpfs, held open by a sleeping
/// process. Inside it the tmpfs is mounted at `dir`; outside, `dir` is an
/// empty folder, and the tmpfs is reached through `/proc/PID/root`.
struct MountNamespace {
    holder: Child,
    /// The host's folder, where the namespace mounts its tmpfs.
    dir: tempfile::TempDir,
}

impl MountNamespace {
    /// A new namespace with a tmpfs of `size` (`"32m"`) at its folder.
    fn with_tmpfs(size: &str) -> anyhow::Result<MountNamespace> {
        let dir = tempfile::tempdir().context("temp dir")?;
        let mut holder = Command::new("unshare")
            .args(["--mount", "--propagation", "private", "sleep", "3600"])
            .stdin(Stdio::null())
            .spawn()
            .context("run unshare (util-linux)")?;
        // `unshare` makes the namespace, then execs `sleep`; until then the
        // process is still in ours, and a mount through it would land here.
        let own = std::fs::read_link("/proc/self/ns/mnt").context("own mount namespace")?;
        let theirs = format!("/proc/{}/ns/mnt", holder.id());
        let mut entered = false;
        for _ in 0..500 {
            if let Some(status) = holder.try_wait().context("wait for unshare")? {
                bail!("unshare --mount failed ({status}): this test needs root (CAP_SYS_ADMIN)");
            }
            if std::fs::read_link(&theirs).is_ok_and(|link| link != own) {
                entered = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let namespace = MountNamespace { holder, dir };
        if !entered {
            bail!("unshare never entered a new mount namespace");
        }
        let dir = namespace.dir().display().to_string();
        namespace.run(&[
            "mount",
            "-t",
            "tmpfs",
            "-o",
            &format!("size={size}"),
            "teachbot-faults",
            &dir,
        ])?;
        Ok(namespace)
    }

    /// The tmpfs, as processes inside the namespace see it.
    fn dir(&self) -> &Path {
        self.dir.path()
    }

    /// `name` on the tmpfs, as seen from outside the namespace (the kernel
    /// follows `/proc/PID/root` into it; SQLite would not, as it resolves
    /// symbolic links itself, so databases are only opened inside).
    fn outside(&self, name: &str) -> PathBuf {
        PathBuf::from(format!("/proc/{}/root", self.holder.id()))
            .join(self.dir().strip_prefix("/").unwrap_or(self.dir()))
            .join(name)
    }

    /// The command prefix that runs a program inside the namespace.
    fn wrapper(&self) -> Vec<String> {
        vec![
            "nsenter".into(),
            "-t".into(),
            self.holder.id().to_string(),
            "-m".into(),
            "--".into(),
        ]
    }

    /// Runs `command` inside the namespace and waits for it to succeed.
    fn run(&self, command: &[&str]) -> anyhow::Result<()> {
        let wrapper = self.wrapper();
        let output = Command::new(&wrapper[0])
            .args(&wrapper[1..])
            .args(command)
            .output()
            .context("run nsenter (util-linux)")?;
        if !output.status.success() {
            bail!(
                "{command:?} in the namespace failed ({}): {}",
                output.status,
                String::from_utf8_lossy(&output.stderr)
            );
        }
        Ok(())
    }

    /// `mount -o remount,MODE` of the tmpfs (`ro` or `rw`).
    fn remount(&self, mode: &str) -> anyhow::Result<()> {
        let dir = self.dir().display().to_string();
        self.run(&["mount", "-o", &format!("remount,{mode}"), &dir])
    }

    /// Writes zeros to a file on the tmpfs until the kernel says ENOSPC;
    /// returns how many bytes it took.
    fn fill(&self) -> anyhow::Result<u64> {
        let mut filler = std::fs::File::create(self.outside("filler")).context("create filler")?;
        let chunk = vec![0u8; 64 * 1024];
        let mut written = 0u64;
        loop {
            match filler.write(&chunk) {
                Ok(0) => bail!("the filler wrote nothing without an error"),
                Ok(n) => written += n as u64,
                Err(error) if error.raw_os_error() == Some(28) => return Ok(written),
                Err(error) => return Err(error).context("write filler"),
            }
        }
    }

    /// Deletes the filler: the disk has room again.
    fn free(&self) -> anyhow::Result<()> {
        std::fs::remove_file(self.outside("filler")).context("remove filler")
    }

    /// Starts a server inside the namespace on the tmpfs's database.
    async fn start_server(&self) -> anyhow::Result<TestServer> {
        let wrapper = self.wrapper();
        let wrapper: Vec<&str> = wrapper.iter().map(String::as_str).collect();
        TestServer::start_wrapped(
            &wrapper,
            &self.dir().join(DB_NAME),
            "127.0.0.1:0",
            &["--recognizer", "none"],
        )
        .await
    }

    /// Copies the database (and its write-ahead log) out of the namespace
    /// into `to`, and returns what SQLite's checks find wrong with the copy.
    async fn problems_of_the_database(&self, to: &Path) -> anyhow::Result<Vec<String>> {
        for suffix in ["", "-wal", "-shm"] {
            let name = format!("{DB_NAME}{suffix}");
            let from = self.outside(&name);
            if from.exists() {
                std::fs::copy(&from, to.join(&name)).with_context(|| format!("copy {name}"))?;
            }
        }
        let mut connection = open_database_read_only(&to.join(DB_NAME)).await?;
        database_problems(&mut connection).await
    }
}

impl Drop for MountNamespace {
    fn drop(&mut self) {
        // The namespace, and its tmpfs, go with their last process.
        let _ = self.holder.kill();
        let _ = self.holder.wait();
    }
}

/// Asserts a 503 `storage_unavailable` whose message names `cause`.
fn assert_storage_unavailable(response: &JsonResponse, cause: &str, what: &str) {
    assert_eq!(response.status, 503, "{what}: {}", response.body);
    assert_eq!(
        response.body["error"]["code"], "storage_unavailable",
        "{what}: {}",
        response.body
    );
    let message = response.body["error"]["message"].as_str().unwrap_or("");
    assert!(
        message.contains(cause),
        "{what}: {message:?} names {cause:?}"
    );
}

async fn post_episode(client: &TestClient, session: &TestSession) -> JsonResponse {
    client
        .send(
            reqwest::Method::POST,
            &format!("/api/sessions/{}/episodes", session.id),
            Some(&session.token),
            Some(json!({"mode": "learn", "speed": 0.0, "max_steps": 300})),
        )
        .await
        .expect("POST episodes answers")
}

async fn post_utterance(client: &TestClient, session: &TestSession, text: &str) -> JsonResponse {
    client
        .send(
            reqwest::Method::POST,
            &format!("/api/sessions/{}/utterances", session.id),
            Some(&session.token),
            Some(json!({ "text": text })),
        )
        .await
        .expect("POST utterances answers")
}

/// Fails unless SQLite's checks find nothing wrong with a copy of the
/// namespace's database, taken once the server is gone.
async fn assert_database_sound(namespace: &MountNamespace) {
    let copy = tempfile::tempdir().expect("temp dir");
    let problems = namespace
        .problems_of_the_database(copy.path())
        .await
        .expect("check the database");
    assert!(problems.is_empty(), "{problems:?}");
}

/// Fails unless both a new episode and the utterance `text` are refused
/// as storage unavailable for `cause`.
async fn assert_episodes_and_utterances_refused(
    client: &TestClient,
    session: &TestSession,
    text: &str,
    cause: &str,
) {
    assert_storage_unavailable(&post_episode(client, session).await, cause, "a new episode");
    assert_storage_unavailable(
        &post_utterance(client, session, text).await,
        cause,
        "an utterance",
    );
}

/// Runs learning episodes to their end, as a teacher would before trouble.
async fn learn(client: &TestClient, session: &TestSession, episodes: usize) {
    for _ in 0..episodes {
        client
            .start_episode(session, "learn", 0.0, 400)
            .await
            .expect("learning starts");
        client.wait_until_idle(session, WAIT).await.expect("idle");
    }
}

/// The stored episodes, each with its step log's length.
async fn episodes_with_logs(client: &TestClient, session: &TestSession) -> Vec<(Value, usize)> {
    let mut episodes = Vec::new();
    for episode in client.episodes(session).await.expect("episodes") {
        let number = episode["number"].as_i64().expect("number");
        let steps = client.steps(session, number).await.expect("steps").len();
        episodes.push((episode, steps));
    }
    episodes
}

/// Polls `condition` until it holds; the bound only keeps a broken server
/// from hanging the test.
async fn eventually<F, Fut>(what: &str, mut condition: F)
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = bool>,
{
    let deadline = tokio::time::Instant::now() + WAIT;
    while !condition().await {
        assert!(tokio::time::Instant::now() < deadline, "never: {what}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// A client of `server` and a session created with `body` that has
/// learned `episodes` episodes, with what it stored of them and its policy:
/// what a storage fault afterwards must not lose.
async fn session_that_has_learned(
    server: &TestServer,
    body: Value,
    episodes: usize,
) -> (TestClient, TestSession, Vec<(Value, usize)>, Value) {
    let client = server.client();
    let session = client.create_session(body).await.expect("session");
    learn(&client, &session, episodes).await;
    let before = episodes_with_logs(&client, &session).await;
    let policy_before = client.policy(&session).await.expect("policy");
    (client, session, before, policy_before)
}

/// The `teachbot_storage_available` gauge: 1 while the database takes
/// writes, 0 while it does not.
async fn storage_available(server: &TestServer) -> f64 {
    server
        .metric("teachbot_storage_available")
        .await
        .expect("metrics")
}

/// The episodes once the storage is back, after checking that the ones
/// stored `before` the fault are still there unchanged.
async fn episodes_after_recovery(
    client: &TestClient,
    session: &TestSession,
    before: &[(Value, usize)],
) -> Vec<(Value, usize)> {
    let after = episodes_with_logs(client, session).await;
    assert_eq!(
        after[..before.len()],
        before[..],
        "nothing committed is lost"
    );
    after
}

fn log_has(server: &TestServer, words: &str) -> bool {
    server.log_lines().iter().any(|line| line.contains(words))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_disk_ends_learning_refuses_new_work_and_recovers_once_there_is_room() {
    let namespace = MountNamespace::with_tmpfs("48m").expect("a tmpfs in a mount namespace");
    let server = namespace.start_server().await.expect("server starts");
    let (client, session, before, policy_before) = session_that_has_learned(
        &server,
        json!({"world": "t1", "language": "es", "params": {"epsilon": 0.1}}),
        3,
    )
    .await;
    let mut socket = WsClient::connect(
        &server,
        &session.id,
        &format!("token={}&laser_every=0", session.token),
    )
    .await
    .expect("teacher socket");
    assert_eq!(
        socket.next_json(WAIT).await.expect("hello")["type"],
        "hello"
    );

    let filled = namespace.fill().expect("fill the disk");
    assert!(filled > 0, "the tmpfs had room to fill");
    // A long episode as fast as the machine goes: its steps need room the
    // disk no longer has.
    let long = client
        .start_episode(&session, "learn", 0.0, 100_000)
        .await
        .expect("an episode starts before any write has failed");
    let number = long["number"].as_i64().expect("number");
    let error = socket
        .wait_for("error", WAIT, |message| {
            message["code"] == "storage_unavailable"
        })
        .await
        .expect("the socket is told the storage failed");
    assert!(
        error["message"]
            .as_str()
            .is_some_and(|message| message.contains("disk is full")),
        "{error}"
    );
    let status = client.wait_until_idle(&session, WAIT).await.expect("idle");
    assert_eq!(status["phase"], "idle", "the running episode was ended");

    // While the disk is full: new work is refused with the cause, over
    // REST and on the socket, which stays open; reads go on.
    assert_episodes_and_utterances_refused(&client, &session, "bien", "disk is full").await;
    socket
        .send_json(json!({"type": "transcript", "text": "avanzar"}))
        .await
        .expect("send on the socket");
    let refused = socket
        .wait_for("error", WAIT, |_| true)
        .await
        .expect("the socket answers");
    assert_eq!(refused["code"], "storage_unavailable", "{refused}");
    assert_eq!(
        client.episodes(&session).await.expect("episodes")[..before.len()],
        before
            .iter()
            .map(|(episode, _)| episode.clone())
            .collect::<Vec<_>>()[..],
        "what was stored reads back while the disk is full"
    );
    assert_eq!(storage_available(&server).await, 0.0);
    assert!(
        server
            .metric("teachbot_storage_errors_total")
            .await
            .expect("metrics")
            >= 1.0
    );
    assert!(
        log_has(&server, "storage unavailable: the database's disk is full"),
        "the log names the cause: {:?}",
        server.log_lines()
    );
    assert!(
        server
            .log_lines()
            .iter()
            .all(|line| !line.contains('\u{1b}')),
        "a log read through a pipe has no colour codes: {:?}",
        server.log_lines()
    );

    // Room again: the writer stores what it kept, by itself.
    namespace.free().expect("free the disk");
    let ended = socket
        .wait_for("episode_ended", WAIT, |message| message["number"] == number)
        .await
        .expect("the held-up end is stored and announced on the same socket");
    assert_eq!(ended["end_reason"], "storage_unavailable", "{ended}");
    assert!(log_has(&server, "storage writable again"));
    assert_eq!(storage_available(&server).await, 1.0);

    let after = episodes_after_recovery(&client, &session, &before).await;
    let (stored, logged) = &after[before.len()];
    assert_eq!(stored["number"], number);
    assert_eq!(stored["status"], "ended");
    assert_eq!(stored["end_reason"], "storage_unavailable");
    assert_eq!(
        stored["steps"].as_u64(),
        Some(*logged as u64),
        "every step of the episode the full disk held up is stored: {stored}"
    );
    let policy = client.policy(&session).await.expect("policy");
    assert!(
        policy["states"].as_array().map_or(0, Vec::len)
            >= policy_before["states"].as_array().map_or(0, Vec::len)
    );
    learn(&client, &session, 1).await;
    let last = client.episodes(&session).await.expect("episodes");
    assert_eq!(last.len(), before.len() + 2);
    assert_eq!(last[before.len() + 1]["status"], "ended");

    drop(socket);
    drop(server);
    assert_database_sound(&namespace).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_read_only_database_serves_reads_refuses_writes_and_recovers_once_writable() {
    let namespace = MountNamespace::with_tmpfs("48m").expect("a tmpfs in a mount namespace");
    let mut server = namespace.start_server().await.expect("server starts");
    let (client, session, before, policy_before) = session_that_has_learned(
        &server,
        json!({"world": "t2", "language": "en", "params": {"epsilon": 0.1}}),
        2,
    )
    .await;
    // A crash in the middle of an episode; the volume comes back read-only.
    let running = client
        .start_episode(&session, "learn", 4.0, 100_000)
        .await
        .expect("an episode");
    let interrupted = running["number"].as_i64().expect("number");
    eventually("the running episode has steps on disk", || async {
        client
            .steps(&session, interrupted)
            .await
            .is_ok_and(|steps| !steps.is_empty())
    })
    .await;
    server.kill_9().expect("kill -9");
    namespace.remount("ro").expect("remount read-only");

    let server = namespace
        .start_server()
        .await
        .expect("the server starts on a read-only database");
    let client = server.client();
    assert!(
        log_has(&server, "starting on a database that takes no writes"),
        "{:?}",
        server.log_lines()
    );
    assert!(log_has(&server, "the database is read-only"));
    let episodes = client.episodes(&session).await.expect("reads work");
    assert_eq!(
        episodes[..before.len()],
        before.iter().map(|(e, _)| e.clone()).collect::<Vec<_>>()[..]
    );
    assert_eq!(
        client.policy(&session).await.expect("the session loads"),
        policy_before
    );
    assert_episodes_and_utterances_refused(&client, &session, "good", "read-only").await;
    let created = client
        .post_session(json!({"world": "t1"}))
        .await
        .expect("POST sessions answers");
    assert_storage_unavailable(&created, "read-only", "a new session");
    assert_eq!(storage_available(&server).await, 0.0);

    // Writable again: the server finds out by itself, with no restart.
    namespace.remount("rw").expect("remount read-write");
    eventually("the server takes new episodes again", || async {
        let response = post_episode(&client, &session).await;
        if response.status != 201 {
            assert_storage_unavailable(&response, "read-only", "while recovering");
        }
        response.status == 201
    })
    .await;
    client.wait_until_idle(&session, WAIT).await.expect("idle");
    assert!(log_has(&server, "storage writable again"));
    assert_eq!(storage_available(&server).await, 1.0);
    let after = episodes_after_recovery(&client, &session, &before).await;
    assert_eq!(after[before.len()].0["number"], interrupted);
    assert_eq!(
        after[before.len()].0["status"],
        "interrupted",
        "the crashed episode is marked once the database takes writes"
    );
    assert_eq!(after[before.len() + 1].0["status"], "ended");
    client
        .create_session(json!({"world": "t1"}))
        .await
        .expect("sessions can be created again");

    drop(server);
    assert_database_sound(&namespace).await;
}
