//! Load generator: N concurrent real-time teaching sessions against one
//! `teachbot serve` on loopback, each with its live WebSocket. Every session
//! gives a short trace by transcripts ("forward" ... "stop"), then runs
//! real-time learning episodes (a new one whenever one ends) while the
//! teacher says "good" every 2 s. Reported per N: steps per second served
//! (live step messages received), the 50th and 99th percentile of the delay
//! from a step being taken to its message arriving, of the delay from sending
//! an utterance to its interpretation arriving (applied in the session), the
//! server's resident memory, and errors.
//!
//! With `--audio N[,N...]` it also runs N concurrent microphone streams on
//! `/listen` (PocketSphinx, English grammar): each plays espeak-ng's "turn
//! left" in 0.1 s frames at real time, releases push-to-talk, and repeats;
//! reported are the delays from a frame to its answer and from the release
//! to the final result. A stream keeps up while its frames are answered
//! within their own 100 ms.
//!
//! ```text
//! cargo bench -p teachbot-e2e --bench load -- --sessions 10,100,500 --seconds 20 --audio 4,8,16
//! ```
//!
//! `--episodes evaluate` runs greedy episodes without learning instead, for a
//! soak whose memory is the server's alone.
//!
//! With `--instances K` the same sessions run across K instances on one
//! throw-away PostgreSQL (a fresh database per N) behind the shipped nginx
//! config: created and taught through the proxy, which sends each session
//! to one instance by the hash of its id. Reported per instance: the
//! sessions whose lease it held (by the database, and its own
//! `teachbot_sessions_owned`), its steps per second, step and utterance
//! delays, memory and errors. Then, with every session learning, the last
//! instance is killed with `kill -9`, and for each session it held the bench
//! times how long until the session answers through nginx again and until
//! a new socket through nginx receives a step of a new episode.
//!
//! ```text
//! cargo bench -p teachbot-e2e --bench load -- --instances 2 --sessions 250,500 --seconds 15
//! ```
//!
//! Bounded: the session counts and the window are given; it talks only to
//! the servers, nginx and PostgreSQL it starts on 127.0.0.1.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use serde_json::{json, Value};
use teachbot_e2e::nginx::{free_port, Nginx};
use teachbot_e2e::server::{TestClient, TestServer, TestSession, WsClient};
use throwaway_postgres::Cluster;
use tokio::sync::Mutex;

/// What one session measured.
#[derive(Default)]
struct SessionFigures {
    steps: u64,
    step_delays_ms: Vec<f64>,
    utterance_delays_ms: Vec<f64>,
    errors: u64,
}

/// What several sessions measured, together: all of one run's, or those
/// one instance ran.
#[derive(Default)]
struct PooledFigures {
    steps: u64,
    step_delays_ms: Vec<f64>,
    utterance_delays_ms: Vec<f64>,
    /// Error messages received, plus one for each session that failed.
    errors: u64,
}

impl PooledFigures {
    /// Adds what one session measured.
    fn add(&mut self, figures: &SessionFigures) {
        self.steps += figures.steps;
        self.errors += figures.errors;
        self.step_delays_ms.extend(&figures.step_delays_ms);
        self.utterance_delays_ms
            .extend(&figures.utterance_delays_ms);
    }

    /// Counts a session that failed as one error.
    fn add_failed(&mut self) {
        self.errors += 1;
    }

    /// Sorts the delays, as [`percentile`] needs them.
    fn sort_delays(&mut self) {
        self.step_delays_ms.sort_by(f64::total_cmp);
        self.utterance_delays_ms.sort_by(f64::total_cmp);
    }

    /// Steps received a second over a session's trace and `window`.
    fn steps_per_s(&self, window: Duration) -> f64 {
        // The trace's steps count too; the window is what learning adds to them.
        let trace_and_window_s = window.as_secs_f64() + 2.0;
        self.steps as f64 / trace_and_window_s
    }
}

fn unix_ms() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default()
        .as_secs_f64()
        * 1000.0
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[rank.min(sorted.len() - 1)]
}

