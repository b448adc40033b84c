//! The server against its own OpenAPI document. schemathesis (PyPI, which
//! `scripts/setup.sh test` installs into the cache) reads the document a
//! real server serves, generates requests from it, valid and invalid, and
//! holds every answer to it with all of its checks: statuses, schemas,
//! content types, headers, that invalid data is refused and valid data is
//! taken, that authentication is not ignored. Its stateful phase follows the
//! document's links from `POST /api/sessions` into the sessions it makes.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::Context;
use serde_json::{json, Value};
use teachbot_e2e::server::TestServer;
use teachbot_e2e::workspace_root;

/// The schemathesis version `scripts/setup.sh` installs into the cache.
const SCHEMATHESIS_VERSION: &str = "4.32.5";

/// Requests per operation and phase: enough for the coverage phase's
/// boundaries and a spread of fuzzed bodies, in about a minute.
const MAX_EXAMPLES: &str = "40";

fn schemathesis_path() -> PathBuf {
    let cache = std::env::var_os("TEACHBOT_CACHE")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|home| Path::new(&home).join(".cache/teachbot")))
        .unwrap_or_default();
    cache.join(format!("schemathesis-{SCHEMATHESIS_VERSION}/bin/st"))
}

/// The two WebSocket routes are documented as what they are, an HTTP
/// upgrade; schemathesis speaks plain HTTP, so a request it counts as valid
/// gets the documented 400 `not_a_websocket` once the token and session have
/// been checked. Only for them is 400 an acceptable answer to valid data.
const WEBSOCKET_ROUTES: &str = r#"
[[operations]]
include-path-regex = "/(ws|listen)$"
checks.positive_data_acceptance.expected-statuses = ["101", "400", "401", "403", "404", "409", "503"]
"#;

/// A world upload or preview whose body fits the schema is still refused
/// when its PNG does not decode, its start stands in a wall or its goal
/// cannot be reached: JSON Schema cannot say what a floorplan must hold, so
/// for these two routes a 400 is an acceptable answer to valid data (each
/// refusal is tested for its own code in `service_world_upload`). Deleting
/// a world schemathesis names at random finds none (404), or a read-only
/// one (409). (An operation's filter is its path alone: a method filter
/// here would select every POST of the API.)
const WORLD_ROUTES: &str = r#"
[[operations]]
include-path-regex = "^/api/worlds(/.*)?$"
checks.positive_data_acceptance.expected-statuses = ["200", "201", "204", "400", "401", "403", "404", "409"]
"#;

/// The stateful phase follows the document's own links only: a link that
/// schemathesis infers by itself carries a session's id without its token.
const DOCUMENT_LINKS_ONLY: &str = r#"
[phases.stateful]
inference.algorithms = []
"#;

/// Runs `st run` against `server` with `config` and `phases`, in `dir`,
/// with `token` for requests to no session schemathesis made (the hooks'
/// `SessionToken`); returns whether it passed, what it printed and the
/// requests of its HAR report.
fn run_schemathesis(
    server: &TestServer,
    dir: &Path,
    config: &str,
    phases: &str,
    token: &str,
) -> anyhow::Result<(bool, String, Vec<Value>)> {
    let config_path = dir.join(format!("schemathesis-{phases}.toml"));
    std::fs::write(&config_path, config)?;
    let har_path = dir.join(format!("{phases}.har"));
    let output = Command::new(schemathesis_path())
        .current_dir(dir)
        .env(
            "SCHEMATHESIS_HOOKS",
            workspace_root().join("tests/schemathesis/hooks.py"),
        )
        .env("TEACHBOT_TOKEN", token)
        .args(["--config-file"])
        .arg(&config_path)
        .args([
            "run",
            &format!("{}/api/openapi.json", server.base_url),
            "--checks",
            "all",
            "--phases",
            phases,
            "--max-examples",
            MAX_EXAMPLES,
            "--seed",
            "1",
            // One worker: with two, CPython 3.11's parser has been seen to
            // fail inside schemathesis ("AST constructor recursion depth
            // mismatch"), an error of the tool, not of the server.
            "--workers",
            "1",
            "--generation-database",
            "none",
            // Tokens come from the hooks' auth provider, never made up, so
            // a token in a request is a real one.
            "--generation-with-security-parameters",
            "false",
            "--no-color",
            "--report",
            "har",
            "--report-har-path",
        ])
        .arg(&har_path)
        .output()
        .with_context(|| {
            format!(
                "start {} (scripts/setup.sh test installs it)",
                schemathesis_path().display()
            )
        })?;
    let printed = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    let har: Value = serde_json::from_slice(
        &std::fs::read(&har_path).with_context(|| format!("no HAR report:\n{printed}"))?,
    )?;
    let entries = har["log"]["entries"]
        .as_array()
        .cloned()
        .context("HAR without entries")?;
    Ok((output.status.success(), printed, entries))
}

