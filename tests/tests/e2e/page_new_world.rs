//! The page's "new world" view in Debian's headless Chromium and Firefox
//! ESR against the real server (issue 20): a floorplan PNG made here is
//! picked with the file input and given its width; the walls the server
//! traces are drawn; a start clicked into a wall is refused in the server's
//! words with Save kept disabled; the start placed with a drag for its
//! heading and the goal with a click (and nudged from the keyboard) show
//! the laser scan and the route; axe-core finds no violation; the saved
//! world is listed and chosen in the first view, and a session taught in
//! it runs an episode there.

use std::path::Path;
use std::time::Duration;

use serde_json::{json, Value};
use teachbot_e2e::browser::{Browser, BrowserKind, BrowserOptions};
use teachbot_e2e::floorplans::floorplan_png;
use teachbot_e2e::server::{TestServer, TestSession};

const WAIT: Duration = Duration::from_secs(60);

/// The floorplan's size: 400 x 200 pixels for 20 x 10 m, 20 pixels a metre.
const WIDTH_PX: u32 = 400;
const HEIGHT_PX: u32 = 200;
const WIDTH_M: f64 = 20.0;

/// Where the robot starts, metres, and where it is dragged to turn it
/// (45 degrees, up and to the right); the goal, in the other room.
const START_M: (f64, f64) = (-5.0, -2.0);
const DRAG_TO_M: (f64, f64) = (-4.0, -1.0);
const GOAL_M: (f64, f64) = (5.0, 2.0);
/// A point inside the wall between the rooms, below its doorway.
const IN_WALL_M: (f64, f64) = (0.0, -3.0);

/// Two rooms: a 1-pixel outer wall, and between the rooms a 2-pixel wall
/// (columns 199 and 200, x from -0.05 to 0.05 m) with a 2 m doorway in its
/// middle (rows 80 to 119, y from -1 to 1 m); white elsewhere.
fn write_two_rooms_png(path: &Path) {
    let png = floorplan_png(
        WIDTH_PX,
        HEIGHT_PX,
        &[
            (0, 0, WIDTH_PX, 1),
            (0, HEIGHT_PX - 1, WIDTH_PX, HEIGHT_PX),
            (0, 0, 1, HEIGHT_PX),
            (WIDTH_PX - 1, 0, WIDTH_PX, HEIGHT_PX),
            (199, 0, 201, 80),
            (199, 120, 201, HEIGHT_PX),
        ],
    );
    std::fs::write(path, png).expect("write the floorplan");
}

/// Where the point (`x_m`, `y_m`) of the map is in the viewport, CSS
/// pixels, by the projection the page drew with (its canvas's data
/// attributes); the canvas is scrolled to the middle of the window first.
async fn screen_point(browser: &Browser, (x_m, y_m): (f64, f64)) -> (i64, i64) {
    let point = browser
        .execute(
            "const c = document.getElementById('nw-canvas'); \
             c.scrollIntoView({block: 'center'}); \
             const r = c.getBoundingClientRect(); \
             const s = Number(c.dataset.pxPerM); \
             const [ox, oy] = c.dataset.originPx.split(',').map(Number); \
             const cx = ox + arguments[0] * s, cy = oy - arguments[1] * s; \
             return [Math.round(r.left + cx * r.width / c.width), Math.round(r.top + cy * r.height / c.height)];",
            json!([x_m, y_m]),
        )
        .await
        .expect("the map's projection");
    (point[0].as_i64().expect("x"), point[1].as_i64().expect("y"))
}

/// The canvas pixels (r, g, b, a) within `radius` pixels of the map's point
/// (`x_m`, `y_m`).
async fn pixels_around(browser: &Browser, (x_m, y_m): (f64, f64), radius: i64) -> Vec<[u8; 4]> {
    let data = browser
        .execute(
            "const c = document.getElementById('nw-canvas'); \
             const s = Number(c.dataset.pxPerM); \
             const [ox, oy] = c.dataset.originPx.split(',').map(Number); \
             const r = arguments[2]; \
             const cx = Math.round(ox + arguments[0] * s), cy = Math.round(oy - arguments[1] * s); \
             return Array.from(c.getContext('2d').getImageData(cx - r, cy - r, 2 * r + 1, 2 * r + 1).data);",
            json!([x_m, y_m, radius]),
        )
        .await
        .expect("the map's pixels");
    let bytes: Vec<u8> = data
        .as_array()
        .expect("an array")
        .iter()
        .map(|v| v.as_u64().unwrap_or(0) as u8)
        .collect();
    bytes
        .chunks_exact(4)
        .map(|p| [p[0], p[1], p[2], p[3]])
        .collect()
}

