//! Step-log writes per second: 4096 step rows stored one transaction per row,
//! in batches of 64 and of 512 through `Store::append_steps`, and through the
//! batching writer with its default parameters. `Throughput::Elements` makes
//! criterion report rows per second.
//!
//! Every benchmark writes to its own fresh database file, in WAL mode with
//! `synchronous=NORMAL` as the server runs it. Each iteration starts a new
//! episode outside the timed part and logs its 4096 steps inside it.

use std::time::{Duration, Instant};

use criterion::{criterion_main, BenchmarkGroup, Criterion, Throughput};
use tempfile::TempDir;
use tokio::runtime::Runtime;

use teachbot::store::{
    spawn_writer, EpisodeStartRow, SessionRow, StepRow, Store, WriteCommand, WriterParams,
};

/// Steps logged per iteration, a long episode's worth.
const N_ROWS: usize = 4096;

/// The session every benchmark logs into.
const SESSION_ID: &str = "bench";

/// A database file in a new temporary folder, holding the session.
fn fresh_store(runtime: &Runtime) -> (TempDir, Store) {
    let dir = TempDir::new().expect("create a temporary folder");
    let url = format!("sqlite://{}", dir.path().join("step_log.db").display());
    let store = runtime.block_on(async {
        let store = Store::open(&url).await.expect("open the database");
        let session = SessionRow {
            id: SESSION_ID.to_owned(),
            token_sha256: "0".repeat(64),
            world: "t4".to_owned(),
            language: "en".to_owned(),
            params_json: "{}".to_owned(),
            n_beams: 180,
            created_at: "2026-12-14T00:00:00Z".to_owned(),
        };
        store
            .insert_session(&session)
            .await
            .expect("insert the session");
        store
    });
    (dir, store)
}

/// Starts episode `number` and returns its `N_ROWS` steps, values varying as
/// a real episode's do.
fn start_episode(runtime: &Runtime, store: &Store, number: i64) -> Vec<StepRow> {
    let start = EpisodeStartRow {
        session_id: SESSION_ID.to_owned(),
        number,
        mode: "learning".to_owned(),
        speed: 1.0,
        max_steps: N_ROWS as i64,
        started_at: "2026-12-14T00:00:00Z".to_owned(),
    };
    runtime
        .block_on(store.start_episode(&start))
        .expect("start the episode");
    (0..N_ROWS as i64)
        .map(|step_idx| {
            let t = step_idx as f64;
            StepRow {
                session_id: SESSION_ID.to_owned(),
                episode_number: number,
                step_idx,
                x_m: 0.01 * t,
                y_m: (0.01 * t).sin(),
                heading_rad: 0.001 * t,
                state_id: Some(step_idx / 7),
                state_is_new: step_idx % 7 == 0,
                first_action: Some("forward".to_owned()),
                first_weight: Some(0.8),
                second_action: Some("left".to_owned()),
                second_weight: Some(0.2),
                linear_m_s: 0.3,
                angular_rad_s: 0.05,
                reward: -1.0,
                user_reward: if step_idx % 50 == 0 { 1.0 } else { 0.0 },
            }
        })
        .collect()
}

/// Measures `log` over `iters` fresh episodes of `store`; only `log` is timed.
fn time_episodes<F>(
    runtime: &Runtime,
    store: &Store,
    episode_number: &mut i64,
    iters: u64,
    mut log: F,
) -> Duration
where
    F: FnMut(Vec<StepRow>) -> Duration,
{
    let mut total = Duration::ZERO;
    for _ in 0..iters {
        *episode_number += 1;
        let rows = start_episode(runtime, store, *episode_number);
        total += log(rows);
    }
    total
}

/// Each row in its own transaction, as a logger without batching does.
fn bench_one_transaction_per_row(
    group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    runtime: &Runtime,
) {
    let (_dir, store) = fresh_store(runtime);
    let mut episode_number = 0;
    group.bench_function("one_transaction_per_row", |b| {
        b.iter_custom(|iters| {
            time_episodes(runtime, &store, &mut episode_number, iters, |rows| {
                let started = Instant::now();
                runtime.block_on(async {
                    for row in &rows {
                        store
                            .append_steps(std::slice::from_ref(row))
                            .await
                            .expect("append a step");
                    }
                });
                started.elapsed()
            })
        });
    });
}

/// `append_steps` in batches of `batch_rows`, one transaction each.
fn bench_append_batches(
    group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    runtime: &Runtime,
    batch_rows: usize,
) {
    let (_dir, store) = fresh_store(runtime);
    let mut episode_number = 0;
    group.bench_function(format!("append_steps_batch_{batch_rows}"), |b| {
        b.iter_custom(|iters| {
            time_episodes(runtime, &store, &mut episode_number, iters, |rows| {
                let started = Instant::now();
                runtime.block_on(async {
                    for batch in rows.chunks(batch_rows) {
                        store.append_steps(batch).await.expect("append a batch");
                    }
                });
                started.elapsed()
            })
        });
    });
}

