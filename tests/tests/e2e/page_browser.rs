//! The teaching page in Debian's headless Chromium and Firefox ESR against
//! the real server: create a session, trace with the command buttons and see
//! the robot move on the canvas, learn a batch and see the charts and the
//! episode list grow, at desktop and tablet widths; speak a command through
//! the mic button (held, and "keep listening") with an espeak-ng recording as
//! Chromium's fake microphone; lose the server and get it back. No console
//! errors and no page-error banner along the way.

use std::time::Duration;

use serde_json::{json, Value};
use teachbot_e2e::browser::{Browser, BrowserKind, BrowserOptions};
use teachbot_e2e::listen::first_uncertain_result;
use teachbot_e2e::server::{TestServer, TestSession};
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

/// Creates a t1 session from the page's form in `language`.
async fn create_session_on_page(browser: &Browser, server: &TestServer, language: &str) {
    browser
        .create_session_on_page(&server.base_url, "t1", language, WAIT)
        .await
        .expect("the session opens and its socket connects");
}

/// Waits until the live view's robot line names `action` (what the robot is
/// doing) and returns the line; `what` says what failed otherwise.
async fn robot_line_with(browser: &Browser, action: &str, what: &str) -> String {
    let script = format!(
        "const t = document.getElementById('robot-info').textContent; return t.includes('{action}') ? t : '';"
    );
    browser
        .wait_until(&format!("a {action} step"), &script, WAIT)
        .await
        .unwrap_or_else(|error| panic!("{what}: {error}"))
        .as_str()
        .unwrap_or_default()
        .to_string()
}

/// Starts a trace from the page and commands forward with its button, until
/// the live view shows the robot going forward.
async fn start_trace_going_forward(browser: &Browser) {
    browser.click("#start-trace").await.expect("trace");
    browser
        .click("[data-action=forward]")
        .await
        .expect("forward");
    robot_line_with(browser, "forward", "the robot goes forward").await;
}

/// The text of the page's element at CSS `selector`.
async fn text_content(browser: &Browser, selector: &str) -> Value {
    browser
        .execute(
            "return document.querySelector(arguments[0]).textContent;",
            json!([selector]),
        )
        .await
        .unwrap_or_else(|error| panic!("the text of {selector}: {error}"))
}

/// Stops the running trace with the page's button and waits until the
/// episode list shows it.
async fn stop_and_see_the_trace_listed(browser: &Browser) {
    browser.click("#stop").await.expect("stop");
    browser
        .wait_until(
            "the trace in the episode list",
            "return document.querySelectorAll('#episode-table tbody tr').length >= 1;",
            WAIT,
        )
        .await
        .expect("the trace is listed");
}

/// Fails if the page shows its error banner.
async fn assert_no_error_banner(browser: &Browser) {
    let banner = text_content(browser, "#page-errors").await;
    assert_eq!(banner, "", "the page reported errors");
}

/// Fails if the browser logged an error (Chromium's console) or the page
/// showed its error banner (every browser).
async fn assert_no_page_errors(browser: &Browser) {
    assert_no_page_errors_but_refused_connections(browser, false).await;
}

/// `assert_no_page_errors`, where `while_the_server_was_down` lets pass the
/// browser's own log lines of refused connections.
async fn assert_no_page_errors_but_refused_connections(
    browser: &Browser,
    while_the_server_was_down: bool,
) {
    let console = browser.console().await.expect("console");
    let severe: Vec<&Value> = console
        .iter()
        .filter(|e| e["level"] == "SEVERE")
        .filter(|e| {
            !(while_the_server_was_down
                && e["message"]
                    .as_str()
                    .is_some_and(|m| m.contains("ERR_CONNECTION_REFUSED")))
        })
        .collect();
    assert!(severe.is_empty(), "console errors: {severe:?}");
    assert_no_error_banner(browser).await;
}

