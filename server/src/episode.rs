//! One episode, step by step: the robot in its world, the learner choosing and
//! learning, and the teacher's events applied between steps. The experiment
//! runner drives it as fast as it can; the server drives it in real time.
//!
//! Invariant: pure and deterministic for a given generator; the caller owns the
//! clock and decides when the next step happens.

use rand::Rng;

use crate::learn::novelty::prefer_exploring_action;
use crate::learn::reward::task_reward;
use crate::learn::shield::safe_actions;
use crate::learn::states::StateId;
use crate::learn::{
    Action, ActionChoice, ChoiceReason, EpisodeMemory, FeedbackTiming, Learner, LearnerParams,
    TeachingEvent, N_ACTIONS,
};
use crate::sim::step::SensorReadings;
use crate::sim::{sense, step_robot, Pose, RobotState, SimParams, StepReport, Velocity, World};

/// What kind of episode this is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EpisodeMode {
    /// The robot does what the teacher commands until the next command or the
    /// end (the paper's initial traces); the learner learns from it.
    Trace,
    /// Reinforcement learning with exploration; the teacher's words may join in.
    Learn,
    /// The greedy policy, no exploration and no learning.
    Evaluate,
}

impl EpisodeMode {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            EpisodeMode::Trace => "trace",
            EpisodeMode::Learn => "learn",
            EpisodeMode::Evaluate => "evaluate",
        }
    }

    fn learns(self) -> bool {
        !matches!(self, EpisodeMode::Evaluate)
    }
}

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EpisodeEnd {
    /// The robot's centre entered the goal region.
    ReachedGoal,
    /// The robot touched a wall.
    Collided,
    /// The step limit was reached.
    StepLimit,
    /// The teacher said "end" or "stop".
    TeacherStopped,
    /// The teacher's connection was lost during a trace and did not come
    /// back in time (the service's watchdog).
    TeacherLost,
}

impl EpisodeEnd {
    /// Whether the episode ended in a terminal state of the task (Q(s', .) = 0).
    fn is_terminal(self) -> bool {
        matches!(self, EpisodeEnd::ReachedGoal | EpisodeEnd::Collided)
    }
}

/// How an episode runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeParams {
    /// Trace, learn or evaluate.
    pub mode: EpisodeMode,
    /// The episode ends after this many steps.
    pub max_steps: u32,
    /// During learning, a commanded action overrides the policy for this many
    /// steps (a spoken command is a short burst of motion, not a single 0.25 s tick).
    pub command_hold_steps: u32,
    /// The robot keeps its action while its scan stays in the same state, up to
    /// this many control steps, and decides (and learns) again when the state
    /// changes: the paper's "if its current state is similar enough to a known
    /// state, the robot continues". 1 decides at every control step.
    pub max_hold_steps: u32,
}

impl EpisodeParams {
    /// Defaults for a mode: 2400 steps (10 simulated minutes), commands held 2 steps.
    pub fn for_mode(mode: EpisodeMode) -> EpisodeParams {
        EpisodeParams {
            mode,
            max_steps: 2400,
            command_hold_steps: 2,
            max_hold_steps: 8,
        }
    }
}

/// Running totals of an episode.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeTotals {
    /// Sum of every step's reward, task and user.
    pub total_reward: f64,
    /// Sum of the user rewards alone.
    pub user_reward: f64,
    /// Teaching events applied (commands and qualifiers).
    pub feedback_events: u32,
    /// States created during the episode.
    pub states_created: u32,
    /// Distance driven, metres.
    pub path_length_m: f32,
}

/// One episode in progress.
#[derive(Clone, Debug)]
pub struct Episode {
    /// How it runs.
    pub params: EpisodeParams,
    /// The robot.
    pub robot: RobotState,
    /// Traces and the step awaiting its update.
    pub memory: EpisodeMemory,
    /// Steps taken so far.
    pub step_idx: u32,
    /// Why it ended, once it has.
    pub ended: Option<EpisodeEnd>,
    /// Running totals.
    pub totals: EpisodeTotals,
    /// Trace mode: the last commanded action, which the robot keeps doing.
    standing_command: Option<Action>,
    /// Learn mode: a commanded action and how many more steps it overrides the policy.
    override_command: Option<(Action, u32)>,
    /// The teaching event of the command in force, which its decisions are
    /// filed under (for "forget that").
    command_teaching: Option<u64>,
    /// Seconds of one control step: the episode's clock for late words.
    control_step_s: f64,
    /// The decision being carried out: its state, its action and the control
    /// steps it has lasted.
    current_decision: Option<(StateId, ActionChoice, u32)>,
    readings: SensorReadings,
}

