//! Benchmarks of one control step on the built-in world t4 (the longest task):
//! the simulator alone, the laser alone, the learner alone, and a whole
//! episode step. Each reports time per step and, through
//! `Throughput::Elements(1)`, steps per second.
//!
//! Every input is built from fixed seeds, so two runs measure the same work.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_main, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use teachbot::episode::{finish_episode, start_episode, step_episode, EpisodeMode, EpisodeParams};
use teachbot::learn::blend::blend_velocity;
use teachbot::learn::{Action, ActionVelocities, EpisodeMemory, Learner, LearnerParams};
use teachbot::sim::step::{footprint_clearance_m, SensorReadings};
use teachbot::sim::{scan_laser, sense, step_robot, Pose, RobotState, SimParams, Velocity, World};
use teachbot::worlds::builtin_world;

/// Poses the benchmarks cycle through.
const N_POSES: usize = 64;

/// Seed of the pose sampler, the learner's warm-up and the benchmarks' generators.
const SEED: u64 = 20_240_611;

/// The learner of `learner_step` and `episode_step` starts with at least this
/// many states, about what a run on t4 holds by the time it has learned.
const MIN_WARM_STATES: usize = 200;

/// The episode benchmark resets its learner once it holds this many states more
/// than at the start, so the match loop measured stays the size of a real run's.
const MAX_EXTRA_STATES: usize = 100;

/// The world t4 and the parameters every benchmark uses (no sensor noise).
fn t4_and_params() -> (World, SimParams) {
    let world = builtin_world("t4").expect("t4 is a built-in world");
    (world, SimParams::default())
}

/// A blend of forward and left, the kind of continuous action Eq. 5 produces;
/// it exercises the arc branch of the motion model.
fn blended_command() -> Velocity {
    blend_velocity(
        &ActionVelocities::default(),
        (Action::Forward, 0.7),
        (Action::Left, 0.3),
    )
}

/// `N_POSES` poses along t4's corridor (x in [0, 18] m, y in [-1.1, 1.1] m),
/// heading roughly along it in either direction, each with room to drive one
/// step of `blended_command` without touching a wall.
fn corridor_poses(world: &World, sim: &SimParams) -> Vec<Pose> {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut poses = Vec::with_capacity(N_POSES);
    while poses.len() < N_POSES {
        let along_rad = if rng.random::<bool>() {
            0.0
        } else {
            std::f32::consts::PI
        };
        let pose = Pose::new(
            rng.random_range(0.5..17.5),
            rng.random_range(-0.6..0.6),
            along_rad + rng.random_range(-0.8..0.8),
        );
        if footprint_clearance_m(&sim.robot, world, &pose) < 0.15 {
            continue;
        }
        let mut probe = RobotState::at(pose);
        if step_robot(sim, world, &mut probe, blended_command()).collided {
            continue;
        }
        poses.push(pose);
    }
    poses
}

/// A learner that has explored t4 for a while: learning episodes started from
/// the corridor poses in turn until it holds at least `MIN_WARM_STATES` states.
fn warm_learner(world: &World, sim: &SimParams, poses: &[Pose]) -> Learner {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut learner = Learner::new(LearnerParams::default(), sim.laser.n_beams);
    let params = EpisodeParams {
        max_steps: 400,
        ..EpisodeParams::for_mode(EpisodeMode::Learn)
    };
    for episode_idx in 0..10_000 {
        if learner.states.len() >= MIN_WARM_STATES {
            break;
        }
        let mut episode = start_episode(sim, params, poses[episode_idx % poses.len()]);
        while step_episode(sim, world, &mut learner, &mut episode, &mut rng).is_some() {}
        finish_episode(sim, world, &mut learner, &mut episode, &mut rng);
    }
    learner
}

/// `sim_step/t4`: sense (laser and sonar) then move with collision checks,
/// from a fresh robot at each pose in turn, so it never stays collided.
fn bench_sim_step(c: &mut Criterion) {
    let (world, sim) = t4_and_params();
    let poses = corridor_poses(&world, &sim);
    let command = blended_command();
    let mut readings = SensorReadings::for_params(&sim);
    let mut pose_idx = 0;
    let mut group = c.benchmark_group("sim_step");
    group.throughput(Throughput::Elements(1));
    group.bench_function("t4", |b| {
        b.iter(|| {
            let mut robot = RobotState::at(poses[pose_idx % N_POSES]);
            pose_idx += 1;
            sense::<ChaCha8Rng>(&sim, &world, &robot.pose, &mut readings, None);
            let report = step_robot(&sim, &world, &mut robot, black_box(command));
            black_box(&readings);
            black_box(report)
        })
    });
    group.finish();
}

