//! Fresh databases and sample rows for the store's tests, which run on
//! both backends: [`on_both_backends!`] makes a SQLite and a PostgreSQL test
//! of each test function that takes a [`TestBackend`].

use std::sync::OnceLock;

use tempfile::TempDir;
use throwaway_postgres::Cluster;

use super::{
    EpisodeEndRow, EpisodeStartRow, EpisodeStatus, SessionRow, StateRow, StepRow, Store,
    StoreError, UtteranceRow,
};

/// Readings per scan in the sample rows, as many as the Pioneer's laser has.
pub(super) const N_BEAMS: usize = 180;

/// The status of the first episode of session `"s1"`, the one
/// [`open_with_running_episode`] starts.
pub(super) async fn first_episode_status(store: &Store) -> EpisodeStatus {
    store.episodes("s1").await.unwrap()[0].status
}

/// Fails unless `error` says that episode 1 was not running and nothing
/// of the refused end was stored: no steps of it, no states of `"s1"`.
pub(super) async fn assert_refused_whole_as_not_running(store: &Store, error: StoreError) {
    assert!(matches!(
        error,
        StoreError::EpisodeNotRunning { number: 1, .. }
    ));
    assert!(store.steps("s1", 1).await.unwrap().is_empty());
    assert!(store.states("s1").await.unwrap().is_empty());
}

/// Which database a test runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum TestBackend {
    /// A new SQLite file in a new temporary folder.
    Sqlite,
    /// A new database on this test process's throw-away PostgreSQL cluster.
    Postgres,
}

/// Makes a `mod sqlite` and a `mod postgres` with one `#[tokio::test]` each
/// for every named `async fn name(backend: TestBackend)` of the module it is
/// called in, so each such test runs once on each backend.
macro_rules! on_both_backends {
    ($($name:ident),* $(,)?) => {
        mod sqlite {
            $(
                #[tokio::test]
                async fn $name() {
                    super::$name(super::TestBackend::Sqlite).await
                }
            )*
        }
        mod postgres {
            $(
                #[tokio::test]
                async fn $name() {
                    super::$name(super::TestBackend::Postgres).await
                }
            )*
        }
    };
}
pub(super) use on_both_backends;

/// The PostgreSQL cluster this test process shares between its tests, each
/// in a database of its own; started by the first that needs it.
pub(super) fn shared_cluster() -> &'static Cluster {
    static CLUSTER: OnceLock<Cluster> = OnceLock::new();
    CLUSTER.get_or_init(|| {
        Cluster::start().unwrap_or_else(|error| {
            panic!("start a throw-away PostgreSQL cluster for the store's tests: {error}")
        })
    })
}

/// A fresh, empty database, kept as long as this lives.
pub(super) struct TestDatabase {
    url: String,
    /// The SQLite file's folder.
    _folder: Option<TempDir>,
}

/// A new, empty database on `backend`.
pub(super) fn fresh_database(backend: TestBackend) -> TestDatabase {
    match backend {
        TestBackend::Sqlite => {
            let folder = TempDir::new().expect("create a temporary folder");
            TestDatabase {
                url: format!("sqlite://{}", folder.path().join("teachbot.db").display()),
                _folder: Some(folder),
            }
        }
        TestBackend::Postgres => TestDatabase {
            url: shared_cluster()
                .create_database()
                .expect("create a test database"),
            _folder: None,
        },
    }
}

/// The URL of `database`.
pub(super) fn url_of(database: &TestDatabase) -> String {
    database.url.clone()
}

/// A store on a new, empty database. Keep the database alive as long as the
/// store.
pub(super) async fn open_fresh(backend: TestBackend) -> (TestDatabase, Store) {
    let database = fresh_database(backend);
    let store = Store::open(&url_of(&database))
        .await
        .expect("open a fresh database");
    (database, store)
}

/// A fresh store holding session `"s1"` with episode 1 running.
pub(super) async fn open_with_running_episode(backend: TestBackend) -> (TestDatabase, Store) {
    let (dir, store) = open_fresh(backend).await;
    store
        .insert_session(&session_row("s1"))
        .await
        .expect("insert session");
    store
        .start_episode(&episode_start("s1", 1))
        .await
        .expect("start episode");
    (dir, store)
}