/// What happened in one step, for logs, the live view and the teacher.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord {
    /// Step number within the episode, from 0.
    pub step_idx: u32,
    /// Pose before the step.
    pub pose_before: Pose,
    /// Pose after the step.
    pub pose_after: Pose,
    /// The state the scan was matched to (`None`: unknown during evaluation,
    /// or a trace waiting for its first command).
    pub state: Option<StateId>,
    /// Whether the state was created by this step's scan.
    pub state_is_new: bool,
    /// The action taken (`None`: a trace waiting for its first command).
    pub choice: Option<ActionChoice>,
    /// The simulator's report.
    pub report: StepReport,
    /// R_RL of the step (user rewards given later are added to it in the learner).
    pub task_reward: f64,
    /// Set when this step ended the episode.
    pub ended: Option<EpisodeEnd>,
}

/// What applying a teaching event did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TeachingOutcome {
    /// User reward added to the last step (0 if none).
    pub reward_applied: f64,
    /// The action that will now be carried out, if the event commanded one.
    pub action_applied: Option<Action>,
    /// The event ended the episode.
    pub ended_episode: bool,
    /// "Forget that" undid an event (its reward, withdrawn, is in
    /// `reward_applied` with the opposite sign).
    pub forgot: bool,
}

impl Episode {
    /// The sensor readings of the last step's scan.
    pub fn readings(&self) -> &SensorReadings {
        &self.readings
    }

    /// Seconds on the episode's clock: the steps taken so far.
    pub fn clock_s(&self) -> f64 {
        f64::from(self.step_idx) * self.control_step_s
    }
}

/// Starts an episode with the robot at `start`.
pub fn start_episode(sim: &SimParams, params: EpisodeParams, start: Pose) -> Episode {
    Episode {
        params,
        robot: RobotState::at(start),
        memory: EpisodeMemory::new(),
        step_idx: 0,
        ended: None,
        totals: EpisodeTotals::default(),
        standing_command: None,
        override_command: None,
        command_teaching: None,
        control_step_s: f64::from(sim.control_step_s),
        current_decision: None,
        readings: SensorReadings::for_params(sim),
    }
}

/// Stops the robot where it stands without ending the episode: the command
/// it was carrying out is dropped, so a trace waits for the next one. What a
/// watchdog does when the teacher can no longer be heard.
pub fn halt_robot(episode: &mut Episode) {
    episode.standing_command = None;
    episode.override_command = None;
    episode.command_teaching = None;
    episode.current_decision = None;
}

/// Applies one teaching event between steps. A qualifier's reward is
/// credited to the decisions it is about, by `timing` and the learner's
/// credit rule (Eq. 10 when it is credited on arrival); a command sets what
/// the robot does next; "stop" ends a trace or a learning episode; "forget
/// that" undoes the last qualifier or command. Evaluation ignores rewards
/// but obeys commands and stop, as a robot should.
pub fn apply_teaching(
    learner: &mut Learner,
    episode: &mut Episode,
    event: &TeachingEvent,
    timing: FeedbackTiming,
) -> TeachingOutcome {
    let mut outcome = TeachingOutcome {
        reward_applied: 0.0,
        action_applied: None,
        ended_episode: false,
        forgot: false,
    };
    let learns = episode.params.mode.learns();
    let mut add_reward =
        |learner: &mut Learner, episode: &mut Episode, reward: f64, teaching: u64| {
            if !learns {
                return;
            }
            let now_step = episode.step_idx;
            let control_step_s = episode.control_step_s;
            let credited = learner.credit_user_reward(
                &mut episode.memory,
                reward,
                teaching,
                timing,
                now_step,
                control_step_s,
            );
            episode.totals.user_reward += credited;
            episode.totals.total_reward += credited;
            outcome.reward_applied += credited;
        };
    if episode.ended.is_some() {
        // The last step still awaits its update, so a qualifier said just after
        // the end ("objetivo!") still counts, and so does forgetting one;
        // commands have nothing left to move.
        match *event {
            TeachingEvent::Qualify { reward, .. } => {
                let teaching = episode.memory.begin_teaching(false);
                add_reward(learner, episode, reward, teaching);
                episode.totals.feedback_events += 1;
            }
            TeachingEvent::Forget => forget(learner, episode, &mut outcome),
            _ => {}
        }
        return outcome;
    }
    match *event {
        TeachingEvent::Qualify { reward, .. } => {
            let teaching = episode.memory.begin_teaching(false);
            add_reward(learner, episode, reward, teaching);
        }
        TeachingEvent::Command { action, qualifier } => {
            let teaching = episode.memory.begin_teaching(true);
            if let Some(qualifier) = qualifier {
                add_reward(learner, episode, qualifier.reward(), teaching);
            }
            match episode.params.mode {
                EpisodeMode::Trace => episode.standing_command = Some(action),
                EpisodeMode::Learn | EpisodeMode::Evaluate => {
                    episode.override_command =
                        Some((action, episode.params.command_hold_steps.max(1)))
                }
            }
            episode.command_teaching = Some(teaching);
            outcome.action_applied = Some(action);
        }
        TeachingEvent::Stop => {
            episode.ended = Some(EpisodeEnd::TeacherStopped);
            outcome.ended_episode = true;
        }
        TeachingEvent::Forget => forget(learner, episode, &mut outcome),
    }
    episode.totals.feedback_events += 1;
    outcome
}

