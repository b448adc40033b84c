//! "Forget that" end to end: the real server on port 0 with a temporary
//! database, taught a mistake over REST, then told to forget it by
//! transcript and by voice (`/listen`, espeak-ng speaking to the real
//! recognizers); what is checked is what a user can see through the API:
//! the interpretation, the Q-values of `GET /policy`, the episode's rewards
//! and the robot's steps on the live socket.

use std::collections::BTreeMap;
use std::time::Duration;

use serde_json::{json, Value};
use teachbot_e2e::listen::{open_listen, stream, RATE_HZ};
use teachbot_e2e::server::{TestClient, TestServer, TestSession, WsClient};
use teachbot_e2e::speech::synthesize;

const WAIT: Duration = Duration::from_secs(60);

/// How close a restored Q-value must be to the one it had.
const TOLERANCE: f64 = 1e-9;

/// The four actions, in the order the policy's Q-values are read.
const ACTIONS: [&str; 4] = ["forward", "backward", "left", "right"];

/// Every state's Q-values, by state id, as `GET /policy` gives them.
async fn q_values(client: &TestClient, session: &TestSession) -> BTreeMap<i64, [f64; 4]> {
    let policy = client.policy(session).await.expect("policy");
    policy["states"]
        .as_array()
        .expect("states")
        .iter()
        .map(|state| {
            let id = state["id"].as_i64().expect("state id");
            let q = ACTIONS.map(|action| state["q"][action].as_f64().expect("a Q-value"));
            (id, q)
        })
        .collect()
}

/// The largest difference between `after` and `before`, a state absent from
/// `before` counting as all zeros (what a new state starts with).
fn largest_change(before: &BTreeMap<i64, [f64; 4]>, after: &BTreeMap<i64, [f64; 4]>) -> f64 {
    assert!(
        before.keys().all(|id| after.contains_key(id)),
        "states are never removed"
    );
    after
        .iter()
        .flat_map(|(id, q)| {
            let was = before.get(id).copied().unwrap_or([0.0; 4]);
            q.iter().zip(was).map(|(now, was)| (now - was).abs())
        })
        .fold(0.0, f64::max)
}

/// Says `text` and checks the kind it was understood as and whether it was
/// applied.
async fn say(
    client: &TestClient,
    session: &TestSession,
    text: &str,
    kind: &str,
    applied: bool,
) -> Value {
    let heard = client.say(session, text).await.expect("utterance accepted");
    assert_eq!(heard["kind"], kind, "{text:?}: {heard}");
    assert_eq!(heard["applied"], applied, "{text:?}: {heard}");
    heard
}

/// Reads the live socket up to the interpretation of kind `forget`, then
/// checks that the robot stands still for the next `n_steps` steps: no
/// action, the same pose.
async fn assert_the_robot_waits_after_the_forget(live: &mut WsClient, n_steps: usize) {
    live.wait_for("interpretation", WAIT, |m| m["kind"] == "forget")
        .await
        .expect("the live socket shows the forget");
    let mut pose: Option<(f64, f64, f64)> = None;
    for _ in 0..n_steps {
        let step = live
            .wait_for("step", WAIT, |_| true)
            .await
            .expect("the trace goes on stepping");
        assert_eq!(step["components"], json!([]), "the robot acts: {step}");
        let here = (
            step["x_m"].as_f64().expect("x"),
            step["y_m"].as_f64().expect("y"),
            step["heading_rad"].as_f64().expect("heading"),
        );
        assert_eq!(*pose.get_or_insert(here), here, "the robot moves: {step}");
    }
}

