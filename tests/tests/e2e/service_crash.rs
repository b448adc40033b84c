//! `kill -9` in the middle of a learning episode loses nothing that had been
//! committed, and the session goes on learning after a restart.

use std::time::Duration;

use serde_json::json;
use teachbot_e2e::server::TestServer;

const WAIT: Duration = Duration::from_secs(60);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_server_restarts_with_every_ended_episode_and_the_last_q_table() {
    let dir = tempfile::tempdir().expect("temp dir");
    let db_path = dir.path().join("teachbot.db");
    let mut server = TestServer::start(&db_path).await.expect("server starts");
    let client = server.client();
    let session = client
        .create_session(json!({"world": "t1", "language": "es", "params": {"epsilon": 0.1}}))
        .await
        .expect("session");
    for _ in 0..3 {
        client
            .start_episode(&session, "learn", 0.0, 800)
            .await
            .expect("learning");
        client.wait_until_idle(&session, WAIT).await.expect("idle");
    }
    let episodes_before = client.episodes(&session).await.expect("episodes");
    assert_eq!(episodes_before.len(), 3);
    let mut steps_before = Vec::new();
    for number in 1..=3 {
        steps_before.push(client.steps(&session, number).await.expect("steps"));
    }
    let policy_before = client.policy(&session).await.expect("policy");
    assert!(!policy_before["states"]
        .as_array()
        .expect("states")
        .is_empty());

    // A slow learning episode, killed once some of its steps are on disk.
    client
        .start_episode(&session, "learn", 4.0, 100_000)
        .await
        .expect("a long episode");
    say_until_logged(&server, &session).await;
    let status = client.status(&session).await.expect("status");
    assert_eq!(
        status["phase"], "learn",
        "episode 4 is still running: {status}"
    );
    server.kill_9().expect("kill -9");

    let server = TestServer::start(&db_path).await.expect("server restarts");
    let client = server.client();
    let episodes_after = client.episodes(&session).await.expect("episodes");
    assert_eq!(episodes_after.len(), 4, "{episodes_after:?}");
    assert_eq!(
        &episodes_after[..3],
        &episodes_before[..],
        "ended episodes are intact"
    );
    // The interrupted episode reports what it committed before the kill.
    let interrupted = &episodes_after[3];
    assert_eq!(interrupted["status"], "interrupted");
    assert_eq!(interrupted["end_reason"], "interrupted", "{interrupted}");
    let committed = client.steps(&session, 4).await.expect("steps");
    assert!(committed.len() >= 5, "{}", committed.len());
    assert_eq!(interrupted["steps"], committed.len(), "{interrupted}");
    let ended_at = interrupted["ended_at"].as_str().expect("an end time");
    let started_at = interrupted["started_at"].as_str().expect("a start time");
    assert!(ended_at > started_at, "{interrupted}");
    assert!(
        interrupted["feedback_events"].as_i64() >= Some(1),
        "the qualifiers said in it: {interrupted}"
    );
    for number in 1..=3 {
        let steps = client.steps(&session, number).await.expect("steps");
        assert_eq!(
            steps,
            steps_before[number as usize - 1],
            "episode {number}'s steps"
        );
    }
    let policy_after = client.policy(&session).await.expect("policy");
    assert_eq!(
        policy_after, policy_before,
        "the Q-table is the one of the last ended episode"
    );
    let status = client.status(&session).await.expect("status");
    assert_eq!(status["phase"], "idle");
    assert_eq!(status["episodes"], 4);

    // And it goes on learning.
    let next = client
        .start_episode(&session, "learn", 0.0, 800)
        .await
        .expect("learning resumes");
    assert_eq!(next["number"], 5);
    client.wait_until_idle(&session, WAIT).await.expect("idle");
    let episodes = client.episodes(&session).await.expect("episodes");
    assert_eq!(episodes.len(), 5);
    assert_eq!(episodes[4]["status"], "ended");
    let policy = client.policy(&session).await.expect("policy");
    assert!(
        policy["states"].as_array().map_or(0, Vec::len)
            >= policy_before["states"].as_array().map_or(0, Vec::len)
    );
}

/// Waits until the running fourth episode has steps in the database, saying
/// a qualifier now and then as a teacher would.
async fn say_until_logged(server: &TestServer, session: &teachbot_e2e::server::TestSession) {
    let client = server.client();
    let deadline = tokio::time::Instant::now() + WAIT;
    loop {
        client.say(session, "bien").await.expect("qualifier");
        let steps = client.steps(session, 4).await.expect("steps");
        if steps.len() >= 5 {
            return;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "no steps of episode 4 were written"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}