/// "Forget that": the learner undoes the last teaching event; a command
/// forgotten also stops driving the robot (a trace waits for the next one,
/// a learning episode returns to the policy).
fn forget(learner: &mut Learner, episode: &mut Episode, outcome: &mut TeachingOutcome) {
    let Some(forgotten) = learner.forget_last_teaching(&mut episode.memory) else {
        return;
    };
    outcome.forgot = true;
    outcome.reward_applied -= forgotten.user_reward;
    episode.totals.user_reward -= forgotten.user_reward;
    episode.totals.total_reward -= forgotten.user_reward;
    if forgotten.was_command && episode.ended.is_none() {
        episode.standing_command = None;
        episode.override_command = None;
        episode.command_teaching = None;
        episode.current_decision = None;
    }
}

/// The actions the learner's shield shows to be safe for these readings
/// (all of them without a shield).
fn shielded_actions(
    params: &LearnerParams,
    sim: &SimParams,
    readings: &SensorReadings,
) -> [bool; N_ACTIONS] {
    params.shield.map_or([true; N_ACTIONS], |shield| {
        safe_actions(&shield, sim, &params.velocities, readings)
    })
}

/// Takes one control step: scan, match the state, complete the previous step's
/// update, choose and carry out the action. Returns `None` once the episode has ended.
pub fn step_episode<R: Rng>(
    sim: &SimParams,
    world: &World,
    learner: &mut Learner,
    episode: &mut Episode,
    rng: &mut R,
) -> Option<StepRecord> {
    if episode.ended.is_some() {
        return None;
    }
    let mode = episode.params.mode;
    let pose_before = episode.robot.pose;
    sense(
        sim,
        world,
        &pose_before,
        &mut episode.readings,
        Some(&mut *rng),
    );

    // A trace with no command yet: the robot waits and learns nothing.
    let mut decision_continues = false;
    let waiting_for_first_command =
        mode == EpisodeMode::Trace && episode.standing_command.is_none();
    let (matched, choice) = if waiting_for_first_command {
        (None, None)
    } else {
        let matched = learner.perceive(&episode.readings.laser_m, mode.learns());
        if matched.is_new {
            episode.totals.states_created += 1;
            // The decision that found a new state earns the novelty bonus.
            let bonus = learner.params.rewards.new_state_bonus;
            if bonus != 0.0 && episode.memory.add_task_reward(bonus) {
                episode.totals.total_reward += bonus;
            }
        }
        let commanded = match mode {
            EpisodeMode::Trace => episode.standing_command,
            _ => episode.override_command.map(|(action, _)| action),
        };
        if let Some((action, remaining)) = episode.override_command {
            episode.override_command = (remaining > 1).then_some((action, remaining - 1));
        }
        let max_hold_steps = episode.params.max_hold_steps;
        let held = episode.current_decision.filter(|&(state, choice, steps)| {
            let same_command = match commanded {
                Some(action) => {
                    choice.reason == ChoiceReason::Commanded && choice.first.0 == action
                }
                None => choice.reason != ChoiceReason::Commanded,
            };
            // A chosen action the shield covers is not held into a wall.
            let shield_ends_it = || {
                learner
                    .params
                    .shield
                    .is_some_and(|shield| shield.chosen_actions)
                    && choice.reason != ChoiceReason::Commanded
                    && !shielded_actions(&learner.params, sim, &episode.readings)
                        [choice.first.0.index()]
            };
            matched.state == Some(state)
                && steps < max_hold_steps
                && same_command
                && !shield_ends_it()
        });
        let choice = match held {
            Some((state, choice, steps)) => {
                episode.current_decision = Some((state, choice, steps + 1));
                choice
            }
            None => {
                let choice = match commanded {
                    Some(action) => learner.commanded(action),
                    None => {
                        if episode.step_idx == 0 {
                            // A new episode: the direction explored last time
                            // was chosen somewhere else.
                            learner.visits.forget_target();
                        }
                        let exploring = match (mode, learner.params.novelty) {
                            (EpisodeMode::Learn, Some(novelty)) => learner.visits.exploring_action(
                                &novelty,
                                sim,
                                &pose_before,
                                &episode.readings,
                            ),
                            _ => None,
                        };
                        // Asked only if the learner draws an action at random.
                        let safe = || shielded_actions(&learner.params, sim, &episode.readings);
                        let allowed = || prefer_exploring_action(exploring, safe());
                        let choice = learner.choose_among(
                            &matched,
                            mode == EpisodeMode::Learn,
                            allowed,
                            rng,
                        );
                        learner.shield_chosen(choice, safe, allowed, rng)
                    }
                };
                if let (true, Some(state)) = (mode.learns(), matched.state) {
                    learner.learn(&mut episode.memory, Some((state, &choice)));
                }
                episode.current_decision = matched.state.map(|state| (state, choice, 1));
                choice
            }
        };
        decision_continues = held.is_some();
        (Some(matched), Some(choice))
    };

    let velocity = choice.map_or(Velocity::default(), |c| c.velocity);
    let report = step_robot(sim, world, &mut episode.robot, velocity);
    let reward = task_reward(&learner.params.rewards, &report);
    let state = matched.and_then(|m| m.state);
    if let (true, Some(state), Some(choice)) = (mode.learns(), state, choice) {
        if decision_continues {
            // The same decision goes on: its reward is its steps' discounted sum.
            let step_discount = learner.params.sarsa.within_decision_discount();
            episode.memory.continue_decision(reward, step_discount);
        } else {
            let taught_by = (choice.reason == ChoiceReason::Commanded)
                .then_some(episode.command_teaching)
                .flatten();
            episode
                .memory
                .record_step(state, choice, reward, episode.step_idx, taught_by);
        }
        if choice.reason == ChoiceReason::Commanded {
            let commanded_reward = learner.params.rewards.commanded_step;
            let taught_by = episode.command_teaching;
            episode.memory.add_user_reward(commanded_reward, taught_by);
            episode.totals.user_reward += commanded_reward;
            episode.totals.total_reward += commanded_reward;
        }
    }
    if choice.is_some() {
        episode.totals.total_reward += reward;
    }
    episode.totals.path_length_m += report.travelled_m;
    episode.step_idx += 1;
    if let (true, Some(novelty)) = (mode.learns(), learner.params.novelty) {
        learner.visits.visit(&novelty, &episode.robot.pose);
    }

    let ended = if report.collided {
        Some(EpisodeEnd::Collided)
    } else if report.reached_goal {
        Some(EpisodeEnd::ReachedGoal)
    } else if episode.step_idx >= episode.params.max_steps {
        Some(EpisodeEnd::StepLimit)
    } else {
        None
    };
    episode.ended = ended;
    Some(StepRecord {
        step_idx: episode.step_idx - 1,
        pose_before,
        pose_after: episode.robot.pose,
        state,
        state_is_new: matched.is_some_and(|m| m.is_new),
        choice,
        report,
        task_reward: reward,
        ended,
    })
}