/// Through the writer with default parameters: every step sent, then a flush
/// awaited, so the time includes the last commit.
fn bench_writer(
    group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    runtime: &Runtime,
) {
    let (_dir, store) = fresh_store(runtime);
    let writer = {
        let _entered = runtime.enter();
        spawn_writer(store.clone(), WriterParams::default())
    };
    let mut episode_number = 0;
    group.bench_function("writer_default_params", |b| {
        b.iter_custom(|iters| {
            time_episodes(runtime, &store, &mut episode_number, iters, |rows| {
                let started = Instant::now();
                runtime.block_on(async {
                    for row in rows {
                        writer
                            .send(WriteCommand::Step(row))
                            .await
                            .expect("send a step");
                    }
                    writer.flush().await.expect("flush the writer");
                });
                started.elapsed()
            })
        });
    });
    runtime.block_on(writer.close()).expect("close the writer");
}

/// 4096 learning steps on t1 with the session's step log written through the
/// writer (`logged`) or not at all: how much logging slows learning. Episodes
/// restart whenever one ends; every step's row is built and sent as the
/// session task does, and the last commit is awaited.
fn bench_learning_with_step_log(
    group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    runtime: &Runtime,
    logged: bool,
) {
    use rand::SeedableRng;
    use teachbot::episode::{
        finish_episode, start_episode, step_episode, EpisodeMode, EpisodeParams,
    };
    use teachbot::learn::Learner;
    use teachbot::service::convert::step_row;
    use teachbot::service::params::session_params_from_json;

    let (_dir, store) = fresh_store(runtime);
    let writer = {
        let _entered = runtime.enter();
        spawn_writer(store.clone(), WriterParams::default())
    };
    let world = teachbot::worlds::builtin_world("t1").expect("t1");
    let params = session_params_from_json(None).expect("default params");
    let mut learner = Learner::new(params.learner, params.sim.laser.n_beams);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut episode_number = 0;
    let name = if logged {
        "learning_logged"
    } else {
        "learning_unlogged"
    };
    group.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let started = Instant::now();
            runtime.block_on(async {
                for _ in 0..iters {
                    let mut steps = 0;
                    while steps < N_ROWS {
                        episode_number += 1;
                        if logged {
                            writer
                                .send(WriteCommand::StartEpisode(EpisodeStartRow {
                                    session_id: SESSION_ID.to_owned(),
                                    number: episode_number,
                                    mode: "learn".to_owned(),
                                    speed: 0.0,
                                    max_steps: 2000,
                                    started_at: "2026-12-14T00:00:00Z".to_owned(),
                                }))
                                .await
                                .expect("start");
                        }
                        let episode_params = EpisodeParams::for_mode(EpisodeMode::Learn);
                        let mut episode = start_episode(&params.sim, episode_params, world.start);
                        while let Some(record) =
                            step_episode(&params.sim, &world, &mut learner, &mut episode, &mut rng)
                        {
                            steps += 1;
                            if logged {
                                let row = step_row(SESSION_ID, episode_number, &record);
                                writer.send(WriteCommand::Step(row)).await.expect("step");
                            }
                            if episode.ended.is_some() || steps >= N_ROWS {
                                break;
                            }
                        }
                        finish_episode(&params.sim, &world, &mut learner, &mut episode, &mut rng);
                    }
                }
                if logged {
                    writer.flush().await.expect("flush the writer");
                }
            });
            started.elapsed()
        });
    });
    runtime.block_on(writer.close()).expect("close the writer");
}

/// Every benchmark of this file. Written out rather than through
/// `criterion_group!`, whose generated function has no doc comment and would
/// trip the workspace's `missing_docs` lint.
fn benches() {
    let runtime = Runtime::new().expect("start a tokio runtime");
    let mut criterion = Criterion::default().configure_from_args();
    let mut group = criterion.benchmark_group("step_log");
    group.throughput(Throughput::Elements(N_ROWS as u64));
    // One iteration of the unbatched variant takes a large fraction of a
    // second; ten samples keep the run within its measurement time.
    group.sample_size(10);
    bench_one_transaction_per_row(&mut group, &runtime);
    bench_append_batches(&mut group, &runtime, 64);
    bench_append_batches(&mut group, &runtime, 512);
    bench_writer(&mut group, &runtime);
    bench_learning_with_step_log(&mut group, &runtime, false);
    bench_learning_with_step_log(&mut group, &runtime, true);
    group.finish();
}

criterion_main!(benches);
