//! Worlds people upload (`POST /api/worlds`), end to end: floorplans of
//! one's own drawn as PNGs (1-pixel walls, doorways, a 40 x 20 m wing with
//! a long corridor) and a world file's text, uploaded, listed, taught in by
//! transcripts, learned, kept over a restart; each bad upload refused with
//! its own 400 and nothing stored; a world in use not deleted; the preview
//! the page draws; and `teachbot experiment --world <uploaded> --db`.

use std::time::Duration;

use base64::Engine;
use reqwest::Method;
use serde_json::{json, Value};
use teachbot_e2e::floorplans::{floorplan_png, rooms_floor_png, two_rooms_png, wing_png};
use teachbot_e2e::server::{database_dump, JsonResponse, TestServer};
use teachbot_e2e::{read_summary, run_experiment, workspace_root};

const WAIT: Duration = Duration::from_secs(60);

fn base64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// The wing of [`wing_png`] as an upload.
fn wing_upload() -> Value {
    json!({
        "name": "wing",
        "description": "Leave the hall by its doorway and follow the long corridor to its end.",
        "floorplan_png_base64": base64(&wing_png()),
        "size_m": [40.0, 20.0],
        "start": {"x": -15.0, "y": 0.0, "heading_deg": 0.0},
        "goal": {"x": 18.0, "y": 0.0, "radius_m": 0.6},
    })
}

/// The two rooms of [`two_rooms_png`] as an upload.
fn rooms_upload(door: bool) -> Value {
    json!({
        "name": "rooms",
        "floorplan_png_base64": base64(&two_rooms_png(door)),
        "size_m": [12.0, 6.0],
        "start": {"x": -3.0, "y": 0.0, "heading_deg": 0.0},
        "goal": {"x": 3.0, "y": 0.0, "radius_m": 0.5},
    })
}

/// A world file's text: a 6 x 4 m room with an L of segments, no bitmap.
const LAB_TOML: &str = r#"name = "lab"
description = "Round the partition to the far corner."
walls = [
    [-3.0, -2.0, 3.0, -2.0], [3.0, -2.0, 3.0, 2.0],
    [3.0, 2.0, -3.0, 2.0], [-3.0, 2.0, -3.0, -2.0],
    [0.0, -2.0, 0.0, 0.8],
]
[start]
pose = [-1.5, -1.0, 90.0]
[goal]
center = [1.5, -1.0]
radius = 0.4
"#;

async fn post_world(server: &TestServer, body: Value) -> JsonResponse {
    server
        .client()
        .send(Method::POST, "/api/worlds", None, Some(body))
        .await
        .expect("an answer")
}

