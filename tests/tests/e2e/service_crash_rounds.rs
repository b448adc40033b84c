//! `kill -9` at random moments over many rounds while three sessions learn:
//! one by learning episodes alone, one taught a trace by REST transcripts,
//! one taught a trace over its WebSocket. After every kill the database file
//! passes SQLite's integrity and foreign-key checks, every episode the API
//! had reported ended is there unchanged with all its steps, and after the
//! restart every session loads with the Q-table of its last ended episode,
//! then starts and finishes a new one.
//!
//! The moments come from a seeded generator; the seed is printed, and
//! `TEACHBOT_CRASH_SEED=N` runs the same plan again (the server's own timing
//! still varies from run to run).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{bail, Context};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use sqlx::Row;
use teachbot_e2e::server::{
    database_problems, open_database_read_only, TestClient, TestServer, TestSession, WsClient,
};
use tokio::sync::watch;

/// Kills, each followed by a restart on the same file.
const ROUNDS: usize = 25;
const WAIT: Duration = Duration::from_secs(60);
/// The longest a round's random delay before the kill runs.
const MAX_KILL_DELAY_MS: u64 = 1500;
/// The fields of an ended episode that must never change once reported.
const SUMMARY_FIELDS: [&str; 10] = [
    "number",
    "mode",
    "steps",
    "total_reward",
    "user_reward",
    "reached_goal",
    "collided",
    "end_reason",
    "states_created",
    "feedback_events",
];

/// How a session is taught.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Teaching {
    /// Learning episodes at full speed, a qualifier now and then over REST.
    LearningOnly,
    /// Now and then a trace by transcripts to `POST /utterances`, else learning.
    RestTrace,
    /// Now and then a trace by transcripts on the teacher's WebSocket, else
    /// learning with qualifiers on the same socket.
    SocketTrace,
}

struct Plan {
    world: &'static str,
    language: &'static str,
    teaching: Teaching,
}

const PLANS: [Plan; 3] = [
    Plan {
        world: "t1",
        language: "es",
        teaching: Teaching::LearningOnly,
    },
    Plan {
        world: "t2",
        language: "en",
        teaching: Teaching::RestTrace,
    },
    Plan {
        world: "t3",
        language: "es",
        teaching: Teaching::SocketTrace,
    },
];

/// What the API has said, per session: the episodes it reported ended (from
/// the live `episode_ended` messages, sent only once committed) and the
/// policy read while the session was idle after its last ended episode.
#[derive(Default)]
struct Ledger {
    ended: Vec<BTreeMap<i64, Value>>,
    /// (episode number, policy right after it ended).
    last_policy: Vec<Option<(i64, Value)>>,
    /// Errors of the clients before the kill: each one a failure.
    unexpected: Vec<String>,
}

type SharedLedger = Arc<Mutex<Ledger>>;

/// How a round's kill is timed.
#[derive(Clone, Copy, Debug)]
enum KillMoment {
    /// After a random delay: mostly in the middle of a batch of steps.
    AfterDelay(Duration),
    /// At once when the next episode-ended message arrives: the writer has
    /// just committed an end and the next episode is starting.
    RightAfterAnEpisodeEnds,
    /// A few milliseconds after the next episode ended.
    ShortlyAfterAnEpisodeEnds(Duration),
}

fn crash_seed() -> u64 {
    std::env::var("TEACHBOT_CRASH_SEED")
        .ok()
        .and_then(|text| text.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|elapsed| elapsed.as_nanos() as u64)
                .unwrap_or(1)
        })
}

