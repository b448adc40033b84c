//! SQLite persistence of sessions, episodes, steps, states and utterances.
//!
//! Read in this order:
//! - [`rows`]: the plain structs that cross the boundary.
//! - `Store::open` below: the pool, its pragmas and the migrations.
//! - `sessions.rs`, `episodes.rs`, `steps.rs`, `states.rs`, `utterances.rs`:
//!   the statements, one table a file, each an `impl Store` block.
//! - [`writer`]: a task that batches step rows so logging never slows learning.
//!
//! **Invariant:** only this module writes SQL. Rows hold no core types; the
//! service converts them by hand.
//!
//! **Durability:** the database runs in WAL mode with `synchronous=NORMAL`. A
//! committed transaction survives the process being killed (even `kill -9`);
//! the last few may be lost to a power cut, which we do not promise to survive.
//! An episode's end, its last steps and the session's whole state table commit
//! in one transaction, so after a crash the Q-table on disk is the one of the
//! last ended episode.

mod episodes;
mod error;
#[cfg(test)]
mod fixtures;
mod readings;
pub mod rows;
mod sessions;
mod states;
mod steps;
mod utterances;
mod worlds;
pub mod writer;

use std::str::FromStr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use sqlx::migrate::Migrator;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::SqlitePool;

pub use error::{StorageFault, StoreError};
pub use rows::{
    EpisodeEndRow, EpisodeRow, EpisodeStartRow, EpisodeStatus, SessionRow, StateRow, StepRow,
    UtteranceRow, WorldDelete, WorldInsert, WorldRow, WorldSourceRow,
};
pub use writer::{spawn_writer, WriteCommand, WriterHandle, WriterParams};

/// The schema, embedded at build time from the workspace's `migrations/`.
static MIGRATOR: Migrator = sqlx::migrate!("../migrations");

/// How long a statement waits for another connection's write lock before it
/// fails with "database is locked".
const BUSY_TIMEOUT: Duration = Duration::from_secs(5);

/// Connections in the pool. SQLite writes one transaction at a time however
/// many there are; the rest serve readers, which WAL lets run beside a writer.
const MAX_CONNECTIONS: u32 = 8;

/// The statement that opens every writing transaction. `IMMEDIATE` takes the
/// write lock up front, so a transaction waits (up to `BUSY_TIMEOUT`) for
/// another writer instead of failing when it upgrades from reading.
const BEGIN_WRITE: &str = "BEGIN IMMEDIATE";

/// A handle on the database: a pool of connections, cheap to clone.
#[derive(Clone, Debug)]
pub struct Store {
    pool: SqlitePool,
    retired: Arc<RetiredConnections>,
}

/// Which connections the pool must close rather than hand out again: those
/// opened before the last storage fault. SQLite opens a file on a read-only
/// file system read-only and keeps it so for the connection's life, so a
/// connection from before the fault would go on failing after the file is
/// writable again; a fresh one sees the file as it is now.
#[derive(Debug)]
struct RetiredConnections {
    /// The pool's time origin.
    origin: Instant,
    /// Milliseconds after `origin` before which every opened connection is
    /// retired; 0 for none.
    opened_before_ms: AtomicU64,
}

impl RetiredConnections {
    /// Whether a connection `age` old is still to be used.
    fn keeps(&self, age: Duration) -> bool {
        let opened_before_ms = self.opened_before_ms.load(Ordering::Relaxed);
        let now_ms = self.origin.elapsed().as_millis() as u64;
        let opened_ms = now_ms.saturating_sub(age.as_millis() as u64);
        opened_before_ms == 0 || opened_ms >= opened_before_ms
    }
}