/// Resident and peak resident memory of a process, MiB, from /proc.
fn memory_mib(pid: u32) -> (f64, f64) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find_map(|line| line.strip_prefix(name))
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|kib| kib.parse::<f64>().ok())
            .map_or(f64::NAN, |kib| kib / 1024.0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

/// `teachbot_states_created_total` from `/metrics`.
async fn states_created(server: &TestServer) -> f64 {
    server
        .metric("teachbot_states_created_total")
        .await
        .unwrap_or(f64::NAN)
}

/// Sends a transcript and waits for its interpretation; the delay, ms.
/// Step and other messages met on the way are counted as usual.
async fn say(
    socket: &mut WsClient,
    text: &str,
    figures: &mut SessionFigures,
) -> anyhow::Result<f64> {
    let sent = unix_ms();
    socket
        .send_json(json!({"type": "transcript", "text": text}))
        .await?;
    loop {
        let message = socket.next_json(Duration::from_secs(30)).await?;
        if count(&message, figures) == Some("interpretation") {
            return Ok(unix_ms() - sent);
        }
    }
}

/// Counts a live message; returns its type.
fn count<'a>(message: &'a Value, figures: &mut SessionFigures) -> Option<&'a str> {
    let kind = message["type"].as_str();
    match kind {
        Some("step") => {
            figures.steps += 1;
            if let Some(taken) = message["taken_at_unix_ms"].as_f64() {
                figures.step_delays_ms.push(unix_ms() - taken);
            }
        }
        Some("error") => figures.errors += 1,
        _ => {}
    }
    kind
}

/// One session's trace and learning window. `ws_base` is where its live
/// socket opens (`ws://HOST:PORT`) and `client` where its REST calls go:
/// the server itself, or the proxy in front of several.
async fn one_session(
    ws_base: &str,
    client: TestClient,
    session: TestSession,
    window: Duration,
    episode_mode: &'static str,
    started: Arc<AtomicU64>,
) -> anyhow::Result<SessionFigures> {
    let mut figures = SessionFigures::default();
    let mut socket = WsClient::connect_at(
        ws_base,
        &session.id,
        "ws",
        &format!("token={}&laser_every=0", session.token),
    )
    .await?;
    socket.next_json(Duration::from_secs(30)).await?;
    // The trace.
    client.start_episode(&session, "trace", 1.0, 4000).await?;
    let delay = say(&mut socket, "go forward", &mut figures).await?;
    figures.utterance_delays_ms.push(delay);
    let until = tokio::time::Instant::now() + Duration::from_secs(2);
    while let Ok(Ok(message)) =
        tokio::time::timeout_at(until, socket.next_json(Duration::from_secs(30))).await
    {
        count(&message, &mut figures);
    }
    let delay = say(&mut socket, "stop", &mut figures).await?;
    figures.utterance_delays_ms.push(delay);
    loop {
        let message = socket.next_json(Duration::from_secs(30)).await?;
        if count(&message, &mut figures) == Some("episode_ended") {
            break;
        }
    }

    // Real-time learning with qualifiers, for the window.
    started.fetch_add(1, Ordering::SeqCst);
    client
        .start_episode(&session, episode_mode, 1.0, 2400)
        .await?;
    let deadline = tokio::time::Instant::now() + window;
    let mut next_qualifier = tokio::time::Instant::now() + Duration::from_secs(2);
    loop {
        let now = tokio::time::Instant::now();
        if now >= deadline {
            break;
        }
        if now >= next_qualifier {
            next_qualifier += Duration::from_secs(2);
            let delay = say(&mut socket, "good", &mut figures).await?;
            figures.utterance_delays_ms.push(delay);
            continue;
        }
        let wake = next_qualifier.min(deadline);
        match tokio::time::timeout_at(wake, socket.next_json(Duration::from_secs(30))).await {
            Err(_) => {}
            Ok(Err(error)) => return Err(error),
            Ok(Ok(message)) => {
                let ended = count(&message, &mut figures) == Some("episode_ended");
                if ended
                    && client
                        .start_episode(&session, episode_mode, 1.0, 2400)
                        .await
                        .is_err()
                {
                    figures.errors += 1;
                }
            }
        }
    }
    let _ = client.stop_episode(&session).await;
    Ok(figures)
}

