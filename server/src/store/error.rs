//! `StoreError`: everything that can go wrong between the service and its
//! database (SQLite or PostgreSQL).

use std::path::PathBuf;

use tokio::sync::mpsc::error::TrySendError;

use super::writer::WriteCommand;

/// An error of the store or of its writer.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The database URL or path could not be parsed.
    #[error("invalid database url {url:?}")]
    InvalidUrl {
        /// The URL as given.
        url: String,
        /// What sqlx made of it.
        #[source]
        source: sqlx::Error,
    },
    /// The folder that should hold the database file could not be created.
    #[error("create database directory {path:?}")]
    CreateDirectory {
        /// The folder.
        path: PathBuf,
        /// Why it could not be created.
        #[source]
        source: std::io::Error,
    },
    /// The URL names a database teachbot cannot store in (`mysql://`, ...):
    /// only SQLite and PostgreSQL are supported.
    #[error(
        "unsupported database url {url:?}: teachbot stores in SQLite or PostgreSQL; give a \
         sqlite:// URL, a file path, or a postgres://user:password@host:port/database URL"
    )]
    UnsupportedScheme {
        /// The URL as given, its password hidden.
        url: String,
    },
    /// The database could not be opened: a file that cannot be, a server
    /// that refused the connection, a wrong password, a missing database.
    #[error("open database {url}: {}", connect_cause(source))]
    Connect {
        /// The database file, or the URL with its password hidden.
        url: String,
        /// Why it could not be opened.
        #[source]
        source: sqlx::Error,
    },
    /// A PostgreSQL server did not answer in time: it is down, or a
    /// firewall drops the connection.
    #[error("open database {url}: no answer from the database server within {waited:?}")]
    ConnectTimedOut {
        /// The URL, its password hidden.
        url: String,
        /// How long opening waited.
        waited: std::time::Duration,
    },
    /// The schema could not be brought up to date.
    #[error("run migrations")]
    Migrate(#[source] sqlx::migrate::MigrateError),
    /// A statement failed: a constraint, a busy database, a full disk.
    #[error("{operation}")]
    Sql {
        /// What the store was doing, e.g. `"append steps"`.
        operation: &'static str,
        /// What SQLite said.
        #[source]
        source: sqlx::Error,
    },
    /// An episode was to be ended that is not running (unknown, already
    /// ended, or interrupted).
    #[error("episode {number} of session {session_id:?} is not running")]
    EpisodeNotRunning {
        /// The session of the episode.
        session_id: String,
        /// The number of the episode.
        number: i64,
    },
    /// A state given with an episode's end belongs to another session.
    #[error("state {state_id} belongs to session {found:?}, not to {expected:?}")]
    StateOfOtherSession {
        /// The session whose episode ended.
        expected: String,
        /// The session the state names.
        found: String,
        /// The id of the state.
        state_id: i64,
    },
    /// Some writes queued before a flush could not be stored (each is said
    /// in the log with its reason); the others were.
    #[error("{lost} writes could not be stored; the log says which and why")]
    WritesLost {
        /// How many.
        lost: usize,
    },
    /// The states given with an episode's end are not in increasing id
    /// order below the table's new length.
    #[error(
        "changed state at index {index} has id {state_id}; changed states must be given in \
         increasing id order, each below the table's length {n_states}"
    )]
    StatesOutOfOrder {
        /// Position of the state among the changed ones.
        index: usize,
        /// The id it carries.
        state_id: i64,
        /// The table's length after the end.
        n_states: i64,
    },
    /// An episode's end would leave the state table without one of its ids
    /// (a new state was not among the changed ones).
    #[error("session {session_id:?} would have {stored} of its {n_states} states stored")]
    StateTableIncomplete {
        /// The session whose episode ended.
        session_id: String,
        /// The table's length after the end.
        n_states: i64,
        /// The rows it would have.
        stored: i64,
    },
    /// A stored BLOB of readings is not a whole number of f32 values.
    #[error("{column} holds {len} bytes, not a whole number of f32 values")]
    BadReadings {
        /// The column.
        column: &'static str,
        /// Its length in bytes.
        len: usize,
    },
    /// A stored episode status is none of the known ones.
    #[error("unknown episode status {status:?}")]
    UnknownEpisodeStatus {
        /// The stored text.
        status: String,
    },
    /// A write of a session's rows was refused: the session's lease is no
    /// longer this instance's (another took it over), so its rows are not
    /// this instance's to write.
    #[error("session {session_id:?} is run by another instance now: its lease moved")]
    LeaseLost {
        /// The session.
        session_id: String,
    },
    /// The writer task has stopped, so a command could not be queued or its
    /// answer never came.
    #[error("the store writer has stopped")]
    WriterClosed,
    /// The writer's queue is full; `try_send` would have had to wait.
    #[error("the store writer's queue is full")]
    WriterQueueFull,
}

impl StoreError {
    /// A closure for `map_err` that names what the store was doing.
    pub(crate) fn sql(operation: &'static str) -> impl FnOnce(sqlx::Error) -> StoreError {
        move |source| StoreError::Sql { operation, source }
    }