impl Store {
    /// Opens the database at `url` and brings its schema up to date.
    ///
    /// `url` is a `sqlite://` URL (`sqlite://data/teachbot.db`) or a plain
    /// path. The file and its parent folder are created if missing. Every
    /// connection runs in WAL mode with `synchronous=NORMAL`, enforces
    /// foreign keys and waits for locks up to a busy timeout.
    pub async fn open(url: &str) -> Result<Store, StoreError> {
        // A URL of another database would otherwise be read as a relative
        // path (`postgres:` a folder) and a SQLite file made in it.
        if let Some((scheme, _)) = url.split_once("://") {
            if scheme != "sqlite" {
                return Err(StoreError::UnsupportedScheme {
                    url: url.to_owned(),
                });
            }
        }
        let options = SqliteConnectOptions::from_str(url)
            .map_err(|source| StoreError::InvalidUrl {
                url: url.to_owned(),
                source,
            })?
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Normal)
            .foreign_keys(true)
            .busy_timeout(BUSY_TIMEOUT);
        let path = options.get_filename().to_path_buf();
        // An in-memory name such as `file:sqlx-in-memory-0` has an empty parent.
        if let Some(folder) = path
            .parent()
            .filter(|folder| !folder.as_os_str().is_empty())
        {
            tokio::fs::create_dir_all(folder).await.map_err(|source| {
                StoreError::CreateDirectory {
                    path: folder.to_path_buf(),
                    source,
                }
            })?;
        }
        let retired = Arc::new(RetiredConnections {
            origin: Instant::now(),
            opened_before_ms: AtomicU64::new(0),
        });
        let (on_acquire, on_release) = (retired.clone(), retired.clone());
        let pool = SqlitePoolOptions::new()
            .max_connections(MAX_CONNECTIONS)
            .before_acquire(move |_, meta| {
                let keep = on_acquire.keeps(meta.age);
                Box::pin(async move { Ok(keep) })
            })
            .after_release(move |_, meta| {
                let keep = on_release.keeps(meta.age);
                Box::pin(async move { Ok(keep) })
            })
            .connect_with(options)
            .await
            .map_err(|source| StoreError::Connect { path, source })?;
        MIGRATOR.run(&pool).await.map_err(StoreError::Migrate)?;
        Ok(Store { pool, retired })
    }

    /// Closes every connection opened until now as it is next released or
    /// acquired, so later statements run on fresh ones. The writer calls it
    /// after a storage fault (see [`RetiredConnections`]).
    pub fn retire_connections(&self) {
        let now_ms = self.retired.origin.elapsed().as_millis() as u64;
        // A connection opened in this same millisecond is retired too.
        self.retired
            .opened_before_ms
            .fetch_max(now_ms + 1, Ordering::Relaxed);
    }

    /// Closes every connection, waiting for those in use to be returned.
    /// Later calls on this store or its clones fail.
    pub async fn close(&self) {
        self.pool.close().await;
    }
}

