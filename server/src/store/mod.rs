//! Persistence of sessions, episodes, steps, states and utterances, in
//! SQLite (the embedded default) or PostgreSQL (several instances on one
//! database).
//!
//! Read in this order:
//! - [`rows`]: the plain structs that cross the boundary.
//! - `Store::open` below: the backend the URL names, its pool, its settings
//!   and its migrations.
//! - `sessions.rs`, `episodes.rs`, `steps.rs`, `states.rs`, `utterances.rs`,
//!   `worlds.rs`: the statements, one table a file, each an `impl Store` block.
//! - [`writer`]: a task that batches step rows so logging never slows learning.
//!
//! **Invariant:** only this module writes SQL. Rows hold no core types; the
//! service converts them by hand.
//!
//! **One statement, both backends.** The store talks to both through sqlx's
//! `Any` driver, so every statement is written once in the SQL the two share:
//! `$1`-style placeholders, no SQLite or PostgreSQL functions, booleans as
//! integers 0 or 1 (`Any` decodes a boolean only from a boolean column, which
//! SQLite has not), and integers as 64 bits (`BIGINT` in PostgreSQL). Only
//! the schema (`migrations/sqlite`, `migrations/postgres`), the statement
//! that opens a writing transaction ([`Backend::begin_write`]) and the
//! reading of storage faults ([`StoreError::storage_fault`]) differ.
//!
//! **Durability:** SQLite runs in WAL mode with `synchronous=NORMAL`. A
//! committed transaction survives the process being killed (even `kill -9`);
//! the last few may be lost to a power cut, which we do not promise to survive.
//! PostgreSQL keeps its own (by default full) durability. An episode's end,
//! its last steps and the session's whole state table commit in one
//! transaction, so after a crash the Q-table in the database is the one of the
//! last ended episode.

mod episodes;
mod error;
#[cfg(test)]
mod fixtures;
mod group;
pub mod leases;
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
use std::sync::{Arc, Once};
use std::time::{Duration, Instant};

use sqlx::any::{AnyConnectOptions, AnyPoolOptions};
use sqlx::migrate::Migrator;
use sqlx::sqlite::SqliteConnectOptions;
use sqlx::{AnyPool, ConnectOptions, Connection, Executor};

pub use error::{ErrorChain, StorageFault, StoreError};
pub use leases::{HeldLeases, LeaseAcquire};
pub use rows::{
    EpisodeEndRow, EpisodeRow, EpisodeStartRow, EpisodeStatus, LogRow, SessionRow, StateRow,
    StateTableChange, StepRow, UtteranceRow, WorldDelete, WorldInsert, WorldRow, WorldSourceRow,
};
pub use writer::{spawn_writer, WriteCommand, WriterHandle, WriterParams};

/// The SQLite schema, embedded at build time from `migrations/sqlite`.
static SQLITE_MIGRATOR: Migrator = sqlx::migrate!("../migrations/sqlite");

/// The PostgreSQL schema, embedded at build time from `migrations/postgres`:
/// the same tables, columns, keys and checks in PostgreSQL's types.
static POSTGRES_MIGRATOR: Migrator = sqlx::migrate!("../migrations/postgres");

/// How long a statement waits for another connection's write lock before it
/// fails with "database is locked" (SQLite).
const BUSY_TIMEOUT: Duration = Duration::from_secs(5);

/// Connections in the pool. SQLite writes one transaction at a time however
/// many there are; the rest serve readers, which WAL lets run beside a writer.
/// PostgreSQL runs them side by side; eight an instance leaves room for
/// several instances within its default 100 connections.
const MAX_CONNECTIONS: u32 = 8;

/// How long opening waits for a PostgreSQL server before it says it cannot
/// be reached, and how long a statement waits for a connection of the pool.
/// Short enough that a server that went away is noticed (and reported as a
/// storage fault) in seconds, not the pool's default 30.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// The database a store keeps its rows in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// A SQLite file: the embedded default.
    Sqlite,
    /// A PostgreSQL server, which several instances can share.
    Postgres,
}

