//! Takes the README's screenshots of the teaching page in the middle of
//! learning, from the real server in Debian's headless Chromium:
//!
//! ```text
//! cargo run --release -p teachbot-e2e --bin page-screenshots -- docs
//! ```
//!
//! Writes `page-first-view.png` (what a newcomer meets: the tasks drawn,
//! the languages with their voice, the three steps), `page-learning.png` (desktop, an English session on t1 after a batch
//! of learning episodes, one more running live at 1x with a spoken-word
//! qualifier just heard) and `page-tablet.png` (an upright tablet, a Korean
//! session on t2 during a trace).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use serde_json::json;
use teachbot_e2e::browser::{Browser, BrowserKind, BrowserOptions};
use teachbot_e2e::server::TestServer;

const WAIT: Duration = Duration::from_secs(120);

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let out_dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "docs".into()));
    std::fs::create_dir_all(&out_dir).with_context(|| format!("create {}", out_dir.display()))?;
    let temp = tempfile::tempdir()?;
    let server = TestServer::start(&temp.path().join("teachbot.db")).await?;

    // Tall enough for the charts and the episode list.
    let desktop = Browser::start_with(BrowserOptions {
        window: (1280, 1500),
        ..BrowserOptions::desktop(BrowserKind::Chromium)
    })
    .await?;
    // The first view, at a laptop's height, with "advanced" open.
    desktop.set_viewport(1280, 960).await?;
    desktop.open(&format!("{}/", server.base_url)).await?;
    desktop.wait_until_first_view(WAIT).await?;
    desktop.click("#advanced summary").await?;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let path = out_dir.join("page-first-view.png");
    std::fs::write(&path, desktop.screenshot().await?)?;
    println!("wrote {}", path.display());
    // The new world view: the README's wing, start and goal typed in,
    // the laser scan and the route drawn.
    desktop.click("#new-world-open").await?;
    let wing = teachbot_e2e::workspace_root().join("docs/floorplans/wing.png");
    desktop
        .send_keys("#nw-file", &wing.display().to_string())
        .await?;
    for (field, value) in [
        ("#nw-width", "40"),
        ("#nw-name", "wing"),
        ("#nw-start-x", "-15"),
        ("#nw-start-y", "0"),
        ("#nw-goal-x", "18"),
        ("#nw-goal-y", "0"),
    ] {
        desktop.send_keys(field, value).await?;
    }
    desktop
        .wait_until(
            "the goal reachable",
            "return document.getElementById('nw-status').textContent.includes('reachable');",
            WAIT,
        )
        .await?;
    let path = out_dir.join("page-new-world.png");
    std::fs::write(&path, desktop.screenshot().await?)?;
    println!("wrote {}", path.display());
    desktop.click("#nw-back").await?;
    desktop.set_viewport(1280, 1500).await?;
    desktop
        .create_session_on_page(&server.base_url, "t1", "en", WAIT)
        .await?;
    desktop
        .execute(
            "document.getElementById('batch').value = '8'; document.getElementById('speed').value = '0';",
            json!([]),
        )
        .await?;
    desktop.click("#start-batch").await?;
    desktop
        .wait_until(
            "eight episodes",
            "return document.querySelectorAll('#episode-table tbody tr').length >= 8 && document.getElementById('phase').textContent === 'idle';",
            WAIT,
        )
        .await?;
    desktop
        .execute("document.getElementById('speed').value = '1';", json!([]))
        .await?;
    desktop.click("#start-learn").await?;
    tokio::time::sleep(Duration::from_secs(5)).await;
    say(&desktop, "good").await?;
    tokio::time::sleep(Duration::from_secs(2)).await;
    let path = out_dir.join("page-learning.png");
    std::fs::write(&path, desktop.screenshot().await?)?;
    println!("wrote {}", path.display());
    drop(desktop);

    let tablet = Browser::start_with(BrowserOptions {
        window: (768, 1024),
        ..BrowserOptions::desktop(BrowserKind::Chromium)
    })
    .await?;
    tablet
        .create_session_on_page(&server.base_url, "t2", "ko", WAIT)
        .await?;
    tablet.click("#start-trace").await?;
    tablet.click("[data-action=forward]").await?;
    tokio::time::sleep(Duration::from_secs(6)).await;
    say(&tablet, "좋아").await?;
    tokio::time::sleep(Duration::from_secs(2)).await;
    let path = out_dir.join("page-tablet.png");
    std::fs::write(&path, tablet.screenshot().await?)?;
    println!("wrote {}", path.display());
    Ok(())
}

/// Types `text` into the transcript box and sends it, as a teacher would.
async fn say(browser: &Browser, text: &str) -> anyhow::Result<()> {
    browser
        .execute(
            "document.getElementById('say-text').value = arguments[0]; document.getElementById('say-form').requestSubmit();",
            json!([text]),
        )
        .await
        .map(|_| ())
}