/// A session in `language` on t1 with its live socket open (a trace's
/// teacher), its hello read.
async fn session_with_live_socket(
    server: &TestServer,
    language: &str,
) -> (TestClient, TestSession, WsClient) {
    let client = server.client();
    let session = client
        .create_session(json!({"world": "t1", "language": language}))
        .await
        .expect("session created");
    let mut live = WsClient::connect(server, &session.id, &format!("token={}", session.token))
        .await
        .expect("live socket");
    let hello = live.next_json(WAIT).await.expect("hello");
    assert_eq!(hello["type"], "hello");
    (client, session, live)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn forgetting_a_wrong_command_in_a_trace_restores_every_q_value_and_the_robot_waits() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let (client, session, mut live) = session_with_live_socket(&server, "en").await;

    // A first trace gives the start's states Q-values of their own.
    client
        .start_episode(&session, "trace", 10.0, 4000)
        .await
        .expect("trace 1 starts");
    say(&client, &session, "go forward", "command", true).await;
    live.wait_for("step", WAIT, |step| {
        step["episode"] == 1 && step["step_idx"].as_i64().unwrap_or(0) >= 20
    })
    .await
    .expect("the robot drives forward");
    say(&client, &session, "stop", "command", true).await;
    client.wait_until_idle(&session, WAIT).await.expect("idle");

    // The second trace waits for its first command; nothing to forget yet.
    client
        .start_episode(&session, "trace", 10.0, 4000)
        .await
        .expect("trace 2 starts");
    let nothing = say(&client, &session, "forget that", "forget", false).await;
    assert_eq!(nothing["action"], Value::Null, "{nothing}");
    let before = q_values(&client, &session).await;
    assert!(
        before.values().flatten().any(|q| q.abs() > TOLERANCE),
        "trace 1 taught something: {before:?}"
    );

    // The mistake: the robot turns left from the start, through states
    // trace 1 knows, and learns from it.
    say(&client, &session, "turn left", "command", true).await;
    live.wait_for("step", WAIT, |step| {
        step["episode"] == 2 && step["step_idx"].as_i64().unwrap_or(0) >= 24
    })
    .await
    .expect("the robot turns left");
    let mistaken = q_values(&client, &session).await;
    assert!(
        largest_change(&before, &mistaken) > 1e-6,
        "the wrong command changed no Q-value: {mistaken:?}"
    );

    let forgot = say(&client, &session, "forget that", "forget", true).await;
    assert_eq!(forgot["words"], json!(["forget that"]), "{forgot}");
    assert_eq!(forgot["action"], Value::Null, "{forgot}");
    assert_eq!(forgot["episode"], 2, "{forgot}");
    let restored = q_values(&client, &session).await;
    assert!(
        largest_change(&before, &restored) <= TOLERANCE,
        "the forgotten command left Q-values changed by {}: before {before:?}, after {restored:?}",
        largest_change(&before, &restored)
    );

    // The trace waits for the next command, learning nothing meanwhile.
    assert_the_robot_waits_after_the_forget(&mut live, 8).await;
    assert!(largest_change(&before, &q_values(&client, &session).await) <= TOLERANCE);

    // Nothing is left to forget in this episode.
    say(&client, &session, "undo that", "forget", false).await;
    // A command after the forget still applies.
    let then_right = say(
        &client,
        &session,
        "scratch that, turn right",
        "forget",
        true,
    )
    .await;
    assert_eq!(then_right["action"], "right", "{then_right}");
    live.wait_for("step", WAIT, |step| {
        step["components"][0]["action"] == "right"
    })
    .await
    .expect("the robot turns right");
    client.stop_episode(&session).await.expect("stop");
    client.wait_until_idle(&session, WAIT).await.expect("idle");
    let stored: Vec<Value> = client.episodes(&session).await.expect("episodes");
    assert_eq!(stored.len(), 2, "{stored:?}");
    assert_eq!(stored[1]["status"], "ended", "{stored:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn forgetting_a_bad_said_by_mistake_while_learning_withdraws_its_reward() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let (client, session, mut live) = session_with_live_socket(&server, "es").await;
    // A step every 2.5 s: the words below arrive between two steps.
    client
        .start_episode(&session, "learn", 0.1, 400)
        .await
        .expect("learning starts");
    let mut attempts = 0;
    loop {
        attempts += 1;
        assert!(attempts <= 3, "a step fell between the words three times");
        live.wait_for("step", WAIT, |step| {
            step["step_idx"].as_i64().unwrap_or(0) >= 2
        })
        .await
        .expect("learning steps");
        let status = client.status(&session).await.expect("status");
        let steps_before = status["current_episode"]["steps"].clone();
        let reward_before = status["current_episode"]["user_reward"]
            .as_f64()
            .expect("user reward");
        assert!(reward_before.abs() <= TOLERANCE, "{status}");
        let before = q_values(&client, &session).await;

        let bad = say(&client, &session, "mal", "qualifier", true).await;
        assert_eq!(bad["reward"], -10.0, "{bad}");
        let judged = client.status(&session).await.expect("status");
        let judged_reward = judged["current_episode"]["user_reward"].as_f64();
        let forgot = say(&client, &session, "olvida eso", "forget", true).await;
        assert_eq!(forgot["qualifier"], Value::Null, "{forgot}");
        let after = q_values(&client, &session).await;
        let status = client.status(&session).await.expect("status");
        if status["current_episode"]["steps"] != steps_before {
            // The robot stepped between the words: the Q-values moved by
            // learning too. The words cancel out; try again.
            continue;
        }
        assert_eq!(judged_reward, Some(-10.0), "the bad was credited: {judged}");
        let reward_after = status["current_episode"]["user_reward"]
            .as_f64()
            .expect("user reward");
        assert!(
            reward_after.abs() <= TOLERANCE,
            "the reward is withdrawn: {status}"
        );
        assert!(
            largest_change(&before, &after) <= TOLERANCE,
            "Q-values changed by {}",
            largest_change(&before, &after)
        );
        break;
    }
    // "no, olvida eso" only forgets: with nothing left, nothing happens
    // (the "no" is not a reward).
    say(&client, &session, "no, olvida eso", "forget", false).await;

    client.stop_episode(&session).await.expect("stop");
    client.wait_until_idle(&session, WAIT).await.expect("idle");
    let episodes = client.episodes(&session).await.expect("episodes");
    let episode = &episodes[0];
    assert!(
        episode["user_reward"].as_f64().expect("stored").abs() <= TOLERANCE,
        "{episode}"
    );
    let steps = client.steps(&session, 1).await.expect("step log");
    let logged: f64 = steps
        .iter()
        .map(|step| step["user_reward"].as_f64().unwrap_or(0.0))
        .sum();
    assert!(logged.abs() <= TOLERANCE, "the step log keeps {logged}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn forget_that_with_nothing_to_forget_is_not_applied_and_an_evaluations_command_can_be() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let client = server.client();
    for (language, phrase, command) in [
        ("en", "forget it", "turn left"),
        ("es", "deshaz eso", "izquierda"),
        ("ko", "잊어버려", "왼쪽"),
    ] {
        let session = client
            .create_session(json!({"world": "t1", "language": language}))
            .await
            .expect("session created");
        // Idle: understood, nothing applied, no episode.
        let idle = say(&client, &session, phrase, "forget", false).await;
        assert_eq!(idle["episode"], Value::Null, "{idle}");
        // An evaluation that was given no command has none to forget. A
        // step every 2.5 s: it is still running when the words arrive.
        client
            .start_episode(&session, "evaluate", 0.1, 400)
            .await
            .expect("evaluation starts");
        let evaluating = say(&client, &session, phrase, "forget", false).await;
        assert_eq!(evaluating["episode"], 1, "{evaluating}");
        // Evaluation learns nothing and gives no rewards, but the robot
        // obeys a command, and the command can be taken back: applied,
        // though no reward or Q-value changes.
        say(&client, &session, command, "command", true).await;
        let forgot = say(&client, &session, phrase, "forget", true).await;
        assert_eq!(forgot["reward"], Value::Null, "{forgot}");
        say(&client, &session, phrase, "forget", false).await;
        client.stop_episode(&session).await.expect("stop");
        client.wait_until_idle(&session, WAIT).await.expect("idle");
        assert!(
            q_values(&client, &session)
                .await
                .values()
                .flatten()
                .all(|q| q.abs() <= TOLERANCE),
            "an evaluation learned"
        );
    }
}

/// Teaches `language`'s session a wrong command, `mistake` (which turns the
/// robot left), over REST during a trace, then says `forget` into `/listen`
/// as espeak-ng speaks it; the final result must be a forget that was applied.
async fn a_spoken_forget_undoes_a_wrong_command(
    server: &TestServer,
    language: &str,
    engine: &str,
    mistake: &str,
    forget: &str,
) {
    let (client, session, mut live) = session_with_live_socket(server, language).await;
    assert_eq!(
        client.status(&session).await.expect("status")["voice"],
        engine,
        "{language}"
    );
    client
        .start_episode(&session, "trace", 10.0, 4000)
        .await
        .expect("trace starts");
    let before = q_values(&client, &session).await;
    let heard = say(&client, &session, mistake, "command", true).await;
    assert_eq!(heard["action"], "left", "{heard}");
    live.wait_for("step", WAIT, |step| {
        step["step_idx"].as_i64().unwrap_or(0) >= 16 && step["components"][0]["action"] == "left"
    })
    .await
    .expect("the robot turns left");

    let mut listen = open_listen(server, &session, RATE_HZ, "push_to_talk").await;
    let audio = synthesize(language, forget, RATE_HZ, 0.3).expect("speech");
    let finals = stream(&mut listen, &audio, RATE_HZ, "reset").await;
    let interpretation = finals
        .iter()
        .filter_map(|result| result.get("interpretation"))
        .find(|i| i["kind"] == "forget")
        .unwrap_or_else(|| panic!("{language}: {forget:?} not heard as forget: {finals:?}"));
    assert_eq!(interpretation["applied"], true, "{interpretation}");
    assert_eq!(interpretation["action"], Value::Null, "{interpretation}");
    assert_the_robot_waits_after_the_forget(&mut live, 6).await;
    let after = q_values(&client, &session).await;
    assert!(
        largest_change(&before, &after) <= TOLERANCE,
        "{language}: Q-values changed by {}",
        largest_change(&before, &after)
    );
    listen.send_json(json!({"eof": 1})).await.expect("eof");
    client.stop_episode(&session).await.expect("stop");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_spoken_forget_that_undoes_a_wrong_command_in_english_spanish_and_korean() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    a_spoken_forget_undoes_a_wrong_command(
        &server,
        "en",
        "pocketsphinx",
        "turn left",
        "forget that",
    )
    .await;
    a_spoken_forget_undoes_a_wrong_command(
        &server,
        "es",
        "pocketsphinx",
        "gira a la izquierda",
        "olvida eso",
    )
    .await;
    a_spoken_forget_undoes_a_wrong_command(&server, "ko", "vosk", "왼쪽", "잊어버려").await;
}