impl Backend {
    /// The name `/healthz` and the log use.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Sqlite => "sqlite",
            Backend::Postgres => "postgres",
        }
    }

    /// Whether several instances may share the database, so sessions are
    /// run under leases ([`leases`]): PostgreSQL. A SQLite file serves one
    /// instance.
    pub fn shares_sessions(self) -> bool {
        self == Backend::Postgres
    }

    /// The statement that opens every writing transaction. SQLite's
    /// `IMMEDIATE` takes the write lock up front, so a transaction waits (up
    /// to `BUSY_TIMEOUT`) for another writer instead of failing when it
    /// upgrades from reading; PostgreSQL locks rows as they are written.
    fn begin_write(self) -> &'static str {
        match self {
            Backend::Sqlite => "BEGIN IMMEDIATE",
            Backend::Postgres => "BEGIN",
        }
    }

    /// What ends a `SELECT` of lease rows a transaction is about to change:
    /// PostgreSQL locks them; SQLite's `BEGIN IMMEDIATE` locked everything.
    fn lock_for_update(self) -> &'static str {
        match self {
            Backend::Sqlite => "",
            Backend::Postgres => " FOR UPDATE",
        }
    }

    /// What ends a `SELECT` of lease rows a transaction relies on until it
    /// commits: PostgreSQL keeps others from changing them meanwhile.
    fn lock_for_share(self) -> &'static str {
        match self {
            Backend::Sqlite => "",
            Backend::Postgres => " FOR SHARE",
        }
    }

    fn migrator(self) -> &'static Migrator {
        match self {
            Backend::Sqlite => &SQLITE_MIGRATOR,
            Backend::Postgres => &POSTGRES_MIGRATOR,
        }
    }
}

/// A handle on the database: a pool of connections, cheap to clone.
#[derive(Clone, Debug)]
pub struct Store {
    pool: AnyPool,
    backend: Backend,
    retired: Arc<RetiredConnections>,
    /// The leases this instance holds, when its writes are fenced by them
    /// ([`Store::fenced_by`]).
    fence: Option<Arc<HeldLeases>>,
}

/// Which connections the pool must close rather than hand out again: those
/// opened before the last storage fault. SQLite opens a file on a read-only
/// file system read-only and keeps it so for the connection's life, so a
/// connection from before the fault would go on failing after the file is
/// writable again; a fresh one sees the file as it is now. A PostgreSQL
/// connection from before the server went away is broken too.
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

/// What `Store::open` makes of a database URL.
struct Target {
    backend: Backend,
    /// The URL sqlx's `Any` driver connects to.
    options: AnyConnectOptions,
    /// The URL with any password replaced, for errors and the log.
    shown: String,
}

/// The URL as it may be shown: a PostgreSQL URL's password is replaced.
fn shown_url(url: &str) -> String {
    match url::Url::parse(url) {
        Ok(mut parsed) if parsed.password().is_some() => {
            let _ = parsed.set_password(Some("***"));
            parsed.to_string()
        }
        _ => url.to_owned(),
    }
}

