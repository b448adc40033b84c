//! Headless browsers driven through the W3C WebDriver protocol, spoken
//! directly over HTTP with reqwest (a handful of commands is all the page
//! tests need): Debian's Chromium through ChromeDriver, and Debian's Firefox
//! ESR through geckodriver. `scripts/setup.sh` installs `chromium`,
//! `chromium-driver` and `firefox-esr`, and builds geckodriver from crates.io
//! into the cache.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context};
use serde_json::{json, Value};

/// The W3C element key in WebDriver answers.
const ELEMENT_KEY: &str = "element-6066-11e4-a52e-4f735466cecf";

/// The geckodriver version `scripts/setup.sh` builds into the cache.
const GECKODRIVER_VERSION: &str = "0.37.1";

/// The axe-core version `scripts/setup.sh` installs into the cache from npm.
const AXE_CORE_VERSION: &str = "4.14.1";

/// Which browser.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BrowserKind {
    /// Debian's `chromium` through `chromedriver`.
    Chromium,
    /// Debian's `firefox-esr` through geckodriver.
    Firefox,
}

/// How to start a browser.
#[derive(Clone, Debug)]
pub struct BrowserOptions {
    /// Which browser.
    pub kind: BrowserKind,
    /// Chromium only: a WAV file played as the microphone.
    pub fake_microphone: Option<PathBuf>,
    /// Window width and height, CSS pixels.
    pub window: (u32, u32),
}

impl BrowserOptions {
    /// A desktop-sized window of `kind`, no microphone.
    pub fn desktop(kind: BrowserKind) -> BrowserOptions {
        BrowserOptions {
            kind,
            fake_microphone: None,
            window: (1280, 900),
        }
    }
}

/// The cache `scripts/setup.sh` installs into.
fn cache_dir() -> PathBuf {
    std::env::var_os("TEACHBOT_CACHE")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|home| Path::new(&home).join(".cache/teachbot")))
        .unwrap_or_default()
}

/// axe-core's browser script, as `scripts/setup.sh` installed it.
fn axe_core_script() -> anyhow::Result<String> {
    let path = cache_dir().join(format!(
        "axe-core-{AXE_CORE_VERSION}/node_modules/axe-core/axe.min.js"
    ));
    std::fs::read_to_string(&path).with_context(|| {
        format!(
            "read {} (scripts/setup.sh test installs axe-core)",
            path.display()
        )
    })
}

/// The geckodriver `scripts/setup.sh` built, or one on the PATH.
fn geckodriver_path() -> PathBuf {
    let built = cache_dir().join(format!("geckodriver-{GECKODRIVER_VERSION}/bin/geckodriver"));
    if built.is_file() {
        built
    } else {
        PathBuf::from("geckodriver")
    }
}

/// A WebDriver process and one browser session in it.
pub struct Browser {
    driver: Child,
    http: reqwest::Client,
    driver_port: u16,
    session_id: String,
    session_url: String,
    /// Which browser this is.
    pub kind: BrowserKind,
}

impl Browser {
    /// Starts ChromeDriver on a free port and a headless Chromium session at
    /// desktop size; `fake_microphone` plays a WAV file as the microphone.
    pub async fn start(fake_microphone: Option<&Path>) -> anyhow::Result<Browser> {
        Browser::start_with(BrowserOptions {
            fake_microphone: fake_microphone.map(Path::to_path_buf),
            ..BrowserOptions::desktop(BrowserKind::Chromium)
        })
        .await
    }

