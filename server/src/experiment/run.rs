//! One seeded run: train a fresh learner on one world in one teaching mode
//! until the greedy policy passes its evaluations or the episode budget ends.
//!
//! Invariant: pure and deterministic for its seed; no threads, files or clocks.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::channel::{RecognitionTally, TeacherChannel};
use super::spec::{action_mode_name, TeacherKind, TeachingMode, TrainingSchedule};
use crate::episode::{
    apply_teaching, finish_episode, start_episode, step_episode, EpisodeEnd, EpisodeMode,
    EpisodeParams,
};
use crate::interpret::Phase;
use crate::learn::credit::FeedbackTiming;
use crate::learn::{ActionMode, Learner, LearnerParams, TeachingEvent};
use crate::sim::{Pose, SimParams, World};
use crate::teacher::{
    learning_feedback, trace_utterance, HumanTeacher, Route, TeacherMemory, TeacherObservation,
    TeacherParams,
};

/// Everything one run needs.
#[derive(Clone, Copy, Debug)]
pub struct RunSpec<'a> {
    /// The world.
    pub world: &'a World,
    /// The teacher's route through it, planned once per world.
    pub route: &'a Route,
    /// How the teacher takes part.
    pub mode: TeachingMode,
    /// Blended or discrete actions.
    pub action_mode: ActionMode,
    /// The run's seed.
    pub seed: u64,
    /// Robot and sensors.
    pub sim: &'a SimParams,
    /// Learner tunables (the action mode is taken from `action_mode`).
    pub learner: &'a LearnerParams,
    /// Teacher tunables.
    pub teacher: &'a TeacherParams,
    /// A person's pace or the oracle's.
    pub teacher_kind: &'a TeacherKind,
    /// Limits and the definition of "learned".
    pub schedule: &'a TrainingSchedule,
}

/// Figures of one training episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeFigures {
    /// A trace (true) or a learning episode.
    pub is_trace: bool,
    /// Steps taken.
    pub steps: u32,
    /// Simulated seconds.
    pub sim_seconds: f64,
    /// Sum of rewards, task and user.
    pub total_reward: f64,
    /// How it ended.
    pub end: Option<EpisodeEnd>,
    /// States stored after the episode.
    pub states_after: usize,
    /// Teaching events during the episode.
    pub feedback_events: u32,
    /// How the evaluations after this episode ended: the failing one, or the
    /// last if all passed (`None` when none ran, between traces).
    pub evaluation_end: Option<EpisodeEnd>,
    /// Utterances the teacher said during a learning episode (0 in traces).
    pub utterances: u32,
    /// Sum of their delays from the moment judged to their arrival, seconds.
    pub feedback_delay_sum_s: f64,
}

/// The outcome of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutcome {
    /// World name.
    pub world: String,
    /// Teaching mode.
    pub mode: TeachingMode,
    /// Action mode.
    pub action_mode: ActionMode,
    /// Seed.
    pub seed: u64,
    /// Whether the greedy policy passed its evaluations within the budget.
    pub learned: bool,
    /// Training episodes (traces included) until learned, or all of them if not.
    pub episodes: u32,
    /// Simulated minutes of training (the teacher's time; evaluations excluded).
    pub sim_minutes: f64,
    /// Every simulated step, training and evaluation.
    pub steps: u64,
    /// Teaching events over the whole run.
    pub feedback_events: u32,
    /// States stored at the end.
    pub states: usize,
    /// Length of the learned greedy path, metres (learned runs only).
    pub path_length_m: Option<f32>,
    /// The learned greedy path (learned runs only).
    pub greedy_path: Vec<(f32, f32)>,
    /// Per training episode.
    pub episode_figures: Vec<EpisodeFigures>,
    /// What the robot heard of the teacher, when a channel can mishear.
    pub recognition: Option<RecognitionTally>,
}