/// The page's answer to `script`.
async fn run(browser: &Browser, script: &str) -> Value {
    browser
        .execute(script, json!([]))
        .await
        .unwrap_or_else(|error| panic!("{script}: {error}"))
}

/// The text of the view's status line.
async fn status_text(browser: &Browser) -> String {
    run(
        browser,
        "return document.getElementById('nw-status').textContent;",
    )
    .await
    .as_str()
    .unwrap_or_default()
    .to_string()
}

async fn save_disabled(browser: &Browser) -> bool {
    run(
        browser,
        "return document.getElementById('nw-save').disabled;",
    )
    .await
        == true
}

/// Waits until the status line says the goal is reachable; returns it.
async fn wait_until_reachable(browser: &Browser, what: &str) -> String {
    browser
        .wait_until(
            what,
            "const t = document.getElementById('nw-status').textContent; \
             return t.startsWith('Goal reachable: route of') && !document.getElementById('nw-save').disabled ? t : '';",
            WAIT,
        )
        .await
        .unwrap_or_else(|error| {
            panic!("{what}: {error}");
        })
        .as_str()
        .unwrap_or_default()
        .to_string()
}

/// Fails if the page showed its error banner, or Chromium logged an error
/// other than the browser's own line for an answer the test expected to be
/// refused.
async fn assert_no_page_errors(browser: &Browser) {
    let banner = run(
        browser,
        "return document.getElementById('page-errors').textContent;",
    )
    .await;
    assert_eq!(banner, "", "the page reported errors");
    let console = browser.console().await.expect("console");
    let severe: Vec<&Value> = console.iter().filter(|e| e["level"] == "SEVERE").collect();
    assert!(severe.is_empty(), "console errors: {severe:?}");
}

