//! The teaching page's files and the vocabulary it builds its buttons from,
//! served by the real server. (The page itself is driven in a browser by the
//! page issue's browser tests.)

use serde_json::json;
use teachbot_e2e::server::TestServer;

/// The `from './x.js'` and `import('./x.js')` targets of a module's text,
/// as absolute paths under `base` (the module's folder).
fn imported_modules(text: &str, base: &str) -> Vec<String> {
    let mut found = Vec::new();
    for quote in ['\'', '"'] {
        for piece in text.split(&format!("from {quote}")).skip(1) {
            if let Some(target) = piece.split(quote).next() {
                let target = target.strip_prefix("./").unwrap_or(target);
                found.push(format!("{base}{target}"));
            }
        }
    }
    found
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_and_every_module_it_imports_are_served_with_their_types() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let http = reqwest::Client::new();
    let fetch = |path: String| {
        let http = http.clone();
        let url = format!("{}{path}", server.base_url);
        async move {
            let response = http.get(url).send().await.expect("answer");
            assert_eq!(response.status(), 200, "{path}");
            let header = response.headers()["content-type"]
                .to_str()
                .expect("ascii")
                .to_string();
            (header, response.text().await.expect("body"))
        }
    };
    for (path, content_type, needle) in [
        ("/", "text/html", "id=\"mic\""),
        (
            "/mic-worklet.js",
            "text/javascript",
            "registerProcessor('mic-downsampler'",
        ),
        ("/style.css", "text/css", ".mic"),
    ] {
        let (header, body) = fetch(path.to_string()).await;
        assert!(header.starts_with(content_type), "{path}: {header}");
        assert!(body.contains(needle), "{path} lacks {needle:?}");
    }
    // From the page's script, every module it imports, and theirs: a module
    // missing from the server's table of page files would be a 404 here.
    let mut pending = vec!["/app.js".to_string()];
    let mut served = Vec::new();
    while let Some(path) = pending.pop() {
        if served.contains(&path) {
            continue;
        }
        let (header, body) = fetch(path.clone()).await;
        assert!(header.starts_with("text/javascript"), "{path}: {header}");
        let base = &path[..=path.rfind('/').expect("a slash")];
        pending.extend(imported_modules(&body, base));
        served.push(path);
    }
    for module in [
        "/modules/api.js",
        "/modules/socket.js",
        "/modules/canvas.js",
        "/modules/charts.js",
        "/modules/mic.js",
        "/modules/controls.js",
        "/modules/first-view.js",
        "/modules/new-world.js",
        "/modules/placing.js",
        "/modules/latest-only.js",
    ] {
        assert!(
            served.iter().any(|path| path == module),
            "{module} is not imported: {served:?}"
        );
    }
    let (_, mic) = fetch("/modules/mic.js".into()).await;
    assert!(
        mic.contains("/listen?token="),
        "the microphone streams to /listen"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_server_says_its_languages_with_their_voice_its_robot_and_its_limits() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let client = server.client();
    let answer = client
        .expect(reqwest::Method::GET, "/api/server", None, None, 200)
        .await
        .expect("the server's description");
    let languages = answer["languages"].as_array().expect("languages");
    let codes: Vec<&str> = languages
        .iter()
        .filter_map(|l| l["code"].as_str())
        .collect();
    assert_eq!(codes, ["en", "es", "ko"], "{answer}");
    for language in languages {
        let code = language["code"].as_str().expect("code");
        assert!(
            language["name"].as_str().is_some_and(|n| !n.is_empty()),
            "{language}"
        );
        // The same voice a session in that language reports.
        let session = client
            .create_session(json!({"world": "t1", "language": code}))
            .await
            .expect("session");
        let status = client.status(&session).await.expect("status");
        assert_eq!(
            language["voice"], status["voice"],
            "{code}: {language} vs {status}"
        );
    }
    assert_eq!(answer["robot"]["laser_beams"], 180, "{answer}");
    assert_eq!(
        answer["robot"]["laser_field_of_view_deg"], 180.0,
        "{answer}"
    );
    assert!(
        answer["robot"]["length_m"]
            .as_f64()
            .is_some_and(|l| (l - 0.44).abs() < 1e-6),
        "{answer}"
    );
    assert!(
        answer["robot"]["width_m"]
            .as_f64()
            .is_some_and(|w| (w - 0.38).abs() < 1e-6),
        "{answer}"
    );
    assert_eq!(answer["limits"]["max_episode_steps"], 100_000, "{answer}");
    assert_eq!(answer["admin_key_required"], false, "{answer}");

    // An episode started without a step limit gets the mode's default.
    let session = client.create_english_session().await.expect("session");
    let path = format!("/api/sessions/{}/episodes", session.id);
    let trace = client
        .expect(
            reqwest::Method::POST,
            &path,
            Some(&session.token),
            Some(json!({"mode": "trace"})),
            201,
        )
        .await
        .expect("a trace without max_steps");
    assert_eq!(
        trace["max_steps"], answer["limits"]["default_max_steps"]["trace"],
        "{trace}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_state_is_served_with_its_q_values_as_the_policy_has_it() {
    let (_server, client, session) = TestServer::start_fresh_with_english_session(&[])
        .await
        .expect("server and session");
    client
        .start_episode(&session, "learn", 0.0, 300)
        .await
        .expect("learning starts");
    client
        .wait_until_idle(&session, std::time::Duration::from_secs(60))
        .await
        .expect("the episode ends");
    let policy = client.policy(&session).await.expect("policy");
    let states = policy["states"].as_array().expect("states");
    assert!(!states.is_empty(), "learning made states");
    for state in states {
        let id = state["id"].as_i64().expect("id");
        let one = client
            .expect(
                reqwest::Method::GET,
                &format!("/api/sessions/{}/states/{id}", session.id),
                Some(&session.token),
                None,
                200,
            )
            .await
            .expect("one state");
        assert_eq!(&one, state, "state {id}");
    }
    let past = states.len();
    for (state, status, code) in [
        (past.to_string(), 404, "not_found"),
        ("-1".to_string(), 400, "invalid_state_id"),
        ("first".to_string(), 400, "invalid_state_id"),
    ] {
        let response = client
            .send(
                reqwest::Method::GET,
                &format!("/api/sessions/{}/states/{state}", session.id),
                Some(&session.token),
                None,
            )
            .await
            .expect("answer");
        assert_eq!(response.status, status, "{state}: {:?}", response.body);
        assert_eq!(response.body["error"]["code"], code, "{state}");
    }
    let stranger = client
        .send(
            reqwest::Method::GET,
            &format!("/api/sessions/{}/states/0", session.id),
            Some("not-the-token"),
            None,
        )
        .await
        .expect("answer");
    assert_eq!(stranger.status, 401, "{:?}", stranger.body);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vocabulary_lists_every_meaning_with_its_phrases_and_rewards() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let client = server.client();
    for language in ["es", "en", "ko"] {
        let response = client
            .send(
                reqwest::Method::GET,
                &format!("/api/vocabularies/{language}"),
                None,
                None,
            )
            .await
            .expect("answer");
        assert_eq!(response.status, 200, "{:?}", response.body);
        assert_eq!(response.body["language"], language);
        let entries = response.body["entries"].as_array().expect("entries");
        let meanings: Vec<&str> = entries
            .iter()
            .map(|e| e["meaning"].as_str().expect("meaning"))
            .collect();
        for meaning in [
            "forward",
            "backward",
            "left",
            "right",
            "stop",
            "excellent",
            "good",
            "bad",
            "terrible",
            "goal",
            "forget",
        ] {
            assert!(meanings.contains(&meaning), "{language} lacks {meaning}");
        }
        for entry in entries {
            assert!(!entry["phrases"].as_array().expect("phrases").is_empty());
            let is_qualifier = ["excellent", "good", "bad", "terrible", "goal"]
                .contains(&entry["meaning"].as_str().unwrap_or_default());
            assert_eq!(entry["reward"].is_number(), is_qualifier, "{entry}");
        }
    }
    let good = client
        .send(reqwest::Method::GET, "/api/vocabularies/es", None, None)
        .await
        .expect("answer");
    let good_entry = good.body["entries"]
        .as_array()
        .and_then(|entries| entries.iter().find(|e| e["meaning"] == "good").cloned())
        .expect("good");
    assert_eq!(good_entry["reward"], 10.0);
    let unknown = client
        .send(reqwest::Method::GET, "/api/vocabularies/xx", None, None)
        .await
        .expect("answer");
    assert_eq!(unknown.status, 404);
    assert_eq!(unknown.body["error"]["code"], "not_found");
}