async fn start_server(db_path: &Path) -> TestServer {
    TestServer::start_with_args(db_path, "127.0.0.1:0", &["--recognizer", "none"])
        .await
        .expect("the server starts on the database")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn random_kills_over_many_rounds_lose_no_ended_episode_and_every_session_goes_on() {
    let seed = crash_seed();
    println!("crash rounds: seed {seed} (TEACHBOT_CRASH_SEED={seed} repeats the plan)");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dir = tempfile::tempdir().expect("temp dir");
    let db_path = dir.path().join("teachbot.db");
    let mut server = start_server(&db_path).await;
    let mut sessions = Vec::new();
    for plan in &PLANS {
        let session = server
            .client()
            .create_session(json!({
                "world": plan.world,
                "language": plan.language,
                "params": {"epsilon": 0.1},
            }))
            .await
            .expect("session");
        sessions.push(session);
    }
    let ledger: SharedLedger = Arc::new(Mutex::new(Ledger {
        ended: vec![BTreeMap::new(); PLANS.len()],
        last_policy: vec![None; PLANS.len()],
        unexpected: Vec::new(),
    }));

    let mut kills: BTreeMap<&str, usize> = BTreeMap::new();
    for round in 0..ROUNDS {
        every_session_finishes_a_new_episode(&server.client(), &sessions, &ledger, round).await;

        let killed = Arc::new(AtomicBool::new(false));
        let (ended_count, ended_signal) = watch::channel(0u64);
        let ended_count = Arc::new(ended_count);
        let mut tasks = Vec::new();
        for (index, session) in sessions.iter().enumerate() {
            let mut watcher = WsClient::connect(
                &server,
                &session.id,
                &format!("token={}&laser_every=0", session.watch_token),
            )
            .await
            .expect("watch socket");
            let watcher_ledger = ledger.clone();
            let ended_count = ended_count.clone();
            tasks.push(tokio::spawn(async move {
                // Until the server dies: note every episode reported ended.
                while let Ok(message) = watcher.next_json(WAIT).await {
                    if message["type"] == "episode_ended" {
                        let number = message["number"].as_i64().unwrap_or(0);
                        watcher_ledger.lock().expect("the ledger").ended[index]
                            .insert(number, message);
                        ended_count.send_modify(|count| *count += 1);
                    }
                }
            }));
            let worker_seed = rng.random();
            let client = server.client();
            let socket = match PLANS[index].teaching {
                Teaching::SocketTrace => Some(
                    WsClient::connect(
                        &server,
                        &session.id,
                        &format!("token={}&laser_every=0", session.token),
                    )
                    .await
                    .expect("teacher socket"),
                ),
                _ => None,
            };
            let session = session.clone();
            let ledger = ledger.clone();
            let killed = killed.clone();
            tasks.push(tokio::spawn(async move {
                let mut worker_rng = ChaCha8Rng::seed_from_u64(worker_seed);
                let result =
                    teach_until_killed(&client, &session, index, socket, &ledger, &mut worker_rng)
                        .await;
                if let Err(error) = result {
                    if !killed.load(Ordering::SeqCst) {
                        ledger
                            .lock()
                            .expect("the ledger")
                            .unexpected
                            .push(format!("session {index} before the kill: {error:#}"));
                    }
                }
            }));
        }

        let moment = match rng.random_range(0..3) {
            0 => KillMoment::AfterDelay(Duration::from_millis(
                rng.random_range(0..MAX_KILL_DELAY_MS),
            )),
            1 => KillMoment::RightAfterAnEpisodeEnds,
            _ => KillMoment::ShortlyAfterAnEpisodeEnds(Duration::from_millis(
                rng.random_range(1..40),
            )),
        };
        let mut ended_signal = ended_signal;
        match moment {
            KillMoment::AfterDelay(delay) => tokio::time::sleep(delay).await,
            KillMoment::RightAfterAnEpisodeEnds => {
                ended_signal.borrow_and_update();
                tokio::time::timeout(WAIT, ended_signal.changed())
                    .await
                    .expect("an episode ends within a minute")
                    .expect("watchers run");
            }
            KillMoment::ShortlyAfterAnEpisodeEnds(delay) => {
                ended_signal.borrow_and_update();
                tokio::time::timeout(WAIT, ended_signal.changed())
                    .await
                    .expect("an episode ends within a minute")
                    .expect("watchers run");
                tokio::time::sleep(delay).await;
            }
        }
        killed.store(true, Ordering::SeqCst);
        server.kill_9().expect("kill -9");
        for task in tasks {
            task.abort();
            let _ = task.await;
        }
        *kills
            .entry(match moment {
                KillMoment::AfterDelay(_) => "after a random delay",
                KillMoment::RightAfterAnEpisodeEnds => "right after an episode ended",
                KillMoment::ShortlyAfterAnEpisodeEnds(_) => "shortly after an episode ended",
            })
            .or_default() += 1;
        {
            let ledger = ledger.lock().expect("the ledger");
            assert!(
                ledger.unexpected.is_empty(),
                "round {round}: clients failed while the server was up: {:?}",
                ledger.unexpected
            );
        }

        let on_disk = check_the_file(&db_path, &sessions, &ledger, round).await;
        server = start_server(&db_path).await;
        check_after_the_restart(&server.client(), &sessions, &ledger, &on_disk, round).await;
        println!("round {round}: killed {moment:?}; file and sessions intact");
    }
    every_session_finishes_a_new_episode(&server.client(), &sessions, &ledger, ROUNDS).await;
    let ledger = ledger.lock().expect("the ledger");
    let reported: usize = ledger.ended.iter().map(BTreeMap::len).sum();
    println!(
        "crash rounds: {ROUNDS} kills {kills:?}; {reported} episodes reported ended, all kept"
    );
    assert!(
        reported >= ROUNDS * PLANS.len(),
        "too few episodes ended for the test to mean much: {reported}"
    );
}

/// Each session runs a short learning episode to its end: a crash left it
/// able to go on. Its end is noted as reported.
async fn every_session_finishes_a_new_episode(
    client: &TestClient,
    sessions: &[TestSession],
    ledger: &SharedLedger,
    round: usize,
) {
    for (index, session) in sessions.iter().enumerate() {
        let before = client.episodes(session).await.expect("episodes").len() as i64;
        let started = client
            .start_episode(session, "learn", 0.0, 60)
            .await
            .unwrap_or_else(|error| panic!("round {round}: session {index} starts: {error:#}"));
        assert_eq!(started["number"], before + 1, "round {round}: {started}");
        client
            .wait_until_idle(session, WAIT)
            .await
            .expect("the episode ends");
        let episodes = client.episodes(session).await.expect("episodes");
        let last = episodes.last().expect("an episode").clone();
        assert_eq!(last["number"], before + 1);
        assert_eq!(last["status"], "ended", "round {round}: {last}");
        let policy = client.policy(session).await.expect("policy");
        let mut ledger = ledger.lock().expect("the ledger");
        ledger.ended[index].insert(before + 1, last);
        ledger.last_policy[index] = Some((before + 1, policy));
    }
}

/// One session's teaching until a request fails (the server was killed).
async fn teach_until_killed(
    client: &TestClient,
    session: &TestSession,
    index: usize,
    mut socket: Option<WsClient>,
    ledger: &SharedLedger,
    rng: &mut ChaCha8Rng,
) -> anyhow::Result<()> {
    let teaching = PLANS[index].teaching;
    loop {
        let trace = teaching != Teaching::LearningOnly && rng.random_bool(0.35);
        let number = if trace {
            let started = client.start_episode(session, "trace", 10.0, 4000).await?;
            let words: &[&str] = match teaching {
                Teaching::RestTrace => &["forward", "left", "forward", "right", "end"],
                _ => &["avanzar", "izquierda", "avanzar", "derecha", "fin"],
            };
            for word in words {
                match socket.as_mut() {
                    Some(socket) => {
                        socket
                            .send_json(json!({"type": "transcript", "text": word}))
                            .await?
                    }
                    None => {
                        client.say(session, word).await?;
                    }
                }
                tokio::time::sleep(Duration::from_millis(rng.random_range(30..200))).await;
            }
            started["number"].as_i64().context("episode number")?
        } else {
            let max_steps = rng.random_range(150..800);
            let started = client
                .start_episode(session, "learn", 0.0, max_steps)
                .await?;
            if rng.random_bool(0.5) {
                match socket.as_mut() {
                    Some(socket) => {
                        socket
                            .send_json(json!({"type": "qualifier", "word": "bien"}))
                            .await?
                    }
                    None => {
                        let word = if PLANS[index].language == "en" {
                            "good"
                        } else {
                            "bien"
                        };
                        client.say(session, word).await?;
                    }
                }
            }
            started["number"].as_i64().context("episode number")?
        };
        match socket.as_mut() {
            // The teacher's socket hears the end (and must keep being read).
            Some(socket) => {
                socket
                    .wait_for("episode_ended", WAIT, |message| message["number"] == number)
                    .await?;
            }
            None => {
                client.wait_until_idle(session, WAIT).await?;
            }
        }
        // Idle now: the learner in memory is the one just committed.
        let policy = client.policy(session).await?;
        let status = client.status(session).await?;
        if status["phase"] != "idle" || status["episodes"] != number {
            bail!("session {index} is not idle after episode {number}: {status}");
        }
        ledger.lock().expect("the ledger").last_policy[index] = Some((number, policy));
    }
}

/// What the file held after a kill, per session: its episodes' statuses and
/// how many states it has.
struct OnDisk {
    episodes: Vec<BTreeMap<i64, String>>,
    states: Vec<i64>,
}

/// The checks made on the file itself, between the kill and the restart,
/// through a read-only connection (so the crashed server's write-ahead log is
/// left for the next server to recover).
async fn check_the_file(
    db_path: &Path,
    sessions: &[TestSession],
    ledger: &SharedLedger,
    round: usize,
) -> OnDisk {
    let mut connection = open_database_read_only(db_path)
        .await
        .expect("open the file");
    let problems = database_problems(&mut connection)
        .await
        .expect("check the file");
    assert!(problems.is_empty(), "round {round}: {problems:?}");

    let mut on_disk = OnDisk {
        episodes: vec![BTreeMap::new(); sessions.len()],
        states: vec![0; sessions.len()],
    };
    let ledger = ledger.lock().expect("the ledger").ended.clone();
    for (index, session) in sessions.iter().enumerate() {
        let rows = sqlx::query(
            "SELECT e.number, e.mode, e.status, e.steps, e.total_reward, e.user_reward, \
             e.reached_goal, e.collided, e.end_reason, e.states_created, e.feedback_events, \
             (SELECT COUNT(*) FROM steps s WHERE s.session_id = e.session_id \
                AND s.episode_number = e.number) AS logged, \
             (SELECT MAX(step_idx) FROM steps s WHERE s.session_id = e.session_id \
                AND s.episode_number = e.number) AS last_idx \
             FROM episodes e WHERE e.session_id = ? ORDER BY e.number",
        )
        .bind(&session.id)
        .fetch_all(&mut connection)
        .await
        .expect("episodes of the file");
        let mut stored = BTreeMap::new();
        for (position, row) in rows.iter().enumerate() {
            let number: i64 = row.get("number");
            let status: String = row.get("status");
            assert_eq!(
                number,
                position as i64 + 1,
                "round {round}: session {index}'s episodes are numbered 1, 2, ..."
            );
            if status == "ended" {
                let steps: i64 = row.get("steps");
                let logged: i64 = row.get("logged");
                let last_idx: Option<i64> = row.get("last_idx");
                assert_eq!(
                    (logged, last_idx),
                    (steps, (steps > 0).then(|| steps - 1)),
                    "round {round}: session {index} episode {number} ended with {steps} steps; \
                     the log has {logged} up to index {last_idx:?}"
                );
                let summary = json!({
                    "number": number,
                    "mode": row.get::<String, _>("mode"),
                    "steps": steps,
                    "total_reward": row.get::<f64, _>("total_reward"),
                    "user_reward": row.get::<f64, _>("user_reward"),
                    "reached_goal": row.get::<bool, _>("reached_goal"),
                    "collided": row.get::<bool, _>("collided"),
                    "end_reason": row.get::<String, _>("end_reason"),
                    "states_created": row.get::<i64, _>("states_created"),
                    "feedback_events": row.get::<i64, _>("feedback_events"),
                });
                stored.insert(number, summary);
            }
            on_disk.episodes[index].insert(number, status);
        }
        for (number, reported) in &ledger[index] {
            let kept = stored.get(number).unwrap_or_else(|| {
                panic!(
                    "round {round}: session {index} episode {number} was reported ended \
                     but the file has it as {:?}",
                    on_disk.episodes[index].get(number)
                )
            });
            assert_eq!(
                summary_of(kept),
                summary_of(reported),
                "round {round}: session {index} episode {number} changed"
            );
        }
        let (count, last_id): (i64, Option<i64>) =
            sqlx::query_as("SELECT COUNT(*), MAX(state_id) FROM states WHERE session_id = ?")
                .bind(&session.id)
                .fetch_one(&mut connection)
                .await
                .expect("states of the file");
        assert_eq!(
            last_id.map_or(0, |id| id + 1),
            count,
            "round {round}: session {index}'s states are numbered 0, 1, 2, ..."
        );
        on_disk.states[index] = count;
    }
    sqlx::Connection::close(connection)
        .await
        .expect("close the file");
    on_disk
}

/// The fields of an episode summary that a crash must not change.
fn summary_of(summary: &Value) -> Value {
    Value::Object(
        SUMMARY_FIELDS
            .iter()
            .map(|field| (field.to_string(), summary[*field].clone()))
            .collect(),
    )
}

/// After the restart: no episode is left running, every reported episode
/// reads back unchanged over the API, and each session's policy is the one
/// of its last ended episode.
async fn check_after_the_restart(
    client: &TestClient,
    sessions: &[TestSession],
    ledger: &SharedLedger,
    on_disk: &OnDisk,
    round: usize,
) {
    let (ended, last_policy) = {
        let ledger = ledger.lock().expect("the ledger");
        (ledger.ended.clone(), ledger.last_policy.clone())
    };
    for (index, session) in sessions.iter().enumerate() {
        let status = client.status(session).await.expect("the session loads");
        assert_eq!(status["phase"], "idle", "round {round}: {status}");
        let episodes = client.episodes(session).await.expect("episodes");
        assert_eq!(episodes.len(), on_disk.episodes[index].len());
        assert_eq!(status["episodes"], episodes.len() as i64);
        for episode in &episodes {
            let number = episode["number"].as_i64().expect("number");
            let expected = match on_disk.episodes[index][&number].as_str() {
                "running" => "interrupted",
                other => other,
            };
            assert_eq!(
                episode["status"], expected,
                "round {round}: session {index} episode {number}"
            );
            if let Some(reported) = ended[index].get(&number) {
                assert_eq!(summary_of(episode), summary_of(reported));
            }
        }
        let policy = client.policy(session).await.expect("the policy reads");
        let states = policy["states"].as_array().expect("states");
        assert_eq!(states.len() as i64, on_disk.states[index], "round {round}");
        let last_ended = episodes
            .iter()
            .filter(|episode| episode["status"] == "ended")
            .filter_map(|episode| episode["number"].as_i64())
            .max();
        if let (Some(last_ended), Some((number, before))) = (last_ended, &last_policy[index]) {
            if last_ended == *number {
                assert_eq!(
                    &policy, before,
                    "round {round}: session {index}'s Q-table is that of episode {number}"
                );
            }
        }
    }
}