/// Reads `url`: `postgres://` or `postgresql://` for PostgreSQL, `sqlite://`
/// or a plain path for SQLite (its folder created if missing). Anything else
/// is refused, never read as a path: `mysql://x` would otherwise make a
/// folder named `mysql:` and a SQLite file in it.
async fn target_of(url: &str) -> Result<Target, StoreError> {
    let shown = shown_url(url);
    let scheme = url.split_once("://").map(|(scheme, _)| scheme);
    match scheme {
        Some("postgres" | "postgresql") => {
            let options =
                AnyConnectOptions::from_str(url).map_err(|source| StoreError::InvalidUrl {
                    url: shown.clone(),
                    source,
                })?;
            Ok(Target {
                backend: Backend::Postgres,
                options,
                shown,
            })
        }
        Some("sqlite") | None => {
            let mut sqlite =
                SqliteConnectOptions::from_str(url).map_err(|source| StoreError::InvalidUrl {
                    url: shown.clone(),
                    source,
                })?;
            // A missing file is made, unless the URL says how to open it
            // (`?mode=ro`): in the URL `Any` is given, "create" would win.
            let mode_given = url
                .split_once('?')
                .is_some_and(|(_, query)| query.split('&').any(|pair| pair.starts_with("mode=")));
            if !mode_given {
                sqlite = sqlite.create_if_missing(true);
            }
            let path = sqlite.get_filename().to_path_buf();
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
            // `Any` rebuilds SQLite's options from a URL, which carries the
            // file and its mode but no pragmas: those are set on every new
            // connection (`set_up_sqlite_connection`).
            let options =
                AnyConnectOptions::from_url(&sqlite.to_url_lossy()).map_err(|source| {
                    StoreError::InvalidUrl {
                        url: shown.clone(),
                        source,
                    }
                })?;
            Ok(Target {
                backend: Backend::Sqlite,
                options,
                shown: path.display().to_string(),
            })
        }
        Some(_) => Err(StoreError::UnsupportedScheme { url: shown }),
    }
}

/// Makes a new SQLite connection what the store relies on: WAL with
/// `synchronous=NORMAL` (see the module's durability note), foreign keys
/// enforced, and a wait for another connection's write lock.
async fn set_up_sqlite_connection(connection: &mut sqlx::AnyConnection) -> Result<(), sqlx::Error> {
    connection.execute("PRAGMA journal_mode = WAL").await?;
    connection.execute("PRAGMA synchronous = NORMAL").await?;
    connection.execute("PRAGMA foreign_keys = ON").await?;
    connection
        .execute(format!("PRAGMA busy_timeout = {}", BUSY_TIMEOUT.as_millis()).as_str())
        .await?;
    Ok(())
}

impl Store {
    /// Opens the database at `url` and brings its schema up to date.
    ///
    /// `url` is a `postgres://user:password@host:port/database` URL, a
    /// `sqlite://` URL (`sqlite://data/teachbot.db`) or a plain path. A
    /// SQLite file and its parent folder are created if missing; every SQLite
    /// connection runs in WAL mode with `synchronous=NORMAL`, enforces
    /// foreign keys and waits for locks up to a busy timeout. A PostgreSQL
    /// database must exist; opening tries one connection first, so a server
    /// that cannot be reached, a wrong password or a missing database is
    /// said as such (within `CONNECT_TIMEOUT`), never retried in silence.
    pub async fn open(url: &str) -> Result<Store, StoreError> {
        static DRIVERS: Once = Once::new();
        DRIVERS.call_once(sqlx::any::install_default_drivers);
        let Target {
            backend,
            options,
            shown,
        } = target_of(url).await?;
        let first =
            tokio::time::timeout(CONNECT_TIMEOUT, sqlx::AnyConnection::connect_with(&options))
                .await
                .map_err(|_| StoreError::ConnectTimedOut {
                    url: shown.clone(),
                    waited: CONNECT_TIMEOUT,
                })?
                .map_err(|source| StoreError::Connect {
                    url: shown.clone(),
                    source,
                })?;
        first.close().await.map_err(|source| StoreError::Connect {
            url: shown.clone(),
            source,
        })?;
        let retired = Arc::new(RetiredConnections {
            origin: Instant::now(),
            opened_before_ms: AtomicU64::new(0),
        });
        let (on_acquire, on_release) = (retired.clone(), retired.clone());
        let pool = AnyPoolOptions::new()
            .max_connections(MAX_CONNECTIONS)
            .acquire_timeout(CONNECT_TIMEOUT)
            .after_connect(move |connection, _| {
                Box::pin(async move {
                    if backend == Backend::Sqlite {
                        set_up_sqlite_connection(connection).await?;
                    }
                    Ok(())
                })
            })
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
            .map_err(|source| StoreError::Connect {
                url: shown.clone(),
                source,
            })?;
        backend
            .migrator()
            .run(&pool)
            .await
            .map_err(StoreError::Migrate)?;
        Ok(Store {
            pool,
            backend,
            retired,
            fence: None,
        })
    }