    /// Starts the driver of `options.kind` on a free port and a headless
    /// browser session in it.
    pub async fn start_with(options: BrowserOptions) -> anyhow::Result<Browser> {
        let port = TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
        let mut driver = match options.kind {
            BrowserKind::Chromium => Command::new("chromedriver")
                .arg(format!("--port={port}"))
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .context("start chromedriver (scripts/setup.sh installs chromium-driver)")?,
            BrowserKind::Firefox => Command::new(geckodriver_path())
                .args(["--port", &port.to_string(), "--log", "error"])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .context("start geckodriver (scripts/setup.sh builds it into the cache)")?,
        };
        let http = reqwest::Client::new();
        let base = format!("http://127.0.0.1:{port}");
        let mut ready = false;
        for _ in 0..100 {
            if let Ok(response) = http.get(format!("{base}/status")).send().await {
                if let Ok(status) = response.json::<Value>().await {
                    if status["value"]["ready"] == true {
                        ready = true;
                        break;
                    }
                }
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        if !ready {
            let _ = driver.kill();
            let _ = driver.wait();
            bail!(
                "the {:?} driver did not become ready on port {port}",
                options.kind
            );
        }
        let (width, height) = options.window;
        let capabilities = match options.kind {
            BrowserKind::Chromium => {
                let mut args = vec![
                    "--headless=new".to_string(),
                    "--no-sandbox".to_string(),
                    "--disable-gpu".to_string(),
                    "--disable-dev-shm-usage".to_string(),
                    // Without these Chromium keeps trying hosts this closed
                    // network refuses.
                    "--disable-background-networking".to_string(),
                    "--disable-component-update".to_string(),
                    format!("--window-size={width},{height}"),
                    "--autoplay-policy=no-user-gesture-required".to_string(),
                ];
                if let Some(wav) = &options.fake_microphone {
                    args.push("--use-fake-ui-for-media-stream".to_string());
                    args.push("--use-fake-device-for-media-stream".to_string());
                    args.push(format!(
                        "--use-file-for-fake-audio-capture={}",
                        wav.display()
                    ));
                }
                json!({"capabilities": {"alwaysMatch": {
                    "browserName": "chrome",
                    "goog:chromeOptions": {"binary": "/usr/bin/chromium", "args": args},
                    "goog:loggingPrefs": {"browser": "ALL"},
                }}})
            }
            BrowserKind::Firefox => {
                if options.fake_microphone.is_some() {
                    bail!("a fake microphone file is a Chromium option");
                }
                json!({"capabilities": {"alwaysMatch": {
                    "browserName": "firefox",
                    "moz:firefoxOptions": {
                        "binary": "/usr/bin/firefox-esr",
                        "args": ["-headless", format!("-width={width}"), format!("-height={height}")],
                        // No update checks, telemetry or remote settings on
                        // a closed network.
                        "prefs": {
                            "app.update.enabled": false,
                            "datareporting.policy.dataSubmissionEnabled": false,
                            "toolkit.telemetry.enabled": false,
                            "browser.shell.checkDefaultBrowser": false,
                            "network.captive-portal-service.enabled": false,
                        },
                    },
                }}})
            }
        };
        let answer: Value = http
            .post(format!("{base}/session"))
            .json(&capabilities)
            .send()
            .await?
            .json()
            .await?;
        let Some(session_id) = answer["value"]["sessionId"].as_str() else {
            let _ = driver.kill();
            let _ = driver.wait();
            bail!("no browser session: {answer}");
        };
        let browser = Browser {
            driver,
            http,
            driver_port: port,
            session_id: session_id.to_string(),
            session_url: format!("{base}/session/{session_id}"),
            kind: options.kind,
        };
        // Headless windows ignore some size flags; set the inner size exactly.
        browser.set_viewport(width, height).await?;
        Ok(browser)
    }

    /// Resizes the window so the page's viewport is `width` x `height`.
    pub async fn set_viewport(&self, width: u32, height: u32) -> anyhow::Result<()> {
        self.command(
            reqwest::Method::POST,
            "/window/rect",
            json!({"width": width, "height": height}),
        )
        .await?;
        let inner = self
            .execute("return [window.innerWidth, window.innerHeight];", json!([]))
            .await?;
        let inner_width = inner[0].as_u64().unwrap_or(width as u64) as i64;
        let inner_height = inner[1].as_u64().unwrap_or(height as u64) as i64;
        // The outer frame takes some pixels in some browsers: grow by them.
        let extra_width = width as i64 - inner_width;
        let extra_height = height as i64 - inner_height;
        if extra_width != 0 || extra_height != 0 {
            self.command(
                reqwest::Method::POST,
                "/window/rect",
                json!({"width": width as i64 + extra_width, "height": height as i64 + extra_height}),
            )
            .await?;
        }
        Ok(())
    }

    async fn command(
        &self,
        method: reqwest::Method,
        path: &str,
        body: Value,
    ) -> anyhow::Result<Value> {
        let mut request = self
            .http
            .request(method, format!("{}{path}", self.session_url));
        if !body.is_null() {
            request = request.json(&body);
        }
        let answer: Value = request.send().await?.json().await?;
        if answer["value"]["error"].is_string() {
            bail!("webdriver {path}: {}", answer["value"]);
        }
        Ok(answer["value"].clone())
    }

    /// Opens `url`.
    pub async fn open(&self, url: &str) -> anyhow::Result<()> {
        self.command(reqwest::Method::POST, "/url", json!({"url": url}))
            .await
            .map(|_| ())
    }

    /// Runs `script` (a function body; `arguments` holds `args`) in the page.
    pub async fn execute(&self, script: &str, args: Value) -> anyhow::Result<Value> {
        self.command(
            reqwest::Method::POST,
            "/execute/sync",
            json!({"script": script, "args": args}),
        )
        .await
    }

    /// Runs `script` (a function body whose last argument is the callback
    /// that ends it) in the page and returns what it passed the callback.
    pub async fn execute_async(&self, script: &str, args: Value) -> anyhow::Result<Value> {
        self.command(
            reqwest::Method::POST,
            "/execute/async",
            json!({"script": script, "args": args}),
        )
        .await
    }

    /// Fails the test if axe-core finds an accessibility violation on the
    /// page as it is now; `when` says which view it was.
    pub async fn assert_accessible(&self, when: &str) {
        let violations = self
            .accessibility_violations()
            .await
            .unwrap_or_else(|error| panic!("axe-core on {when}: {error}"));
        assert!(
            violations.is_empty(),
            "{} accessibility violations on {when} in {:?}: {}",
            violations.len(),
            self.kind,
            serde_json::to_string_pretty(&violations).unwrap_or_default()
        );
    }

    /// The accessibility violations axe-core finds on the page as it is now
    /// (every rule of axe's default set: WCAG 2 A and AA, and its best
    /// practices), each as `{id, impact, help, nodes}`.
    pub async fn accessibility_violations(&self) -> anyhow::Result<Vec<Value>> {
        let loaded = self
            .execute("return typeof window.axe === 'object';", json!([]))
            .await?;
        if loaded != true {
            let script = axe_core_script()?;
            self.execute(&format!("{script}\nreturn true;"), json!([]))
                .await
                .context("inject axe-core")?;
        }
        let answer = self
            .execute_async(
                "const done = arguments[arguments.length - 1];\
                 window.axe.run(document, {resultTypes: ['violations']})\
                   .then((result) => done({passed: result.passes.length, violations: result.violations.map((v) => ({id: v.id, impact: v.impact, help: v.help,\
                     nodes: v.nodes.map((n) => n.target.join(' ') + ': ' + n.failureSummary)}))}))\
                   .catch((error) => done({error: String(error)}));",
                json!([]),
            )
            .await?;
        if let Some(error) = answer.get("error") {
            bail!("axe-core failed: {error}");
        }
        // A run that checked nothing would find nothing: a page this size
        // passes dozens of rules.
        let passed = answer["passed"].as_u64().unwrap_or(0);
        if passed < 10 {
            bail!("axe-core passed only {passed} rules: did it run? {answer}");
        }
        Ok(answer["violations"].as_array().cloned().unwrap_or_default())
    }

    /// The id (or, without one, the tag and name) of the focused element.
    pub async fn focused(&self) -> anyhow::Result<String> {
        let value = self
            .execute(
                "const e = document.activeElement; if (!e) return ''; \
                 return e.id || `${e.tagName.toLowerCase()}[name=${e.getAttribute('name') || ''}][value=${e.getAttribute('value') || ''}]`;",
                json!([]),
            )
            .await?;
        Ok(value.as_str().unwrap_or_default().to_string())
    }

    /// Presses Tab until the element matching `selector` has the focus, at
    /// most `most` times; returns what had the focus on the way, in order.
    pub async fn tab_to(&self, selector: &str, most: usize) -> anyhow::Result<Vec<String>> {
        self.move_focus_to(selector, most, false).await
    }

    /// [`Browser::tab_to`] backwards, with Shift+Tab.
    pub async fn tab_back_to(&self, selector: &str, most: usize) -> anyhow::Result<Vec<String>> {
        self.move_focus_to(selector, most, true).await
    }

    async fn move_focus_to(
        &self,
        selector: &str,
        most: usize,
        backwards: bool,
    ) -> anyhow::Result<Vec<String>> {
        let mut path = Vec::new();
        for _ in 0..most {
            if backwards {
                self.press_chord("\u{E008}", "\u{E004}").await?;
            } else {
                self.press_key("\u{E004}").await?;
            }
            path.push(self.focused().await?);
            let there = self
                .execute(
                    "return document.activeElement === document.querySelector(arguments[0]);",
                    json!([selector]),
                )
                .await?;
            if there == true {
                return Ok(path);
            }
        }
        bail!("{selector} took no focus in {most} presses of Tab (backwards: {backwards}); the focus went {path:?}")
    }

    /// Presses `key` with `modifier` held (Shift is `"\u{E008}"`).
    pub async fn press_chord(&self, modifier: &str, key: &str) -> anyhow::Result<()> {
        self.perform(json!([{
            "type": "key",
            "id": "keyboard",
            "actions": [
                {"type": "keyDown", "value": modifier},
                {"type": "keyDown", "value": key},
                {"type": "keyUp", "value": key},
                {"type": "keyUp", "value": modifier},
            ],
        }]))
        .await
    }

    /// Holds one key down for `hold`, then releases it, on the focused element.
    pub async fn hold_key(&self, key: &str, hold: Duration) -> anyhow::Result<()> {
        self.perform(json!([{
            "type": "key",
            "id": "keyboard",
            "actions": [
                {"type": "keyDown", "value": key},
                {"type": "pause", "duration": hold.as_millis() as u64},
                {"type": "keyUp", "value": key},
            ],
        }]))
        .await
    }

    /// Performs WebDriver input `sources` (keys, a pointer), then releases
    /// whatever they left pressed.
    async fn perform(&self, sources: Value) -> anyhow::Result<()> {
        self.command(
            reqwest::Method::POST,
            "/actions",
            json!({ "actions": sources }),
        )
        .await?;
        self.command(reqwest::Method::DELETE, "/actions", Value::Null)
            .await
            .map(|_| ())
    }

    /// The WebDriver id of the first element matching `selector`.
    async fn element_id(&self, selector: &str) -> anyhow::Result<String> {
        let element = self
            .command(
                reqwest::Method::POST,
                "/element",
                json!({"using": "css selector", "value": selector}),
            )
            .await
            .with_context(|| format!("find {selector}"))?;
        let id = element[ELEMENT_KEY]
            .as_str()
            .with_context(|| format!("no element id for {selector}: {element}"))?
            .to_string();
        Ok(id)
    }

    /// Clicks the first element matching `selector`.
    pub async fn click(&self, selector: &str) -> anyhow::Result<()> {
        let id = self.element_id(selector).await?;
        self.command(
            reqwest::Method::POST,
            &format!("/element/{id}/click"),
            json!({}),
        )
        .await
        .map(|_| ())
    }

    /// Types `text` into the first element matching `selector` (WebDriver's
    /// element send keys). For an `<input type=file>`, `text` is the
    /// absolute path of the file to pick.
    pub async fn send_keys(&self, selector: &str, text: &str) -> anyhow::Result<()> {
        let id = self.element_id(selector).await?;
        self.command(
            reqwest::Method::POST,
            &format!("/element/{id}/value"),
            json!({ "text": text }),
        )
        .await
        .with_context(|| format!("type into {selector}"))
        .map(|_| ())
    }

    /// Presses the mouse at the first of `points` (CSS pixels of the
    /// viewport, which must show them), moves it through the others, and
    /// releases it at the last: one point is a click, two or more a drag.
    pub async fn pointer_path(&self, points: &[(i64, i64)]) -> anyhow::Result<()> {
        let Some((&(x, y), rest)) = points.split_first() else {
            bail!("a pointer path needs a point");
        };
        let mut actions = vec![
            json!({"type": "pointerMove", "origin": "viewport", "x": x, "y": y}),
            json!({"type": "pointerDown", "button": 0}),
        ];
        for &(x, y) in rest {
            actions.push(json!({"type": "pointerMove", "origin": "viewport", "x": x, "y": y, "duration": 50}));
        }
        actions.push(json!({"type": "pointerUp", "button": 0}));
        self.perform(json!([{
            "type": "pointer",
            "id": "mouse",
            "parameters": {"pointerType": "mouse"},
            "actions": actions,
        }]))
        .await
    }

    /// Opens the teaching page at `base_url`, creates a session on `world`
    /// in `language` with the page's form, and waits until its live socket
    /// is connected.
    pub async fn create_session_on_page(
        &self,
        base_url: &str,
        world: &str,
        language: &str,
        timeout: Duration,
    ) -> anyhow::Result<()> {
        self.open(&format!("{base_url}/")).await?;
        self.wait_until_first_view(timeout).await?;
        self.click(&format!("input[name=world][value={world}]"))
            .await?;
        self.click(&format!("input[name=language][value={language}]"))
            .await?;
        self.click("#create").await?;
        self.wait_until_teaching(timeout).await
    }

    /// Waits until the teaching view shows and its live socket is connected.
    pub async fn wait_until_teaching(&self, timeout: Duration) -> anyhow::Result<()> {
        self.wait_until(
            "the teaching view",
            "return !document.getElementById('teach').hidden && document.getElementById('connection').textContent === 'connected';",
            timeout,
        )
        .await
        .map(|_| ())
    }

    /// Opens the page of the server at `base_url` and waits for its first
    /// view.
    pub async fn open_first_view(&self, base_url: &str, timeout: Duration) -> anyhow::Result<()> {
        self.open(&format!("{base_url}/")).await?;
        self.wait_until_first_view(timeout).await
    }

    /// Waits until the first view shows every task with its picture and
    /// every language.
    pub async fn wait_until_first_view(&self, timeout: Duration) -> anyhow::Result<()> {
        self.wait_until(
            "the first view",
            "return document.querySelectorAll('input[name=world]').length >= 4 \
               && document.querySelectorAll('input[name=language]').length >= 3;",
            timeout,
        )
        .await
        .map(|_| ())
    }

    /// Presses and releases one key on the focused element; `key` is a
    /// character or a WebDriver key code (`"\u{E014}"` is the right arrow).
    pub async fn press_key(&self, key: &str) -> anyhow::Result<()> {
        self.perform(json!([{
            "type": "key",
            "id": "keyboard",
            "actions": [{"type": "keyDown", "value": key}, {"type": "keyUp", "value": key}],
        }]))
        .await
    }

    /// Presses the mouse on the first element matching `selector`, holds it
    /// for `hold`, and releases it: a real press-and-hold, with pointer
    /// events, as a person holds a push-to-talk button.
    pub async fn press_and_hold(&self, selector: &str, hold: Duration) -> anyhow::Result<()> {
        let id = self.element_id(selector).await?;
        self.perform(json!([{
            "type": "pointer",
            "id": "mouse",
            "parameters": {"pointerType": "mouse"},
            "actions": [
                {"type": "pointerMove", "origin": {ELEMENT_KEY: id}, "x": 0, "y": 0},
                {"type": "pointerDown", "button": 0},
                {"type": "pause", "duration": hold.as_millis() as u64},
                {"type": "pointerUp", "button": 0},
            ],
        }]))
        .await
    }

    /// Waits until `script` returns something truthy, and returns it.
    pub async fn wait_until(
        &self,
        what: &str,
        script: &str,
        timeout: Duration,
    ) -> anyhow::Result<Value> {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let value = self.execute(script, json!([])).await?;
            let truthy = match &value {
                Value::Null => false,
                Value::Bool(b) => *b,
                Value::Number(n) => n.as_f64() != Some(0.0),
                Value::String(s) => !s.is_empty(),
                _ => true,
            };
            if truthy {
                return Ok(value);
            }
            if tokio::time::Instant::now() > deadline {
                bail!("timed out waiting for {what}");
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    /// The browser console's entries so far (ChromeDriver's log endpoint;
    /// geckodriver has none, so Firefox answers an empty list and the tests
    /// rely on the page's own error banner there).
    pub async fn console(&self) -> anyhow::Result<Vec<Value>> {
        if self.kind == BrowserKind::Firefox {
            return Ok(Vec::new());
        }
        let value = self
            .command(reqwest::Method::POST, "/se/log", json!({"type": "browser"}))
            .await?;
        Ok(value.as_array().cloned().unwrap_or_default())
    }

    /// A PNG screenshot of the window.
    pub async fn screenshot(&self) -> anyhow::Result<Vec<u8>> {
        use base64::Engine as _;
        let value = self
            .command(reqwest::Method::GET, "/screenshot", Value::Null)
            .await?;
        let encoded = value.as_str().context("screenshot is not a string")?;
        Ok(base64::engine::general_purpose::STANDARD.decode(encoded)?)
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        // Ending the session closes the browser (geckodriver's Firefox would
        // outlive a killed driver); then the driver goes. Drop cannot await,
        // so the DELETE is written by hand on a plain socket.
        if let Ok(mut stream) = TcpStream::connect(("127.0.0.1", self.driver_port)) {
            let _ = stream.set_read_timeout(Some(Duration::from_secs(10)));
            let request = format!(
                "DELETE /session/{} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
                self.session_id, self.driver_port
            );
            if stream.write_all(request.as_bytes()).is_ok() {
                let mut answer = Vec::new();
                let _ = stream.read_to_end(&mut answer);
            }
        }
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}