/// The whole teaching flow with buttons in one browser.
async fn teach_with_buttons_and_watch_learning(kind: BrowserKind) {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let browser = Browser::start_with(BrowserOptions::desktop(kind))
        .await
        .expect("the browser starts");
    create_session_on_page(&browser, &server, "es").await;

    // The quick buttons carry the language's own words.
    let left_label = text_content(&browser, "[data-action=left]").await;
    assert_eq!(left_label, "← izquierda", "{left_label}");

    let before = canvas(&browser, "world-canvas").await;
    start_trace_going_forward(&browser).await;
    browser.click("[data-action=left]").await.expect("left");
    let info = robot_line_with(&browser, "left", "the robot turns left").await;
    assert!(info.contains("episode 1"), "{info}");
    assert!(
        canvas(&browser, "world-canvas").await != before,
        "the canvas shows the move"
    );
    // The keyboard shortcut for right.
    browser.press_key("\u{E014}").await.expect("right arrow");
    robot_line_with(&browser, "right", "the right arrow turns the robot right").await;
    let heard = text_content(&browser, "#heard").await;
    assert!(
        heard.as_str().is_some_and(|t| t.contains("left")),
        "{heard}"
    );
    // F (the "forget that" button's shortcut) takes the command back: the
    // heard list says so, and the trace waits for the next command.
    let forget_label = text_content(&browser, "#forget").await;
    assert_eq!(forget_label, "↶ olvida eso", "{forget_label}");
    browser.press_key("f").await.expect("F");
    browser
        .wait_until(
            "the forget in the heard list",
            "return [...document.querySelectorAll('#heard li.forget')].some((li) => li.textContent.includes('olvida eso') && !li.textContent.includes('nothing'));",
            WAIT,
        )
        .await
        .expect("the page shows the forget");
    browser
        .wait_until(
            "the robot waiting",
            "const t = document.getElementById('robot-info').textContent; return t !== '' && !['forward', 'backward', 'left', 'right'].some((a) => t.includes(a));",
            WAIT,
        )
        .await
        .expect("the forgotten command no longer drives the robot");
    stop_and_see_the_trace_listed(&browser).await;

    // A batch of three learning episodes at full speed grows the charts.
    let chart_before = canvas(&browser, "chart-steps").await;
    let duration_before = canvas(&browser, "chart-duration").await;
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
    assert!(
        canvas(&browser, "chart-duration").await != duration_before,
        "the duration chart (Figure 3) grew"
    );

    // Choosing an episode replays it on the canvas.
    let before_replay = canvas(&browser, "world-canvas").await;
    browser
        .click("#episode-table tbody tr:nth-last-child(2) td")
        .await
        .expect("choose the first learning episode");
    browser
        .wait_until(
            "the replay",
            "return document.getElementById('world-canvas').dataset.replay === '2';",
            WAIT,
        )
        .await
        .expect("the episode is replayed");
    assert!(
        canvas(&browser, "world-canvas").await != before_replay,
        "the replay is drawn"
    );

    // Reopening the link resumes the session. The query makes it a full new
    // page load (the same address with only its hash would not reload), and
    // WebDriver's navigation waits for that load; the marker proves the old
    // page is gone.
    let link = browser
        .execute("window.oldPage = true; return location.href;", json!([]))
        .await
        .expect("link");
    let reopened = link
        .as_str()
        .expect("href")
        .replacen("/#", "/?reopened#", 1);
    browser.open(&reopened).await.expect("reopen");
    browser
        .wait_until(
            "the resumed session",
            "return window.oldPage === undefined && document.querySelectorAll('#episode-table tbody tr').length >= 4;",
            WAIT,
        )
        .await
        .expect("resumed with its episodes");
    assert_no_page_errors(&browser).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_teacher_creates_a_session_traces_with_buttons_and_watches_learning_in_chromium() {
    teach_with_buttons_and_watch_learning(BrowserKind::Chromium).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_teacher_creates_a_session_traces_with_buttons_and_watches_learning_in_firefox() {
    teach_with_buttons_and_watch_learning(BrowserKind::Firefox).await;
}

/// Fails if anything of the page sticks out of the window sideways, or the
/// given elements are not on the screen's width.
async fn assert_fits_width(browser: &Browser, selectors: &[&str]) {
    let overflow = browser
        .execute(
            "return document.documentElement.scrollWidth - document.documentElement.clientWidth;",
            json!([]),
        )
        .await
        .expect("scroll width");
    assert_eq!(overflow, 0, "the page scrolls sideways by {overflow} px");
    for selector in selectors {
        let fits = browser
            .execute(
                "const r = document.querySelector(arguments[0]).getBoundingClientRect(); return r.width > 0 && r.left >= 0 && r.right <= window.innerWidth;",
                json!([selector]),
            )
            .await
            .expect("bounds");
        assert_eq!(fits, true, "{selector} is not within the window's width");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_fits_a_tablet_upright_and_sideways() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    // An iPad's 768 x 1024 CSS pixels, upright.
    let browser = Browser::start_with(BrowserOptions {
        window: (768, 1024),
        ..BrowserOptions::desktop(BrowserKind::Chromium)
    })
    .await
    .expect("chromium starts");
    browser
        .open(&format!("{}/", server.base_url))
        .await
        .expect("open");
    browser
        .wait_until(
            "the world list",
            "return document.getElementById('world').options.length >= 4;",
            WAIT,
        )
        .await
        .expect("worlds load");
    assert_fits_width(&browser, &["#create-form", "#create"]).await;
    create_session_on_page(&browser, &server, "ko").await;
    let teaching_view = [
        "#world-canvas",
        "#mic",
        "#command-buttons",
        "#qualifier-buttons",
        "#say-text",
        "#chart-steps",
        "#episode-table",
    ];
    assert_fits_width(&browser, &teaching_view).await;
    // Upright, the charts go below the world, not beside it.
    let stacked = browser
        .execute(
            "return document.getElementById('chart-steps').getBoundingClientRect().top > document.getElementById('world-canvas').getBoundingClientRect().bottom;",
            json!([]),
        )
        .await
        .expect("layout");
    assert_eq!(stacked, true, "the charts sit below the world when upright");
    // The Korean buttons carry Korean words.
    let left_label = text_content(&browser, "[data-action=left]").await;
    assert!(
        left_label
            .as_str()
            .is_some_and(|t| t.chars().any(|c| ('\u{ac00}'..='\u{d7a3}').contains(&c))),
        "{left_label}"
    );
    start_trace_going_forward(&browser).await;

    // Sideways: 1024 x 768.
    browser
        .set_viewport(1024, 768)
        .await
        .expect("turn the tablet");
    assert_fits_width(&browser, &teaching_view).await;
    browser.click("[data-action=right]").await.expect("right");
    robot_line_with(&browser, "right", "the robot turns right").await;
    browser.click("#stop").await.expect("stop");
    assert_no_page_errors(&browser).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_says_when_the_server_is_gone_and_reconnects_when_it_is_back() {
    let dir = tempfile::tempdir().expect("temp dir");
    let db = dir.path().join("teachbot.db");
    let mut server = TestServer::start(&db).await.expect("server starts");
    let addr = server.addr().to_string();
    let browser = Browser::start(None).await.expect("chromium starts");
    create_session_on_page(&browser, &server, "en").await;

    server.kill_9().expect("kill the server");
    browser
        .wait_until(
            "the dropped socket",
            "return document.getElementById('connection').textContent === 'disconnected: reconnecting';",
            WAIT,
        )
        .await
        .expect("the page says the socket dropped");
    browser.click("#start-trace").await.expect("trace");
    browser
        .wait_until(
            "the unreachable server",
            "return document.getElementById('connection').textContent === 'server unreachable' && document.getElementById('heard').textContent.includes('unreachable');",
            WAIT,
        )
        .await
        .expect("the page says the server is unreachable");

    // The server comes back on the same address with the same database: the
    // page reconnects by itself (its backoff tops out at 8 s) and teaching goes on.
    let _server = TestServer::start_at(&db, &addr)
        .await
        .expect("server restarts");
    browser
        .wait_until(
            "the reconnected socket",
            "return document.getElementById('connection').textContent === 'connected';",
            WAIT,
        )
        .await
        .expect("the page reconnects");
    start_trace_going_forward(&browser).await;
    stop_and_see_the_trace_listed(&browser).await;
    // A lost connection is a message, not a page error.
    assert_no_page_errors_but_refused_connections(&browser, true).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_mic_button_hears_a_spoken_command_and_the_robot_does_it() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    // Chromium loops the file as its microphone: "turn left" and a pause.
    let dir = tempfile::tempdir().expect("temp dir");
    let wav = dir.path().join("turn-left.wav");
    std::fs::write(
        &wav,
        spoken_wav("en", "turn left", 48_000, 1).expect("speech"),
    )
    .expect("wav");
    let browser = Browser::start(Some(&wav)).await.expect("chromium starts");
    create_session_on_page(&browser, &server, "en").await;
    start_trace_going_forward(&browser).await;
    // Push-to-talk: hold the mic button with the mouse through one loop of
    // the recording, release, and the utterance ends.
    browser
        .press_and_hold("#mic", Duration::from_millis(3500))
        .await
        .expect("hold the mic button");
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
    let mic_label = text_content(&browser, "#mic-label").await;
    assert_eq!(
        mic_label, "hold to talk",
        "released, the mic stops listening"
    );

    // The held stream looped the recording more than once: until the
    // release's last result is back, a second "turn left" may still come and
    // undo the forward below.
    browser
        .wait_until(
            "the released utterance's last result",
            "return document.getElementById('mic').dataset.finishing === undefined;",
            WAIT,
        )
        .await
        .expect("the release's reset is answered");

    // "Keep listening": the stream stays open and the engine's endpointing
    // ends each utterance. Forward first, so a new "left" shows.
    browser
        .click("[data-action=forward]")
        .await
        .expect("forward");
    robot_line_with(&browser, "forward", "the robot goes forward").await;
    browser.click("#mic-toggle").await.expect("toggle");
    browser.click("#mic").await.expect("mic on");
    robot_line_with(
        &browser,
        "left",
        "the robot turns left on the spoken command, listening on",
    )
    .await;
    browser.click("#mic").await.expect("mic off");
    assert_no_page_errors(&browser).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_server_with_an_admin_key_asks_for_it_on_the_page() {
    let server = TestServer::start_fresh(&["--admin-key", "page-key"])
        .await
        .expect("server starts");
    let browser = Browser::start(None).await.expect("chromium starts");
    browser
        .open(&format!("{}/", server.base_url))
        .await
        .expect("open");
    browser
        .wait_until(
            "the admin key field",
            "return !document.getElementById('admin-key-label').hidden && document.getElementById('world').options.length >= 4;",
            WAIT,
        )
        .await
        .expect("the page asks for the admin key");
    browser
        .click("#create")
        .await
        .expect("create without the key");
    browser
        .wait_until(
            "the refusal",
            "const e = document.getElementById('setup-error'); return !e.hidden && e.textContent.includes('admin key');",
            WAIT,
        )
        .await
        .expect("the page says the key is needed");
    browser
        .execute(
            "document.getElementById('admin-key').value = 'page-key';",
            json!([]),
        )
        .await
        .expect("type the key");
    browser.click("#create").await.expect("create with the key");
    browser
        .wait_until(
            "the teaching view",
            "return !document.getElementById('teach').hidden && document.getElementById('connection').textContent === 'connected';",
            WAIT,
        )
        .await
        .expect("the session opens");
    // The refused attempt is a message on the form, not a page error (the
    // browser itself logs the 401 response).
    assert_no_error_banner(&browser).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_says_when_words_were_heard_without_enough_confidence_to_apply() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let browser = Browser::start(None).await.expect("chromium starts");
    create_session_on_page(&browser, &server, "en").await;
    start_trace_going_forward(&browser).await;
    // The page's own session, as this browser keeps it; the audio comes from
    // a second client, as from a teacher's other device.
    let ids = browser
        .execute(
            "const id = location.hash.match(/session=([\\w-]+)/)[1]; \
             return [id, localStorage.getItem(`teachbot.token.${id}`)];",
            json!([]),
        )
        .await
        .expect("the page's session");
    let session = TestSession {
        id: ids[0].as_str().expect("id").to_owned(),
        token: ids[1].as_str().expect("token").to_owned(),
        watch_token: String::new(),
    };
    let uncertain = first_uncertain_result(&server, &session)
        .await
        .expect("some phrase is heard without enough confidence");
    assert_eq!(uncertain["interpretation"]["applied"], false, "{uncertain}");
    let shown = browser
        .wait_until(
            "the uncertain result on the page",
            "const item = [...document.querySelectorAll('#heard li')].find((li) => li.textContent.includes('not applied, say it again')); \
             return item ? item.textContent : '';",
            WAIT,
        )
        .await
        .expect("the page says what it heard and that it did not apply it");
    let guess = &uncertain["interpretation"]["guess"];
    let meant = guess["action"]
        .as_str()
        .or_else(|| guess["qualifier"].as_str())
        .expect("a guessed meaning");
    assert!(
        shown.as_str().is_some_and(|text| text.contains(meant)),
        "the page names the guess {meant:?}: {shown}"
    );
    assert_no_page_errors(&browser).await;
}
