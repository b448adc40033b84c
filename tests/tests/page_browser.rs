//! The teaching page in Debian's headless Chromium against the real server:
//! create a session, trace with the command buttons and see the robot move
//! on the canvas, learn a batch and see the charts and the episode list grow,
//! and speak a command through the mic button with an espeak-ng recording
//! as Chromium's fake microphone. No console errors along the way.

use std::time::Duration;

use serde_json::{json, Value};
use teachbot_e2e::browser::Browser;
use teachbot_e2e::server::TestServer;
use teachbot_e2e::speech::spoken_wav;

const WAIT: Duration = Duration::from_secs(60);

/// The canvas's pixels, as a data URL, to tell whether it changed.
const CANVAS_PIXELS: &str = "return document.getElementById(arguments[0]).toDataURL();";

async fn canvas(browser: &Browser, id: &str) -> String {
    browser
        .execute(CANVAS_PIXELS, json!([id]))
        .await
        .expect("canvas pixels")
        .as_str()
        .unwrap_or_default()
        .to_string()
}

/// Creates a session from the page's form in `language`.
async fn create_session_on_page(browser: &Browser, server: &TestServer, language: &str) {
    browser
        .open(&format!("{}/", server.base_url))
        .await
        .expect("open the page");
    browser
        .wait_until(
            "the world list",
            "return document.getElementById('world').options.length >= 4;",
            WAIT,
        )
        .await
        .expect("worlds load");
    browser
        .execute(
            "document.getElementById('world').value = 't1'; document.getElementById('language').value = arguments[0];",
            json!([language]),
        )
        .await
        .expect("choose");
    browser.click("#create").await.expect("create");
    browser
        .wait_until(
            "the teaching view",
            "return !document.getElementById('teach').hidden && document.getElementById('connection').textContent === 'connected';",
            WAIT,
        )
        .await
        .expect("the session opens and its socket connects");
}

/// Starts a trace from the page and commands forward with its button, until
/// the live view shows the robot going forward.
async fn start_trace_going_forward(browser: &Browser) {
    browser.click("#start-trace").await.expect("trace");
    browser
        .click("[data-action=forward]")
        .await
        .expect("forward");
    browser
        .wait_until(
            "a forward step",
            "return document.getElementById('robot-info').textContent.includes('forward');",
            WAIT,
        )
        .await
        .expect("the robot goes forward");
}

fn severe_console_entries(entries: &[Value]) -> Vec<&Value> {
    entries.iter().filter(|e| e["level"] == "SEVERE").collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_teacher_creates_a_session_traces_with_buttons_and_watches_learning() {
    let dir = tempfile::tempdir().expect("temp dir");
    let server = TestServer::start(&dir.path().join("teachbot.db"))
        .await
        .expect("server starts");
    let browser = Browser::start(None).await.expect("chromium starts");
    create_session_on_page(&browser, &server, "es").await;

    // The quick buttons carry the language's own words.
    let left_label = browser
        .execute(
            "return document.querySelector('[data-action=left]').textContent;",
            json!([]),
        )
        .await
        .expect("label");
    assert_eq!(left_label, "← izquierda", "{left_label}");

    let before = canvas(&browser, "world-canvas").await;
    start_trace_going_forward(&browser).await;
    browser.click("[data-action=left]").await.expect("left");
    let info = browser
        .wait_until(
            "a left step",
            "const t = document.getElementById('robot-info').textContent; return t.includes('left') ? t : '';",
            WAIT,
        )
        .await
        .expect("the robot turns left");
    assert!(
        info.as_str().is_some_and(|t| t.contains("episode 1")),
        "{info}"
    );
    assert!(
        canvas(&browser, "world-canvas").await != before,
        "the canvas shows the move"
    );
    let heard = browser
        .execute(
            "return document.getElementById('heard').textContent;",
            json!([]),
        )
        .await
        .expect("heard");
    assert!(
        heard.as_str().is_some_and(|t| t.contains("left")),
        "{heard}"
    );
    browser.click("#stop").await.expect("stop");
    browser
        .wait_until(
            "the trace in the episode list",
            "return document.querySelectorAll('#episode-table tbody tr').length >= 1;",
            WAIT,
        )
        .await
        .expect("the trace is listed");

    // A batch of three learning episodes at full speed grows the charts.
    let chart_before = canvas(&browser, "chart-steps").await;
    browser
        .execute(
            "document.getElementById('batch').value = '3'; document.getElementById('speed').value = '0';",
            json!([]),
        )
        .await
        .expect("batch settings");
    browser.click("#start-batch").await.expect("batch");
    browser
        .wait_until(
            "four episodes listed",
            "return document.querySelectorAll('#episode-table tbody tr').length >= 4 && document.getElementById('phase').textContent === 'idle';",
            Duration::from_secs(180),
        )
        .await
        .expect("the batch runs to its end");
    assert!(
        canvas(&browser, "chart-steps").await != chart_before,
        "the chart grew"
    );

    // Choosing an episode replays it on the canvas.
    let before_replay = canvas(&browser, "world-canvas").await;
    browser
        .click("#episode-table tbody tr:last-child")
        .await
        .expect("choose the trace");
    browser
        .wait_until(
            "the replay",
            "return document.getElementById('world-canvas').dataset.replay === '1';",
            WAIT,
        )
        .await
        .expect("the trace is replayed");
    assert!(
        canvas(&browser, "world-canvas").await != before_replay,
        "the replay is drawn"
    );

    // Reopening the link resumes the session.
    let link = browser
        .execute("return location.href;", json!([]))
        .await
        .expect("link");
    browser
        .open(link.as_str().expect("href"))
        .await
        .expect("reopen");
    browser
        .execute("location.reload();", json!([]))
        .await
        .expect("reload");
    browser
        .wait_until(
            "the resumed session",
            "return document.querySelectorAll('#episode-table tbody tr').length >= 4;",
            WAIT,
        )
        .await
        .expect("resumed with its episodes");

    let console = browser.console().await.expect("console");
    let severe = severe_console_entries(&console);
    assert!(severe.is_empty(), "console errors: {severe:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_mic_button_hears_a_spoken_command_and_the_robot_does_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let server = TestServer::start(&dir.path().join("teachbot.db"))
        .await
        .expect("server starts");
    // Chromium loops the file as its microphone: "turn left" and a pause.
    let wav = dir.path().join("turn-left.wav");
    std::fs::write(
        &wav,
        spoken_wav("en", "turn left", 48_000, 1).expect("speech"),
    )
    .expect("wav");
    let browser = Browser::start(Some(&wav)).await.expect("chromium starts");
    create_session_on_page(&browser, &server, "en").await;
    start_trace_going_forward(&browser).await;
    // "Keep listening", then the mic button: the stream stays open and the
    // engine's endpointing ends each utterance.
    browser.click("#mic-toggle").await.expect("toggle");
    browser.click("#mic").await.expect("mic on");
    browser
        .wait_until(
            "the spoken command carried out",
            "return document.getElementById('robot-info').textContent.includes('left') && document.getElementById('heard').textContent.includes('left');",
            WAIT,
        )
        .await
        .expect("the robot turns left on the spoken command");
    let level = browser
        .execute("return document.getElementById('level').value;", json!([]))
        .await
        .expect("level");
    assert!(
        level.as_f64().is_some_and(|l| l > 0.0),
        "the meter moved: {level}"
    );
    browser.click("#mic").await.expect("mic off");
    let console = browser.console().await.expect("console");
    let severe = severe_console_entries(&console);
    assert!(severe.is_empty(), "console errors: {severe:?}");
}
