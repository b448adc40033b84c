//! Several real `teachbot serve` instances on one real PostgreSQL (a
//! throw-away cluster of the test's own, `initdb` and `postgres` from
//! Debian's package): a session created on one is known to the other, which
//! answers its requests 307 to the instance that runs it; killed with
//! `kill -9` mid-learning, the running instance's sessions are taken over by
//! the other once their lease expired (within 10 s), from the last committed
//! state, and go on learning; the database shows one owner an epoch and no
//! step lost or added. And PostgreSQL stopped under a learning session and
//! started again: the instance waits it out and recovers by itself, with
//! every step stored.

use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use reqwest::Method;
use serde_json::{json, Value};
use sqlx::{Connection, PgConnection};
use teachbot_e2e::server::{TestServer, TestSession};
use throwaway_postgres::Cluster;

/// The takeover bound the issue asks for: a lease lives 6 s.
const TAKEOVER_BOUND: Duration = Duration::from_secs(10);

const WAIT: Duration = Duration::from_secs(60);

/// Checks every episode of `session_id` in the database: an ended or
/// interrupted episode holds exactly as many step rows as its summary says,
/// numbered 0..n; and each lease epoch was granted to one owner, in order.
/// Returns the episodes' (number, status, lease_epoch).
async fn check_the_database(
    database_url: &str,
    session_id: &str,
) -> anyhow::Result<Vec<(i64, String, Option<i64>)>> {
    let mut db = PgConnection::connect(database_url).await?;
    let episodes: Vec<(i64, String, Option<i64>, Option<i64>)> = sqlx::query_as(
        "SELECT number, status, steps, lease_epoch FROM episodes WHERE session_id = $1 ORDER BY number",
    )
    .bind(session_id)
    .fetch_all(&mut db)
    .await?;
    for (number, status, steps, _) in &episodes {
        let (count, top): (i64, Option<i64>) = sqlx::query_as(
            "SELECT COUNT(*), MAX(step_idx) FROM steps WHERE session_id = $1 AND episode_number = $2",
        )
        .bind(session_id)
        .bind(number)
        .fetch_one(&mut db)
        .await?;
        if status != "running" && Some(count) != *steps {
            bail!("episode {number} ({status}) says {steps:?} steps, the database holds {count}");
        }
        if count > 0 && top != Some(count - 1) {
            bail!("episode {number}: {count} steps but the last is {top:?}");
        }
    }
    let grants: Vec<(i64, String)> = sqlx::query_as(
        "SELECT epoch, owner FROM session_lease_grants WHERE session_id = $1 ORDER BY epoch",
    )
    .bind(session_id)
    .fetch_all(&mut db)
    .await?;
    for (index, (epoch, _)) in grants.iter().enumerate() {
        if *epoch != index as i64 + 1 {
            bail!("lease epochs are not 1, 2, ...: {grants:?}");
        }
    }
    // Episodes run under non-decreasing epochs: never one epoch after a later one.
    let epochs: Vec<i64> = episodes.iter().filter_map(|episode| episode.3).collect();
    if epochs.windows(2).any(|pair| pair[1] < pair[0]) {
        bail!("episodes ran under epochs {epochs:?}");
    }
    Ok(episodes
        .into_iter()
        .map(|(number, status, _, epoch)| (number, status, epoch))
        .collect())
}

/// The owners of the session's lease grants, in epoch order.
async fn lease_owners(database_url: &str, session_id: &str) -> anyhow::Result<Vec<String>> {
    let mut db = PgConnection::connect(database_url).await?;
    Ok(sqlx::query_scalar(
        "SELECT owner FROM session_lease_grants WHERE session_id = $1 ORDER BY epoch",
    )
    .bind(session_id)
    .fetch_all(&mut db)
    .await?)
}

