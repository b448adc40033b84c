//! A PostgreSQL cluster of its own for tests, as `pg_virtualenv` makes one:
//! `initdb` in a temporary folder, a server on a free port of 127.0.0.1 with
//! password authentication, and nothing left behind when the test process
//! ends, however it ends.
//!
//! PostgreSQL refuses to run as root, so as root the cluster runs as the
//! `postgres` user Debian's package creates (through `setpriv`).
//!
//! **Why a shell stands between:** the server is run by a small `sh` script
//! that reads commands (`stop`, `start`, `kill`) on its standard input. When
//! the test process exits, even by `SIGKILL`, that input closes, and the
//! script stops the server and removes its folder: a test never leaves a
//! server running, and a process-wide cluster in a `static` needs no drop.
//!
//! The cluster runs with `fsync=off`: it is thrown away with the test, and
//! its data need only survive the server's restarts and kills, not the
//! machine's.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The superuser the cluster is made with, and its password.
pub const USER: &str = "teachbot";
/// The superuser's password.
pub const PASSWORD: &str = "teachbot-test-password";

/// How long a start may take before it is said to have failed.
const START_TIMEOUT: Duration = Duration::from_secs(30);

/// The controlling script: `$1` the cluster's folder, `$2` its port.
/// Answers every command with a line once it is done.
const CONTROL_SCRIPT: &str = r#"
dir=$1; port=$2
start() {
    postgres -D "$dir/data" -p "$port" -k "$dir" -c listen_addresses=127.0.0.1 \
        -c fsync=off -c full_page_writes=off -c max_connections=300 \
        -c shared_buffers=32MB >>"$dir/server.log" 2>&1 &
    pid=$!
}
stop() { kill -"$1" "$pid" 2>/dev/null; wait "$pid" 2>/dev/null; }
start
echo started
while read -r command; do
    case $command in
        stop) stop INT ;;
        kill) stop KILL ;;
        start) start ;;
    esac
    echo "$command"
done
stop QUIT
rm -rf "$dir"
"#;

/// A running throw-away cluster.
pub struct Cluster {
    port: u16,
    folder: PathBuf,
    control: Mutex<Control>,
    bin_dir: PathBuf,
    next_database: AtomicU64,
}

struct Control {
    _child: Child,
    input: ChildStdin,
    output: BufReader<ChildStdout>,
}

/// Where Debian keeps the newest installed PostgreSQL's programs, or `None`
/// to find them on `PATH`.
fn postgres_bin_dir() -> Option<PathBuf> {
    let mut versions: Vec<(u32, PathBuf)> = std::fs::read_dir("/usr/lib/postgresql")
        .ok()?
        .filter_map(Result::ok)
        .filter_map(|entry| {
            let version = entry.file_name().to_str()?.parse().ok()?;
            let bin = entry.path().join("bin");
            bin.join("postgres").exists().then_some((version, bin))
        })
        .collect();
    versions.sort();
    versions.pop().map(|(_, bin)| bin)
}

fn running_as_root() -> bool {
    // The effective user id, read without a libc binding.
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|status| {
            status
                .lines()
                .find(|line| line.starts_with("Uid:"))
                .and_then(|line| line.split_whitespace().nth(2).map(|uid| uid == "0"))
        })
        .unwrap_or(false)
}

/// A command that runs `program` as the cluster's owner: `postgres` when
/// this process is root, this process's user otherwise.
fn as_owner(bin_dir: &Path, folder: &Path, program: &str) -> Command {
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut command = if running_as_root() {
        let mut setpriv = Command::new("setpriv");
        setpriv.args([
            "--reuid=postgres",
            "--regid=postgres",
            "--init-groups",
            "--",
            program,
        ]);
        setpriv
    } else {
        Command::new(program)
    };
    // In the cluster's folder: the owner may not be able to enter ours.
    command
        .env("PATH", path)
        .env_remove("PGDATA")
        .current_dir(folder);
    command
}

