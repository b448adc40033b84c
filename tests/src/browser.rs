//! Debian's headless Chromium driven through ChromeDriver's W3C WebDriver
//! protocol, spoken directly over HTTP with reqwest (a handful of commands is
//! all the page tests need). `scripts/setup.sh` installs `chromium` and
//! `chromium-driver`.

use std::net::TcpListener;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context};
use serde_json::{json, Value};

/// The W3C element key in WebDriver answers.
const ELEMENT_KEY: &str = "element-6066-11e4-a52e-4f735466cecf";

/// A ChromeDriver process and one browser session in it.
pub struct Browser {
    driver: Child,
    http: reqwest::Client,
    session_url: String,
}

impl Browser {
    /// Starts ChromeDriver on a free port and a headless Chromium session;
    /// `fake_microphone` plays a WAV file as the microphone.
    pub async fn start(fake_microphone: Option<&Path>) -> anyhow::Result<Browser> {
        let port = TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
        let driver = Command::new("chromedriver")
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .context("start chromedriver (scripts/setup.sh installs chromium-driver)")?;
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
            bail!("chromedriver did not become ready on port {port}");
        }
        let mut args = vec![
            "--headless=new".to_string(),
            "--no-sandbox".to_string(),
            "--disable-gpu".to_string(),
            "--disable-dev-shm-usage".to_string(),
            "--window-size=1280,900".to_string(),
            "--autoplay-policy=no-user-gesture-required".to_string(),
        ];
        if let Some(wav) = fake_microphone {
            args.push("--use-fake-ui-for-media-stream".to_string());
            args.push("--use-fake-device-for-media-stream".to_string());
            args.push(format!(
                "--use-file-for-fake-audio-capture={}",
                wav.display()
            ));
        }
        let capabilities = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": "/usr/bin/chromium", "args": args},
            "goog:loggingPrefs": {"browser": "ALL"},
        }}});
        let answer: Value = http
            .post(format!("{base}/session"))
            .json(&capabilities)
            .send()
            .await?
            .json()
            .await?;
        let session_id = answer["value"]["sessionId"]
            .as_str()
            .with_context(|| format!("no browser session: {answer}"))?;
        Ok(Browser {
            driver,
            http,
            session_url: format!("{base}/session/{session_id}"),
        })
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

    /// Clicks the first element matching `selector`.
    pub async fn click(&self, selector: &str) -> anyhow::Result<()> {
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
        self.command(
            reqwest::Method::POST,
            &format!("/element/{id}/click"),
            json!({}),
        )
        .await
        .map(|_| ())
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

    /// The browser console's entries so far (ChromeDriver's log endpoint).
    pub async fn console(&self) -> anyhow::Result<Vec<Value>> {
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
        // Chromium goes with its driver.
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}
