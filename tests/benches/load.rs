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
//! Bounded: the session counts and the window are given; it talks only to
//! the server it starts on 127.0.0.1.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use serde_json::{json, Value};
use teachbot_e2e::server::{TestClient, TestServer, TestSession, WsClient};
use tokio::sync::Mutex;

/// What one session measured.
#[derive(Default)]
struct SessionFigures {
    steps: u64,
    step_delays_ms: Vec<f64>,
    utterance_delays_ms: Vec<f64>,
    errors: u64,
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

async fn one_session(
    server: &TestServer,
    client: TestClient,
    session: TestSession,
    window: Duration,
    episode_mode: &'static str,
    started: Arc<AtomicU64>,
) -> anyhow::Result<SessionFigures> {
    let mut figures = SessionFigures::default();
    let mut socket = WsClient::connect(
        server,
        &session.id,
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
        let server = server.clone();
        let client = server.client();
        let started = started.clone();
        let results = results.clone();
        tasks.push(tokio::spawn(async move {
            let outcome =
                one_session(&server, client, session, window, episode_mode, started).await;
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
    let mut steps = 0;
    let mut errors = 0;
    let mut step_delays = Vec::new();
    let mut utterance_delays = Vec::new();
    for result in results {
        match result {
            Ok(figures) => {
                steps += figures.steps;
                errors += figures.errors;
                step_delays.extend(figures.step_delays_ms);
                utterance_delays.extend(figures.utterance_delays_ms);
            }
            Err(error) => {
                errors += 1;
                eprintln!("a session failed: {error:#}");
            }
        }
    }
    step_delays.sort_by(f64::total_cmp);
    utterance_delays.sort_by(f64::total_cmp);
    // The trace's steps count too; the window is what learning adds to them.
    let trace_and_window_s = window.as_secs_f64() + 2.0;
    println!(
        "{n:>5} | {:>9.0} | {:>7.1} | {:>7.1} | {:>8.1} | {:>8.1} | {:>7.0} | {:>5.0} -> {:>5.0} | {:>8.0} | {:>6.1} | {errors}",
        steps as f64 / trace_and_window_s,
        percentile(&step_delays, 0.5),
        percentile(&step_delays, 0.99),
        percentile(&utterance_delays, 0.5),
        percentile(&utterance_delays, 0.99),
        rss_max,
        rss_early,
        rss_late,
        states_grown,
        kib_per_state,
    );
    Ok(())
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
    println!(
        "load: real-time sessions on one server (t1, transcripts, live sockets), {seconds} s of {episode_mode} episodes each"
    );
    println!(
        "    N | steps/s   | step p50 | step p99 | utter p50 | utter p99 | RSS MiB | early -> late MiB | +states | KiB/state | errors"
    );
    for n in sessions {
        run_load(n, Duration::from_secs_f64(seconds), episode_mode).await?;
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
