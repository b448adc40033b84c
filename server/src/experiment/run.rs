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
use crate::worlds::step_limits::step_limit_for_route;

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
        // A route too long to drive four times within the limit gets more
        // steps, as in the service (`worlds::step_limits`).
        max_steps: u32::try_from(step_limit_for_route(
            i64::from(spec.schedule.max_steps_per_episode),
            spec.route.length_m(),
            spec.learner.velocities.forward_m_s * spec.sim.control_step_s,
        ))
        .unwrap_or(u32::MAX),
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
            human.pace_traces(
                spec.teacher,
                control_step_s,
                spec.learner.velocities.turn_rad_s,
            ),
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
    use crate::learn::CreditRule;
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
                learner: &spec.learner,
                teacher: &spec.teacher,
                teacher_kind: &spec.teacher_kind,
                schedule: &spec.schedule,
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
    fn one_learner_learns_t1_alone_and_sooner_with_traces_and_the_human_teacher() {
        // `teachbot experiment --world t1 --seeds 20`: alone 98 episodes and
        // 513 simulated minutes over the 20 seeds, with traces and the
        // human-paced teacher 92 episodes and 309 minutes. Five seeds are
        // too few for the episodes (seeds 0-4: 15 alone, 30 taught, two of
        // them the traces), so the teacher's time over 20 is compared.
        let world = builtin_world("t1").expect("t1");
        let budget = 15;
        let (mut alone_minutes, mut taught_minutes) = (0.0, 0.0);
        for seed in 0..20 {
            let alone = outcome(&world, TeachingMode::Rl, seed, budget);
            let taught = outcome(&world, TeachingMode::RlTF, seed, budget);
            for run in [&alone, &taught] {
                assert!(
                    run.learned,
                    "{:?} seed {seed}: {:?}",
                    run.mode, run.episode_figures
                );
                assert!(run.path_length_m.is_some_and(|m| m > 5.0));
            }
            alone_minutes += alone.sim_minutes;
            taught_minutes += taught.sim_minutes;
        }
        assert!(
            taught_minutes < 0.8 * alone_minutes,
            "rl-t-f {taught_minutes:.1} minutes vs rl {alone_minutes:.1}"
        );
    }

    #[test]
    fn the_human_teacher_speaks_at_a_persons_pace_and_its_words_arrive_late() {
        let world = builtin_world("t2").expect("t2");
        let run = outcome(&world, TeachingMode::RlF, 0, 3);
        let learning: Vec<&EpisodeFigures> =
            run.episode_figures.iter().filter(|f| !f.is_trace).collect();
        let utterances: u32 = learning.iter().map(|f| f.utterances).sum();
        let minutes: f64 = learning.iter().map(|f| f.sim_seconds).sum::<f64>() / 60.0;
        let delay_s: f64 = learning.iter().map(|f| f.feedback_delay_sum_s).sum::<f64>()
            / f64::from(utterances.max(1));
        let rate = f64::from(utterances) / minutes;
        // At most one a second; one every 2 to 4 s while there is something
        // to say, fewer when there is not.
        assert!(
            utterances >= 10 && (5.0..=30.0).contains(&rate),
            "{utterances} in {minutes} min"
        );
        assert!((0.8..=1.2).contains(&delay_s), "mean delay {delay_s} s");
        // Learning alone, nobody speaks.
        let alone = outcome(&world, TeachingMode::Rl, 0, 1);
        assert_eq!(alone.episode_figures[0].utterances, 0);
    }

    #[test]
    fn the_oracle_teacher_is_heard_at_once() {
        let world = builtin_world("t1").expect("t1");
        let mut spec = ExperimentSpec::new(vec![world.clone()], vec![], vec![], 1);
        spec.teacher_kind = TeacherKind::Oracle;
        spec.schedule.max_episodes = 1;
        let run = outcome_of(&spec, &world, TeachingMode::RlF, 0);
        let figures = &run.episode_figures[0];
        assert!(figures.utterances > 0);
        assert_eq!(figures.feedback_delay_sum_s, 0.0);
    }

    #[test]
    fn crediting_late_words_by_their_delay_learns_faster_than_on_arrival() {
        // RL+F under the human-paced teacher, t1 and t2, seeds 0-4 (`--mode
        // rl-f --set credit=arrival`): 38 episodes in all by delay, 74 on
        // arrival. The same seeds face the same teacher and starts.
        let mut episodes = [0u32; 2];
        for (idx, credit) in [CreditRule::default(), CreditRule::OnArrival]
            .into_iter()
            .enumerate()
        {
            for name in ["t1", "t2"] {
                let world = builtin_world(name).expect("world");
                let mut spec = ExperimentSpec::new(vec![world.clone()], vec![], vec![], 1);
                spec.learner.credit = credit;
                spec.schedule.max_episodes = 30;
                for seed in 0..5 {
                    episodes[idx] += outcome_of(&spec, &world, TeachingMode::RlF, seed).episodes;
                }
            }
        }
        let [by_delay, on_arrival] = episodes;
        assert!(
            by_delay <= on_arrival,
            "by delay {by_delay} episodes, on arrival {on_arrival}"
        );
    }
}