/// A session named `id`.
pub(super) fn session_row(id: &str) -> SessionRow {
    SessionRow {
        id: id.to_owned(),
        token_sha256: format!("{id}-token-sha256"),
        world: "t1".to_owned(),
        language: "en".to_owned(),
        params_json: r#"{"alpha":0.1,"lambda":0.9}"#.to_owned(),
        n_beams: N_BEAMS as i64,
        created_at: "2026-12-14T10:00:00Z".to_owned(),
    }
}

/// Episode `number` of `session_id`, starting.
pub(super) fn episode_start(session_id: &str, number: i64) -> EpisodeStartRow {
    EpisodeStartRow {
        session_id: session_id.to_owned(),
        number,
        mode: "learning".to_owned(),
        speed: 2.5,
        max_steps: 1000,
        started_at: format!("2026-12-14T10:{number:02}:00Z"),
    }
}

/// The end of episode `number` of `session_id`.
pub(super) fn episode_end(session_id: &str, number: i64) -> EpisodeEndRow {
    EpisodeEndRow {
        session_id: session_id.to_owned(),
        number,
        steps: 3,
        total_reward: -12.75,
        user_reward: 2.0,
        reached_goal: true,
        collided: false,
        end_reason: "goal".to_owned(),
        sim_seconds: 0.3,
        path_length_m: 0.125,
        feedback_events: 1,
        states_created: 2,
        ended_at: format!("2026-12-14T10:{number:02}:30Z"),
    }
}

/// Step `step_idx` of episode `episode_number` of `session_id`, with values
/// that differ from step to step.
pub(super) fn step_row(session_id: &str, episode_number: i64, step_idx: i64) -> StepRow {
    let t = step_idx as f64;
    StepRow {
        session_id: session_id.to_owned(),
        episode_number,
        step_idx,
        x_m: 1.0 + 0.01 * t,
        y_m: -2.0 - 0.02 * t,
        heading_rad: 0.1 * t,
        state_id: if step_idx % 3 == 0 {
            None
        } else {
            Some(step_idx / 2)
        },
        state_is_new: step_idx % 2 == 0,
        first_action: Some("forward".to_owned()),
        first_weight: Some(0.75),
        second_action: if step_idx % 2 == 0 {
            Some("left".to_owned())
        } else {
            None
        },
        second_weight: if step_idx % 2 == 0 { Some(0.25) } else { None },
        linear_m_s: 0.3,
        angular_rad_s: -0.05 * t,
        reward: -1.0 + t,
        user_reward: if step_idx % 5 == 0 { 1.0 } else { 0.0 },
    }
}

/// State `state_id` of `session_id`, its readings and Q-values derived from
/// `q_base` so tests can tell one save from another.
pub(super) fn state_row(session_id: &str, state_id: i64, q_base: f64) -> StateRow {
    let prototype: Vec<f32> = (0..N_BEAMS)
        .map(|beam| 0.02 + beam as f32 * 0.0371 + state_id as f32)
        .collect();
    StateRow {
        session_id: session_id.to_owned(),
        state_id,
        mean: Some(prototype.iter().map(|reading| reading * 0.5).collect()),
        sq_dev: if state_id % 2 == 0 {
            Some(vec![0.125; N_BEAMS])
        } else {
            None
        },
        prototype,
        count: state_id + 1,
        q: [q_base, q_base - 1.0, q_base + 0.5, -q_base],
        created_in_episode: 1,
    }
}

/// The states `0..n` of `session_id`, Q-values from `q_base`.
pub(super) fn state_rows(session_id: &str, n: i64, q_base: f64) -> Vec<StateRow> {
    (0..n)
        .map(|state_id| state_row(session_id, state_id, q_base))
        .collect()
}

/// Something the teacher said in `session_id`, during episode
/// `episode_number` if given.
pub(super) fn utterance_row(
    session_id: &str,
    episode_number: Option<i64>,
    text: &str,
) -> UtteranceRow {
    UtteranceRow {
        session_id: session_id.to_owned(),
        episode_number,
        step_idx: episode_number.map(|_| 7),
        text: text.to_owned(),
        source: "ws".to_owned(),
        kind: "command".to_owned(),
        words_json: r#"["go","forward"]"#.to_owned(),
        action: Some("forward".to_owned()),
        reward: episode_number.map(|_| 0.5),
        created_at: "2026-12-14T10:01:05Z".to_owned(),
    }
}