/// `laser_scan/t4`: the 180-beam scan alone.
fn bench_laser_scan(c: &mut Criterion) {
    let (world, sim) = t4_and_params();
    let poses = corridor_poses(&world, &sim);
    let mut ranges_m = vec![0.0; sim.laser.n_beams];
    let mut pose_idx = 0;
    let mut group = c.benchmark_group("laser_scan");
    group.throughput(Throughput::Elements(1));
    group.bench_function("t4", |b| {
        b.iter(|| {
            let pose = poses[pose_idx % N_POSES];
            pose_idx += 1;
            scan_laser::<ChaCha8Rng>(&sim.laser, &world, black_box(&pose), &mut ranges_m, None);
            black_box(&ranges_m);
        })
    });
    // The reference form, one parry ray cast per beam, for comparison.
    group.bench_function("t4_by_ray_casts", |b| {
        b.iter(|| {
            let pose = poses[pose_idx % N_POSES];
            pose_idx += 1;
            teachbot::sim::laser::scan_laser_by_ray_casts::<ChaCha8Rng>(
                &sim.laser,
                &world,
                black_box(&pose),
                &mut ranges_m,
                None,
            );
            black_box(&ranges_m);
        })
    });
    group.finish();
}

/// `learner_step/t4`: perceive a scan, choose an action and complete the
/// previous step's SARSA(lambda) update, on a learner of a run's size. The
/// scans are precomputed at the corridor poses; the eligibility traces carry
/// over from step to step as they do within an episode.
fn bench_learner_step(c: &mut Criterion) {
    let (world, sim) = t4_and_params();
    let poses = corridor_poses(&world, &sim);
    let mut learner = warm_learner(&world, &sim, &poses);
    let scans: Vec<Vec<f32>> = poses
        .iter()
        .map(|pose| {
            let mut readings = SensorReadings::for_params(&sim);
            sense::<ChaCha8Rng>(&sim, &world, pose, &mut readings, None);
            readings.laser_m
        })
        .collect();
    let step_reward = learner.params.rewards.step;
    let mut memory = EpisodeMemory::new();
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut scan_idx = 0;
    let mut group = c.benchmark_group("learner_step");
    group.throughput(Throughput::Elements(1));
    group.bench_function("t4", |b| {
        b.iter(|| {
            let scan = &scans[scan_idx % N_POSES];
            scan_idx += 1;
            let matched = learner.perceive(black_box(scan), true);
            let choice = learner.choose(&matched, true, &mut rng);
            let delta = matched.state.map(|state| {
                let delta = learner.learn(&mut memory, Some((state, &choice)));
                memory.record_step(state, choice, step_reward, scan_idx as u32, None);
                delta
            });
            black_box(delta)
        })
    });
    group.finish();
    eprintln!(
        "learner_step/t4: learner held {} states",
        learner.states.len()
    );
}

/// `episode_step/t4`: one `step_episode` in learn mode. Episodes start from the
/// corridor poses in turn; when one ends (usually by a collision) the next
/// starts, and once the learner has grown by `MAX_EXTRA_STATES` it is reset to
/// its warmed-up copy. Restarts and resets happen outside the timed region.
fn bench_episode_step(c: &mut Criterion) {
    let (world, sim) = t4_and_params();
    let poses = corridor_poses(&world, &sim);
    let warm = warm_learner(&world, &sim, &poses);
    let warm_states = warm.states.len();
    let params = EpisodeParams::for_mode(EpisodeMode::Learn);
    let mut learner = warm.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut episode_idx = 0;
    let mut episode = start_episode(&sim, params, poses[0]);
    let mut group = c.benchmark_group("episode_step");
    group.throughput(Throughput::Elements(1));
    group.bench_function("t4", |b| {
        b.iter_custom(|iters| {
            let mut timed = Duration::ZERO;
            for _ in 0..iters {
                if episode.ended.is_some() {
                    finish_episode(&sim, &world, &mut learner, &mut episode, &mut rng);
                    if learner.states.len() >= warm_states + MAX_EXTRA_STATES {
                        learner = warm.clone();
                    }
                    episode_idx += 1;
                    episode = start_episode(&sim, params, poses[episode_idx % N_POSES]);
                }
                let started = Instant::now();
                let record = step_episode(&sim, &world, &mut learner, &mut episode, &mut rng);
                timed += started.elapsed();
                black_box(record);
            }
            timed
        })
    });
    group.finish();
    eprintln!(
        "episode_step/t4: {} episodes, learner started at {warm_states} states",
        episode_idx + 1
    );
}

/// Every benchmark of this file. Written out rather than through
/// `criterion_group!`, whose generated function has no doc comment and would
/// trip the workspace's `missing_docs` lint.
fn benches() {
    let mut criterion = Criterion::default().configure_from_args();
    bench_sim_step(&mut criterion);
    bench_laser_scan(&mut criterion);
    bench_learner_step(&mut criterion);
    bench_episode_step(&mut criterion);
}

criterion_main!(benches);
