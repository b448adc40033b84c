//! Debian's real nginx run with the shipped configuration
//! (`docker/nginx/teachbot.conf`) in front of real `teachbot serve`
//! instances: the end-to-end suites (`proxy_nginx`, `scale_postgres`) and
//! the load bench (`--instances 2`) start it the same way, so it lives
//! here rather than in one of them.
//!
//! Everything nginx writes (its configs, logs, pid and temp folders) stays
//! in a temporary folder of its own, removed when the [`Nginx`] is dropped.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context};

use crate::server::TestClient;
use crate::workspace_root;

/// How many connections nginx's one worker may hold at once. Each WebSocket
/// through the proxy holds two (the client's and the upstream's), and the
/// load bench opens up to a thousand of them beside its REST connections:
/// the 256 these tests started with would refuse connections past about a
/// hundred sockets ("worker_connections are not enough"). The process's
/// open-file limit must allow as many descriptors.
const WORKER_CONNECTIONS: usize = 4096;

/// The upstream names and listen address the shipped file is written with
/// (the compose file's service names), replaced by the test's own.
const SHIPPED_FIRST_UPSTREAM: &str = "server teachbot-1:8080;";
const SHIPPED_SECOND_UPSTREAM: &str = "server teachbot-2:8080;";
const SHIPPED_LISTEN: &str = "listen 8080;";
const SHIPPED_LOG_FOLDER: &str = "/var/log/nginx/";

/// Debian's nginx binary: on the `PATH`, or in `/usr/sbin`, which a
/// non-root user's `PATH` often lacks.
fn nginx_binary() -> anyhow::Result<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain([PathBuf::from("/usr/sbin"), PathBuf::from("/usr/local/sbin")])
        .map(|folder| folder.join("nginx"))
        .find(|candidate| candidate.is_file())
        .context("nginx is not installed (`scripts/setup.sh test` installs Debian's nginx)")
}

/// Replaces `from` with `to` in `text`, which must hold it exactly
/// `expected` times: if the shipped file changes shape, this says so
/// instead of testing something else.
fn replace_counted(text: &str, from: &str, to: &str, expected: usize) -> anyhow::Result<String> {
    let found = text.matches(from).count();
    if found != expected {
        bail!("the shipped config has {found} times {from:?}, expected {expected}");
    }
    Ok(text.replace(from, to))
}

/// The shipped configuration with the test's upstreams, listen address and
/// log folder in place of its own; nothing else changes.
fn instance_config(
    shipped: &str,
    upstreams: &[&str],
    listen: &str,
    log_folder: &Path,
) -> anyhow::Result<String> {
    let (first, rest) = upstreams.split_first().context("at least one upstream")?;
    let config = replace_counted(
        shipped,
        SHIPPED_FIRST_UPSTREAM,
        &format!("server {first};"),
        2,
    )?;
    // The second upstream's line names the rest, one `server` line each.
    let rest: Vec<String> = rest.iter().map(|addr| format!("server {addr};")).collect();
    let config = replace_counted(&config, SHIPPED_SECOND_UPSTREAM, &rest.join("\n    "), 2)?;
    let config = replace_counted(&config, SHIPPED_LISTEN, &format!("listen {listen};"), 1)?;
    replace_counted(
        &config,
        SHIPPED_LOG_FOLDER,
        &format!("{}/", log_folder.display()),
        2,
    )
}

/// A free port on 127.0.0.1 (bound and released: nginx binds it next).
pub fn free_port() -> anyhow::Result<u16> {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").context("bind port 0")?;
    Ok(listener.local_addr().context("local address")?.port())
}

/// nginx in the foreground, run by this test with everything it writes in
/// its own folder.
pub struct Nginx {
    child: Child,
    folder: tempfile::TempDir,
    /// `http://127.0.0.1:PORT`.
    pub base_url: String,
}