/// A stable 64-bit FNV-1a hash, so a run's seed does not depend on the
/// standard library's randomised hasher.
pub fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |hash, byte| {
        (hash ^ byte as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The generator seed of a run: the user's seed mixed with what is being run,
/// so runs differ from one another but each is reproducible on its own.
pub fn run_rng_seed(world: &str, mode: TeachingMode, action_mode: ActionMode, seed: u64) -> u64 {
    fnv1a(&format!(
        "{world}/{}/{}/{seed}",
        mode.name(),
        action_mode_name(action_mode)
    ))
}

/// A start pose offset uniformly within the schedule's jitter.
fn jittered_start<R: Rng>(schedule: &TrainingSchedule, start: Pose, rng: &mut R) -> Pose {
    let j = schedule.start_jitter_m;
    let jd = schedule.start_jitter_deg.to_radians();
    let offset = |rng: &mut R, limit: f32| {
        if limit > 0.0 {
            rng.random_range(-limit..=limit)
        } else {
            0.0
        }
    };
    Pose::new(
        start.x_m + offset(rng, j),
        start.y_m + offset(rng, j),
        start.heading_rad + offset(rng, jd),
    )
}

/// One training episode, a trace or a learning episode, with the teacher
/// speaking as the mode allows.
fn run_training_episode(
    spec: &RunSpec,
    learner: &mut Learner,
    channel: &mut dyn TeacherChannel,
    is_trace: bool,
    rng: &mut ChaCha8Rng,
) -> EpisodeFigures {
    let mode = if is_trace {
        EpisodeMode::Trace
    } else {
        EpisodeMode::Learn
    };
    let params = EpisodeParams {
        max_steps: spec.schedule.max_steps_per_episode,
        max_hold_steps: spec.schedule.max_hold_steps,
        ..EpisodeParams::for_mode(mode)
    };
    let start = jittered_start(spec.schedule, spec.world.start, rng);
    let mut episode = start_episode(spec.sim, params, start);
    let mut teacher_memory = TeacherMemory::starting_at(spec.route, &start);
    let gives_feedback = spec.mode.has_feedback() && !is_trace;
    let control_step_s = f64::from(spec.sim.control_step_s);
    let (mut human, trace_teacher) = match spec.teacher_kind {
        TeacherKind::Human(human) => (
            Some(HumanTeacher::new(*human)),
            human.pace_traces(spec.teacher, control_step_s),
        ),
        TeacherKind::Oracle => (None, *spec.teacher),
    };
    let mut oracle_utterances = 0;
    loop {
        if is_trace {
            if let Some(event) = trace_utterance(
                &trace_teacher,
                spec.route,
                &mut teacher_memory,
                &episode.robot.pose,
                episode.step_idx,
                rng,
            ) {
                // A command acts when it is heard; the robot has not moved
                // since it was said.
                let timing = FeedbackTiming::About {
                    moment_s: episode.step_idx as f64 * control_step_s,
                };
                for heard in channel.hear(&event, Phase::Trace, rng) {
                    apply_teaching(learner, &mut episode, &heard, timing);
                }
            }
        }
        let Some(record) = step_episode(spec.sim, spec.world, learner, &mut episode, rng) else {
            break;
        };
        if gives_feedback {
            let observation = TeacherObservation {
                pose_before: record.pose_before,
                pose_after: record.pose_after,
                report: record.report,
                step_idx: record.step_idx,
            };
            let now_s = episode.step_idx as f64 * control_step_s;
            match human.as_mut() {
                Some(human) => {
                    human.watch(
                        spec.teacher,
                        spec.route,
                        &mut teacher_memory,
                        &observation,
                        now_s,
                        rng,
                    );
                    for word in human.arrived(now_s) {
                        let timing = FeedbackTiming::Heard {
                            heard_at_s: word.arrives_at_s,
                        };
                        deliver(learner, &mut episode, channel, &word.event, timing, rng);
                    }
                }
                None => {
                    if let Some(event) = learning_feedback(
                        spec.teacher,
                        spec.route,
                        &mut teacher_memory,
                        &observation,
                        rng,
                    ) {
                        oracle_utterances += 1;
                        // The oracle judges the step just taken and is heard at once.
                        let timing = FeedbackTiming::About {
                            moment_s: now_s - 0.5 * control_step_s,
                        };
                        deliver(learner, &mut episode, channel, &event, timing, rng);
                    }
                }
            }
        }
        if episode.ended.is_some() {
            break;
        }
    }
    let (utterances, feedback_delay_sum_s) = match human.as_mut() {
        Some(human) => {
            // The words about the last moments arrive after the end; the
            // learner waits for them before its last update.
            for word in human.still_in_flight() {
                let timing = FeedbackTiming::Heard {
                    heard_at_s: word.arrives_at_s,
                };
                deliver(learner, &mut episode, channel, &word.event, timing, rng);
            }
            (human.utterances, human.delay_sum_s)
        }
        None => (oracle_utterances, 0.0),
    };
    finish_episode(spec.sim, spec.world, learner, &mut episode, rng);
    EpisodeFigures {
        is_trace,
        steps: episode.step_idx,
        sim_seconds: episode.step_idx as f64 * spec.sim.control_step_s as f64,
        total_reward: episode.totals.total_reward,
        end: episode.ended,
        states_after: learner.states.len(),
        feedback_events: episode.totals.feedback_events,
        evaluation_end: None,
        utterances,
        feedback_delay_sum_s,
    }
}

/// Applies what the robot hears of a word said during learning, with the
/// timing its source knows.
fn deliver(
    learner: &mut Learner,
    episode: &mut crate::episode::Episode,
    channel: &mut dyn TeacherChannel,
    said: &TeachingEvent,
    timing: FeedbackTiming,
    rng: &mut ChaCha8Rng,
) {
    for heard in channel.hear(said, Phase::Learn, rng) {
        apply_teaching(learner, episode, &heard, timing);
    }
}

/// One greedy evaluation episode: whether it reached the goal, its path and steps.
fn run_evaluation<R: Rng>(
    spec: &RunSpec,
    learner: &mut Learner,
    rng: &mut R,
) -> (Option<EpisodeEnd>, Vec<(f32, f32)>, f32, u64) {
    let params = EpisodeParams {
        max_steps: spec.schedule.max_steps_per_evaluation,
        max_hold_steps: spec.schedule.max_hold_steps,
        ..EpisodeParams::for_mode(EpisodeMode::Evaluate)
    };
    let start = jittered_start(spec.schedule, spec.world.start, rng);
    let mut episode = start_episode(spec.sim, params, start);
    let mut path = vec![(start.x_m, start.y_m)];
    while let Some(record) = step_episode(spec.sim, spec.world, learner, &mut episode, rng) {
        path.push((record.pose_after.x_m, record.pose_after.y_m));
    }
    (
        episode.ended,
        path,
        episode.totals.path_length_m,
        episode.step_idx as u64,
    )
}

/// Trains a fresh learner as `spec` says, the teacher's words reaching the
/// robot through `channel`, and reports how long it took to learn.
pub fn run_one(spec: &RunSpec, channel: &mut dyn TeacherChannel) -> RunOutcome {
    let mut rng = ChaCha8Rng::seed_from_u64(run_rng_seed(
        &spec.world.name,
        spec.mode,
        spec.action_mode,
        spec.seed,
    ));
    let learner_params = LearnerParams {
        action_mode: spec.action_mode,
        ..*spec.learner
    };
    let mut learner = Learner::new(learner_params, spec.sim.laser.n_beams);
    let mut outcome = RunOutcome {
        world: spec.world.name.clone(),
        mode: spec.mode,
        action_mode: spec.action_mode,
        seed: spec.seed,
        learned: false,
        episodes: 0,
        sim_minutes: 0.0,
        steps: 0,
        feedback_events: 0,
        states: 0,
        path_length_m: None,
        greedy_path: Vec::new(),
        episode_figures: Vec::new(),
        recognition: None,
    };
    for episode_idx in 0..spec.schedule.max_episodes {
        let is_trace = spec.mode.has_traces() && episode_idx < spec.schedule.n_traces;
        let figures = run_training_episode(spec, &mut learner, channel, is_trace, &mut rng);
        outcome.episodes += 1;
        outcome.sim_minutes += figures.sim_seconds / 60.0;
        outcome.steps += figures.steps as u64;
        outcome.feedback_events += figures.feedback_events;
        outcome.episode_figures.push(figures);
        // A policy is only tested once the traces are over: a person would
        // not test a robot between two demonstrations.
        if is_trace && episode_idx + 1 < spec.schedule.n_traces {
            continue;
        }
        let mut passed = 0;
        let mut first_path = None;
        while passed < spec.schedule.evaluations_to_pass {
            let (end, path, length_m, steps) = run_evaluation(spec, &mut learner, &mut rng);
            outcome.steps += steps;
            if let Some(last) = outcome.episode_figures.last_mut() {
                last.evaluation_end = end;
            }
            if end != Some(EpisodeEnd::ReachedGoal) {
                break;
            }
            first_path.get_or_insert((path, length_m));
            passed += 1;
        }
        if passed == spec.schedule.evaluations_to_pass {
            outcome.learned = true;
            if let Some((path, length_m)) = first_path {
                outcome.greedy_path = path;
                outcome.path_length_m = Some(length_m);
            }
            break;
        }
    }
    outcome.states = learner.states.len();
    outcome.recognition = channel.tally();
    outcome
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::channel::PerfectChannel;
    use crate::experiment::spec::ExperimentSpec;
    use crate::teacher::plan_route;
    use crate::worlds::builtin_world;

    fn outcome(world: &World, mode: TeachingMode, seed: u64, max_episodes: u32) -> RunOutcome {
        let mut spec = ExperimentSpec::new(
            vec![world.clone()],
            vec![mode],
            vec![ActionMode::Continuous],
            1,
        );
        spec.schedule.max_episodes = max_episodes;
        outcome_of(&spec, world, mode, seed)
    }

    /// A run of `mode` on `world` with `spec`'s tunables and a perfect channel.
    fn outcome_of(
        spec: &ExperimentSpec,
        world: &World,
        mode: TeachingMode,
        seed: u64,
    ) -> RunOutcome {
        let route = plan_route(world, &spec.sim.robot, &spec.teacher).expect("route");
        run_one(
            &RunSpec {
                world,
                route: &route,
                mode,
                action_mode: ActionMode::Continuous,
                seed,
                sim: &spec.sim,
                learner: spec.learner_for(mode),
                teacher: &spec.teacher,
                teacher_kind: &spec.teacher_kind,
                schedule: &spec.schedule_for(mode),
            },
            &mut PerfectChannel,
        )
    }

    #[test]
    fn a_run_is_deterministic_for_its_seed() {
        let world = builtin_world("t1").expect("t1");
        let first = outcome(&world, TeachingMode::RlTF, 3, 4);
        let second = outcome(&world, TeachingMode::RlTF, 3, 4);
        assert_eq!(first, second);
    }

    #[test]
    fn traces_and_feedback_teach_t1_in_fewer_episodes_than_learning_alone() {
        let world = builtin_world("t1").expect("t1");
        let budget = 20;
        let mut taught_episodes = 0;
        let mut alone_episodes = 0;
        for seed in 0..3 {
            let taught = outcome(&world, TeachingMode::RlTF, seed, budget);
            assert!(
                taught.learned,
                "rl-t-f seed {seed} did not learn t1: {taught:?}"
            );
            assert!(taught.path_length_m.is_some_and(|m| m > 5.0));
            taught_episodes += taught.episodes;
            alone_episodes += outcome(&world, TeachingMode::Rl, seed, budget).episodes;
        }
        assert!(
            taught_episodes < alone_episodes,
            "rl-t-f {taught_episodes} episodes vs rl {alone_episodes}"
        );
    }

    #[test]
    fn learning_alone_learns_t1_with_its_own_learner_and_not_with_the_teaching_one() {
        // Seeds 0 and 4 learn t1 alone in 2 and 3 episodes (`teachbot
        // experiment --world t1 --mode rl --seeds 10`); with the teaching
        // modes' fine states, neither does in 10.
        let world = builtin_world("t1").expect("t1");
        for seed in [0, 4] {
            let alone = outcome(&world, TeachingMode::Rl, seed, 10);
            assert!(alone.learned, "seed {seed}: {:?}", alone.episode_figures);
            assert!(alone.path_length_m.is_some_and(|m| m > 5.0));
            let mut spec = ExperimentSpec::new(vec![world.clone()], vec![], vec![], 1);
            spec.alone = None;
            spec.schedule.max_episodes = 10;
            let fine = outcome_of(&spec, &world, TeachingMode::Rl, seed);
            assert!(!fine.learned, "seed {seed} learned with fine states");
        }
    }

    #[test]
    fn traces_and_feedback_teach_every_builtin_world_within_ten_episodes() {
        for name in crate::worlds::BUILTIN_WORLD_NAMES {
            let world = builtin_world(name).expect("built-in world");
            for seed in 0..2 {
                let taught = outcome(&world, TeachingMode::RlTF, seed, 10);
                assert!(
                    taught.learned,
                    "rl-t-f did not learn {name} with seed {seed}: {:?}",
                    taught.episode_figures
                );
            }
        }
    }
}
