//! The teaching page in Debian's headless Chromium and Firefox ESR against
//! the real server: a newcomer's path from the first view (every task drawn,
//! which languages have voice, the sessions to resume) to a trace with the
//! command buttons and to learning, the charts and the episode list growing;
//! the same by keyboard alone; axe-core finding no accessibility violation
//! on the way; desktop and tablet widths; a command spoken through the mic
//! button (held with the mouse and with the keyboard, and "keep listening")
//! with an espeak-ng recording as Chromium's fake microphone; an error page
//! that is not JSON; losing the server and getting it back. No console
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
    match browser
        .wait_until(&format!("a {action} step"), &script, WAIT)
        .await
    {
        Ok(line) => line.as_str().unwrap_or_default().to_string(),
        Err(error) => {
            // What the page showed, so a timeout says whether the command was
            // not heard, not carried out, or the episode had ended.
            let shown = browser
                .execute(
                    "const t = (id) => (document.getElementById(id) || {}).textContent; return {robot: t('robot-info'), phase: t('phase'), heard: t('heard'), mic: t('mic-label')};",
                    json!([]),
                )
                .await
                .unwrap_or_else(|error| json!(format!("the page could not be read: {error}")));
            panic!("{what}: {error}; the page showed {shown}")
        }
    }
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

/// The server's own description, as the page reads it.
async fn server_description(server: &TestServer) -> Value {
    server
        .client()
        .expect(reqwest::Method::GET, "/api/server", None, None, 200)
        .await
        .expect("GET /api/server")
}

/// The first view as a newcomer meets it: every world drawn with its line,
/// every language saying whether it has voice here, as the server says.
async fn check_the_first_view(browser: &Browser, server: &TestServer) {
    browser
        .wait_until_first_view(WAIT)
        .await
        .expect("the first view shows the tasks and languages");
    let previews = browser
        .execute(
            "return [...document.querySelectorAll('canvas.world-preview')].map((c) => { \
               const blank = document.createElement('canvas'); blank.width = c.width; blank.height = c.height; \
               const line = c.closest('label').querySelector('.world-line').textContent; \
               return [c.dataset.world, c.toDataURL() !== blank.toDataURL(), line]; });",
            json!([]),
        )
        .await
        .expect("the previews");
    let previews = previews.as_array().expect("an array");
    let names: Vec<&str> = previews.iter().filter_map(|p| p[0].as_str()).collect();
    assert_eq!(names, ["t1", "t2", "t3", "t4"], "{previews:?}");
    for preview in previews {
        assert_eq!(preview[1], true, "{} is drawn: {preview}", preview[0]);
        assert!(
            preview[2].as_str().is_some_and(|line| line.len() > 20),
            "{} has a line on its task: {preview}",
            preview[0]
        );
    }
    let description = server_description(server).await;
    for language in description["languages"].as_array().expect("languages") {
        let code = language["code"].as_str().expect("code");
        let tag = browser
            .execute(
                "return document.querySelector(`.voice-tag[data-language=${arguments[0]}]`).textContent;",
                json!([code]),
            )
            .await
            .expect("the voice tag");
        let tag = tag.as_str().unwrap_or_default();
        match language["voice"].as_str() {
            Some(engine) => assert!(tag.contains(engine), "{code}: {tag:?} names {engine}"),
            None => assert!(
                tag.contains("no voice"),
                "{code}: {tag:?} says it has no voice"
            ),
        }
    }
    // The three steps, in the chosen language's words.
    let steps = text_content(browser, "#how-steps").await;
    assert!(
        steps
            .as_str()
            .is_some_and(|t| t.contains("Trace") && t.contains("Learn") && t.contains("Evaluate")),
        "{steps}"
    );
}