/// A person's whole way in one browser: a floorplan to a saved world, and
/// a session taught in it.
async fn a_floorplan_becomes_a_world_taught_in(kind: BrowserKind) {
    let dir = tempfile::tempdir().expect("temp dir");
    let png = dir.path().join("two-rooms.png");
    write_two_rooms_png(&png);
    let server = TestServer::start_fresh(&[]).await.expect("server starts");
    let browser = Browser::start_with(BrowserOptions::desktop(kind))
        .await
        .expect("the browser starts");
    browser
        .open_first_view(&server.base_url, WAIT)
        .await
        .expect("the first view");

    browser
        .click("#new-world-open")
        .await
        .expect("open the new world view");
    browser
        .wait_until(
            "the new world view",
            "return !document.getElementById('new-world').hidden && document.getElementById('setup').hidden;",
            WAIT,
        )
        .await
        .expect("the view takes the first view's place");
    assert!(save_disabled(&browser).await, "nothing to save yet");
    browser.assert_accessible("the empty new world view").await;

    // The floorplan and its width: the height follows the image.
    browser
        .send_keys("#nw-file", png.to_str().expect("a UTF-8 path"))
        .await
        .expect("pick the floorplan");
    browser
        .send_keys("#nw-width", &WIDTH_M.to_string())
        .await
        .expect("type the width");
    let traced = browser
        .wait_until(
            "the traced walls",
            "const c = document.getElementById('nw-canvas'); \
             return Number(c.dataset.walls || 0) > 0 && document.getElementById('nw-status').textContent.includes('walls traced') \
               ? Number(c.dataset.walls) : 0;",
            WAIT,
        )
        .await
        .expect("the server traces the walls and the page draws them");
    assert!(traced.as_u64().is_some_and(|n| n >= 4), "{traced} walls");
    let height = run(
        &browser,
        "return document.getElementById('nw-height').textContent;",
    )
    .await;
    assert!(
        height
            .as_str()
            .is_some_and(|t| t.contains("400 × 200") && t.contains("10.00 m")),
        "{height}"
    );
    // The wall between the rooms is drawn where it is: dark, opaque pixels
    // (the picked image beneath is only faint).
    let wall = pixels_around(&browser, IN_WALL_M, 2).await;
    assert!(
        wall.iter()
            .any(|&[r, g, b, a]| a > 200 && r < 100 && g < 100 && b < 100),
        "no wall drawn at {IN_WALL_M:?}: {wall:?}"
    );

    // A start clicked into the wall: the server's words, and no Save.
    let in_wall = screen_point(&browser, IN_WALL_M).await;
    browser
        .pointer_path(&[in_wall])
        .await
        .expect("click in the wall");
    let problem = browser
        .wait_until(
            "the start refused",
            "return document.getElementById('nw-status').dataset.problem || '';",
            WAIT,
        )
        .await
        .expect("the page says what is wrong with the start");
    assert_eq!(problem, "start_in_wall", "{}", status_text(&browser).await);
    let said = status_text(&browser).await;
    assert!(
        said.contains("start") && said.contains("wall"),
        "the status says it in words: {said}"
    );
    assert!(save_disabled(&browser).await, "a bad start cannot be saved");
    // Placed, the start hands over to the goal.
    let placing = run(
        &browser,
        "return document.querySelector('input[name=placing]:checked').value;",
    )
    .await;
    assert_eq!(placing, "goal", "the goal is placed next");

    // The start again, dragged to turn it; then the goal.
    browser
        .click("input[name=placing][value=start]")
        .await
        .expect("place the start again");
    let from = screen_point(&browser, START_M).await;
    let to = screen_point(&browser, DRAG_TO_M).await;
    let halfway = ((from.0 + to.0) / 2, (from.1 + to.1) / 2);
    browser
        .pointer_path(&[from, halfway, to])
        .await
        .expect("drag the start");
    let start = run(
        &browser,
        "return ['nw-start-x', 'nw-start-y', 'nw-start-heading'].map((id) => Number(document.getElementById(id).value));",
    )
    .await;
    let start: Vec<f64> = start
        .as_array()
        .expect("numbers")
        .iter()
        .map(|v| v.as_f64().unwrap_or(f64::NAN))
        .collect();
    assert!(
        (start[0] - START_M.0).abs() < 0.1 && (start[1] - START_M.1).abs() < 0.1,
        "the start is where it was clicked: {start:?}"
    );
    assert!(
        (start[2] - 45.0).abs() <= 3.0,
        "the drag turned the start to 45 degrees: {start:?}"
    );
    let goal = screen_point(&browser, GOAL_M).await;
    browser.pointer_path(&[goal]).await.expect("click the goal");
    browser
        .send_keys("#nw-name", "two-rooms")
        .await
        .expect("name the world");
    browser
        .send_keys("#nw-description", "Two rooms and a doorway between them.")
        .await
        .expect("describe the world");
    let reachable = wait_until_reachable(&browser, "the goal reachable").await;
    assert!(reachable.ends_with(" m."), "{reachable}");
    let drawn = run(
        &browser,
        "const d = document.getElementById('nw-canvas').dataset; return [Number(d.laserRays), Number(d.routePoints)];",
    )
    .await;
    let description = server
        .client()
        .expect(reqwest::Method::GET, "/api/server", None, None, 200)
        .await
        .expect("GET /api/server");
    assert!(
        drawn[0].as_u64() == description["robot"]["laser_beams"].as_u64(),
        "every beam of the laser is drawn: {drawn}, {}",
        description["robot"]
    );
    assert!(
        drawn[1].as_u64().is_some_and(|n| n >= 2),
        "the route is drawn: {drawn}"
    );
    // A ray of the scan, a metre from the start to its right (35 degrees
    // below +x, away from the route to the door): laser red, not the
    // route's orange.
    let angle = (-35.0f64).to_radians();
    let on_ray = (START_M.0 + angle.cos(), START_M.1 + angle.sin());
    let ray = pixels_around(&browser, on_ray, 2).await;
    assert!(
        ray.iter().any(|&[r, g, b, a]| a > 60
            && r as i32 - g as i32 > 60
            && (g as i32 - b as i32).abs() < 40),
        "no laser ray drawn at {on_ray:?}: {ray:?}"
    );

    // The keyboard: Tab reaches the map, an arrow nudges the goal.
    browser
        .tab_to("#nw-canvas", 20)
        .await
        .expect("the map takes the focus");
    browser.press_key("\u{E014}").await.expect("right arrow");
    let goal_x = run(
        &browser,
        "return Number(document.getElementById('nw-goal-x').value);",
    )
    .await;
    let clicked_goal_x = goal_x.as_f64().unwrap_or(f64::NAN);
    assert!(
        (clicked_goal_x - (GOAL_M.0 + 0.1)).abs() < 0.1,
        "the right arrow moved the goal 0.1 m right: {goal_x}"
    );
    wait_until_reachable(&browser, "the nudged goal reachable").await;
    browser
        .assert_accessible("the new world view, placed")
        .await;

    // Saved: back in the first view, listed and chosen.
    browser.click("#nw-save").await.expect("save");
    browser
        .wait_until(
            "the new world chosen in the first view",
            "return !document.getElementById('setup').hidden && document.getElementById('new-world').hidden \
               && document.querySelector('input[name=world][value=\"two-rooms\"]:checked') !== null;",
            WAIT,
        )
        .await
        .expect("the saved world is listed and chosen");
    let line = run(
        &browser,
        "return document.querySelector('input[name=world][value=\"two-rooms\"]').closest('label').querySelector('.world-line').textContent;",
    )
    .await;
    assert_eq!(line, "Two rooms and a doorway between them.");
    let worlds = server
        .client()
        .expect(reqwest::Method::GET, "/api/worlds", None, None, 200)
        .await
        .expect("GET /api/worlds");
    let stored = worlds
        .as_array()
        .expect("a list")
        .iter()
        .find(|w| w["name"] == "two-rooms")
        .unwrap_or_else(|| panic!("the world is stored: {worlds}"));
    assert_eq!(stored["origin"], "uploaded", "{stored}");
    browser
        .assert_accessible("the first view with the new world")
        .await;

    // Taught in: a trace with a few commands and the goal word.
    browser
        .click("input[name=language][value=en]")
        .await
        .expect("choose English");
    browser.click("#create").await.expect("start teaching");
    browser
        .wait_until_teaching(WAIT)
        .await
        .expect("the session opens in the new world");
    let label = run(
        &browser,
        "return document.getElementById('session-label').textContent;",
    )
    .await;
    assert!(
        label.as_str().is_some_and(|t| t.contains("two-rooms")),
        "{label}"
    );
    browser.click("#start-trace").await.expect("trace");
    for action in ["forward", "left", "forward"] {
        browser
            .click(&format!("[data-action={action}]"))
            .await
            .expect("a command");
        browser
            .wait_until(
                &format!("a {action} step"),
                &format!("return document.getElementById('robot-info').textContent.includes('{action}');"),
                WAIT,
            )
            .await
            .expect("the robot does the command");
    }
    let goal_word = run(
        &browser,
        "return document.querySelector('[data-qualifier=goal]').textContent;",
    )
    .await;
    let goal_word = goal_word.as_str().expect("the goal word").to_string();
    browser
        .send_keys("#say-text", &format!("{goal_word}\u{E007}"))
        .await
        .expect("say the goal word");
    browser
        .wait_until(
            "the goal word heard",
            &format!("return [...document.querySelectorAll('#heard li')].some((li) => li.textContent.includes('{goal_word}'));"),
            WAIT,
        )
        .await
        .expect("the goal word is heard");
    if run(
        &browser,
        "return document.getElementById('phase').textContent;",
    )
    .await
        != "idle"
    {
        browser.click("#stop").await.expect("stop");
    }
    browser
        .wait_until(
            "the trace listed",
            "return document.querySelectorAll('#episode-table tbody tr').length >= 1 && document.getElementById('phase').textContent === 'idle';",
            WAIT,
        )
        .await
        .expect("the trace ends and is listed");

    // The server agrees: the session is in the new world and ran an episode.
    let ids = run(
        &browser,
        "const id = location.hash.match(/session=([\\w-]+)/)[1]; return [id, localStorage.getItem(`teachbot.token.${id}`)];",
    )
    .await;
    let session = TestSession {
        id: ids[0].as_str().expect("id").to_owned(),
        token: ids[1].as_str().expect("token").to_owned(),
        watch_token: String::new(),
    };
    let client = server.client();
    let status = client.status(&session).await.expect("the session");
    assert_eq!(status["world"], "two-rooms", "{status}");
    let episodes = client.episodes(&session).await.expect("its episodes");
    assert!(
        episodes.first().is_some_and(
            |e| e["mode"] == "trace" && e["steps"].as_u64().is_some_and(|steps| steps > 0)
        ),
        "{episodes:?}"
    );
    assert_no_page_errors(&browser).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_floorplan_becomes_a_world_and_a_session_is_taught_in_it_in_chromium() {
    a_floorplan_becomes_a_world_taught_in(BrowserKind::Chromium).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_floorplan_becomes_a_world_and_a_session_is_taught_in_it_in_firefox() {
    a_floorplan_becomes_a_world_taught_in(BrowserKind::Firefox).await;
}