fn free_port() -> std::io::Result<u16> {
    Ok(TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

impl Cluster {
    /// Makes and starts a cluster; fails with what went wrong (PostgreSQL
    /// not installed, `initdb` refusing, the server not coming up).
    pub fn start() -> Result<Cluster, String> {
        let bin_dir = postgres_bin_dir().unwrap_or_default();
        let folder = tempfile::Builder::new()
            .prefix("throwaway-postgres-")
            .tempdir()
            .map_err(|error| format!("make the cluster's folder: {error}"))?
            .keep();
        let password_file = folder.join("password");
        std::fs::write(&password_file, PASSWORD)
            .map_err(|error| format!("write the password file: {error}"))?;
        if running_as_root() {
            let chowned = Command::new("chown")
                .args(["-R", "postgres:postgres"])
                .arg(&folder)
                .status()
                .map_err(|error| format!("chown the cluster's folder: {error}"))?;
            if !chowned.success() {
                return Err("chown the cluster's folder to postgres failed".into());
            }
        }
        let initdb = as_owner(&bin_dir, &folder, "initdb")
            .arg("-D")
            .arg(folder.join("data"))
            .args(["-U", USER, "--auth=scram-sha-256", "--no-sync"])
            .args(["--encoding=UTF8", "--locale=C.UTF-8"])
            .arg(format!("--pwfile={}", password_file.display()))
            .output()
            .map_err(|error| format!("run initdb (is Debian's postgresql installed?): {error}"))?;
        if !initdb.status.success() {
            return Err(format!(
                "initdb failed: {}",
                String::from_utf8_lossy(&initdb.stderr)
            ));
        }
        let port = free_port().map_err(|error| format!("find a free port: {error}"))?;
        let mut child = as_owner(&bin_dir, &folder, "sh")
            .args(["-c", CONTROL_SCRIPT, "control"])
            .arg(&folder)
            .arg(port.to_string())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|error| format!("start the cluster's control script: {error}"))?;
        let input = child.stdin.take().expect("piped");
        let output = BufReader::new(child.stdout.take().expect("piped"));
        let cluster = Cluster {
            port,
            folder,
            control: Mutex::new(Control {
                _child: child,
                input,
                output,
            }),
            bin_dir,
            next_database: AtomicU64::new(0),
        };
        cluster.read_answer()?;
        cluster.wait_until_ready()?;
        Ok(cluster)
    }

    fn read_answer(&self) -> Result<(), String> {
        let mut control = self.control.lock().unwrap_or_else(|p| p.into_inner());
        let mut line = String::new();
        control
            .output
            .read_line(&mut line)
            .map_err(|error| format!("read the control script: {error}"))?;
        if line.is_empty() {
            return Err("the cluster's control script exited".into());
        }
        Ok(())
    }

    fn command(&self, command: &str) -> Result<(), String> {
        {
            let mut control = self.control.lock().unwrap_or_else(|p| p.into_inner());
            writeln!(control.input, "{command}")
                .and_then(|()| control.input.flush())
                .map_err(|error| format!("tell the control script to {command}: {error}"))?;
        }
        self.read_answer()
    }

    /// Waits until the server accepts connections (`pg_isready`).
    pub fn wait_until_ready(&self) -> Result<(), String> {
        let started = Instant::now();
        loop {
            let ready = Command::new(self.bin_dir.join("pg_isready"))
                .args(["-q", "-h", "127.0.0.1", "-p", &self.port.to_string()])
                .status();
            let ready = match ready {
                Ok(status) => status.success(),
                // Not in Debian's folder: from PATH.
                Err(_) => Command::new("pg_isready")
                    .args(["-q", "-h", "127.0.0.1", "-p", &self.port.to_string()])
                    .status()
                    .is_ok_and(|status| status.success()),
            };
            if ready {
                return Ok(());
            }
            if started.elapsed() > START_TIMEOUT {
                let log =
                    std::fs::read_to_string(self.folder.join("server.log")).unwrap_or_default();
                return Err(format!(
                    "the server did not accept connections within {START_TIMEOUT:?}: {log}"
                ));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// The port the server listens on, on 127.0.0.1.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// The URL of `database` as the superuser.
    pub fn url(&self, database: &str) -> String {
        format!(
            "postgres://{USER}:{PASSWORD}@127.0.0.1:{}/{database}",
            self.port
        )
    }

    /// Creates a new, empty database and returns its URL; each call a new
    /// name, so tests sharing the cluster never share a database.
    pub fn create_database(&self) -> Result<String, String> {
        let name = format!(
            "test_{}_{}",
            std::process::id(),
            self.next_database.fetch_add(1, Ordering::Relaxed)
        );
        let mut createdb = Command::new(self.bin_dir.join("createdb"));
        if !self.bin_dir.join("createdb").exists() {
            createdb = Command::new("createdb");
        }
        let created = createdb
            .args(["-h", "127.0.0.1", "-p", &self.port.to_string(), "-U", USER])
            .arg(&name)
            .env("PGPASSWORD", PASSWORD)
            .output()
            .map_err(|error| format!("run createdb: {error}"))?;
        if !created.status.success() {
            return Err(format!(
                "createdb {name} failed: {}",
                String::from_utf8_lossy(&created.stderr)
            ));
        }
        Ok(self.url(&name))
    }

    /// Stops the server as an administrator would (`SIGINT`, a fast
    /// shutdown: connections are cut, committed data kept).
    pub fn stop(&self) -> Result<(), String> {
        self.command("stop")
    }

    /// Kills the server with `SIGKILL`, as a crash would.
    pub fn kill(&self) -> Result<(), String> {
        self.command("kill")
    }

    /// Starts a stopped or killed server again on the same port and data,
    /// and waits until it accepts connections.
    pub fn restart(&self) -> Result<(), String> {
        self.command("start")?;
        self.wait_until_ready()
    }
}