/// The route template a request's URL matches, its method and status.
fn answered(entry: &Value) -> (String, String, u64) {
    let method = entry["request"]["method"]
        .as_str()
        .unwrap_or("")
        .to_string();
    let url = entry["request"]["url"].as_str().unwrap_or("");
    let path = url
        .split_once("://")
        .and_then(|(_, rest)| rest.find('/').map(|slash| &rest[slash..]))
        .unwrap_or("")
        .split('?')
        .next()
        .unwrap_or("")
        .to_string();
    let segments: Vec<&str> = path.split('/').collect();
    let template = match segments.as_slice() {
        ["", "api", "sessions", _] => "/api/sessions/{id}".to_string(),
        ["", "api", "sessions", _, "episodes", "current", "stop"] => {
            "/api/sessions/{id}/episodes/current/stop".to_string()
        }
        ["", "api", "sessions", _, "episodes", _, "steps"] => {
            "/api/sessions/{id}/episodes/{n}/steps".to_string()
        }
        ["", "api", "sessions", _, "states", _] => "/api/sessions/{id}/states/{state}".to_string(),
        ["", "api", "sessions", _, route] => format!("/api/sessions/{{id}}/{route}"),
        ["", "api", "vocabularies", _] => "/api/vocabularies/{language}".to_string(),
        ["", "api", "worlds", name] if *name != "preview" => "/api/worlds/{name}".to_string(),
        _ => path,
    };
    let status = entry["response"]["status"].as_u64().unwrap_or(0);
    (template, method, status)
}

#[tokio::test(flavor = "multi_thread")]
async fn schemathesis_with_all_its_checks_finds_nothing_the_document_does_not_say(
) -> anyhow::Result<()> {
    let server = TestServer::start_fresh(&[]).await?;
    let dir = tempfile::tempdir()?;
    // A session in English, which has voice here, so `/audio` and `/listen`
    // are reached past their 409; the phases that test one operation at a
    // time use it (the stateful phase makes its own).
    let session = server
        .client()
        .create_session(json!({"world": "t1", "language": "en"}))
        .await?;
    let pinned = format!(
        "{WEBSOCKET_ROUTES}{WORLD_ROUTES}
[parameters]
\"path.id\" = \"{id}\"
",
        id = session.id,
    );
    let (passed, printed, entries) = run_schemathesis(
        &server,
        dir.path(),
        &pinned,
        "examples,coverage,fuzzing",
        &session.token,
    )?;
    assert!(passed, "schemathesis found failures:\n{printed}");
    let (stateful_passed, stateful_printed, stateful_entries) = run_schemathesis(
        &server,
        dir.path(),
        &format!("{WEBSOCKET_ROUTES}{WORLD_ROUTES}{DOCUMENT_LINKS_ONLY}"),
        "stateful",
        &session.token,
    )?;
    assert!(
        stateful_passed,
        "schemathesis's stateful phase found failures:\n{stateful_printed}"
    );
    assert!(
        server.panic_lines().is_empty(),
        "{:?}",
        server.panic_lines()
    );

    // It reached the routes, not only their 401s: every operation of the
    // document got an answer past authentication in the first run.
    let document = server
        .client()
        .send(reqwest::Method::GET, "/api/openapi.json", None, None)
        .await?
        .body;
    let reached: Vec<(String, String, u64)> = entries.iter().map(answered).collect();
    for (path, item) in document["paths"].as_object().context("paths")? {
        for method in item.as_object().context("a path item")?.keys() {
            let method = method.to_uppercase();
            let past_auth = reached.iter().any(|(template, sent, status)| {
                template == path && *sent == method && ![401, 0].contains(status)
            });
            assert!(
                past_auth,
                "{method} {path} was never answered past its token"
            );
        }
    }
    // The WAV serializer's files reached the decoder, good and broken.
    let audio_statuses: Vec<u64> = reached
        .iter()
        .filter(|(template, _, _)| template == "/api/sessions/{id}/audio")
        .map(|(_, _, status)| *status)
        .collect();
    assert!(
        audio_statuses.contains(&200),
        "no WAV was heard: {audio_statuses:?}"
    );
    assert!(
        audio_statuses.contains(&400),
        "no WAV was refused: {audio_statuses:?}"
    );
    // The stateful phase followed the links from a session it made into
    // that session's routes.
    let stateful: Vec<(String, String, u64)> = stateful_entries.iter().map(answered).collect();
    let made = stateful
        .iter()
        .filter(|(template, method, status)| {
            template == "/api/sessions" && method == "POST" && *status == 201
        })
        .count();
    let followed = stateful
        .iter()
        .filter(|(template, _, status)| {
            template.starts_with("/api/sessions/{id}") && (200..300).contains(status)
        })
        .count();
    assert!(
        made > 0 && followed > 0,
        "stateful phase: {made} sessions made, {followed} of their routes answered 2xx"
    );
    Ok(())
}
