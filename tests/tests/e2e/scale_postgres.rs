//! Several real `teachbot serve` instances on one real PostgreSQL (a
//! throw-away cluster of the test's own, `initdb` and `postgres` from
//! Debian's package): a session created on one is known to the other, which
//! answers its requests 307 to the instance that runs it; killed with
//! `kill -9` mid-learning, the running instance's sessions are taken over by
//! the other once their lease expired (within 10 s), from the last committed
//! state, and go on learning; the database shows one owner an epoch and no
//! step lost or added. And PostgreSQL stopped under two instances' learning
//! sessions and started again: the instances wait it out and recover by
//! themselves, with every step stored.

use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use reqwest::Method;
use serde_json::{json, Value};
use sqlx::{Connection, PgConnection};
use teachbot_e2e::nginx::{free_port, Nginx};
use teachbot_e2e::server::{TestClient, TestServer, TestSession};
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

/// How long until the instance at `base_url` answers the session itself,
/// having answered 307 (to the instance that held it) until then.
async fn time_until_it_answers(base_url: &str, session: &TestSession) -> anyhow::Result<Duration> {
    let asked_at = Instant::now();
    loop {
        let answer = status_at(base_url, session).await?;
        if answer.status() == 200 {
            return Ok(asked_at.elapsed());
        }
        if answer.status() != 307 {
            bail!("{} before it answered", answer.status());
        }
        if asked_at.elapsed() > WAIT {
            bail!("never answered the session itself");
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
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
    let taken_over_in = time_until_it_answers(&second.base_url, &session).await?;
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

    // The first comes back at its address, and the session's requests reach
    // it (as a proxy's hash would send them): the second, holding the idle
    // session, hands it over within a renewal or two.
    let first_addr = first.addr().to_owned();
    drop(first);
    let first = TestServer::start_on_database_at(&database_url, &first_addr, &[]).await?;
    let handed_over_in = time_until_it_answers(&first.base_url, &session).await?;
    eprintln!("handed back to the instance its requests reach in {handed_over_in:?}");
    assert!(handed_over_in <= TAKEOVER_BOUND, "{handed_over_in:?}");
    first
        .client()
        .start_episode(&session, "learn", 0.0, 300)
        .await?;
    first.client().wait_until_idle(&session, WAIT).await?;
    assert_eq!(
        lease_owners(&database_url, &session.id).await?,
        [
            first.base_url.clone(),
            second.base_url.clone(),
            first.base_url.clone()
        ]
    );
    let statuses: Vec<String> = check_the_database(&database_url, &session.id)
        .await?
        .into_iter()
        .map(|episode| episode.1)
        .collect();
    assert_eq!(statuses, ["ended", "interrupted", "ended", "ended"]);
    Ok(())
}

/// Sessions each instance runs while PostgreSQL restarts.
const RESTART_SESSIONS_EACH: usize = 4;

/// Waits until `client`'s `/healthz` says the database is `reachable` (and
/// no storage fault) or unreachable with the fault `unreachable`.
async fn wait_for_database(client: &TestClient, reachable: bool) -> anyhow::Result<()> {
    let deadline = Instant::now() + WAIT;
    loop {
        let health = client
            .expect(Method::GET, "/healthz", None, None, 200)
            .await?;
        let database = &health["database"];
        let as_expected = if reachable {
            database["reachable"] == true && database["storage_fault"].is_null()
        } else {
            database["reachable"] == false && database["storage_fault"] == "unreachable"
        };
        if as_expected {
            return Ok(());
        }
        if Instant::now() > deadline {
            bail!("the database never became reachable={reachable}: {health}");
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn postgres_restarted_under_load_loses_nothing_and_both_instances_recover(
) -> anyhow::Result<()> {
    let cluster = Cluster::start().map_err(anyhow::Error::msg)?;
    let database_url = cluster.create_database().map_err(anyhow::Error::msg)?;
    let instances = [
        TestServer::start_on_database(&database_url, &[]).await?,
        TestServer::start_on_database(&database_url, &[]).await?,
    ];
    // Each instance runs its own sessions, created on it: one quick episode
    // each, then learning at four times real time through the outage.
    let mut sessions: Vec<(usize, TestSession)> = Vec::new();
    for (index, instance) in instances.iter().enumerate() {
        let client = instance.client();
        for _ in 0..RESTART_SESSIONS_EACH {
            let session = client
                .create_session(json!({"world": "t1", "language": "en"}))
                .await?;
            client.start_episode(&session, "learn", 0.0, 300).await?;
            sessions.push((index, session));
        }
    }
    for (index, session) in &sessions {
        let client = instances[*index].client();
        client.wait_until_idle(session, WAIT).await?;
        client.start_episode(session, "learn", 4.0, 2400).await?;
    }
    tokio::time::sleep(Duration::from_secs(1)).await;

    cluster.stop().map_err(anyhow::Error::msg)?;
    // Both instances say the database is gone and hold their writes, and
    // refuse new work meanwhile, in words.
    for instance in &instances {
        let client = instance.client();
        wait_for_database(&client, false).await?;
        let refused = client
            .send(
                Method::POST,
                "/api/sessions",
                None,
                Some(json!({"world": "t1", "language": "en"})),
            )
            .await?;
        assert_eq!(refused.status, 503, "{:?}", refused.body);
    }
    tokio::time::sleep(Duration::from_secs(2)).await;

    cluster.restart().map_err(anyhow::Error::msg)?;
    // They recover by themselves: each session's episode went on, ends, and
    // a new one runs, all of it stored, on the instance that ran it before.
    for instance in &instances {
        wait_for_database(&instance.client(), true).await?;
    }
    for (index, session) in &sessions {
        let client = instances[*index].client();
        client.stop_episode(session).await?;
        client.wait_until_idle(session, WAIT).await?;
        client.start_episode(session, "learn", 0.0, 300).await?;
    }
    for (index, session) in &sessions {
        let client = instances[*index].client();
        client.wait_until_idle(session, WAIT).await?;
        let stored = check_the_database(&database_url, &session.id).await?;
        let statuses: Vec<&str> = stored.iter().map(|episode| episode.1.as_str()).collect();
        assert_eq!(
            statuses,
            ["ended", "ended", "ended"],
            "{}: {stored:?}",
            session.id
        );
        let episodes = client.episodes(session).await?;
        assert!(
            episodes[1]["steps"].as_i64().unwrap_or(0) > 4,
            "the episode went on through the outage: {}",
            episodes[1]
        );
        // No session moved: every grant of its lease went to its instance.
        let mut owners = lease_owners(&database_url, &session.id).await?;
        owners.dedup();
        assert_eq!(owners.len(), 1, "{}: {owners:?}", session.id);
    }
    Ok(())
}

/// Instances behind nginx in the rounds test.
const INSTANCES: usize = 3;
/// Sessions taught through nginx in the rounds test.
const ROUND_SESSIONS: usize = 6;
/// Rounds of `kill -9`.
const ROUNDS: usize = 20;

/// A request through the proxy with the session's token, following a 307
/// to the instance that runs the session by hand (with the token: an HTTP
/// client drops it on a redirect to another host). `None` while nobody can
/// answer for the session (its runner just died and its lease lives on).
async fn through_proxy(
    http: &reqwest::Client,
    proxy: &str,
    method: Method,
    path: &str,
    session: &TestSession,
    body: Option<Value>,
) -> anyhow::Result<Option<(u16, Value)>> {
    let mut url = format!("{proxy}{path}");
    for _ in 0..3 {
        let mut request = http
            .request(method.clone(), &url)
            .bearer_auth(&session.token);
        if let Some(body) = &body {
            request = request.json(body);
        }
        let answer = match request.send().await {
            Ok(answer) => answer,
            // The Location named the instance that just died.
            Err(error) if error.is_connect() => return Ok(None),
            Err(error) => return Err(error.into()),
        };
        let status = answer.status().as_u16();
        if status == 307 {
            url = answer
                .headers()
                .get("location")
                .context("a 307 without Location")?
                .to_str()?
                .to_owned();
            continue;
        }
        // nginx found no instance to answer (all it tried were down).
        if status == 502 || status == 504 {
            return Ok(None);
        }
        let text = answer.text().await?;
        return Ok(Some((
            status,
            serde_json::from_str(&text).unwrap_or(Value::Null),
        )));
    }
    Ok(None)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_instances_behind_nginx_survive_twenty_kills_at_random_moments() -> anyhow::Result<()>
{
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    let cluster = Cluster::start().map_err(anyhow::Error::msg)?;
    let database_url = cluster.create_database().map_err(anyhow::Error::msg)?;
    let mut addrs = Vec::new();
    let mut instances = Vec::new();
    for _ in 0..INSTANCES {
        let addr = format!("127.0.0.1:{}", free_port()?);
        instances.push(Some(
            TestServer::start_on_database_at(&database_url, &addr, &[]).await?,
        ));
        addrs.push(addr);
    }
    let upstreams: Vec<&str> = addrs.iter().map(String::as_str).collect();
    let nginx = Nginx::start(&upstreams).await?;
    let proxy = nginx.base_url.clone();
    let http = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .timeout(Duration::from_secs(10))
        .build()?;
    let client = TestClient::new(&proxy);
    let mut sessions = Vec::new();
    for _ in 0..ROUND_SESSIONS {
        sessions.push(
            client
                .create_session(json!({"world": "t1", "language": "en"}))
                .await?,
        );
    }
    // Keeps every session learning, slowly (four times real time): an
    // episode is started wherever none runs. Returns how long until every
    // session answered, and the episodes seen ended.
    let keep_learning = |sessions: Vec<TestSession>| {
        let http = http.clone();
        let proxy = proxy.clone();
        async move {
            let started = Instant::now();
            let mut ended = Vec::new();
            for session in &sessions {
                loop {
                    let path = format!("/api/sessions/{}", session.id);
                    match through_proxy(&http, &proxy, Method::GET, &path, session, None).await? {
                        Some((200, status)) => {
                            if status["phase"] == "idle" {
                                let path = format!("/api/sessions/{}/episodes", session.id);
                                let body =
                                    json!({"mode": "learn", "speed": 4.0, "max_steps": 2400});
                                let answer = through_proxy(
                                    &http,
                                    &proxy,
                                    Method::POST,
                                    &path,
                                    session,
                                    Some(body),
                                )
                                .await?;
                                if !matches!(answer, Some((201, _))) {
                                    tokio::time::sleep(Duration::from_millis(100)).await;
                                    continue;
                                }
                            }
                            let path = format!("/api/sessions/{}/episodes", session.id);
                            if let Some((200, episodes)) =
                                through_proxy(&http, &proxy, Method::GET, &path, session, None)
                                    .await?
                            {
                                for episode in episodes.as_array().into_iter().flatten() {
                                    if episode["status"] == "ended" {
                                        ended.push((
                                            session.id.clone(),
                                            episode["number"].as_i64().unwrap_or(0),
                                            episode["steps"].as_i64().unwrap_or(-1),
                                        ));
                                    }
                                }
                            }
                            break;
                        }
                        Some((status, body)) if status != 503 => {
                            bail!("session {}: {status} {body}", session.id)
                        }
                        _ => {}
                    }
                    if started.elapsed() > WAIT {
                        bail!("session {} never answered again", session.id);
                    }
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
            anyhow::Ok((started.elapsed(), ended))
        }
    };
    keep_learning(sessions.clone()).await?;
    let mut ended_seen = Vec::new();
    let mut slowest = Duration::ZERO;
    for round in 0..ROUNDS {
        tokio::time::sleep(Duration::from_millis(rng.random_range(500..3500))).await;
        let victim = rng.random_range(0..INSTANCES);
        let mut killed = instances[victim].take().context("every instance runs")?;
        killed.kill_9()?;
        let (answered_in, ended) = keep_learning(sessions.clone()).await?;
        assert!(
            answered_in <= TAKEOVER_BOUND,
            "round {round}: the sessions answered again only after {answered_in:?}"
        );
        slowest = slowest.max(answered_in);
        ended_seen.extend(ended);
        instances[victim] =
            Some(TestServer::start_on_database_at(&database_url, &addrs[victim], &[]).await?);
    }
    eprintln!("{ROUNDS} kills: every session answered again within {slowest:?}");

    // From the database: no ended episode lost or changed, no step lost or
    // added, one owner an epoch, and each session's episodes run under
    // non-decreasing epochs (never advanced by two instances).
    let mut db = PgConnection::connect(&database_url).await?;
    for (session_id, number, steps) in &ended_seen {
        let stored: (String, Option<i64>) = sqlx::query_as(
            "SELECT status, steps FROM episodes WHERE session_id = $1 AND number = $2",
        )
        .bind(session_id)
        .bind(number)
        .fetch_one(&mut db)
        .await?;
        assert_eq!(stored, ("ended".to_owned(), Some(*steps)));
    }
    let mut takeovers = 0;
    for session in &sessions {
        let stored = check_the_database(&database_url, &session.id).await?;
        let running = stored
            .iter()
            .filter(|episode| episode.1 == "running")
            .count();
        assert!(running <= 1, "{stored:?}");
        takeovers += lease_owners(&database_url, &session.id).await?.len() - 1;
    }
    assert!(
        takeovers >= ROUNDS / INSTANCES,
        "only {takeovers} takeovers"
    );
    let integrity: Vec<(String, i64)> = sqlx::query_as(
        "SELECT 'steps without episode', COUNT(*) FROM steps s WHERE NOT EXISTS \
         (SELECT 1 FROM episodes e WHERE e.session_id = s.session_id AND e.number = s.episode_number) \
         UNION ALL SELECT 'grants without session', COUNT(*) FROM session_lease_grants g \
         WHERE NOT EXISTS (SELECT 1 FROM sessions x WHERE x.id = g.session_id)",
    )
    .fetch_all(&mut db)
    .await?;
    for (what, count) in integrity {
        assert_eq!(count, 0, "{what}");
    }
    eprintln!(
        "{takeovers} takeovers, {} ended episodes checked",
        ended_seen.len()
    );
    Ok(())
}
