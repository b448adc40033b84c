//! `teachbot serve --world-dir DIR`: a floorplan of one's own building,
//! a world file and its PNG in a folder, offered beside the built-in
//! worlds; a session taught in it by transcripts, learning, the server
//! restarted, and the session going on. A folder that does not load stops
//! the server before it listens, with the file named.

use std::path::Path;
use std::time::Duration;

use serde_json::json;
use teachbot_e2e::floorplans::wing_png;
use teachbot_e2e::run_teachbot;
use teachbot_e2e::server::TestServer;

const WAIT: Duration = Duration::from_secs(60);

/// The wing of [`wing_png`] as a world file beside its PNG.
fn write_wing(dir: &Path) {
    let png = wing_png();
    std::fs::write(dir.join("wing.png"), png).expect("write the floorplan");
    std::fs::write(
        dir.join("wing.toml"),
        r#"name = "wing"
description = "Leave the hall by its doorway and follow the long corridor to its end."
[floorplan]
bitmap = "wing.png"
size = [40.0, 20.0]
[start]
pose = [-15.0, 0.0, 0.0]
[goal]
center = [18.0, 0.0]
radius = 0.6
"#,
    )
    .expect("write the world file");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_world_of_ones_own_is_offered_taught_in_and_kept_over_a_restart() {
    let worlds = tempfile::tempdir().expect("world folder");
    write_wing(worlds.path());
    let data = tempfile::tempdir().expect("data folder");
    let db = data.path().join("teachbot.db");
    let world_dir = worlds.path().to_str().expect("utf-8 path").to_string();
    let args = ["--world-dir", world_dir.as_str()];
    let server = TestServer::start_with_args(&db, "127.0.0.1:0", &args)
        .await
        .expect("server starts");
    let client = server.client();

    let listed = client
        .expect(reqwest::Method::GET, "/api/worlds", None, None, 200)
        .await
        .expect("worlds");
    let names: Vec<&str> = listed
        .as_array()
        .expect("a list")
        .iter()
        .filter_map(|w| w["name"].as_str())
        .collect();
    assert_eq!(names, ["t1", "t2", "t3", "t4", "wing"], "{listed}");
    let wing = &listed[4];
    assert!(
        wing["description"]
            .as_str()
            .is_some_and(|d| d.contains("corridor")),
        "{wing}"
    );
    for (bound, corner) in [
        (&wing["bounds_min"], [-20.0, -10.0]),
        (&wing["bounds_max"], [20.0, 10.0]),
    ] {
        for (got, wanted) in bound.as_array().expect("a corner").iter().zip(corner) {
            assert!(
                (got.as_f64().unwrap_or(f64::NAN) - wanted).abs() < 0.01,
                "{wing}"
            );
        }
    }
    // The API document offers it too.
    let offered = client.document_world_names().await.expect("the document");
    assert!(offered.iter().any(|name| name == "wing"), "{offered:?}");

    // A trace by transcripts: the robot leaves the start going east.
    let session = client
        .create_session(json!({"world": "wing", "language": "en"}))
        .await
        .expect("a session in the wing");
    client
        .start_episode(&session, "trace", 10.0, 4000)
        .await
        .expect("trace starts");
    let forward = client.say(&session, "go forward").await.expect("forward");
    assert_eq!(forward["action"], "forward", "{forward}");
    assert_eq!(forward["applied"], true, "{forward}");
    tokio::time::sleep(Duration::from_secs(2)).await;
    client.stop_episode(&session).await.expect("stop");
    client.wait_until_idle(&session, WAIT).await.expect("idle");
    let steps = client.steps(&session, 1).await.expect("the trace's steps");
    let first_x = steps
        .first()
        .and_then(|s| s["x_m"].as_f64())
        .expect("a step");
    let last_x = steps
        .last()
        .and_then(|s| s["x_m"].as_f64())
        .expect("a step");
    assert!(
        last_x > first_x + 0.5,
        "the robot went east: {first_x} -> {last_x}"
    );
    client
        .start_episode(&session, "learn", 0.0, 300)
        .await
        .expect("learning starts");
    let learned = client.wait_until_idle(&session, WAIT).await.expect("idle");
    assert!(learned["states"].as_u64().unwrap_or(0) > 0, "{learned}");
    let policy_before = client.policy(&session).await.expect("policy");
    drop(server);

    // Restarted on the same database and folder: the session goes on.
    let server = TestServer::start_with_args(&db, "127.0.0.1:0", &args)
        .await
        .expect("server restarts");
    let client = server.client();
    client
        .resumes_and_learns_on(&session, "wing", 2, &policy_before)
        .await
        .expect("the session goes on");
    drop(server);

    // Started without the folder, the server keeps the session but says
    // why it cannot load it.
    let server = TestServer::start_with_args(&db, "127.0.0.1:0", &[])
        .await
        .expect("server restarts without the folder");
    let path = format!("/api/sessions/{}", session.id);
    let refused = server
        .client()
        .send(reqwest::Method::GET, &path, Some(&session.token), None)
        .await
        .expect("answer");
    assert_eq!(refused.status, 503, "{:?}", refused.body);
    let message = refused.body["error"]["message"]
        .as_str()
        .unwrap_or_default();
    assert!(
        message.contains("\"wing\"") && message.contains("--world-dir"),
        "{message}"
    );
    drop(server);
    let server = TestServer::start_with_args(&db, "127.0.0.1:0", &args)
        .await
        .expect("server restarts with the folder");
    let status = server
        .client()
        .status(&session)
        .await
        .expect("the session is back");
    assert_eq!(status["episodes"], 3, "{status}");
}

#[test]
fn a_world_folder_that_does_not_load_stops_the_server_with_the_file_named() {
    let data = tempfile::tempdir().expect("data folder");
    let db = format!("sqlite://{}", data.path().join("teachbot.db").display());
    let worlds = tempfile::tempdir().expect("world folder");
    std::fs::write(worlds.path().join("lab.toml"), "walls = [[0, 0, 1").expect("write");
    let folder = worlds.path().to_str().expect("utf-8 path");
    for (dir, named) in [
        (folder, "lab.toml"),
        ("/nonexistent/worlds", "/nonexistent/worlds"),
    ] {
        let run = run_teachbot([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--db",
            &db,
            "--world-dir",
            dir,
        ])
        .expect("run teachbot");
        assert!(!run.succeeded, "{}", run.transcript());
        assert!(
            run.stderr.contains(named),
            "names {named}: {}",
            run.transcript()
        );
    }
}