async fn world_names(server: &TestServer) -> Vec<String> {
    let listed = server
        .client()
        .expect(Method::GET, "/api/worlds", None, None, 200)
        .await
        .expect("worlds");
    listed
        .as_array()
        .expect("a list")
        .iter()
        .filter_map(|w| w["name"].as_str().map(str::to_string))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uploaded_worlds_are_stored_taught_in_learned_and_kept_over_a_restart() {
    let data = tempfile::tempdir().expect("data folder");
    let db = data.path().join("teachbot.db");
    let server = TestServer::start(&db).await.expect("server starts");
    let client = server.client();

    let created = post_world(&server, wing_upload()).await;
    assert_eq!(created.status, 201, "{}", created.body);
    assert_eq!(created.body["name"], "wing");
    assert_eq!(created.body["origin"], "uploaded");
    for (bound, corner) in [
        (&created.body["bounds_min"], [-20.0, -10.0]),
        (&created.body["bounds_max"], [20.0, 10.0]),
    ] {
        for (got, wanted) in bound.as_array().expect("a corner").iter().zip(corner) {
            assert!(
                (got.as_f64().unwrap_or(f64::NAN) - wanted).abs() < 0.06,
                "{}",
                created.body
            );
        }
    }
    // The wing's 33 m route is driven four times within the paper's limits:
    // its episodes keep them.
    assert_eq!(
        created.body["default_max_steps"],
        json!({"trace": 4000, "learn": 2400, "evaluate": 2400}),
        "{}",
        created.body
    );
    // The same world again is the same answer, not a second world; a
    // different world under its name is refused.
    let again = post_world(&server, wing_upload()).await;
    assert_eq!(again.status, 200, "{}", again.body);
    assert_eq!(again.body, created.body);
    let mut other = wing_upload();
    other["goal"]["x"] = json!(17.0);
    let taken = post_world(&server, other).await;
    assert_eq!(taken.status, 400, "{}", taken.body);
    assert_eq!(taken.body["error"]["code"], "world_name_taken");

    let rooms = post_world(&server, rooms_upload(true)).await;
    assert_eq!(rooms.status, 201, "{}", rooms.body);
    let lab = post_world(&server, json!({"world_toml": LAB_TOML})).await;
    assert_eq!(lab.status, 201, "{}", lab.body);
    assert_eq!(
        lab.body["description"],
        "Round the partition to the far corner."
    );
    assert_eq!(
        world_names(&server).await,
        ["t1", "t2", "t3", "t4", "lab", "rooms", "wing"]
    );
    let t4 = client
        .expect(Method::GET, "/api/worlds", None, None, 200)
        .await
        .expect("worlds")[3]
        .clone();
    assert_eq!(t4["origin"], "builtin");
    assert_eq!(t4["default_max_steps"]["learn"], 2400, "{t4}");
    let offered = client.document_world_names().await.expect("the document");
    assert!(offered.iter().any(|name| name == "wing"), "{offered:?}");

    // A trace by transcripts in the wing: the robot leaves the start east.
    let session = client
        .create_session(json!({"world": "wing", "language": "en"}))
        .await
        .expect("a session in the wing");
    let started = client
        .send(
            Method::POST,
            &format!("/api/sessions/{}/episodes", session.id),
            Some(&session.token),
            Some(json!({"mode": "trace", "speed": 10.0})),
        )
        .await
        .expect("trace starts");
    assert_eq!(started.status, 201, "{}", started.body);
    assert_eq!(started.body["max_steps"], 4000, "{}", started.body);
    let forward = client.say(&session, "go forward").await.expect("forward");
    assert_eq!(forward["action"], "forward", "{forward}");
    tokio::time::sleep(Duration::from_secs(2)).await;
    client.stop_episode(&session).await.expect("stop");
    client.wait_until_idle(&session, WAIT).await.expect("idle");
    let steps = client.steps(&session, 1).await.expect("the trace's steps");
    let x = |step: Option<&Value>| step.and_then(|s| s["x_m"].as_f64()).expect("a step");
    assert!(
        x(steps.last()) > x(steps.first()) + 0.5,
        "the robot went east"
    );
    client
        .start_episode(&session, "learn", 0.0, 300)
        .await
        .expect("learning starts");
    let learned = client.wait_until_idle(&session, WAIT).await.expect("idle");
    assert!(learned["states"].as_u64().unwrap_or(0) > 0, "{learned}");
    let policy_before = client.policy(&session).await.expect("policy");

    // A world a session uses is not deleted; one nobody uses is, and a
    // built-in one never.
    let in_use = client
        .send(Method::DELETE, "/api/worlds/wing", None, None)
        .await
        .expect("answer");
    assert_eq!(in_use.status, 409, "{}", in_use.body);
    assert_eq!(in_use.body["error"]["code"], "world_in_use");
    let builtin = client
        .send(Method::DELETE, "/api/worlds/t1", None, None)
        .await
        .expect("answer");
    assert_eq!(builtin.status, 409, "{}", builtin.body);
    assert_eq!(builtin.body["error"]["code"], "world_read_only");
    let unknown = client
        .send(Method::DELETE, "/api/worlds/attic", None, None)
        .await
        .expect("answer");
    assert_eq!(unknown.status, 404, "{}", unknown.body);
    let deleted = client
        .send(Method::DELETE, "/api/worlds/lab", None, None)
        .await
        .expect("answer");
    assert_eq!(deleted.status, 204, "{}", deleted.body);
    assert_eq!(
        world_names(&server).await,
        ["t1", "t2", "t3", "t4", "rooms", "wing"]
    );
    drop(server);

    // Restarted on the same database: the worlds are offered again and the
    // session goes on where it was.
    let server = TestServer::start(&db).await.expect("server restarts");
    let client = server.client();
    assert_eq!(
        world_names(&server).await,
        ["t1", "t2", "t3", "t4", "rooms", "wing"]
    );
    client
        .resumes_and_learns_on(&session, "wing", 2, &policy_before)
        .await
        .expect("the session goes on");
    drop(server);

    // The experiment runner finds an uploaded world by name in the database
    // and learns it.
    let out = tempfile::tempdir().expect("output folder");
    let db_arg = db.to_str().expect("utf-8 path");
    let run = run_experiment(
        &[
            "--world",
            "rooms",
            "--db",
            db_arg,
            "--mode",
            "rl-t-f",
            "--seeds",
            "2",
            "--max-episodes",
            "40",
        ],
        out.path(),
    )
    .expect("run the experiment");
    assert!(run.succeeded, "{}", run.transcript());
    let summary = read_summary(out.path()).expect("summary.json");
    let row = &summary["summary"][0];
    assert_eq!(row["world"], "rooms", "{summary}");
    assert_eq!(row["learned_fraction"], 1.0, "{}", run.transcript());
    let unknown = run_experiment(&["--world", "attic", "--db", db_arg], out.path())
        .expect("run the experiment");
    assert!(!unknown.succeeded);
    assert!(
        unknown.stderr.contains("attic") && unknown.stderr.contains("rooms"),
        "names the world and what was uploaded: {}",
        unknown.transcript()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn each_bad_upload_gets_its_own_400_and_stores_nothing() {
    let data = tempfile::tempdir().expect("data folder");
    let db = data.path().join("teachbot.db");
    let server = TestServer::start(&db).await.expect("server starts");
    let with = |change: &dyn Fn(&mut Value)| {
        let mut upload = rooms_upload(true);
        change(&mut upload);
        upload
    };
    let png = |bytes: Vec<u8>| json!(base64(&bytes));
    let cases: Vec<(&str, Value)> = vec![
        (
            "invalid_world_name",
            with(&|u| u["name"] = json!("Rooms 2")),
        ),
        (
            "invalid_world_name",
            with(&|u| u["name"] = json!("a".repeat(41))),
        ),
        ("world_name_taken", with(&|u| u["name"] = json!("t1"))),
        (
            "invalid_base64",
            with(&|u| u["floorplan_png_base64"] = json!("not base64!")),
        ),
        (
            "floorplan_not_png",
            with(&|u| u["floorplan_png_base64"] = png(b"GIF89a....".to_vec())),
        ),
        (
            "floorplan_not_png",
            with(&|u| {
                let mut cut = two_rooms_png(true);
                cut.truncate(cut.len() / 2);
                u["floorplan_png_base64"] = png(cut);
            }),
        ),
        (
            "floorplan_too_large",
            with(&|u| u["floorplan_png_base64"] = png(vec![0; (4 << 20) + 1])),
        ),
        (
            "floorplan_too_many_pixels",
            with(&|u| u["floorplan_png_base64"] = png(floorplan_png(4001, 8, &[(0, 0, 4001, 1)]))),
        ),
        (
            "floorplan_without_walls",
            with(&|u| u["floorplan_png_base64"] = png(floorplan_png(40, 20, &[]))),
        ),
        (
            "invalid_world_size",
            with(&|u| u["size_m"] = json!([0.5, 6.0])),
        ),
        (
            "invalid_world_size",
            with(&|u| u["size_m"] = json!([12.0, 151.0])),
        ),
        ("start_outside", with(&|u| u["start"]["x"] = json!(-6.5))),
        // Against the middle wall: the footprint touches it.
        (
            "start_in_wall",
            with(&|u| u["start"] = json!({"x": -0.2, "y": -2.0, "heading_deg": 0.0})),
        ),
        ("goal_outside", with(&|u| u["goal"]["y"] = json!(3.5))),
        (
            "goal_in_wall",
            with(&|u| u["goal"] = json!({"x": 0.0, "y": -2.5, "radius_m": 0.3})),
        ),
        (
            "invalid_coordinates",
            with(&|u| u["goal"]["radius_m"] = json!(0.0)),
        ),
        ("goal_unreachable", rooms_upload(false)),
        ("missing_field", with(&|u| u["goal"] = Value::Null)),
        (
            "mixed_world_sources",
            with(&|u| u["world_toml"] = json!(LAB_TOML)),
        ),
        (
            "invalid_world_file",
            json!({"world_toml": "walls = [[0, 0, 1"}),
        ),
        (
            "invalid_world_file",
            json!({"world_toml": "name = \"lab\"\n[floorplan]\nbitmap = \"/etc/passwd\"\nsize = [5.0, 5.0]\n[start]\npose = [0.0, 0.0, 0.0]\n[goal]\ncenter = [1.0, 1.0]\nradius = 0.5\n"}),
        ),
        (
            "invalid_world_name",
            json!({"world_toml": LAB_TOML.replace("name = \"lab\"", "")}),
        ),
        (
            "invalid_request",
            with(&|u| u["size_m"] = json!("twelve by six")),
        ),
        ("invalid_request", with(&|u| u["colour"] = json!("blue"))),
    ];
    for (code, body) in cases {
        let answer = post_world(&server, body).await;
        assert_eq!(answer.status, 400, "{code}: {}", answer.body);
        assert_eq!(answer.body["error"]["code"], code, "{}", answer.body);
        assert!(
            !answer.body["error"]["message"]
                .as_str()
                .unwrap_or_default()
                .is_empty(),
            "{}",
            answer.body
        );
    }
    // A body over the route's own limit is 413, before anything is decoded.
    let huge = with(&|u| u["floorplan_png_base64"] = json!("A".repeat(6 << 20)));
    let answer = post_world(&server, huge).await;
    assert_eq!(answer.status, 413, "{}", answer.body);

    assert_eq!(world_names(&server).await, ["t1", "t2", "t3", "t4"]);
    drop(server);
    let dump = database_dump(&db).await.expect("dump");
    assert!(
        !dump.iter().any(|line| line.contains("INSERT INTO worlds")),
        "nothing stored: {dump:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_preview_draws_walls_scans_at_the_start_and_says_what_stands_in_the_way() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let client = server.client();
    let floorplan = base64(&two_rooms_png(true));
    let preview = |body: Value| {
        let client = client.clone();
        async move {
            client
                .expect(Method::POST, "/api/worlds/preview", None, Some(body), 200)
                .await
                .expect("a preview")
        }
    };
    // The floorplan alone: its walls, nothing else.
    let walls_only =
        preview(json!({"floorplan_png_base64": floorplan, "size_m": [12.0, 6.0]})).await;
    assert!(
        walls_only["walls"].as_array().is_some_and(|w| w.len() >= 4),
        "{walls_only}"
    );
    assert!(walls_only["problem"].is_null() && walls_only["laser"].is_null());
    // A start: its scan, 180 beams, the nearest wall ahead at the doorway's
    // side or the far room's wall.
    let start = json!({"x": -3.0, "y": 0.0, "heading_deg": 0.0});
    let scanned =
        preview(json!({"floorplan_png_base64": floorplan, "size_m": [12.0, 6.0], "start": start}))
            .await;
    let ranges = scanned["laser"]["ranges_m"].as_array().expect("a scan");
    assert_eq!(ranges.len(), 180, "{scanned}");
    let ahead = ranges[90].as_f64().unwrap_or(0.0);
    assert!(
        (2.5..=8.0).contains(&ahead),
        "straight ahead through the doorway: {ahead}"
    );
    let right = ranges[0].as_f64().unwrap_or(0.0);
    assert!(
        (right - 3.0).abs() < 0.2,
        "the south wall 3 m to the right: {right}"
    );
    assert!(scanned["problem"].is_null(), "{scanned}");
    // Start and goal: the route, through the doorway.
    let goal = json!({"x": 3.0, "y": 0.0, "radius_m": 0.5});
    let routed = preview(json!({"floorplan_png_base64": floorplan, "size_m": [12.0, 6.0], "start": start, "goal": goal})).await;
    assert!(routed["problem"].is_null(), "{routed}");
    let length = routed["route_length_m"].as_f64().unwrap_or(0.0);
    assert!((5.9..8.0).contains(&length), "{routed}");
    assert!(routed["route"].as_array().is_some_and(|r| r.len() >= 2));
    // Closed wall: the problem is the one an upload would get.
    let closed = preview(json!({"floorplan_png_base64": base64(&two_rooms_png(false)), "size_m": [12.0, 6.0], "start": start, "goal": goal})).await;
    assert_eq!(closed["problem"]["code"], "goal_unreachable", "{closed}");
    assert!(closed["route"].is_null());
    let in_wall = preview(
        json!({"floorplan_png_base64": floorplan, "size_m": [12.0, 6.0],
        "start": {"x": -0.2, "y": -2.0, "heading_deg": 0.0}}),
    )
    .await;
    assert_eq!(in_wall["problem"]["code"], "start_in_wall", "{in_wall}");
    // A floorplan with nothing to draw is a 400.
    let answer = client
        .send(
            Method::POST,
            "/api/worlds/preview",
            None,
            Some(json!({"floorplan_png_base64": base64(b"not a png"), "size_m": [12.0, 6.0]})),
        )
        .await
        .expect("answer");
    assert_eq!(answer.status, 400, "{}", answer.body);
    assert_eq!(answer.body["error"]["code"], "floorplan_not_png");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_an_admin_key_only_its_holder_uploads_previews_or_deletes() {
    let server = TestServer::start_fresh(&["--admin-key", "k3y"])
        .await
        .expect("server starts");
    let http = reqwest::Client::new();
    let url = |path: &str| format!("{}{path}", server.client().base_url);
    for (method, path, body) in [
        (Method::POST, "/api/worlds", Some(rooms_upload(true))),
        (
            Method::POST,
            "/api/worlds/preview",
            Some(
                json!({"floorplan_png_base64": base64(&two_rooms_png(true)), "size_m": [12.0, 6.0]}),
            ),
        ),
        (Method::DELETE, "/api/worlds/rooms", None),
    ] {
        let mut request = http.request(method.clone(), url(path));
        if let Some(body) = &body {
            request = request.json(body);
        }
        let answer = request.send().await.expect("answer");
        assert_eq!(answer.status(), 401, "{method} {path} without the key");
    }
    let created = http
        .post(url("/api/worlds"))
        .header("x-admin-key", "k3y")
        .json(&rooms_upload(true))
        .send()
        .await
        .expect("answer");
    assert_eq!(created.status(), 201);
    let deleted = http
        .delete(url("/api/worlds/rooms"))
        .header("x-admin-key", "k3y")
        .send()
        .await
        .expect("answer");
    assert_eq!(deleted.status(), 204);
}

/// The README's first session uploads `docs/floorplans/wing.png` and opens
/// a session in it, in two curl lines; they are run here as a reader would
/// paste them, and the floorplan they upload is the one these tests draw.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_readmes_two_upload_lines_upload_a_world_and_open_a_session_in_it() {
    let root = workspace_root();
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    let lines: Vec<&str> = readme.lines().collect();
    let upload = lines
        .iter()
        .position(|line| line.starts_with("curl -s -X POST $S/api/worlds"))
        .expect("the README uploads a world");
    let session_line = lines[upload + 1];
    assert!(
        session_line.contains("\"world\": \"wing\""),
        "{session_line}"
    );
    let readme_png = std::fs::read(root.join("docs/floorplans/wing.png")).expect("the floorplan");
    let decoded = image::load_from_memory(&readme_png)
        .expect("a PNG")
        .to_luma8();
    let drawn = image::load_from_memory(&wing_png())
        .expect("a PNG")
        .to_luma8();
    assert_eq!(
        decoded, drawn,
        "docs/floorplans/wing.png is the wing these tests draw"
    );

    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let script = format!(
        "set -euo pipefail\nS={}\nJSON='content-type: application/json'\n{}\n{}\n",
        server.client().base_url,
        lines[upload],
        session_line
    );
    let output = std::process::Command::new("bash")
        .current_dir(&root)
        .args(["-c", &script])
        .output()
        .expect("run bash");
    let printed = String::from_utf8_lossy(&output.stdout).to_string();
    assert!(
        output.status.success(),
        "{printed}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let answers: Vec<Value> = printed
        .lines()
        .map(|line| serde_json::from_str(line).expect("jq prints JSON"))
        .collect();
    assert_eq!(answers.len(), 2, "{printed}");
    assert_eq!(answers[0]["name"], "wing", "{printed}");
    assert_eq!(answers[0]["origin"], "uploaded", "{printed}");
    assert_eq!(answers[1]["world"], "wing", "{printed}");
    assert!(answers[1]["id"].as_str().is_some_and(|id| !id.is_empty()));
}

/// A floor too long for the paper's limits (150 x 75 m of 10 m rooms, a
/// 170 m route that takes 1,364 steps to drive): its episodes get four
/// drives' worth, and an episode that asks for no limit gets that.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_world_too_long_for_the_papers_limits_gets_longer_episodes() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let client = server.client();
    let created = post_world(
        &server,
        json!({
            "name": "floor",
            "floorplan_png_base64": base64(&rooms_floor_png()),
            "size_m": [150.0, 75.0],
            "start": {"x": -70.0, "y": -35.0, "heading_deg": 0.0},
            "goal": {"x": 70.0, "y": 35.0, "radius_m": 0.6},
        }),
    )
    .await;
    assert_eq!(created.status, 201, "{}", created.body);
    let limits = &created.body["default_max_steps"];
    let learn = limits["learn"].as_i64().unwrap_or(0);
    assert!((5000..6000).contains(&learn), "{limits}");
    assert_eq!(limits["trace"], learn, "{limits}");
    let session = client
        .create_session(json!({"world": "floor", "language": "en"}))
        .await
        .expect("a session on the floor");
    let started = client
        .send(
            Method::POST,
            &format!("/api/sessions/{}/episodes", session.id),
            Some(&session.token),
            Some(json!({"mode": "learn", "speed": 0.0})),
        )
        .await
        .expect("learning starts");
    assert_eq!(started.status, 201, "{}", started.body);
    assert_eq!(started.body["max_steps"], learn, "{}", started.body);
    client.stop_episode(&session).await.expect("stop");
}