/// The URLs the page fetched so far, from the browser's own resource timing.
async fn fetched_urls(browser: &Browser) -> Vec<String> {
    browser
        .execute(
            "return performance.getEntriesByType('resource').map((e) => e.name);",
            json!([]),
        )
        .await
        .expect("resource timing")
        .as_array()
        .map(|urls| {
            urls.iter()
                .filter_map(|u| u.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

/// A newcomer's whole path in one browser: the first view, a session made
/// there, a trace with the buttons, learning, and the session resumed from
/// the first view's list.
async fn newcomer_path(kind: BrowserKind) {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let browser = Browser::start_with(BrowserOptions::desktop(kind))
        .await
        .expect("the browser starts");
    browser
        .open(&format!("{}/", server.base_url))
        .await
        .expect("open");
    check_the_first_view(&browser, &server).await;
    let resume_hidden = browser
        .execute(
            "return document.getElementById('resume').hidden;",
            json!([]),
        )
        .await
        .expect("resume list");
    assert_eq!(
        resume_hidden, true,
        "a new browser has no sessions to resume"
    );
    browser.assert_accessible("the first view").await;
    // The learner's parameters wait under "advanced".
    browser
        .click("#advanced summary")
        .await
        .expect("open advanced");
    browser
        .assert_accessible("the first view with advanced open")
        .await;

    browser
        .click("input[name=world][value=t1]")
        .await
        .expect("choose t1");
    browser
        .click("input[name=language][value=es]")
        .await
        .expect("choose Spanish");
    let said = text_content(&browser, "#language-voice").await;
    assert!(
        said.as_str().is_some_and(|t| t.contains("Español")),
        "{said}"
    );
    let goal_word = text_content(&browser, "#how-goal").await;
    assert_ne!(goal_word, "goal", "the steps name the Spanish goal word");
    browser.click("#create").await.expect("start teaching");
    browser
        .wait_until_teaching(WAIT)
        .await
        .expect("the session opens");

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
    browser
        .assert_accessible("the teaching view during a trace")
        .await;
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
    // Said politely to screen readers: how the trace ended.
    let announced = text_content(&browser, "#announcer").await;
    assert!(
        announced.as_str().is_some_and(|t| t.contains("Episode 1")),
        "{announced}"
    );

    // Learning live at 1x: the Q-values of the current state come one state
    // at a time, never as the whole policy.
    browser.click("#start-learn").await.expect("learn one");
    browser
        .wait_until(
            "a state's Q-values fetched",
            "return document.getElementById('phase').textContent === 'learn' \
               && performance.getEntriesByType('resource').some((e) => e.name.includes('/states/'));",
            WAIT,
        )
        .await
        .expect("the page fetches the current state's Q-row while learning");
    browser
        .assert_accessible("the teaching view during learning")
        .await;
    let urls = fetched_urls(&browser).await;
    assert!(
        !urls.iter().any(|url| url.contains("/policy")),
        "the page fetched the whole policy: {urls:?}"
    );
    browser.click("#stop").await.expect("stop learning");

    // A batch of three learning episodes at full speed grows the charts.
    browser
        .wait_until(
            "the stopped episode",
            "return document.getElementById('phase').textContent === 'idle';",
            WAIT,
        )
        .await
        .expect("idle");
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
            "five episodes listed",
            "return document.querySelectorAll('#episode-table tbody tr').length >= 5 && document.getElementById('phase').textContent === 'idle';",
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
    let urls = fetched_urls(&browser).await;
    assert!(
        !urls.iter().any(|url| url.contains("/policy")),
        "the page fetched the whole policy: {urls:?}"
    );

    // Choosing an episode replays it on the canvas.
    let before_replay = canvas(&browser, "world-canvas").await;
    browser
        .click("#episode-table tbody tr:nth-last-child(2) td:nth-child(2)")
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

    // Back to the first view: the session is in the list to resume, and
    // its link resumes it.
    let id = browser
        .execute(
            "return location.hash.match(/session=([\\w-]+)/)[1];",
            json!([]),
        )
        .await
        .expect("the session id");
    let id = id.as_str().expect("id").to_string();
    browser.click("#home-link").await.expect("home");
    browser
        .wait_until(
            "the session in the resume list",
            &format!("return !document.getElementById('resume').hidden && document.querySelector('#resume-list li[data-session=\"{id}\"] a') !== null;"),
            WAIT,
        )
        .await
        .expect("the first view lists the session");
    let entry = text_content(&browser, &format!("#resume-list li[data-session=\"{id}\"]")).await;
    assert!(
        entry
            .as_str()
            .is_some_and(|t| t.contains("t1") && t.contains("Español") && t.contains("5 episodes")),
        "{entry}"
    );
    browser
        .assert_accessible("the first view with a session to resume")
        .await;
    browser
        .click(&format!("#resume-list li[data-session=\"{id}\"] a"))
        .await
        .expect("resume");
    browser
        .wait_until(
            "the resumed session",
            "return !document.getElementById('teach').hidden && document.querySelectorAll('#episode-table tbody tr').length >= 5 \
               && document.getElementById('connection').textContent === 'connected';",
            WAIT,
        )
        .await
        .expect("resumed with its episodes");
    assert_no_page_errors(&browser).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_newcomer_goes_from_the_first_view_to_a_trace_and_learning_in_chromium() {
    newcomer_path(BrowserKind::Chromium).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_newcomer_goes_from_the_first_view_to_a_trace_and_learning_in_firefox() {
    newcomer_path(BrowserKind::Firefox).await;
}

/// Presses Enter on the focused element.
async fn press_enter(browser: &Browser) {
    browser.press_key("\u{E007}").await.expect("Enter");
}

/// Moves the focus to the button `control` with Tab (`backwards`: with
/// Shift+Tab), presses Enter, and waits until the phase reads `phase`.
async fn press_by_keyboard(browser: &Browser, control: &str, backwards: bool, phase: &str) {
    let moved = if backwards {
        browser.tab_back_to(control, 40).await
    } else {
        browser.tab_to(control, 40).await
    };
    moved.unwrap_or_else(|error| panic!("{control} takes the focus: {error}"));
    press_enter(browser).await;
    browser
        .wait_until(
            &format!("the {phase} phase"),
            &format!("return document.getElementById('phase').textContent === '{phase}';"),
            WAIT,
        )
        .await
        .unwrap_or_else(|error| panic!("Enter on {control}: {error}"));
}

/// The number of rows of the episode list, once it has at least `least`.
async fn episodes_listed(browser: &Browser, least: u64) -> u64 {
    browser
        .wait_until(
            &format!("{least} episodes listed"),
            &format!("const n = document.querySelectorAll('#episode-table tbody tr').length; return n >= {least} ? n : 0;"),
            WAIT,
        )
        .await
        .unwrap_or_else(|error| panic!("the episode list: {error}"))
        .as_u64()
        .unwrap_or(0)
}

/// Teaching by keyboard alone: Tab to each control, Enter to press it,
/// arrows to choose and to command, letters to judge.
async fn teach_by_keyboard_alone(kind: BrowserKind) {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let browser = Browser::start_with(BrowserOptions::desktop(kind))
        .await
        .expect("the browser starts");
    browser
        .open_first_view(&server.base_url, WAIT)
        .await
        .expect("the first view");
    // The task: Tab into the group, the arrow chooses the next one.
    browser
        .tab_to("input[name=world]:checked", 20)
        .await
        .expect("the tasks take the focus");
    browser.press_key("\u{E014}").await.expect("right arrow");
    let world = browser
        .execute(
            "return document.querySelector('input[name=world]:checked').value;",
            json!([]),
        )
        .await
        .expect("chosen world");
    assert_eq!(world, "t2", "the arrow chose the next task");
    browser
        .tab_to("input[name=language]:checked", 10)
        .await
        .expect("the languages take the focus");
    browser
        .tab_to("#advanced summary", 10)
        .await
        .expect("advanced takes the focus");
    press_enter(&browser).await;
    let open = browser
        .execute(
            "return document.getElementById('advanced').open;",
            json!([]),
        )
        .await
        .expect("advanced");
    assert_eq!(open, true, "Enter opens the advanced parameters");
    browser
        .tab_to("#epsilon", 10)
        .await
        .expect("the learner's parameters take the focus");
    browser
        .tab_to("#create", 10)
        .await
        .expect("the start button takes the focus");
    press_enter(&browser).await;
    browser
        .wait_until_teaching(WAIT)
        .await
        .expect("the session opens from the keyboard");

    press_by_keyboard(&browser, "#start-trace", false, "trace").await;
    browser.press_key("\u{E013}").await.expect("up arrow");
    robot_line_with(&browser, "forward", "the up arrow drives the robot forward").await;
    browser.press_key("\u{E012}").await.expect("left arrow");
    robot_line_with(&browser, "left", "the left arrow turns the robot left").await;
    browser.press_key("g").await.expect("G");
    browser
        .wait_until(
            "the good word heard",
            "return [...document.querySelectorAll('#heard li')].some((li) => li.textContent.includes('good'));",
            WAIT,
        )
        .await
        .expect("G judges the robot good");
    // Every control of the teaching view is on the Tab path: the mic (this
    // English session has voice), the word buttons, the typed words.
    for control in [
        "#mic",
        "#mic-toggle",
        "[data-action=right]",
        "[data-qualifier=bad]",
        "#say-text",
    ] {
        browser
            .tab_to(control, 40)
            .await
            .unwrap_or_else(|error| panic!("{control} by keyboard: {error}"));
    }
    // Typed words, sent with Enter.
    browser.press_key("r").await.expect("type");
    for letter in "ight".chars() {
        browser.press_key(&letter.to_string()).await.expect("type");
    }
    press_enter(&browser).await;
    robot_line_with(&browser, "right", "the typed word turns the robot right").await;
    // Back with Shift+Tab: past the page's end, headless Firefox keeps the
    // focus in its own window frame once it wraps around.
    press_by_keyboard(&browser, "#stop", true, "idle").await;
    assert_eq!(
        episodes_listed(&browser, 1).await,
        1,
        "Enter on Stop ended the trace"
    );
    press_by_keyboard(&browser, "#start-learn", true, "learn").await;
    browser.press_key("b").await.expect("B");
    browser
        .wait_until(
            "the bad word heard",
            "return [...document.querySelectorAll('#heard li')].some((li) => li.textContent.includes('bad'));",
            WAIT,
        )
        .await
        .expect("B judges the robot bad");
    press_by_keyboard(&browser, "#stop", false, "idle").await;
    assert_eq!(episodes_listed(&browser, 2).await, 2, "learning stopped");
    // The replay, from the keyboard too.
    browser
        .tab_to("button.replay", 60)
        .await
        .expect("a replay button takes the focus");
    press_enter(&browser).await;
    browser
        .wait_until(
            "a replay",
            "return document.getElementById('world-canvas').dataset.replay !== undefined;",
            WAIT,
        )
        .await
        .expect("Enter replays the episode");
    assert_no_page_errors(&browser).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_teacher_teaches_by_keyboard_alone_in_chromium() {
    teach_by_keyboard_alone(BrowserKind::Chromium).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_teacher_teaches_by_keyboard_alone_in_firefox() {
    teach_by_keyboard_alone(BrowserKind::Firefox).await;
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
        .open_first_view(&server.base_url, WAIT)
        .await
        .expect("the first view");
    assert_fits_width(&browser, &["#create-form", "#world-choices", "#create"]).await;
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
    // undo the right turn below.
    browser
        .wait_until(
            "the released utterance's last result",
            "return document.getElementById('mic').dataset.finishing === undefined;",
            WAIT,
        )
        .await
        .expect("the release's reset is answered");

    // From the keyboard: Space held on the focused mic button talks while
    // held, as the mouse did. Right first, so a new "left" shows: turning on
    // the spot, the robot cannot end the episode against a wall while the
    // focus and the recognizer take their time on a busy machine (driving
    // forward, it did, once in CI).
    browser.click("[data-action=right]").await.expect("right");
    robot_line_with(&browser, "right", "the robot turns right").await;
    browser
        .tab_to("#mic", 40)
        .await
        .expect("the mic button takes the focus");
    browser
        .hold_key(" ", Duration::from_millis(3500))
        .await
        .expect("hold Space on the mic button");
    robot_line_with(
        &browser,
        "left",
        "the robot turns left on the command spoken with Space held",
    )
    .await;
    browser
        .wait_until(
            "the released utterance's last result",
            "return document.getElementById('mic').dataset.finishing === undefined && document.getElementById('mic-label').textContent === 'hold to talk';",
            WAIT,
        )
        .await
        .expect("released, the mic stops listening");

    // "Keep listening": the stream stays open and the engine's endpointing
    // ends each utterance. Right first, so a new "left" shows.
    browser.click("[data-action=right]").await.expect("right");
    robot_line_with(&browser, "right", "the robot turns right").await;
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
            "return !document.getElementById('admin-key-label').hidden && document.querySelectorAll('input[name=world]').length >= 4;",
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
        .wait_until_teaching(WAIT)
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

/// A stand-in for a misconfigured reverse proxy in front of the server: it
/// answers `GET /api/worlds` with an HTML error page, as nginx does when its
/// upstream fails, and passes every other request through (one request per
/// connection, so each is seen). Returns its base URL.
async fn start_html_error_proxy(upstream: String) -> String {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind the proxy");
    let addr = listener.local_addr().expect("proxy address");
    tokio::spawn(async move {
        while let Ok((mut client, _)) = listener.accept().await {
            let upstream = upstream.clone();
            tokio::spawn(async move {
                let mut head = Vec::new();
                let mut byte = [0u8; 1];
                while !head.ends_with(b"\r\n\r\n") {
                    match client.read(&mut byte).await {
                        Ok(1) => head.push(byte[0]),
                        _ => return,
                    }
                }
                let text = String::from_utf8_lossy(&head).to_string();
                if text.starts_with("GET /api/worlds ") {
                    let page = "<html><head><title>502 Bad Gateway</title></head><body><center><h1>502 Bad Gateway</h1></center><hr><center>nginx</center></body></html>";
                    let answer = format!(
                        "HTTP/1.1 502 Bad Gateway\r\nContent-Type: text/html\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{page}",
                        page.len()
                    );
                    let _ = client.write_all(answer.as_bytes()).await;
                    return;
                }
                // One request per connection: the server closes after its answer.
                let mut lines: Vec<&str> = text
                    .trim_end()
                    .split("\r\n")
                    .filter(|line| !line.to_ascii_lowercase().starts_with("connection:"))
                    .collect();
                lines.push("Connection: close");
                let rewritten = format!("{}\r\n\r\n", lines.join("\r\n"));
                let Ok(mut server) = tokio::net::TcpStream::connect(&upstream).await else {
                    return;
                };
                if server.write_all(rewritten.as_bytes()).await.is_ok() {
                    let _ = tokio::io::copy_bidirectional(&mut client, &mut server).await;
                }
            });
        }
    });
    format!("http://{addr}")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_error_page_that_is_not_json_is_shown_not_thrown() {
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let proxy = start_html_error_proxy(server.addr().to_string()).await;
    let browser = Browser::start(None).await.expect("chromium starts");
    browser.open(&format!("{proxy}/")).await.expect("open");
    let shown = browser
        .wait_until(
            "the error on the page",
            "const e = document.getElementById('setup-error'); return e.hidden ? '' : e.textContent;",
            WAIT,
        )
        .await
        .expect("the page says what went wrong");
    let shown = shown.as_str().unwrap_or_default();
    assert!(shown.contains("502 Bad Gateway"), "{shown}");
    assert!(!shown.contains('<'), "the HTML is read as words: {shown}");
    let badge = text_content(&browser, "#connection").await;
    assert_eq!(badge, "server error", "{badge}");
    // Shown, not thrown: no page error, and nothing in the console but the
    // browser's own line for the 502.
    assert_no_error_banner(&browser).await;
    let console = browser.console().await.expect("console");
    let thrown: Vec<&Value> = console
        .iter()
        .filter(|e| e["level"] == "SEVERE")
        .filter(|e| !e["message"].as_str().is_some_and(|m| m.contains("502")))
        .collect();
    assert!(thrown.is_empty(), "console errors: {thrown:?}");
}
