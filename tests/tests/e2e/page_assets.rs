//! The teaching page's files and the vocabulary it builds its buttons from,
//! served by the real server. (The page itself is driven in a browser by the
//! page issue's browser tests.)

use teachbot_e2e::server::TestServer;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_its_script_worklet_and_style_are_served_with_their_types() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let http = reqwest::Client::new();
    for (path, content_type, needle) in [
        ("/", "text/html", "id=\"mic\""),
        ("/app.js", "text/javascript", "/listen?token="),
        (
            "/mic-worklet.js",
            "text/javascript",
            "registerProcessor('mic-downsampler'",
        ),
        ("/style.css", "text/css", ".mic"),
    ] {
        let response = http
            .get(format!("{}{path}", server.base_url))
            .send()
            .await
            .expect("answer");
        assert_eq!(response.status(), 200, "{path}");
        let header = response.headers()["content-type"]
            .to_str()
            .expect("ascii")
            .to_string();
        assert!(header.starts_with(content_type), "{path}: {header}");
        let body = response.text().await.expect("body");
        assert!(body.contains(needle), "{path} lacks {needle:?}");
    }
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