impl Nginx {
    /// Starts nginx with the shipped config in front of `upstreams`
    /// (`127.0.0.1:PORT` each) and waits until it answers `/healthz`.
    pub async fn start(upstreams: &[&str]) -> anyhow::Result<Nginx> {
        let binary = nginx_binary()?;
        let shipped_path = workspace_root().join("docker/nginx/teachbot.conf");
        let shipped = std::fs::read_to_string(&shipped_path)
            .with_context(|| format!("read {}", shipped_path.display()))?;
        let folder = tempfile::tempdir().context("nginx folder")?;
        // nginx's workers run as `nobody` under root: they must reach the
        // temp folders nginx makes (and hands to them) inside this one.
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(folder.path(), std::fs::Permissions::from_mode(0o755))
                .context("open the nginx folder to its workers")?;
        }
        let dir = folder.path();
        let port = free_port()?;
        let listen = format!("127.0.0.1:{port}");
        std::fs::write(
            dir.join("teachbot.conf"),
            instance_config(&shipped, upstreams, &listen, dir)?,
        )
        .context("write the instance's teachbot.conf")?;
        // The stand-in for Debian's /etc/nginx/nginx.conf: the main context
        // and an http block that includes the shipped file.
        let d = dir.display();
        let main_config = format!(
            "worker_processes 1;\n\
             pid {d}/nginx.pid;\n\
             error_log {d}/main-error.log notice;\n\
             events {{ worker_connections {WORKER_CONNECTIONS}; }}\n\
             http {{\n\
             \x20   client_body_temp_path {d}/body;\n\
             \x20   proxy_temp_path {d}/proxy;\n\
             \x20   fastcgi_temp_path {d}/fastcgi;\n\
             \x20   uwsgi_temp_path {d}/uwsgi;\n\
             \x20   scgi_temp_path {d}/scgi;\n\
             \x20   include {d}/teachbot.conf;\n\
             }}\n"
        );
        let main_path = dir.join("nginx.conf");
        std::fs::write(&main_path, main_config).context("write nginx.conf")?;
        let output = File::create(dir.join("nginx.out")).context("nginx output file")?;
        let mut child = Command::new(&binary)
            .arg("-p")
            .arg(format!("{d}/"))
            .arg("-e")
            .arg(dir.join("startup-error.log"))
            .arg("-c")
            .arg(&main_path)
            .args(["-g", "daemon off;"])
            .stdin(Stdio::null())
            .stdout(output.try_clone().context("nginx output file")?)
            .stderr(output)
            .spawn()
            .with_context(|| format!("start {}", binary.display()))?;
        let base_url = format!("http://{listen}");
        let deadline = tokio::time::Instant::now() + Duration::from_secs(20);
        loop {
            if let Some(status) = child.try_wait().context("nginx status")? {
                let said = std::fs::read_to_string(dir.join("nginx.out")).unwrap_or_default();
                let startup =
                    std::fs::read_to_string(dir.join("startup-error.log")).unwrap_or_default();
                bail!("nginx exited ({status}):\n{said}\n{startup}");
            }
            if let Ok(answer) = reqwest::get(format!("{base_url}/healthz")).await {
                if answer.status().is_success() {
                    break;
                }
            }
            if tokio::time::Instant::now() > deadline {
                let _ = child.kill();
                bail!("nginx did not answer /healthz within 20 s");
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        Ok(Nginx {
            child,
            folder,
            base_url,
        })
    }

    /// A client that talks to the proxy.
    pub fn client(&self) -> TestClient {
        TestClient::new(&self.base_url)
    }

    /// `ws://127.0.0.1:PORT`, the proxy's WebSocket base.
    pub fn ws_base(&self) -> String {
        self.base_url.replacen("http://", "ws://", 1)
    }

    /// The text of the file `name` in nginx's folder (a log, say), or
    /// empty if there is none yet.
    pub fn read(&self, name: &str) -> String {
        std::fs::read_to_string(self.folder.path().join(name)).unwrap_or_default()
    }

    /// The access log, parsed, line by line.
    pub fn access_log(&self) -> Vec<AccessLine> {
        self.read("teachbot-access.log")
            .lines()
            .map(|line| AccessLine::parse(line).unwrap_or_else(|| panic!("unparsed: {line}")))
            .collect()
    }

    /// Every error log nginx writes for this test, as one text.
    pub fn error_logs(&self) -> String {
        [
            "teachbot-error.log",
            "main-error.log",
            "startup-error.log",
            "nginx.out",
        ]
        .iter()
        .map(|name| self.read(name))
        .collect::<Vec<_>>()
        .join("\n")
    }

    /// Waits until the access log has a line that `accept`s (nginx writes a
    /// request's line once it is done, a socket's once it closes); panics
    /// after 10 s without one, as a test's assertion would.
    pub async fn wait_for_line(&self, accept: impl Fn(&AccessLine) -> bool) -> AccessLine {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(line) = self.access_log().into_iter().find(&accept) {
                return line;
            }
            assert!(
                tokio::time::Instant::now() < deadline,
                "no such line in the access log:\n{}",
                self.read("teachbot-access.log")
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

impl Drop for Nginx {
    fn drop(&mut self) {
        // SIGTERM: the master stops its workers and exits (a SIGKILL would
        // leave the workers running).
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let _ = self.child.wait();
    }
}

/// One line of the shipped `teachbot` log format.
#[derive(Clone, Debug)]
pub struct AccessLine {
    /// The whole line, for messages.
    pub raw: String,
    /// `GET`, `POST`, ...
    pub method: String,
    /// The path, without its query (the shipped format logs none).
    pub uri: String,
    /// The status nginx answered.
    pub status: u16,
    /// The request's length in bytes, body included.
    pub request_length: u64,
    /// The session id in the path, or empty.
    pub session: String,
    /// The instance (or instances, comma-separated) nginx asked, or `-`.
    pub upstream: String,
    /// What each asked instance answered, comma-separated, or `-`.
    pub upstream_status: String,
}

impl AccessLine {
    /// `ADDR [TIME] "METHOD URI PROTO" STATUS BYTES LENGTH TIME
    /// session="ID" upstream="ADDR" upstream_status="CODE" "AGENT"`.
    pub fn parse(raw: &str) -> Option<AccessLine> {
        let (_, rest) = raw.split_once("] \"")?;
        let (request, rest) = rest.split_once("\" ")?;
        let mut request = request.split(' ');
        let method = request.next()?.to_string();
        let uri = request.next()?.to_string();
        let mut numbers = rest.split(' ');
        let status = numbers.next()?.parse().ok()?;
        let _bytes_sent = numbers.next()?;
        let request_length = numbers.next()?.parse().ok()?;
        let quoted = |name: &str| -> Option<String> {
            let (_, after) = rest.split_once(&format!("{name}=\""))?;
            Some(after.split_once('"')?.0.to_string())
        };
        Some(AccessLine {
            raw: raw.to_string(),
            method,
            uri,
            status,
            request_length,
            session: quoted("session")?,
            upstream: quoted("upstream")?,
            upstream_status: quoted("upstream_status")?,
        })
    }
}