/// `GET /api/sessions/{id}` on `base_url` without following redirects.
async fn status_at(base_url: &str, session: &TestSession) -> anyhow::Result<reqwest::Response> {
    let client = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()?;
    Ok(client
        .get(format!("{base_url}/api/sessions/{}", session.id))
        .bearer_auth(&session.token)
        .send()
        .await?)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_instances_session_goes_on_on_another_from_what_it_committed() -> anyhow::Result<()>
{
    let cluster = Cluster::start().map_err(anyhow::Error::msg)?;
    let database_url = cluster.create_database().map_err(anyhow::Error::msg)?;
    let mut first = TestServer::start_on_database(&database_url, &[]).await?;
    let second = TestServer::start_on_database(&database_url, &[]).await?;
    let health = second
        .client()
        .expect(Method::GET, "/healthz", None, None, 200)
        .await?;
    assert_eq!(health["database"]["backend"], "postgres", "{health}");
    assert_eq!(health["database"]["reachable"], true, "{health}");

    // Taught on the first: one quick episode, then learning slowly enough
    // (four times real time) to be killed in.
    let session = first
        .client()
        .create_session(json!({"world": "t1", "language": "en"}))
        .await?;
    let on_first = first.client();
    on_first.start_episode(&session, "learn", 0.0, 300).await?;
    on_first.wait_until_idle(&session, WAIT).await?;
    on_first.start_episode(&session, "learn", 4.0, 2400).await?;

    // The second knows the session (same database) and sends it to the first.
    let redirected = status_at(&second.base_url, &session).await?;
    assert_eq!(redirected.status(), 307);
    let location = redirected
        .headers()
        .get("location")
        .context("a Location")?
        .to_str()?
        .to_owned();
    assert_eq!(
        location,
        format!("{}/api/sessions/{}", first.base_url, session.id)
    );
    assert!(redirected.headers().get("retry-after").is_some());
    let body: Value = redirected.json().await?;
    assert_eq!(body["error"]["code"], "session_elsewhere", "{body}");
    // Asked where the Location says, with the token (an HTTP client drops
    // the Authorization header on a redirect to another host and port, as
    // it should), the session answers.
    let followed: Value = reqwest::Client::new()
        .get(&location)
        .bearer_auth(&session.token)
        .send()
        .await?
        .json()
        .await?;
    assert_eq!(followed["phase"], "learn", "{followed}");

    // Mid-learning, the first dies.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    first.kill_9()?;
    let killed_at = Instant::now();
    let taken_over_in = loop {
        let answer = status_at(&second.base_url, &session).await?;
        if answer.status() == 200 {
            break killed_at.elapsed();
        }
        assert_eq!(answer.status(), 307, "until the lease expires");
        if killed_at.elapsed() > WAIT {
            bail!("never taken over");
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert!(
        taken_over_in <= TAKEOVER_BOUND,
        "taken over after {taken_over_in:?}"
    );
    eprintln!("takeover after kill -9: {taken_over_in:?}");

    // The second runs it from the last committed state: the killed
    // episode interrupted with what it committed, the learned states kept.
    let on_second = second.client();
    let episodes = on_second.episodes(&session).await?;
    assert_eq!(episodes.len(), 2, "{episodes:?}");
    assert_eq!(episodes[1]["status"], "interrupted", "{}", episodes[1]);
    let learned_states = on_second.policy(&session).await?["states"]
        .as_array()
        .map_or(0, Vec::len);
    assert!(learned_states > 0, "the learned states are loaded");
    on_second.start_episode(&session, "learn", 0.0, 300).await?;
    on_second.wait_until_idle(&session, WAIT).await?;
    let episodes = on_second.episodes(&session).await?;
    assert_eq!(episodes[2]["status"], "ended", "{}", episodes[2]);

    let stored = check_the_database(&database_url, &session.id).await?;
    let statuses: Vec<&str> = stored.iter().map(|episode| episode.1.as_str()).collect();
    assert_eq!(statuses, ["ended", "interrupted", "ended"]);
    let epochs: Vec<Option<i64>> = stored.iter().map(|episode| episode.2).collect();
    assert_eq!(
        epochs,
        [Some(1), Some(1), Some(2)],
        "the first's epoch, then the second's"
    );
    assert_eq!(
        lease_owners(&database_url, &session.id).await?,
        [first.base_url.clone(), second.base_url.clone()]
    );
    let metrics = second.metrics_text().await?;
    assert_eq!(
        teachbot_e2e::server::metric_sample(&metrics, "teachbot_lease_takeovers_total"),
        Some(1.0),
        "{metrics}"
    );
    assert_eq!(
        teachbot_e2e::server::metric_sample(&metrics, "teachbot_sessions_owned"),
        Some(1.0),
        "{metrics}"
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn postgres_restarted_under_a_learning_session_loses_nothing() -> anyhow::Result<()> {
    let cluster = Cluster::start().map_err(anyhow::Error::msg)?;
    let database_url = cluster.create_database().map_err(anyhow::Error::msg)?;
    let server = TestServer::start_on_database(&database_url, &[]).await?;
    let client = server.client();
    let session = client
        .create_session(json!({"world": "t1", "language": "en"}))
        .await?;
    client.start_episode(&session, "learn", 0.0, 300).await?;
    client.wait_until_idle(&session, WAIT).await?;
    client.start_episode(&session, "learn", 4.0, 2400).await?;
    tokio::time::sleep(Duration::from_secs(1)).await;

    cluster.stop().map_err(anyhow::Error::msg)?;
    // The instance says the database is gone and holds its writes.
    let deadline = Instant::now() + WAIT;
    loop {
        let health = client
            .expect(Method::GET, "/healthz", None, None, 200)
            .await?;
        if health["database"]["reachable"] == false
            && health["database"]["storage_fault"] == "unreachable"
        {
            break;
        }
        if Instant::now() > deadline {
            bail!("the fault was never reported: {health}");
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    // New work is refused meanwhile, in words.
    let refused = client
        .send(
            Method::POST,
            "/api/sessions",
            None,
            Some(json!({"world": "t1", "language": "en"})),
        )
        .await?;
    assert_eq!(refused.status, 503, "{:?}", refused.body);
    tokio::time::sleep(Duration::from_secs(2)).await;

    cluster.restart().map_err(anyhow::Error::msg)?;
    // It recovers by itself: the episode goes on and ends, all of it stored.
    let deadline = Instant::now() + WAIT;
    loop {
        let health = client
            .expect(Method::GET, "/healthz", None, None, 200)
            .await?;
        if health["database"]["reachable"] == true && health["database"]["storage_fault"].is_null()
        {
            break;
        }
        if Instant::now() > deadline {
            bail!("never recovered: {health}");
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    client.stop_episode(&session).await?;
    client.wait_until_idle(&session, WAIT).await?;
    client.start_episode(&session, "learn", 0.0, 300).await?;
    client.wait_until_idle(&session, WAIT).await?;
    let stored = check_the_database(&database_url, &session.id).await?;
    let statuses: Vec<&str> = stored.iter().map(|episode| episode.1.as_str()).collect();
    assert_eq!(statuses, ["ended", "ended", "ended"], "{stored:?}");
    let episodes = client.episodes(&session).await?;
    assert!(
        episodes[1]["steps"].as_i64().unwrap_or(0) > 4,
        "the episode went on through the outage: {}",
        episodes[1]
    );
    Ok(())
}