#[cfg(test)]
mod tests {
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};

    use super::fixtures::{
        episode_end, episode_start, open_fresh, session_row, state_rows, step_row, url_of,
        utterance_row,
    };
    use super::*;

    /// What the child prints once it has committed. libtest may print the
    /// test's name on the same line, so the parent looks for it within one.
    const CRASH_CHILD_COMMITTED: &str = "crash child: committed";

    /// Environment variable that turns `committed_rows_survive_the_process_being_killed`
    /// into the child process it kills.
    const CRASH_CHILD_DB: &str = "TEACHBOT_STORE_CRASH_CHILD_DB";

    /// Writes one ended episode with states, a running one with steps and an
    /// utterance of session `"s1"`: what a live session leaves behind.
    async fn write_a_session(store: &Store) {
        store.insert_session(&session_row("s1")).await.unwrap();
        store.start_episode(&episode_start("s1", 1)).await.unwrap();
        store.append_steps(&[step_row("s1", 1, 0)]).await.unwrap();
        store
            .finish_episode(
                &episode_end("s1", 1),
                &[step_row("s1", 1, 1)],
                &state_rows("s1", 3, 2.0),
            )
            .await
            .unwrap();
        store.start_episode(&episode_start("s1", 2)).await.unwrap();
        store
            .append_steps(&[step_row("s1", 2, 0), step_row("s1", 2, 1)])
            .await
            .unwrap();
        store
            .insert_utterance(&utterance_row("s1", Some(2), "go left"))
            .await
            .unwrap();
    }

    /// Checks that `store` holds what `write_a_session` wrote, the running
    /// episode marked interrupted as a restart does.
    async fn check_the_session_after_a_restart(store: &Store) {
        assert_eq!(
            store.mark_running_episodes_interrupted(0.25).await.unwrap(),
            1
        );
        assert_eq!(store.sessions().await.unwrap(), vec![session_row("s1")]);
        let episodes = store.episodes("s1").await.unwrap();
        assert_eq!(episodes[0].status, EpisodeStatus::Ended);
        assert_eq!(episodes[0].end, Some(episode_end("s1", 1)));
        assert_eq!(episodes[1].status, EpisodeStatus::Interrupted);
        // The interrupted episode's summary is what it committed: two steps
        // (rewards -1 and 0, the teacher's 1 and 0, one new state), the
        // words said in it, and the time its last steps committed.
        let interrupted = episodes[1].end.clone().expect("a summary");
        assert_eq!(interrupted.steps, 2);
        assert_eq!(interrupted.total_reward, -1.0);
        assert_eq!(interrupted.user_reward, 1.0);
        assert_eq!(interrupted.states_created, 1);
        assert_eq!(interrupted.feedback_events, 1);
        assert_eq!(interrupted.sim_seconds, 0.5);
        assert!((interrupted.path_length_m - 0.01f64.hypot(0.02)).abs() < 1e-9);
        assert_eq!(interrupted.end_reason, episodes::INTERRUPTED_END_REASON);
        assert!(!interrupted.reached_goal && !interrupted.collided);
        assert!(
            interrupted.ended_at.ends_with('Z')
                && interrupted.ended_at > episodes[1].start.started_at,
            "{} after {}",
            interrupted.ended_at,
            episodes[1].start.started_at
        );
        assert_eq!(
            store.steps("s1", 1).await.unwrap(),
            vec![step_row("s1", 1, 0), step_row("s1", 1, 1)]
        );
        assert_eq!(store.steps("s1", 2).await.unwrap().len(), 2);
        assert_eq!(store.states("s1").await.unwrap(), state_rows("s1", 3, 2.0));
        assert_eq!(
            store.utterances("s1").await.unwrap(),
            vec![utterance_row("s1", Some(2), "go left")]
        );
        assert_eq!(store.last_episode_number("s1").await.unwrap(), 2);
    }

    #[tokio::test]
    async fn reopening_the_file_sees_everything_committed() {
        let (dir, store) = open_fresh().await;
        write_a_session(&store).await;
        drop(store);
        let reopened = Store::open(&url_of(&dir)).await.unwrap();
        check_the_session_after_a_restart(&reopened).await;
    }

    #[tokio::test]
    async fn committed_rows_survive_the_process_being_killed() {
        if let Ok(url) = std::env::var(CRASH_CHILD_DB) {
            // The child: commit, say so, and wait to be killed.
            let store = Store::open(&url).await.unwrap();
            write_a_session(&store).await;
            println!("{CRASH_CHILD_COMMITTED}");
            tokio::time::sleep(std::time::Duration::from_secs(60)).await;
            return;
        }
        let dir = tempfile::TempDir::new().unwrap();
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "store::tests::committed_rows_survive_the_process_being_killed",
            ])
            .args(["--nocapture", "--test-threads", "1"])
            .env(CRASH_CHILD_DB, url_of(&dir))
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let stdout = BufReader::new(child.stdout.take().unwrap());
        let committed = stdout
            .lines()
            .map_while(Result::ok)
            .any(|line| line.contains(CRASH_CHILD_COMMITTED));
        // SIGKILL, as `kill -9`: no destructor runs, the pool is never closed.
        child.kill().unwrap();
        child.wait().unwrap();
        assert!(committed, "the child process never committed");
        let reopened = Store::open(&url_of(&dir)).await.unwrap();
        check_the_session_after_a_restart(&reopened).await;
    }

    #[tokio::test]
    async fn opening_creates_a_missing_parent_directory() {
        let dir = tempfile::TempDir::new().unwrap();
        let path = dir.path().join("nested").join("deeper").join("teachbot.db");
        let store = Store::open(&format!("sqlite://{}", path.display()))
            .await
            .unwrap();
        store.insert_session(&session_row("s1")).await.unwrap();
        assert!(path.exists());
    }

    #[tokio::test]
    async fn a_url_of_another_database_is_refused_and_creates_nothing() {
        // Read as a path, this URL made the folder `postgres:` here.
        let url = "postgres://user:pw@localhost/teachbot";
        match Store::open(url).await {
            Err(error @ StoreError::UnsupportedScheme { .. }) => {
                assert!(error.to_string().contains("SQLite"), "{error}")
            }
            other => panic!("expected UnsupportedScheme, got {:?}", other.map(|_| ())),
        }
        assert!(!std::path::Path::new("postgres:").exists());
    }

    #[tokio::test]
    async fn opening_accepts_a_plain_path() {
        let dir = tempfile::TempDir::new().unwrap();
        let path = dir.path().join("plain.db");
        let store = Store::open(path.to_str().unwrap()).await.unwrap();
        store.insert_session(&session_row("s1")).await.unwrap();
        assert!(path.exists());
    }

    #[tokio::test]
    async fn the_database_runs_in_wal_mode_with_foreign_keys() {
        let (_dir, store) = open_fresh().await;
        let journal_mode: String = sqlx::query_scalar("PRAGMA journal_mode")
            .fetch_one(&store.pool)
            .await
            .unwrap();
        let foreign_keys: i64 = sqlx::query_scalar("PRAGMA foreign_keys")
            .fetch_one(&store.pool)
            .await
            .unwrap();
        // 1 is NORMAL.
        let synchronous: i64 = sqlx::query_scalar("PRAGMA synchronous")
            .fetch_one(&store.pool)
            .await
            .unwrap();
        assert_eq!(journal_mode, "wal");
        assert_eq!(foreign_keys, 1);
        assert_eq!(synchronous, 1);
    }

    #[tokio::test]
    async fn reopening_an_opened_database_runs_no_migration_twice() {
        let (dir, store) = open_fresh().await;
        store.close().await;
        let again = Store::open(&url_of(&dir)).await.unwrap();
        let applied: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM _sqlx_migrations")
            .fetch_one(&again.pool)
            .await
            .unwrap();
        assert!(
            MIGRATOR.migrations.len() >= 2,
            "the migrations are embedded"
        );
        assert_eq!(applied, MIGRATOR.migrations.len() as i64);
    }

    #[tokio::test]
    async fn rejects_a_url_with_an_unknown_mode() {
        let error = Store::open("sqlite://x.db?mode=nonsense")
            .await
            .unwrap_err();
        assert!(matches!(error, StoreError::InvalidUrl { .. }));
    }
}