async fn run_load(n: usize, window: Duration, episode_mode: &'static str) -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let server = Arc::new(TestServer::start(&dir.path().join("load.db")).await?);
    let client = server.client();
    let mut sessions = Vec::new();
    for _ in 0..n {
        sessions.push(
            client
                .create_session(json!({"world": "t1", "language": "en"}))
                .await?,
        );
    }
    let started = Arc::new(AtomicU64::new(0));
    let results = Arc::new(Mutex::new(Vec::new()));
    let mut tasks = Vec::new();
    for session in sessions {
        let ws_base = server.ws_base();
        let client = server.client();
        let started = started.clone();
        let results = results.clone();
        tasks.push(tokio::spawn(async move {
            let outcome =
                one_session(&ws_base, client, session, window, episode_mode, started).await;
            results.lock().await.push(outcome);
        }));
    }
    // Memory, sampled through the window; the largest is reported.
    // Memory, sampled through the window: the largest, and the first and
    // last tenth's means (growth between them would be a leak).
    // States created are read alongside: the learners' knowledge grows
    // memory by design (a prototype scan per state), a leak would not
    // follow them.
    let pid = server.pid();
    let mut samples = Vec::new();
    let mut states = Vec::new();
    let until = tokio::time::Instant::now() + window + Duration::from_secs(3);
    while tokio::time::Instant::now() < until {
        samples.push(memory_mib(pid).0);
        states.push(states_created(&server).await);
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    let rss_max = samples.iter().copied().fold(0.0, f64::max);
    let tenth = (samples.len() / 10).max(1);
    let mean = |part: &[f64]| part.iter().sum::<f64>() / part.len().max(1) as f64;
    // Past the trace (a few seconds in): the first tenth of the learning.
    let skip = (samples.len() / 20).min(samples.len().saturating_sub(tenth));
    let early = skip..skip + tenth.min(samples.len() - skip);
    let late = samples.len() - tenth..samples.len();
    let rss_early = mean(&samples[early.clone()]);
    let rss_late = mean(&samples[late.clone()]);
    let states_grown = mean(&states[late]) - mean(&states[early]);
    let kib_per_state = (rss_late - rss_early) * 1024.0 / states_grown.max(1.0);
    for task in tasks {
        task.await.context("session task")?;
    }
    let results = std::mem::take(&mut *results.lock().await);
    let mut pooled = PooledFigures::default();
    for result in results {
        match result {
            Ok(figures) => pooled.add(&figures),
            Err(error) => {
                pooled.add_failed();
                eprintln!("a session failed: {error:#}");
            }
        }
    }
    pooled.sort_delays();
    println!(
        "{n:>5} | {:>9.0} | {:>7.1} | {:>7.1} | {:>8.1} | {:>8.1} | {:>7.0} | {:>5.0} -> {:>5.0} | {:>8.0} | {:>6.1} | {}",
        pooled.steps_per_s(window),
        percentile(&pooled.step_delays_ms, 0.5),
        percentile(&pooled.step_delays_ms, 0.99),
        percentile(&pooled.utterance_delays_ms, 0.5),
        percentile(&pooled.utterance_delays_ms, 0.99),
        rss_max,
        rss_early,
        rss_late,
        states_grown,
        kib_per_state,
        pooled.errors,
    );
    Ok(())
}

/// How often a session that does not answer through the proxy yet is asked
/// again: often enough to time a takeover to half a second, seldom enough
/// that hundreds of sessions asking do not load the instance that is taking
/// them over.
const ANSWER_POLL: Duration = Duration::from_millis(500);

/// How long a session may take to answer through the proxy before it is
/// said to have failed: a lease lives 6 s, so well past any takeover.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(60);

/// One `teachbot serve` of several on one database.
struct Instance {
    server: TestServer,
    /// Its `--advertise-url`: its name as the owner of a session's lease.
    advertise_url: String,
}

/// Starts `count` instances on `database_url`, each on a free port of
/// 127.0.0.1 that it also advertises (the lease owner's name must be known
/// before it starts, to map a lease to an instance).
async fn start_instances(database_url: &str, count: usize) -> anyhow::Result<Vec<Instance>> {
    let mut instances = Vec::new();
    for _ in 0..count {
        let addr = format!("127.0.0.1:{}", free_port()?);
        let advertise_url = format!("http://{addr}");
        let server = TestServer::start_on_database_at(
            database_url,
            &addr,
            &["--advertise-url", &advertise_url],
        )
        .await?;
        instances.push(Instance {
            server,
            advertise_url,
        });
    }
    Ok(instances)
}

/// How long after `since` the session answers `GET /api/sessions/{id}`
/// through the proxy with a 200: until then the instance the proxy's hash
/// sends it to answers 307 (another instance holds its lease: it hands
/// an idle session over, or its lease expires when it died), or the proxy
/// 503 (no instance answered).
async fn time_until_it_answers(
    proxy: &TestClient,
    session: &TestSession,
    since: tokio::time::Instant,
) -> anyhow::Result<Duration> {
    let path = format!("/api/sessions/{}", session.id);
    loop {
        let answer = proxy
            .send(reqwest::Method::GET, &path, Some(&session.token), None)
            .await?;
        match answer.status {
            200 => return Ok(since.elapsed()),
            307 | 503 => {}
            other => anyhow::bail!("session {}: {other} {}", session.id, answer.body),
        }
        if since.elapsed() > ANSWER_TIMEOUT {
            anyhow::bail!(
                "session {} did not answer within {ANSWER_TIMEOUT:?}",
                session.id
            );
        }
        tokio::time::sleep(ANSWER_POLL).await;
    }
}

/// Waits until every session answers through the proxy, asking for all at
/// once (each ask tells the holder that the session's requests arrive
/// elsewhere, and it hands the session over within a lease renewal).
async fn wait_until_every_session_answers(
    proxy: &TestClient,
    sessions: &[TestSession],
) -> anyhow::Result<()> {
    let since = tokio::time::Instant::now();
    let mut waits = Vec::new();
    for session in sessions {
        let (proxy, session) = (proxy.clone(), session.clone());
        waits.push(tokio::spawn(async move {
            time_until_it_answers(&proxy, &session, since).await
        }));
    }
    for wait in waits {
        wait.await.context("wait task")??;
    }
    Ok(())
}

/// Which instance holds each session's lease, by the database
/// (`session_leases.owner`, unexpired), as an index into `instances`.
async fn lease_owners(
    database_url: &str,
    instances: &[Instance],
) -> anyhow::Result<HashMap<String, usize>> {
    use sqlx::Connection;
    let mut db = sqlx::PgConnection::connect(database_url)
        .await
        .context("connect to the bench's database")?;
    let now_ms = unix_ms() as i64;
    let leases: Vec<(String, String)> =
        sqlx::query_as("SELECT session_id, owner FROM session_leases WHERE expires_at_ms > $1")
            .bind(now_ms)
            .fetch_all(&mut db)
            .await
            .context("read the leases")?;
    Ok(leases
        .into_iter()
        .filter_map(|(session_id, owner)| {
            let index = instances
                .iter()
                .position(|instance| instance.advertise_url == owner)?;
            Some((session_id, index))
        })
        .collect())
}

/// For one session whose instance was killed at `killed_at`: how long
/// until it answers through the proxy again, and until a new socket
/// through the proxy receives a step of a new episode started through it.
async fn time_until_it_steps_again(
    proxy: TestClient,
    ws_base: String,
    session: TestSession,
    killed_at: tokio::time::Instant,
) -> anyhow::Result<(Duration, Duration)> {
    let answered_after = time_until_it_answers(&proxy, &session, killed_at).await?;
    let mut socket = WsClient::connect_at(
        &ws_base,
        &session.id,
        "ws",
        &format!("token={}&laser_every=0", session.token),
    )
    .await?;
    socket.next_json(ANSWER_TIMEOUT).await?;
    // The episode the killed instance ran was interrupted when the lease
    // was taken over, so the session is idle and a new one starts.
    proxy.start_episode(&session, "learn", 1.0, 2400).await?;
    socket.wait_for("step", ANSWER_TIMEOUT, |_| true).await?;
    Ok((answered_after, killed_at.elapsed()))
}

/// Makes sure the session runs an episode: starts a learning one once it
/// is idle, or leaves the one that runs.
async fn keep_learning(proxy: &TestClient, session: &TestSession) -> anyhow::Result<()> {
    let since = tokio::time::Instant::now();
    loop {
        let status = proxy.status(session).await?;
        if status["phase"] != "idle" {
            return Ok(());
        }
        if proxy
            .start_episode(session, "learn", 1.0, 2400)
            .await
            .is_ok()
        {
            return Ok(());
        }
        if since.elapsed() > ANSWER_TIMEOUT {
            anyhow::bail!("session {} would not learn again: {status}", session.id);
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// What the takeover of one N measured.
struct TakeoverFigures {
    n: usize,
    /// Sessions the killed instance held.
    held_by_killed: usize,
    /// Seconds from the kill until each answered again, sorted.
    answered_s: Vec<f64>,
    /// Seconds from the kill until each sent a step again, sorted.
    stepping_s: Vec<f64>,
    /// Sessions that did not come back within [`ANSWER_TIMEOUT`].
    failed: usize,
    /// `teachbot_lease_takeovers_total`, summed over the survivors.
    takeovers_counted: f64,
}

/// N sessions across `instance_count` instances on one PostgreSQL database
/// behind nginx, created and taught through the proxy; prints one row per
/// instance and one for all, then kills the last instance with every
/// session learning and times its sessions' takeover.
async fn run_load_across_instances(
    cluster: &Cluster,
    instance_count: usize,
    n: usize,
    window: Duration,
    episode_mode: &'static str,
) -> anyhow::Result<TakeoverFigures> {
    let database_url = cluster.create_database().map_err(anyhow::Error::msg)?;
    let mut instances = start_instances(&database_url, instance_count).await?;
    let upstreams: Vec<&str> = instances
        .iter()
        .map(|instance| instance.server.addr())
        .collect();
    let nginx = Nginx::start(&upstreams).await?;
    // One client for every session: its pool keeps a few connections to
    // nginx, not one a session (each is two of nginx's connections).
    let proxy = TestClient::without_redirects(&nginx.base_url);
    let mut sessions = Vec::new();
    for _ in 0..n {
        sessions.push(
            proxy
                .create_session(json!({"world": "t1", "language": "en"}))
                .await?,
        );
    }
    // A session is created on whichever instance nginx's round-robin sent
    // the POST to; its own requests go to the one its id hashes to. Asked
    // there, the creator hands it over: wait for that before teaching, so
    // every socket opens where its session runs.
    wait_until_every_session_answers(&proxy, &sessions).await?;
    let owners = lease_owners(&database_url, &instances).await?;
    let mut owned_by_metric = Vec::new();
    for instance in &instances {
        owned_by_metric.push(
            instance
                .server
                .metric("teachbot_sessions_owned")
                .await
                .unwrap_or(f64::NAN),
        );
    }

    let started = Arc::new(AtomicU64::new(0));
    let mut tasks = Vec::new();
    for session in sessions.clone() {
        let ws_base = nginx.ws_base();
        let client = proxy.clone();
        let started = started.clone();
        let session_id = session.id.clone();
        tasks.push(tokio::spawn(async move {
            let outcome =
                one_session(&ws_base, client, session, window, episode_mode, started).await;
            (session_id, outcome)
        }));
    }
    let pids: Vec<u32> = instances
        .iter()
        .map(|instance| instance.server.pid())
        .collect();
    let mut rss_max = vec![0.0_f64; instances.len()];
    let until = tokio::time::Instant::now() + window + Duration::from_secs(3);
    while tokio::time::Instant::now() < until {
        for (largest, pid) in rss_max.iter_mut().zip(&pids) {
            *largest = largest.max(memory_mib(*pid).0);
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    let mut per_instance: Vec<PooledFigures> = (0..instances.len())
        .map(|_| PooledFigures::default())
        .collect();
    let mut everyone = PooledFigures::default();
    let mut unowned = 0;
    for task in tasks {
        let (session_id, outcome) = task.await.context("session task")?;
        // A session's figures count for the instance that held its lease
        // when teaching began, and in the total; one the database showed
        // no live lease for (none should be) only in the total.
        let owner = owners.get(&session_id).copied();
        if owner.is_none() {
            unowned += 1;
        }
        match outcome {
            Ok(figures) => {
                everyone.add(&figures);
                if let Some(index) = owner {
                    per_instance[index].add(&figures);
                }
            }
            Err(error) => {
                everyone.add_failed();
                if let Some(index) = owner {
                    per_instance[index].add_failed();
                }
                eprintln!("a session failed: {error:#}");
            }
        }
    }
    if unowned > 0 {
        eprintln!("{unowned} sessions had no live lease when teaching began");
    }
    let owners_after = lease_owners(&database_url, &instances).await?;
    let moved_during_load = owners
        .iter()
        .filter(|(id, index)| owners_after.get(*id).is_some_and(|after| after != *index))
        .count();
    if moved_during_load > 0 {
        eprintln!("{moved_during_load} sessions changed instance during the window");
    }
    for (index, figures) in per_instance.iter_mut().enumerate() {
        let held = owners.values().filter(|owner| **owner == index).count();
        figures.sort_delays();
        print_instance_row(
            n,
            &(index + 1).to_string(),
            held,
            owned_by_metric[index],
            figures,
            rss_max[index],
            window,
        );
    }
    everyone.sort_delays();
    print_instance_row(
        n,
        "all",
        owners.len(),
        owned_by_metric.iter().sum(),
        &everyone,
        rss_max.iter().sum(),
        window,
    );

    // The takeover: every session learning again (its episode of the
    // window was stopped, which on a loaded machine may take a while to
    // end, or not have been, which leaves it learning), then the last
    // instance killed as a crash would.
    let mut restarts = Vec::new();
    for session in sessions.clone() {
        let proxy = proxy.clone();
        restarts.push(tokio::spawn(async move {
            keep_learning(&proxy, &session).await
        }));
    }
    let mut not_learning = 0;
    for restart in restarts {
        if let Err(error) = restart.await.context("restart task")? {
            not_learning += 1;
            eprintln!("{error:#}");
        }
    }
    if not_learning > 0 {
        eprintln!("{not_learning} sessions were not learning when the instance was killed");
    }
    // A lease renewal or two under way, as in a real crash.
    tokio::time::sleep(Duration::from_secs(3)).await;
    let victim = instances.len() - 1;
    let held_by_victim: Vec<TestSession> = sessions
        .iter()
        .filter(|session| owners.get(&session.id) == Some(&victim))
        .cloned()
        .collect();
    instances[victim].server.kill_9()?;
    let killed_at = tokio::time::Instant::now();
    let mut waits = Vec::new();
    for (index, session) in held_by_victim.iter().cloned().enumerate() {
        // The sessions' first asks spread evenly over one poll interval, so
        // that they do not all ask at the same instants: each time is late
        // by up to one interval, but the sessions' times do not all fall on
        // the same few ticks.
        let first_ask = killed_at + ANSWER_POLL.mul_f64(index as f64 / held_by_victim.len() as f64);
        let (proxy, ws_base) = (proxy.clone(), nginx.ws_base());
        waits.push(tokio::spawn(async move {
            tokio::time::sleep_until(first_ask).await;
            time_until_it_steps_again(proxy, ws_base, session, killed_at).await
        }));
    }
    let (mut answered_s, mut stepping_s, mut failed) = (Vec::new(), Vec::new(), 0);
    for wait in waits {
        match wait.await.context("takeover task")? {
            Ok((answered_after, stepping_after)) => {
                answered_s.push(answered_after.as_secs_f64());
                stepping_s.push(stepping_after.as_secs_f64());
            }
            Err(error) => {
                failed += 1;
                eprintln!("a session did not come back: {error:#}");
            }
        }
    }
    answered_s.sort_by(f64::total_cmp);
    stepping_s.sort_by(f64::total_cmp);
    let mut takeovers_counted = 0.0;
    for instance in &instances[..victim] {
        takeovers_counted += instance
            .server
            .metric("teachbot_lease_takeovers_total")
            .await
            .unwrap_or(f64::NAN);
    }
    Ok(TakeoverFigures {
        n,
        held_by_killed: held_by_victim.len(),
        answered_s,
        stepping_s,
        failed,
        takeovers_counted,
    })
}

/// Prints one row of the table of load across instances.
fn print_instance_row(
    n: usize,
    name: &str,
    held: usize,
    owned_by_metric: f64,
    figures: &PooledFigures,
    rss_mib: f64,
    window: Duration,
) {
    println!(
        "{n:>5} | {name:>8} | {held:>8} | {owned_by_metric:>7.0} | {:>9.0} | {:>8.1} | {:>8.1} | {:>9.1} | {:>9.1} | {rss_mib:>7.0} | {}",
        figures.steps_per_s(window),
        percentile(&figures.step_delays_ms, 0.5),
        percentile(&figures.step_delays_ms, 0.99),
        percentile(&figures.utterance_delays_ms, 0.5),
        percentile(&figures.utterance_delays_ms, 0.99),
        figures.errors,
    );
}

/// Prints the takeover table, one row per N.
fn print_takeovers(takeovers: &[TakeoverFigures]) {
    println!(
        "takeover: the last instance killed (kill -9) with every session learning; times from the kill, through nginx"
    );
    println!(
        "    N | held by killed | answers p50 s | answers max s | steps p50 s | steps max s | takeovers (metric) | not back"
    );
    for takeover in takeovers {
        println!(
            "{:>5} | {:>14} | {:>13.1} | {:>13.1} | {:>11.1} | {:>11.1} | {:>18.0} | {}",
            takeover.n,
            takeover.held_by_killed,
            percentile(&takeover.answered_s, 0.5),
            takeover.answered_s.last().copied().unwrap_or(f64::NAN),
            percentile(&takeover.stepping_s, 0.5),
            takeover.stepping_s.last().copied().unwrap_or(f64::NAN),
            takeover.takeovers_counted,
            takeover.failed,
        );
    }
}

/// One real-time microphone stream: frame answer delays and final delays, ms.
async fn one_stream(
    server: &TestServer,
    session: TestSession,
    utterance: Arc<Vec<u8>>,
    window: Duration,
) -> anyhow::Result<(Vec<f64>, Vec<f64>, u64)> {
    let mut listen = WsClient::connect_path(
        server,
        &session.id,
        "listen",
        &format!("token={}", session.token),
    )
    .await?;
    listen
        .send_json(json!({"config": {"sample_rate": 16000}}))
        .await?;
    let (mut frame_delays, mut final_delays, mut errors) = (Vec::new(), Vec::new(), 0);
    let frame_bytes = 1600 * 2;
    let deadline = tokio::time::Instant::now() + window;
    let mut next_frame = tokio::time::Instant::now();
    while tokio::time::Instant::now() < deadline {
        for frame in utterance.chunks(frame_bytes) {
            tokio::time::sleep_until(next_frame).await;
            next_frame += Duration::from_millis(100);
            let sent = unix_ms();
            listen.send_binary(frame.to_vec()).await?;
            let answer = listen.next_json(Duration::from_secs(30)).await?;
            if answer.get("error").is_some() {
                errors += 1;
            }
            frame_delays.push(unix_ms() - sent);
        }
        let released = unix_ms();
        listen.send_json(json!({"reset": 1})).await?;
        let answer = listen.next_json(Duration::from_secs(30)).await?;
        if answer.get("error").is_some() {
            errors += 1;
        }
        final_delays.push(unix_ms() - released);
    }
    Ok((frame_delays, final_delays, errors))
}

async fn run_audio_load(n: usize, window: Duration) -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let server = Arc::new(TestServer::start(&dir.path().join("audio.db")).await?);
    let client = server.client();
    let utterance = Arc::new(teachbot_e2e::speech::synthesize(
        "en",
        "turn left",
        16_000,
        0.3,
    )?);
    let mut tasks = Vec::new();
    for _ in 0..n {
        let session = client
            .create_session(json!({"world": "t1", "language": "en"}))
            .await?;
        let server = server.clone();
        let utterance = utterance.clone();
        tasks.push(tokio::spawn(async move {
            one_stream(&server, session, utterance, window).await
        }));
    }
    let (mut frames, mut finals, mut errors) = (Vec::new(), Vec::new(), 0);
    for task in tasks {
        match task.await.context("stream task")? {
            Ok((f, l, e)) => {
                frames.extend(f);
                finals.extend(l);
                errors += e;
            }
            Err(error) => {
                errors += 1;
                eprintln!("a stream failed: {error:#}");
            }
        }
    }
    frames.sort_by(f64::total_cmp);
    finals.sort_by(f64::total_cmp);
    let late = frames.iter().filter(|d| **d > 100.0).count() as f64 / frames.len().max(1) as f64;
    let (rss, _) = memory_mib(server.pid());
    println!(
        "{n:>5} | {:>9.1} | {:>9.1} | {:>7.1}% | {:>9.1} | {:>9.1} | {:>7.0} | {errors}",
        percentile(&frames, 0.5),
        percentile(&frames, 0.99),
        late * 100.0,
        percentile(&finals, 0.5),
        percentile(&finals, 0.99),
        rss,
    );
    Ok(())
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let mut sessions = vec![10, 100];
    let mut seconds = 15.0;
    let mut audio_streams: Vec<usize> = Vec::new();
    // `evaluate` runs the greedy policy without learning: no state is
    // created, so a soak shows the server's own memory apart from the
    // learners' growing knowledge.
    let mut episode_mode = "learn";
    // With `--instances K`: K instances on one PostgreSQL behind nginx
    // instead of one server on SQLite.
    let mut instance_count: Option<usize> = None;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--sessions" => {
                sessions = args
                    .next()
                    .context("--sessions needs N[,N...]")?
                    .split(',')
                    .map(|n| n.trim().parse().context("a session count"))
                    .collect::<anyhow::Result<_>>()?;
            }
            "--seconds" => {
                seconds = args.next().context("--seconds needs S")?.parse()?;
            }
            "--audio" => {
                audio_streams = args
                    .next()
                    .context("--audio needs N[,N...]")?
                    .split(',')
                    .map(|n| n.trim().parse().context("a stream count"))
                    .collect::<anyhow::Result<_>>()?;
            }
            "--instances" => {
                let count: usize = args
                    .next()
                    .context("--instances needs a count")?
                    .parse()
                    .context("an instance count")?;
                if count < 2 {
                    anyhow::bail!(
                        "--instances needs 2 or more (leave it out for one server on SQLite)"
                    );
                }
                instance_count = Some(count);
            }
            "--episodes" => {
                episode_mode = match args.next().as_deref() {
                    Some("learn") => "learn",
                    Some("evaluate") => "evaluate",
                    _ => anyhow::bail!("--episodes needs learn or evaluate"),
                };
            }
            // cargo bench passes --bench.
            _ => {}
        }
    }
    if let Some(instance_count) = instance_count {
        let cluster = Cluster::start().map_err(anyhow::Error::msg)?;
        println!(
            "load: real-time sessions across {instance_count} instances on one PostgreSQL behind nginx (t1, transcripts, live sockets through nginx), {seconds} s of {episode_mode} episodes each"
        );
        println!(
            "    N | instance | sessions | owned   | steps/s   | step p50 | step p99 | utter p50 | utter p99 | RSS MiB | errors"
        );
        let mut takeovers = Vec::new();
        for n in sessions {
            // One N failing (an overloaded machine) leaves the others' rows.
            match run_load_across_instances(
                &cluster,
                instance_count,
                n,
                Duration::from_secs_f64(seconds),
                episode_mode,
            )
            .await
            {
                Ok(takeover) => takeovers.push(takeover),
                Err(error) => eprintln!("{n} sessions across instances failed: {error:#}"),
            }
        }
        print_takeovers(&takeovers);
    } else {
        println!(
            "load: real-time sessions on one server (t1, transcripts, live sockets), {seconds} s of {episode_mode} episodes each"
        );
        println!(
            "    N | steps/s   | step p50 | step p99 | utter p50 | utter p99 | RSS MiB | early -> late MiB | +states | KiB/state | errors"
        );
        for n in sessions {
            run_load(n, Duration::from_secs_f64(seconds), episode_mode).await?;
        }
    }
    if !audio_streams.is_empty() {
        println!("audio: real-time microphone streams on /listen (pocketsphinx, en grammar), {seconds} s each");
        println!(
            "    N | frame p50 | frame p99 | late     | final p50 | final p99 | RSS MiB | errors"
        );
        for n in audio_streams {
            run_audio_load(n, Duration::from_secs_f64(seconds)).await?;
        }
    }
    Ok(())
}