    /// The database this store keeps its rows in.
    pub fn backend(&self) -> Backend {
        self.backend
    }

    /// Opens a writing transaction (see [`Backend::begin_write`]).
    async fn begin_write(
        &self,
        operation: &'static str,
    ) -> Result<sqlx::Transaction<'static, sqlx::Any>, StoreError> {
        self.pool
            .begin_with(self.backend.begin_write())
            .await
            .map_err(StoreError::sql(operation))
    }

    /// Whether the database answers a trivial statement now.
    pub async fn reachable(&self) -> bool {
        sqlx::query("SELECT 1").execute(&self.pool).await.is_ok()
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

/// A statement that may bind a missing real (`None::<f64>`): on PostgreSQL
/// prepared anew each time it runs instead of once a connection.
///
/// sqlx 0.8's `Any` driver sends a missing `f64` to PostgreSQL typed as a
/// 4-byte `REAL` (its `AnyArguments` swaps the two float kinds of a NULL). A
/// statement prepared once with such a NULL keeps that parameter's type, and
/// a later run with a number there fails: "incorrect binary data format in
/// bind parameter". Prepared for each run, each parameter has the type of
/// its value; the column converts a `REAL` NULL as any other. The store's
/// tests on PostgreSQL fail if this is taken away.
///
/// SQLite types values, not parameters, so there the statement is prepared
/// once and cached: the step log's inserts of 64 rows were parsed anew for
/// every batch, a share of the writer's time under load
/// (docs/performance.md).
fn query_with_missing_reals(
    backend: Backend,
    statement: &str,
) -> sqlx::query::Query<'_, sqlx::Any, sqlx::any::AnyArguments<'_>> {
    sqlx::query(statement).persistent(backend == Backend::Sqlite)
}

/// Placeholders for `rows` rows of `columns` values: on PostgreSQL
/// `"($1, $2, $3), ($4, $5, $6)"`, numbered from `$1` (sqlx's query builder
/// cannot make them for the `Any` driver: it writes `?`, which PostgreSQL
/// does not read); on SQLite `"(?, ?, ?), (?, ?, ?)"`, bound in order.
///
/// Why not `$N` on SQLite too: sqlx binds each parameter after asking
/// SQLite its name, and SQLite finds a numbered parameter's name by a scan
/// of the statement's names, so a statement of 1,024 parameters took a
/// million steps to bind; that was a tenth of the server's time at 2,000
/// sessions (docs/performance.md). Anonymous `?` have no names to scan.
fn values_placeholders(backend: Backend, rows: usize, columns: usize) -> String {
    let mut text = String::with_capacity(rows * columns * 5);
    for row in 0..rows {
        if row > 0 {
            text.push_str(", ");
        }
        text.push('(');
        for column in 0..columns {
            if column > 0 {
                text.push_str(", ");
            }
            match backend {
                Backend::Sqlite => text.push('?'),
                Backend::Postgres => {
                    text.push('$');
                    text.push_str(&(row * columns + column + 1).to_string());
                }
            }
        }
        text.push(')');
    }
    text
}

#[cfg(test)]
mod tests {
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};

    use super::fixtures::{
        episode_end, episode_start, fresh_database, on_both_backends, open_fresh, session_row,
        state_rows, step_row, url_of, utterance_row, TestBackend,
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
                &[LogRow::Step(step_row("s1", 1, 1))],
                &StateTableChange::whole(state_rows("s1", 3, 2.0)),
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

    async fn reopening_the_file_sees_everything_committed(backend: TestBackend) {
        let (dir, store) = open_fresh(backend).await;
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
        let dir = fresh_database(TestBackend::Sqlite);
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
        // Read as a path, this URL would make the folder `mysql:` here.
        let url = "mysql://user:secret@localhost/teachbot";
        match Store::open(url).await {
            Err(error @ StoreError::UnsupportedScheme { .. }) => {
                let said = error.to_string();
                assert!(
                    said.contains("SQLite") && said.contains("PostgreSQL"),
                    "{said}"
                );
                assert!(!said.contains("secret"), "the password is shown: {said}");
            }
            other => panic!("expected UnsupportedScheme, got {:?}", other.map(|_| ())),
        }
        assert!(!std::path::Path::new("mysql:").exists());
    }

    #[tokio::test]
    async fn a_postgres_server_that_is_not_there_is_said_to_be_unreachable() {
        // A port nothing listens on: bound, then released.
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let url = format!("postgres://teachbot:secret@127.0.0.1:{port}/teachbot");
        let error = Store::open(&url).await.map(|_| ()).unwrap_err();
        let said = format!("{error}");
        assert!(matches!(error, StoreError::Connect { .. }), "{said}");
        assert!(said.contains("nothing accepts connections"), "{said}");
        assert!(!said.contains("secret"), "the password is shown: {said}");
    }

    #[tokio::test]
    async fn a_wrong_postgres_password_is_said_to_be_refused() {
        let cluster = fixtures::shared_cluster();
        let url = format!(
            "postgres://{}:wrong-password@127.0.0.1:{}/postgres",
            throwaway_postgres::USER,
            cluster.port()
        );
        let error = Store::open(&url).await.map(|_| ()).unwrap_err();
        let said = format!("{error}");
        assert!(said.contains("refused the user or password"), "{said}");
        assert!(
            !said.contains("wrong-password"),
            "the password is shown: {said}"
        );
        assert_eq!(error.storage_fault(), None, "not a fault to wait out");
    }

    #[tokio::test]
    async fn a_missing_postgres_database_is_said_to_be_missing() {
        let cluster = fixtures::shared_cluster();
        let error = Store::open(&cluster.url("no_such_database"))
            .await
            .map(|_| ())
            .unwrap_err();
        assert!(error.to_string().contains("does not exist"), "{error}");
    }

    #[tokio::test]
    async fn a_postgres_store_names_its_backend() {
        let (_database, store) = open_fresh(TestBackend::Postgres).await;
        assert_eq!(store.backend(), Backend::Postgres);
        assert!(store.reachable().await);
        let (_database, store) = open_fresh(TestBackend::Sqlite).await;
        assert_eq!(store.backend(), Backend::Sqlite);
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
        let (_dir, store) = open_fresh(TestBackend::Sqlite).await;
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

    async fn reopening_an_opened_database_runs_no_migration_twice(backend: TestBackend) {
        let (dir, store) = open_fresh(backend).await;
        store.close().await;
        let again = Store::open(&url_of(&dir)).await.unwrap();
        let applied: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM _sqlx_migrations")
            .fetch_one(&again.pool)
            .await
            .unwrap();
        let migrator = again.backend.migrator();
        assert!(
            migrator.migrations.len() >= 3,
            "the migrations are embedded"
        );
        assert_eq!(applied, migrator.migrations.len() as i64);
    }

    #[tokio::test]
    async fn rejects_a_url_with_an_unknown_mode() {
        let error = Store::open("sqlite://x.db?mode=nonsense")
            .await
            .unwrap_err();
        assert!(matches!(error, StoreError::InvalidUrl { .. }));
    }

    on_both_backends!(
        reopening_the_file_sees_everything_committed,
        reopening_an_opened_database_runs_no_migration_twice,
    );
}