    /// Whether this error is the storage failing (a full disk, a read-only
    /// file, an input/output error) rather than the data: the same write can
    /// succeed once the disk is writable again, so it is worth keeping and
    /// retrying, and the client is told to wait rather than that it erred.
    pub fn storage_fault(&self) -> Option<StorageFault> {
        let source = match self {
            StoreError::Sql { source, .. } | StoreError::Connect { source, .. } => source,
            _ => return None,
        };
        match source {
            sqlx::Error::Database(database_error) => {
                if let Some(postgres) =
                    database_error.try_downcast_ref::<sqlx::postgres::PgDatabaseError>()
                {
                    return postgres_storage_fault(postgres.code());
                }
                // sqlx gives SQLite's extended result code; its low byte is
                // the primary code (SQLITE_IOERR_WRITE is 778 = 10 + 3 * 256).
                let code: i32 = database_error.code()?.parse().ok()?;
                match code & 0xff {
                    SQLITE_FULL => Some(StorageFault::Full),
                    SQLITE_READONLY => Some(StorageFault::ReadOnly),
                    SQLITE_IOERR | SQLITE_CANTOPEN => Some(StorageFault::Io),
                    _ => None,
                }
            }
            sqlx::Error::Io(_) => Some(StorageFault::Io),
            // The connection broke mid-statement (a PostgreSQL server that
            // went away), or none could be had in time (one that is down).
            sqlx::Error::Protocol(_) | sqlx::Error::Tls(_) => Some(StorageFault::Unreachable),
            sqlx::Error::PoolTimedOut => Some(StorageFault::Unreachable),
            _ => None,
        }
    }
}

/// What a PostgreSQL error's SQLSTATE says of the storage
/// (<https://www.postgresql.org/docs/current/errcodes-appendix.html>).
fn postgres_storage_fault(sqlstate: &str) -> Option<StorageFault> {
    match sqlstate {
        // disk_full, and the rest of class 53, insufficient resources.
        "53100" => Some(StorageFault::Full),
        _ if sqlstate.starts_with("53") => Some(StorageFault::Unreachable),
        // read_only_sql_transaction: a standby, or a database set read-only.
        "25006" => Some(StorageFault::ReadOnly),
        // Class 58, system error: io_error, undefined_file, duplicate_file.
        _ if sqlstate.starts_with("58") => Some(StorageFault::Io),
        // Class 08, connection exception; admin_shutdown, crash_shutdown,
        // cannot_connect_now (a server stopping or starting).
        _ if sqlstate.starts_with("08") => Some(StorageFault::Unreachable),
        "57P01" | "57P02" | "57P03" => Some(StorageFault::Unreachable),
        _ => None,
    }
}

/// The cause of a failed open, in words, beside sqlx's own.
fn connect_cause(source: &sqlx::Error) -> String {
    if let sqlx::Error::Database(database_error) = source {
        if let Some(postgres) = database_error.try_downcast_ref::<sqlx::postgres::PgDatabaseError>()
        {
            let said = match postgres.code() {
                "28P01" | "28000" => "the database server refused the user or password",
                "3D000" => "the database does not exist on the server (create it first)",
                _ => "the database server refused the connection",
            };
            return format!("{said}: {}", postgres.message());
        }
    }
    if let sqlx::Error::Io(io) = source {
        if io.kind() == std::io::ErrorKind::ConnectionRefused {
            return format!(
                "nothing accepts connections at that host and port (is the server running?): {io}"
            );
        }
    }
    source.to_string()
}

/// SQLite's primary result codes that mean the storage, not the statement,
/// failed (<https://www.sqlite.org/rescode.html>).
const SQLITE_READONLY: i32 = 8;
const SQLITE_IOERR: i32 = 10;
const SQLITE_FULL: i32 = 13;
const SQLITE_CANTOPEN: i32 = 14;

/// Why the database cannot take writes for now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StorageFault {
    /// `SQLITE_FULL`: the disk (or the file system's quota) has no room.
    Full,
    /// `SQLITE_READONLY`: the file or its file system is read-only.
    ReadOnly,
    /// `SQLITE_IOERR`, `SQLITE_CANTOPEN`: the disk reports an error, or the
    /// file cannot be opened; PostgreSQL's class 58, system errors.
    Io,
    /// A PostgreSQL server that cannot be reached or is shutting down or
    /// starting: connections refused or broken, none to be had in time.
    Unreachable,
}

impl StorageFault {
    /// The name used in logs and metrics labels.
    pub fn name(self) -> &'static str {
        match self {
            StorageFault::Full => "disk_full",
            StorageFault::ReadOnly => "read_only",
            StorageFault::Io => "io_error",
            StorageFault::Unreachable => "unreachable",
        }
    }

    /// The cause in words, for clients and the log.
    pub fn describe(self) -> &'static str {
        match self {
            StorageFault::Full => "the database's disk is full",
            StorageFault::ReadOnly => "the database is read-only",
            StorageFault::Io => "the database's disk reports input/output errors",
            StorageFault::Unreachable => "the database server cannot be reached",
        }
    }
}

impl From<Box<TrySendError<WriteCommand>>> for StoreError {
    fn from(error: Box<TrySendError<WriteCommand>>) -> StoreError {
        match *error {
            TrySendError::Full(_) => StoreError::WriterQueueFull,
            TrySendError::Closed(_) => StoreError::WriterClosed,
        }
    }
}

/// Shows an error with its sources, `outer: inner: innermost`, for the log.
pub struct ErrorChain<'a>(pub &'a (dyn std::error::Error + 'static));

impl std::fmt::Display for ErrorChain<'_> {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(formatter, "{}", self.0)?;
        let mut source = self.0.source();
        while let Some(error) = source {
            write!(formatter, ": {error}")?;
            source = error.source();
        }
        Ok(())
    }
}