/// Completes the last step's update once the episode has ended: with Q(s', .) = 0
/// after the goal or a collision, and otherwise bootstrapped from the greedy
/// value of where the robot stands (the task did not end there, only the episode).
pub fn finish_episode<R: Rng>(
    sim: &SimParams,
    world: &World,
    learner: &mut Learner,
    episode: &mut Episode,
    rng: &mut R,
) {
    let Some(end) = episode.ended else {
        return;
    };
    if !episode.params.mode.learns() || !episode.memory.has_pending_step() {
        return;
    }
    if end.is_terminal() {
        learner.learn(&mut episode.memory, None);
        return;
    }
    sense(
        sim,
        world,
        &episode.robot.pose,
        &mut episode.readings,
        Some(&mut *rng),
    );
    let matched = learner.perceive(&episode.readings.laser_m, false);
    match matched.state {
        Some(state) => {
            let greedy = learner.choose(&matched, false, rng);
            learner.learn(&mut episode.memory, Some((state, &greedy)));
        }
        None => {
            learner.learn(&mut episode.memory, None);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::{LearnerParams, Qualifier};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Applies `event` as heard just after the last step, about that step.
    fn teach(
        learner: &mut Learner,
        episode: &mut Episode,
        event: &TeachingEvent,
    ) -> TeachingOutcome {
        let timing = FeedbackTiming::About {
            moment_s: episode.clock_s() - 0.5 * episode.control_step_s,
        };
        apply_teaching(learner, episode, event, timing)
    }

    fn corridor() -> World {
        // A corridor 2 m wide, closed at both ends; the goal 3 m ahead of the start.
        crate::sim::world::test_corridor(3.0, true)
    }

    /// The corridor, a fresh learner with `params`, a generator seeded with
    /// `seed`, and an episode of `mode` at the start.
    fn corridor_episode(
        mode: EpisodeMode,
        params: LearnerParams,
        seed: u64,
    ) -> (SimParams, World, Learner, ChaCha8Rng, Episode) {
        let sim = SimParams::default();
        let world = corridor();
        let learner = Learner::new(params, sim.laser.n_beams);
        let episode = start_episode(&sim, EpisodeParams::for_mode(mode), world.start);
        (
            sim,
            world,
            learner,
            ChaCha8Rng::seed_from_u64(seed),
            episode,
        )
    }

    #[test]
    fn a_trace_follows_the_standing_command_to_the_goal_and_learns() {
        let (sim, world, mut learner, mut rng, mut episode) =
            corridor_episode(EpisodeMode::Trace, LearnerParams::default(), 1);
        // Before the first command the robot waits.
        let idle =
            step_episode(&sim, &world, &mut learner, &mut episode, &mut rng).expect("running");
        assert_eq!(idle.choice, None);
        assert_eq!(idle.pose_after, world.start);
        teach(
            &mut learner,
            &mut episode,
            &TeachingEvent::Command {
                action: Action::Forward,
                qualifier: None,
            },
        );
        let mut steps = 0;
        while let Some(record) = step_episode(&sim, &world, &mut learner, &mut episode, &mut rng) {
            steps += 1;
            assert_eq!(record.choice.map(|c| c.first.0), Some(Action::Forward));
        }
        // 2.5 m to the goal's edge at 0.125 m per step: 20 steps.
        assert_eq!(steps, 20);
        assert_eq!(episode.ended, Some(EpisodeEnd::ReachedGoal));
        finish_episode(&sim, &world, &mut learner, &mut episode, &mut rng);
        // The +100 of the goal reached the forward Q-value of the last state.
        let best_forward = learner
            .q
            .rows()
            .iter()
            .map(|row| row[Action::Forward.index()])
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(best_forward > 10.0, "{best_forward}");
    }

    #[test]
    fn a_halted_trace_waits_in_place_until_the_next_command() {
        let (sim, world, mut learner, mut rng, mut episode) =
            corridor_episode(EpisodeMode::Trace, LearnerParams::default(), 3);
        let forward = TeachingEvent::Command {
            action: Action::Forward,
            qualifier: None,
        };
        teach(&mut learner, &mut episode, &forward);
        for _ in 0..3 {
            step_episode(&sim, &world, &mut learner, &mut episode, &mut rng).expect("running");
        }
        halt_robot(&mut episode);
        let pose = episode.robot.pose;
        let halted =
            step_episode(&sim, &world, &mut learner, &mut episode, &mut rng).expect("running");
        assert_eq!(halted.choice, None, "no command is carried out");
        assert_eq!(halted.pose_after, pose, "the robot stands still");
        assert_eq!(episode.ended, None, "halting does not end the trace");
        teach(&mut learner, &mut episode, &forward);
        let moving =
            step_episode(&sim, &world, &mut learner, &mut episode, &mut rng).expect("running");
        assert_eq!(moving.choice.map(|c| c.first.0), Some(Action::Forward));
        assert!(moving.pose_after.x_m > pose.x_m);
    }

    #[test]
    fn a_qualifier_adds_to_the_last_step_and_stop_ends_the_episode() {
        let (sim, world, mut learner, mut rng, mut episode) =
            corridor_episode(EpisodeMode::Learn, LearnerParams::default(), 2);
        // Nothing to reward before the first step.
        let early = teach(
            &mut learner,
            &mut episode,
            &TeachingEvent::Qualify {
                qualifier: Qualifier::Good,
                reward: 10.0,
            },
        );
        assert_eq!(early.reward_applied, 0.0);
        step_episode(&sim, &world, &mut learner, &mut episode, &mut rng).expect("running");
        let outcome = teach(
            &mut learner,
            &mut episode,
            &TeachingEvent::Command {
                action: Action::Left,
                qualifier: Some(Qualifier::Bad),
            },
        );
        assert_eq!(outcome.reward_applied, -10.0);
        assert_eq!(outcome.action_applied, Some(Action::Left));
        let record =
            step_episode(&sim, &world, &mut learner, &mut episode, &mut rng).expect("running");
        assert_eq!(
            record.choice.map(|c| (c.first.0, c.reason)),
            Some((Action::Left, crate::learn::ChoiceReason::Commanded))
        );
        assert!(teach(&mut learner, &mut episode, &TeachingEvent::Stop).ended_episode);
        assert_eq!(episode.ended, Some(EpisodeEnd::TeacherStopped));
        assert!(step_episode(&sim, &world, &mut learner, &mut episode, &mut rng).is_none());
        assert_eq!(episode.totals.feedback_events, 3);
    }

    #[test]
    fn evaluation_creates_no_states() {
        let sim = SimParams::default();
        let world = corridor();
        let mut learner = Learner::new(LearnerParams::default(), sim.laser.n_beams);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut episode = start_episode(
            &sim,
            EpisodeParams {
                max_steps: 30,
                ..EpisodeParams::for_mode(EpisodeMode::Evaluate)
            },
            world.start,
        );
        while step_episode(&sim, &world, &mut learner, &mut episode, &mut rng).is_some() {}
        assert!(learner.states.is_empty());
        assert!(episode.ended.is_some());
    }

    #[test]
    fn a_decision_that_finds_a_new_state_earns_the_novelty_bonus() {
        let mut params = LearnerParams::default();
        params.rewards.new_state_bonus = 7.0;
        let (sim, world, mut learner, mut rng, mut episode) =
            corridor_episode(EpisodeMode::Learn, params, 4);
        let first =
            step_episode(&sim, &world, &mut learner, &mut episode, &mut rng).expect("running");
        // The very first state is new, but no decision led to it: no bonus.
        assert!(first.state_is_new);
        assert_eq!(episode.totals.total_reward, first.task_reward);
        // Carry the robot to face the corridor's end wall up close: a scan unlike the first.
        episode.robot.pose = Pose::new(4.0, 0.0, 0.0);
        let second =
            step_episode(&sim, &world, &mut learner, &mut episode, &mut rng).expect("running");
        assert!(second.state_is_new);
        let expected = first.task_reward + 7.0 + second.task_reward;
        assert!(
            (episode.totals.total_reward - expected).abs() < 1e-9,
            "{}",
            episode.totals.total_reward
        );
    }

    #[test]
    fn novelty_counts_where_the_learning_robot_has_been_and_only_when_asked() {
        let novelty = LearnerParams {
            novelty: Some(crate::learn::novelty::NoveltyParams::default()),
            ..LearnerParams::default()
        };
        for (params, counts) in [(novelty, true), (LearnerParams::default(), false)] {
            let (sim, world, mut learner, mut rng, mut episode) =
                corridor_episode(EpisodeMode::Learn, params, 5);
            let mut steps = 0;
            while steps < 40
                && step_episode(&sim, &world, &mut learner, &mut episode, &mut rng).is_some()
            {
                steps += 1;
            }
            let start = world.start;
            let start_visits = learner.visits.count_at(
                &crate::learn::novelty::NoveltyParams::default(),
                start.x_m,
                start.y_m,
            );
            if counts {
                assert!(learner.visits.visited_cells() >= 1);
                assert!(
                    start_visits >= 1,
                    "{steps} steps, none counted at the start"
                );
            } else {
                assert_eq!(learner.visits.visited_cells(), 0);
            }
        }
    }
}
