//! End-to-end helpers: build the real `teachbot` binary once per test process,
//! run it, and read what it wrote.
//!
//! Cargo only hands a package's own integration tests the path of its
//! binaries (`CARGO_BIN_EXE_<name>`); this crate is another package, so it
//! builds the binary the way a user would, with `cargo build -p teachbot`, and
//! finds it under the workspace's target folder.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use anyhow::Context;

pub mod browser;
pub mod floorplans;
pub mod listen;
pub mod nginx;
pub mod server;
pub mod speech;

/// The workspace root: the parent of this crate's folder.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the e2e crate sits inside the workspace")
        .to_path_buf()
}

/// The Cargo profile matching this build: the suite runs with `--release`, and
/// the binary it drives should be built the same way.
fn profile_folder() -> &'static str {
    if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    }
}

/// The target folder: `CARGO_TARGET_DIR` if set (a relative one is taken from
/// the workspace root, where the build below runs), else `<root>/target`.
fn target_dir() -> PathBuf {
    let root = workspace_root();
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) if !dir.is_empty() => root.join(dir),
        _ => root.join("target"),
    }
}

/// Builds the `teachbot` binary (once per process) and returns its path.
/// Panics with Cargo's output if the build fails: no test can run without it.
pub fn teachbot_binary() -> PathBuf {
    static BINARY: OnceLock<PathBuf> = OnceLock::new();
    BINARY
        .get_or_init(|| {
            let mut build = Command::new(env!("CARGO"));
            build
                .current_dir(workspace_root())
                .args(["build", "-p", "teachbot", "--bin", "teachbot"]);
            if !cfg!(debug_assertions) {
                build.arg("--release");
            }
            let output = build
                .output()
                .expect("cargo can be started to build teachbot");
            assert!(
                output.status.success(),
                "cargo build of teachbot failed ({}):\n{}",
                output.status,
                String::from_utf8_lossy(&output.stderr)
            );
            let binary = target_dir()
                .join(profile_folder())
                .join(format!("teachbot{}", std::env::consts::EXE_SUFFIX));
            assert!(
                binary.is_file(),
                "cargo built teachbot but {} is not there",
                binary.display()
            );
            binary
        })
        .clone()
}

/// What one run of the binary did.
#[derive(Debug)]
pub struct TeachbotRun {
    /// Whether it exited with status 0.
    pub succeeded: bool,
    /// The exit status, for messages.
    pub status: String,
    /// Standard output, lossily decoded.
    pub stdout: String,
    /// Standard error, lossily decoded.
    pub stderr: String,
}

impl From<Output> for TeachbotRun {
    fn from(output: Output) -> TeachbotRun {
        TeachbotRun {
            succeeded: output.status.success(),
            status: output.status.to_string(),
            stdout: String::from_utf8_lossy(&output.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
        }
    }
}

impl TeachbotRun {
    /// Both streams, for assertion messages.
    pub fn transcript(&self) -> String {
        format!(
            "status: {}\n--- stdout\n{}--- stderr\n{}",
            self.status, self.stdout, self.stderr
        )
    }
}

/// Runs `teachbot` with `args` from the workspace root and waits for it.
/// stderr is not a terminal, so the runner shows no progress bar.
pub fn run_teachbot<I, S>(args: I) -> anyhow::Result<TeachbotRun>
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let binary = teachbot_binary();
    let output = Command::new(&binary)
        .current_dir(workspace_root())
        .args(args)
        .output()
        .with_context(|| format!("run {}", binary.display()))?;
    Ok(output.into())
}

/// Runs `teachbot experiment` with `args` plus `--out out_dir`.
pub fn run_experiment(args: &[&str], out_dir: &Path) -> anyhow::Result<TeachbotRun> {
    let mut all: Vec<&OsStr> = vec![OsStr::new("experiment")];
    all.extend(args.iter().map(OsStr::new));
    all.push(OsStr::new("--out"));
    all.push(out_dir.as_os_str());
    run_teachbot(all)
}

/// Reads and parses `summary.json` in `out_dir`.
pub fn read_summary(out_dir: &Path) -> anyhow::Result<serde_json::Value> {
    let path = out_dir.join("summary.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parse {}", path.display()))
}

/// The eight bytes every PNG file starts with.
pub const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// Whether the file at `path` exists and starts with the PNG signature.
pub fn is_png_file(path: &Path) -> bool {
    std::fs::read(path).is_ok_and(|bytes| bytes.starts_with(&PNG_SIGNATURE))
}
