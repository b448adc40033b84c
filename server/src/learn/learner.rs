//! The learner step by step: perceive a scan as a state, choose an action
//! (random in a new state, otherwise Eq. 5's blend), and learn from the reward
//! with the modified SARSA(lambda).

use std::collections::VecDeque;

use rand::Rng;

use super::action::{Action, ActionVelocities, N_ACTIONS};
#[cfg(test)]
use super::blend::OppositeRule;
use super::blend::{blend_velocity, decide_blend, BlendDecision, BlendParams};
use super::credit::{credit_shares, CreditRule, FeedbackTiming};
use super::novelty::{NoveltyParams, VisitMap};
use super::reward::RewardParams;
use super::sarsa::{
    sarsa_lambda_update, trace_increment, DecisionOutcome, EligibilityTraces, QTable, SarsaParams,
};
use super::shield::ShieldParams;
use super::states::{StateId, StateMatch, StateRepresentation, StateStore};
use crate::sim::Velocity;

/// Whether actions are blended (the paper's method) or single discrete actions
/// (its Experiment 1, for Figure 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionMode {
    /// Blend the two best actions by Eq. 5.
    Continuous,
    /// Take the best action alone.
    Discrete,
}

/// How a laser scan is transformed before it is matched to states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScanTransform {
    /// The readings as they are, as the paper uses them.
    Raw,
    /// The logarithm of each reading: near walls, which matter for steering,
    /// weigh as much as the far ones that dominate raw ranges.
    Log,
    /// The inverse of each reading (nearness).
    Inverse,
}

impl ScanTransform {
    /// Applies the transform, reading by reading.
    pub fn apply(self, readings: &[f32], out: &mut Vec<f32>) {
        out.clear();
        match self {
            ScanTransform::Raw => out.extend_from_slice(readings),
            ScanTransform::Log => out.extend(readings.iter().map(|&r| r.max(0.05).ln())),
            ScanTransform::Inverse => out.extend(readings.iter().map(|&r| 1.0 / r.max(0.05))),
        }
    }
}

/// Every tunable of the learner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LearnerParams {
    /// State representation and its similarity threshold.
    pub representation: StateRepresentation,
    /// alpha, gamma, lambda.
    pub sarsa: SarsaParams,
    /// Eq. 5's reading and the "all similar" tolerance.
    pub blend: BlendParams,
    /// Blended or discrete actions.
    pub action_mode: ActionMode,
    /// Probability of a random action in a known state while learning (epsilon).
    pub exploration_rate: f64,
    /// The velocity of each discrete action.
    pub velocities: ActionVelocities,
    /// The task's rewards.
    pub rewards: RewardParams,
    /// A new state starts with the Q-values of the state it was most similar
    /// to, instead of zeros: what the robot learned in the most alike place is
    /// its best guess for a new one. (The paper starts states at zero.)
    pub inherit_q_from_nearest: bool,
    /// The Q-value every action of a new state starts with (the paper's 0).
    /// Well above what the robot can expect (optimism), each action it has
    /// tried falls below the untried ones, so it tries them all in turn
    /// (systematic exploration); measured, it does not help learning alone
    /// (docs/learning.md, "Learning alone"), so the paper's 0 stays.
    pub initial_q: f64,
    /// The transform applied to each scan before matching.
    pub scan_transform: ScanTransform,
    /// Random actions drawn only among those the sensors show to be safe
    /// (the default; `None` is the paper's uniform draw). See [`super::shield`].
    pub shield: Option<ShieldParams>,
    /// Random actions prefer the direction the robot's odometry has visited
    /// least (`None`, the default: no preference). See [`super::novelty`].
    pub novelty: Option<NoveltyParams>,
    /// Which decisions a teacher's reward is credited to: over the recent
    /// ones by the teacher's delay (the default, after TAMER), or the one
    /// running when it arrives (the paper's Eq. 10). See [`super::credit`].
    pub credit: CreditRule,
}

impl Default for LearnerParams {
    fn default() -> Self {
        LearnerParams {
            representation: StateRepresentation::default(),
            sarsa: SarsaParams::default(),
            blend: BlendParams::default(),
            action_mode: ActionMode::Continuous,
            exploration_rate: 0.05,
            velocities: ActionVelocities::default(),
            rewards: RewardParams::default(),
            inherit_q_from_nearest: false,
            initial_q: 0.0,
            scan_transform: ScanTransform::Raw,
            shield: Some(ShieldParams::default()),
            novelty: None,
            credit: CreditRule::default(),
        }
    }
}

/// Why an action was chosen; shown to the teacher and logged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChoiceReason {
    /// The state was just created: a random action, as the paper says.
    NewState,
    /// Evaluation met a scan like no stored state: a random action.
    UnknownState,
    /// Exploration (epsilon).
    Explore,
    /// The blend of the two best actions (Eq. 5).
    Blend,
    /// The two best were opposite; one of them at random.
    OppositePickOne,
    /// All Q-values alike; any action at random.
    AllSimilar,
    /// Discrete mode: the best action.
    Greedy,
    /// The teacher commanded it.
    Commanded,
    /// The shield replaced an unsafe chosen action by a safe random one.
    Shielded,
}

impl ChoiceReason {
    /// Whether the action was drawn at random rather than chosen from Q-values
    /// or commanded.
    pub fn is_random(self) -> bool {
        matches!(
            self,
            ChoiceReason::NewState
                | ChoiceReason::UnknownState
                | ChoiceReason::Explore
                | ChoiceReason::AllSimilar
                | ChoiceReason::Shielded
        )
    }
}

/// The action taken in one step: one or two weighted components and their velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionChoice {
    /// The main component and its weight.
    pub first: (Action, f64),
    /// The second component of a blend, if any.
    pub second: Option<(Action, f64)>,
    /// The velocity sent to the robot.
    pub velocity: Velocity,
    /// Why this action.
    pub reason: ChoiceReason,
}

impl ActionChoice {
    /// A single discrete action with weight 1.
    pub fn single(
        velocities: &ActionVelocities,
        action: Action,
        reason: ChoiceReason,
    ) -> ActionChoice {
        ActionChoice {
            first: (action, 1.0),
            second: None,
            velocity: velocities.of(action),
            reason,
        }
    }

    /// The component actions (one or two).
    pub fn components(&self) -> impl Iterator<Item = Action> + '_ {
        self.weighted_components().map(|(action, _)| action)
    }

    /// The component actions with their weights in the blend.
    pub fn weighted_components(&self) -> impl Iterator<Item = (Action, f64)> + '_ {
        std::iter::once(self.first).chain(self.second)
    }

    /// Q(s, a) of this action in a row: the weighted sum of its components'
    /// Q-values, so a blend is valued as the mix it is.
    pub fn q_value(&self, q_row: &[f64; N_ACTIONS]) -> f64 {
        let mut value = self.first.1 * q_row[self.first.0.index()];
        if let Some((action, weight)) = self.second {
            value += weight * q_row[action.index()];
        }
        value
    }
}

/// What one episode remembers between steps: the eligibility traces, the
/// decision whose reward is still being collected, the decisions a late word
/// may still be about, and what each recent teaching event changed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeMemory {
    /// e(s, a).
    pub traces: EligibilityTraces,
    pending: Option<PendingStep>,
    /// The decisions already updated, oldest first, as long as a late word
    /// may be about them.
    recent: VecDeque<DecisionRecord>,
    /// What the last teaching events changed, oldest first, for "forget that".
    teachings: Vec<TeachingRecord>,
    next_teaching_id: u64,
}

/// How many teaching events "forget that" can walk back, one at a time.
/// Eight: more than a person remembers saying.
const TEACHINGS_KEPT: usize = 8;

/// How many updated decisions are kept for late words. Decisions last 0.25
/// to 2 s, so sixteen cover at least 4 s, past the longest delay credited.
const DECISIONS_KEPT: usize = 16;

/// A decision that was taken and is waiting for its update: it may go on for
/// more control steps, and its reward may still grow as the teacher's
/// qualifiers arrive (Eq. 10).
#[derive(Clone, Debug, PartialEq)]
struct PendingStep {
    state: StateId,
    choice: ActionChoice,
    reward: f64,
    /// Control steps the decision has lasted so far (k of gamma^k).
    control_steps: u32,
    /// The control step of the episode it began on.
    start_step: u32,
    /// The command that made it, if the teacher commanded it.
    taught_by: Option<u64>,
    /// The user rewards teaching events added to it: (event, amount).
    user_rewards: Vec<(u64, f64)>,
}

/// A decision kept after its update, for the late words about it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct DecisionRecord {
    state: StateId,
    choice: ActionChoice,
    start_step: u32,
    control_steps: u32,
    taught_by: Option<u64>,
}

/// What one teaching event changed, so that "forget that" can undo it.
#[derive(Clone, Debug, PartialEq)]
struct TeachingRecord {
    id: u64,
    /// Every change it made to Q: (state, action, amount added).
    q_changes: Vec<(StateId, Action, f64)>,
    /// Whether it was a command (its decisions are undone with it).
    is_command: bool,
    /// The user reward it gave, for the episode's totals.
    user_reward: f64,
}

/// What "forget that" undid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Forgotten {
    /// Whether the event forgotten was a command.
    pub was_command: bool,
    /// The user reward it had given, now withdrawn.
    pub user_reward: f64,
}

impl EpisodeMemory {
    /// A fresh episode: no traces, nothing pending.
    pub fn new() -> EpisodeMemory {
        EpisodeMemory::default()
    }

    /// Records the decision just taken at control step `step_idx` in `state`
    /// with `choice` and its task reward; `taught_by` is the command that
    /// made it (from [`EpisodeMemory::begin_teaching`]), if any.
    pub fn record_step(
        &mut self,
        state: StateId,
        choice: ActionChoice,
        task_reward: f64,
        step_idx: u32,
        taught_by: Option<u64>,
    ) {
        self.pending = Some(PendingStep {
            state,
            choice,
            reward: task_reward,
            control_steps: 1,
            start_step: step_idx,
            taught_by,
            user_rewards: Vec::new(),
        });
    }

    /// Starts the record of a teaching event (a qualifier or a command) and
    /// returns its id; the rewards and Q changes it causes are filed under it.
    pub fn begin_teaching(&mut self, is_command: bool) -> u64 {
        let id = self.next_teaching_id;
        self.next_teaching_id += 1;
        if self.teachings.len() == TEACHINGS_KEPT {
            self.teachings.remove(0);
        }
        self.teachings.push(TeachingRecord {
            id,
            q_changes: Vec::new(),
            is_command,
            user_reward: 0.0,
        });
        id
    }

    fn teaching_mut(&mut self, id: u64) -> Option<&mut TeachingRecord> {
        self.teachings.iter_mut().find(|record| record.id == id)
    }

    /// Adds a user reward R_U to the last step taken (Eq. 10), filed under
    /// the teaching event `teaching`; returns false if no step is waiting for
    /// its update.
    pub fn add_user_reward(&mut self, user_reward: f64, teaching: Option<u64>) -> bool {
        let Some(step) = self.pending.as_mut() else {
            return false;
        };
        step.reward = super::reward::total_reward_eq10(step.reward, user_reward);
        if let Some(id) = teaching {
            step.user_rewards.push((id, user_reward));
            if let Some(record) = self.teaching_mut(id) {
                record.user_reward += user_reward;
            }
        }
        true
    }

    /// One more control step of the decision still being carried out: its
    /// task reward joins the decision's, discounted by `step_discount`^j for
    /// the j steps already gone (the decision's return from its start; see
    /// `SarsaParams::within_decision_discount`). Returns false if no decision
    /// is pending.
    pub fn continue_decision(&mut self, task_reward: f64, step_discount: f64) -> bool {
        match self.pending.as_mut() {
            Some(step) => {
                step.reward += step_discount.powi(step.control_steps as i32) * task_reward;
                step.control_steps += 1;
                true
            }
            None => false,
        }
    }

    /// Adds a task reward to the pending decision without lengthening it
    /// (the bonus for finding a new state, earned by the decision that led there).
    pub fn add_task_reward(&mut self, task_reward: f64) -> bool {
        match self.pending.as_mut() {
            Some(step) => {
                step.reward += task_reward;
                true
            }
            None => false,
        }
    }

    /// Whether a step is waiting for its update.
    pub fn has_pending_step(&self) -> bool {
        self.pending.is_some()
    }

    /// Whether a teaching event is left for "forget that" to undo.
    pub fn has_teaching_to_forget(&self) -> bool {
        !self.teachings.is_empty()
    }
}

/// What a learner knows: its parameters, its states and their Q-values. This
/// is what a session keeps from episode to episode and stores.
#[derive(Clone, Debug, PartialEq)]
pub struct Learner {
    /// Tunables.
    pub params: LearnerParams,
    /// The states created so far.
    pub states: StateStore,
    /// Q(s, a) of every state.
    pub q: QTable,
    /// Where the robot has been, for novelty-directed random actions. Not
    /// stored with a session: a restarted session counts afresh.
    pub visits: VisitMap,
    transformed: Vec<f32>,
}

/// The paper's coin between two opposite best actions, `a` or `b`; a safe
/// one is taken over an unsafe one (see [`super::shield`]).
fn pick_one_of_opposites<R: Rng>(
    a: Action,
    b: Action,
    safe: [bool; N_ACTIONS],
    rng: &mut R,
) -> Action {
    let coin = rng.random::<bool>();
    match (safe[a.index()], safe[b.index()]) {
        (true, false) => a,
        (false, true) => b,
        _ if coin => a,
        _ => b,
    }
}

/// An action drawn uniformly among the `allowed` ones, or among all four if
/// none is allowed.
fn random_action_among<R: Rng>(allowed: [bool; N_ACTIONS], rng: &mut R) -> Action {
    let n_allowed = allowed.iter().filter(|&&ok| ok).count();
    if n_allowed == 0 {
        return Action::ALL[rng.random_range(0..N_ACTIONS)];
    }
    let pick = rng.random_range(0..n_allowed);
    Action::ALL
        .into_iter()
        .filter(|action| allowed[action.index()])
        .nth(pick)
        .unwrap_or(Action::Forward)
}

impl Learner {
    /// A learner with no states, for scans of `n_beams` readings.
    pub fn new(params: LearnerParams, n_beams: usize) -> Learner {
        Learner {
            params,
            states: StateStore::new(params.representation, n_beams),
            q: QTable::new(),
            visits: VisitMap::default(),
            transformed: Vec::with_capacity(n_beams),
        }
    }

    /// Matches a scan to a state; with `grow`, unknown scans become new states.
    pub fn perceive(&mut self, readings: &[f32], grow: bool) -> StateMatch {
        self.params
            .scan_transform
            .apply(readings, &mut self.transformed);
        let matched = if grow {
            self.states.match_or_insert(&self.transformed)
        } else {
            self.states.lookup(&self.transformed)
        };
        if let Some(state) = matched.state {
            self.q.ensure_state(state);
            if matched.is_new {
                let row = match (self.params.inherit_q_from_nearest, matched.nearest) {
                    (true, Some(nearest)) => self.q.row(nearest),
                    _ => [self.params.initial_q; N_ACTIONS],
                };
                for action in Action::ALL {
                    self.q.set(state, action, row[action.index()]);
                }
            }
        }
        matched
    }

    /// The Q-values the policy acts on in `state`: its row of the Q-table.
    pub fn q_row(&self, state: StateId) -> [f64; N_ACTIONS] {
        self.q.row(state)
    }

    /// Chooses an action in `matched` following Section 4.2. `explore` enables
    /// the epsilon exploration (learning); evaluation passes false.
    pub fn choose<R: Rng>(&self, matched: &StateMatch, explore: bool, rng: &mut R) -> ActionChoice {
        self.choose_among(matched, explore, || [true; N_ACTIONS], rng)
    }

    /// [`Learner::choose`], with the actions drawn at random limited to those
    /// `safe` allows (indexed by `Action::index`; see [`super::shield`]),
    /// asked only when an action is drawn at random. When none is allowed
    /// every action may be drawn. A chosen blend is not changed.
    pub fn choose_among<R: Rng>(
        &self,
        matched: &StateMatch,
        explore: bool,
        safe: impl FnOnce() -> [bool; N_ACTIONS],
        rng: &mut R,
    ) -> ActionChoice {
        let velocities = &self.params.velocities;
        let Some(state) = matched.state else {
            return ActionChoice::single(
                velocities,
                random_action_among(safe(), rng),
                ChoiceReason::UnknownState,
            );
        };
        // The paper acts at random in a new state. A state that inherited the
        // Q-values of its nearest neighbour has something better to go on.
        let has_inherited = self.params.inherit_q_from_nearest && matched.nearest.is_some();
        if matched.is_new && !has_inherited {
            return ActionChoice::single(
                velocities,
                random_action_among(safe(), rng),
                ChoiceReason::NewState,
            );
        }
        if explore && rng.random::<f64>() < self.params.exploration_rate {
            return ActionChoice::single(
                velocities,
                random_action_among(safe(), rng),
                ChoiceReason::Explore,
            );
        }
        let row = self.q_row(state);
        match (
            decide_blend(&self.params.blend, &row),
            self.params.action_mode,
        ) {
            (BlendDecision::AllSimilarPickAny, _) => ActionChoice::single(
                velocities,
                random_action_among(safe(), rng),
                ChoiceReason::AllSimilar,
            ),
            (BlendDecision::OppositePickOne(a, b), _)
            | (BlendDecision::OppositeBlendNext { pair: (a, b), .. }, ActionMode::Discrete) => {
                let pick = pick_one_of_opposites(a, b, safe(), rng);
                ActionChoice::single(velocities, pick, ChoiceReason::OppositePickOne)
            }
            (BlendDecision::Blend { best, .. }, ActionMode::Discrete) => {
                ActionChoice::single(velocities, best.0, ChoiceReason::Greedy)
            }
            (
                BlendDecision::Blend { best, second }
                | BlendDecision::OppositeBlendNext { best, second, .. },
                ActionMode::Continuous,
            ) => ActionChoice {
                first: best,
                second: Some(second),
                velocity: blend_velocity(velocities, best, second),
                reason: ChoiceReason::Blend,
            },
        }
    }

    /// `choice`, or a random one among `allowed` when the shield covers
    /// chosen actions (`ShieldParams::chosen_actions`) and the choice's main
    /// component is not safe (`safe` gives the safe actions, and `allowed`
    /// narrows them, for instance to the exploring action). A random choice
    /// was already drawn among the allowed ones, and a commanded one is the
    /// teacher's to make.
    pub fn shield_chosen<R: Rng>(
        &self,
        choice: ActionChoice,
        safe: impl Fn() -> [bool; N_ACTIONS],
        allowed: impl FnOnce() -> [bool; N_ACTIONS],
        rng: &mut R,
    ) -> ActionChoice {
        let covers_chosen = self
            .params
            .shield
            .is_some_and(|shield| shield.chosen_actions);
        if !covers_chosen || choice.reason.is_random() || choice.reason == ChoiceReason::Commanded {
            return choice;
        }
        let safe = safe();
        if safe[choice.first.0.index()] || !safe.contains(&true) {
            return choice;
        }
        let allowed = allowed();
        let allowed = if allowed.contains(&true) {
            allowed
        } else {
            safe
        };
        let action = random_action_among(allowed, rng);
        ActionChoice::single(&self.params.velocities, action, ChoiceReason::Shielded)
    }

    /// The choice for a commanded action: the teacher's word overrides the policy.
    pub fn commanded(&self, action: Action) -> ActionChoice {
        ActionChoice::single(&self.params.velocities, action, ChoiceReason::Commanded)
    }

    /// Completes the pending step's update with the modified SARSA(lambda).
    /// `next` is the state and action of the step about to be taken, or `None`
    /// when the pending step ended the episode (then Q(s', a') = 0). Returns
    /// delta, or `None` if nothing was pending.
    pub fn learn(
        &mut self,
        memory: &mut EpisodeMemory,
        next: Option<(StateId, &ActionChoice)>,
    ) -> Option<f64> {
        let pending = memory.pending.take()?;
        let q_next = next.map_or(0.0, |(state, choice)| choice.q_value(&self.q_row(state)));
        let q_current = pending.choice.q_value(&self.q_row(pending.state));
        if self.params.sarsa.cut_traces_after_random_actions && pending.choice.reason.is_random() {
            memory.traces.clear();
        }
        let mut components = [(Action::Forward, 0.0); 2];
        let mut n_components = 0;
        for component in pending.choice.weighted_components() {
            components[n_components] = component;
            n_components += 1;
        }
        let decision = DecisionOutcome {
            state: pending.state,
            components: &components[..n_components],
            control_steps: self.params.sarsa.discounted_steps(pending.control_steps),
            reward: pending.reward,
        };
        let delta = sarsa_lambda_update(
            &self.params.sarsa,
            &mut self.q,
            &mut memory.traces,
            decision,
            q_current,
            q_next,
        );
        // Eq. 6 is linear in the reward: a user reward r of this decision
        // moved every traced pair by alpha r e(s, a). Each teaching event
        // files its own part, and a command the rest of the update.
        let alpha = self.params.sarsa.alpha;
        let mut filed_reward = 0.0;
        for &(id, reward) in &pending.user_rewards {
            let Some(record) = memory.teachings.iter_mut().find(|r| r.id == id) else {
                continue;
            };
            if pending.taught_by == Some(id) {
                continue;
            }
            filed_reward += reward;
            for &(state, action, e) in memory.traces.entries() {
                record.q_changes.push((state, action, alpha * reward * e));
            }
        }
        if let Some(record) = pending
            .taught_by
            .and_then(|id| memory.teachings.iter_mut().find(|r| r.id == id))
        {
            for &(state, action, e) in memory.traces.entries() {
                record
                    .q_changes
                    .push((state, action, alpha * (delta - filed_reward) * e));
            }
        }
        if memory.recent.len() == DECISIONS_KEPT {
            memory.recent.pop_front();
        }
        memory.recent.push_back(DecisionRecord {
            state: pending.state,
            choice: pending.choice,
            start_step: pending.start_step,
            control_steps: pending.control_steps,
            taught_by: pending.taught_by,
        });
        Some(delta)
    }

    /// Credits a user reward R_U (Eq. 10) given by teaching event `teaching`
    /// to the decisions it is about, as the learner's [`CreditRule`] says:
    /// the share of the decision still pending joins its reward, and a
    /// decision already updated gets its share straight into Q, alpha times
    /// the share for each of its components (by their trace increment, as
    /// Eq. 8 would have raised them). `now_step` is the control step the
    /// episode is at and `control_step_s` its length. Returns the reward
    /// credited: 0 when no decision has been taken yet.
    pub fn credit_user_reward(
        &mut self,
        memory: &mut EpisodeMemory,
        user_reward: f64,
        teaching: u64,
        timing: FeedbackTiming,
        now_step: u32,
        control_step_s: f64,
    ) -> f64 {
        let seconds = |step: u32| f64::from(step) * control_step_s;
        let mut intervals: Vec<(f64, f64)> = memory
            .recent
            .iter()
            .map(|d| {
                (
                    seconds(d.start_step),
                    seconds(d.start_step + d.control_steps),
                )
            })
            .collect();
        if let Some(pending) = &memory.pending {
            intervals.push((
                seconds(pending.start_step),
                seconds(now_step.max(pending.start_step + 1)),
            ));
        }
        if intervals.is_empty() {
            return 0.0;
        }
        let shares = credit_shares(&self.params.credit, timing, &intervals);
        let alpha = self.params.sarsa.alpha;
        let sarsa = self.params.sarsa;
        let mut changes = Vec::new();
        for (decision, &share) in memory.recent.iter().zip(&shares) {
            if share <= 0.0 {
                continue;
            }
            for (action, weight) in decision.choice.weighted_components() {
                let amount = alpha * share * user_reward * trace_increment(&sarsa, weight);
                let value = self.q.get(decision.state, action) + amount;
                self.q.set(decision.state, action, value);
                changes.push((decision.state, action, amount));
            }
        }
        let pending_share = if memory.pending.is_some() {
            shares.last().copied().unwrap_or(0.0)
        } else {
            0.0
        };
        if let Some(record) = memory.teaching_mut(teaching) {
            record.q_changes.extend(changes);
            record.user_reward += user_reward * (1.0 - pending_share);
        }
        if pending_share > 0.0 {
            memory.add_user_reward(pending_share * user_reward, Some(teaching));
        }
        user_reward
    }

    /// "Forget that": undoes the last teaching event of the episode still
    /// kept (see [`TEACHINGS_KEPT`]; saying it again walks further back).
    ///
    /// The rule: every change the event made to Q is subtracted (its rewards
    /// credited straight into Q and its share of the updates that carried
    /// them, alpha r e(s, a)), and its reward still waiting in the pending
    /// decision is withdrawn. A command takes with it the decisions it made:
    /// their updates are subtracted whole, their traces dropped, and its
    /// decision still pending is dropped without an update. Later updates
    /// that bootstrapped on the values it changed are not replayed: a
    /// "forget" said at once undoes the mistake exactly, one said seconds
    /// later nearly. Returns `None` when there is nothing left to forget.
    pub fn forget_last_teaching(&mut self, memory: &mut EpisodeMemory) -> Option<Forgotten> {
        let record = memory.teachings.pop()?;
        for &(state, action, amount) in record.q_changes.iter().rev() {
            let value = self.q.get(state, action) - amount;
            self.q.set(state, action, value);
        }
        if let Some(pending) = memory.pending.as_mut() {
            let own: f64 = pending
                .user_rewards
                .iter()
                .filter(|(id, _)| *id == record.id)
                .map(|(_, reward)| reward)
                .sum();
            pending.reward -= own;
            pending.user_rewards.retain(|(id, _)| *id != record.id);
        }
        if record.is_command {
            if memory
                .pending
                .as_ref()
                .is_some_and(|pending| pending.taught_by == Some(record.id))
            {
                memory.pending = None;
            }
            for decision in memory
                .recent
                .iter()
                .filter(|d| d.taught_by == Some(record.id))
            {
                for action in decision.choice.components() {
                    memory.traces.remove(decision.state, action);
                }
            }
            memory.recent.retain(|d| d.taught_by != Some(record.id));
        }
        Some(Forgotten {
            was_command: record.is_command,
            user_reward: record.user_reward,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn scan(values: &[f32]) -> Vec<f32> {
        values.to_vec()
    }

    /// The state a scan of `values` is perceived as, growing the store.
    fn state_of(learner: &mut Learner, values: &[f32]) -> StateId {
        learner
            .perceive(&scan(values), true)
            .state
            .expect("a growing store always names a state")
    }

    #[test]
    fn new_state_gets_a_random_single_action() {
        let mut learner = Learner::new(LearnerParams::default(), 4);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let matched = learner.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
        assert!(matched.is_new);
        let choice = learner.choose(&matched, true, &mut rng);
        assert_eq!(choice.reason, ChoiceReason::NewState);
        assert!(choice.second.is_none());
    }

    #[test]
    fn a_new_state_starts_at_initial_q_unless_it_inherits_from_its_nearest() {
        let params = LearnerParams {
            initial_q: 30.0,
            ..LearnerParams::default()
        };
        let mut learner = Learner::new(params, 4);
        let first = learner.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
        assert_eq!(learner.q.row(first.state.unwrap()), [30.0; N_ACTIONS]);
        learner.q.set(0, Action::Left, -7.0);
        // Seen again, the state keeps what it learned.
        learner.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
        assert_eq!(learner.q.get(0, Action::Left), -7.0);

        let mut inheriting = Learner::new(
            LearnerParams {
                inherit_q_from_nearest: true,
                ..params
            },
            4,
        );
        inheriting.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
        inheriting.q.set(0, Action::Left, -7.0);
        // Anti-correlated: a new state, whose nearest is state 0.
        let second = inheriting.perceive(&scan(&[4.0, 3.0, 2.0, 1.0]), true);
        assert!(second.is_new && second.nearest == Some(0), "{second:?}");
        assert_eq!(
            inheriting.q.row(second.state.unwrap()),
            [30.0, 30.0, -7.0, 30.0]
        );
    }

    #[test]
    fn random_actions_are_drawn_among_the_safe_ones_and_blends_are_kept() {
        let mut learner = Learner::new(LearnerParams::default(), 4);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let only_turns = [false, false, true, true];
        // A new state acts at random: never forward or backward here.
        for _ in 0..50 {
            let mut fresh = Learner::new(LearnerParams::default(), 4);
            let matched = fresh.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
            let choice = fresh.choose_among(&matched, true, || only_turns, &mut rng);
            assert_eq!(choice.reason, ChoiceReason::NewState);
            assert!(matches!(choice.first.0, Action::Left | Action::Right));
        }
        // Two opposite best actions, one of them unsafe: the safe one.
        let matched = learner.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
        let matched = StateMatch {
            is_new: false,
            ..matched
        };
        learner.q.set(0, Action::Forward, 10.0);
        learner.q.set(0, Action::Backward, 9.0);
        let mut no_exploring = learner.clone();
        no_exploring.params.exploration_rate = 0.0;
        // The paper's coin (a blend would mix forward with a turn instead).
        no_exploring.params.blend.opposite = OppositeRule::Coin;
        for _ in 0..20 {
            let choice =
                no_exploring.choose_among(&matched, true, || [false, true, true, true], &mut rng);
            assert_eq!(choice.reason, ChoiceReason::OppositePickOne);
            assert_eq!(choice.first.0, Action::Backward);
        }
        // A blend is the policy's own choice: the shield does not touch it.
        no_exploring.q.set(0, Action::Backward, -5.0);
        no_exploring.q.set(0, Action::Left, 8.0);
        let choice = no_exploring.choose_among(&matched, true, || only_turns, &mut rng);
        assert_eq!(choice.reason, ChoiceReason::Blend);
        assert_eq!(choice.first.0, Action::Forward);
        // Nothing safe: any action may be drawn, as without a shield.
        let mut drawn = std::collections::BTreeSet::new();
        for _ in 0..200 {
            let mut fresh = Learner::new(LearnerParams::default(), 4);
            let matched = fresh.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
            drawn.insert(
                fresh
                    .choose_among(&matched, true, || [false; N_ACTIONS], &mut rng)
                    .first
                    .0
                    .index(),
            );
        }
        assert_eq!(drawn.len(), N_ACTIONS);
    }

    #[test]
    fn a_shield_over_chosen_actions_replaces_an_unsafe_blend_and_nothing_else() {
        let mut learner = Learner::new(LearnerParams::default(), 4);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let matched = learner.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
        let matched = StateMatch {
            is_new: false,
            ..matched
        };
        learner.params.exploration_rate = 0.0;
        learner.q.set(0, Action::Forward, 10.0);
        learner.q.set(0, Action::Left, 8.0);
        let only_turns = || [false, false, true, true];
        let blend = learner.choose_among(&matched, true, only_turns, &mut rng);
        assert_eq!(blend.reason, ChoiceReason::Blend);
        // The default shield leaves a chosen blend alone.
        let kept = learner.shield_chosen(blend, only_turns, only_turns, &mut rng);
        assert_eq!(kept, blend);
        // Covering chosen actions, it replaces the blend: forward is unsafe,
        // and the draw keeps to what is allowed (only left here).
        learner.params.shield = Some(ShieldParams {
            chosen_actions: true,
            ..ShieldParams::default()
        });
        for _ in 0..20 {
            let replaced =
                learner.shield_chosen(blend, only_turns, || [false, false, true, false], &mut rng);
            assert_eq!(replaced.reason, ChoiceReason::Shielded);
            assert_eq!(replaced.first.0, Action::Left);
            assert!(replaced.second.is_none());
        }
        // A safe main component, a command, or nothing safe at all: unchanged.
        let safe_forward = || [true, false, false, false];
        assert_eq!(
            learner.shield_chosen(blend, safe_forward, safe_forward, &mut rng),
            blend
        );
        let commanded = learner.commanded(Action::Forward);
        assert_eq!(
            learner.shield_chosen(commanded, only_turns, only_turns, &mut rng),
            commanded
        );
        let nothing = || [false; N_ACTIONS];
        assert_eq!(
            learner.shield_chosen(blend, nothing, nothing, &mut rng),
            blend
        );
    }

    #[test]
    fn known_state_blends_its_two_best_actions() {
        let params = LearnerParams {
            exploration_rate: 0.0,
            ..LearnerParams::default()
        };
        let mut learner = Learner::new(params, 4);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        learner.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
        learner.q.set(0, Action::Forward, 4.0);
        learner.q.set(0, Action::Backward, -2.0);
        learner.q.set(0, Action::Left, -1.0);
        learner.q.set(0, Action::Right, 10.0);
        let matched = learner.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
        let choice = learner.choose(&matched, true, &mut rng);
        assert_eq!(choice.reason, ChoiceReason::Blend);
        assert_eq!(choice.first.0, Action::Right);
        assert_eq!(choice.second.map(|(a, _)| a), Some(Action::Forward));
        // Q of the blend: 2/3 * 10 + 1/3 * 4 = 8.
        assert!((choice.q_value(&learner.q.row(0)) - 8.0).abs() < 1e-9);

        let discrete = Learner {
            params: LearnerParams {
                action_mode: ActionMode::Discrete,
                ..learner.params
            },
            ..learner.clone()
        };
        let choice = discrete.choose(&matched, true, &mut rng);
        assert_eq!(
            (choice.first.0, choice.reason),
            (Action::Right, ChoiceReason::Greedy)
        );
    }

    #[test]
    fn opposite_best_actions_blend_past_the_opposite_and_discrete_actions_toss_a_coin() {
        // Forward 10, backward 9, left 2, right 0: forward and backward are
        // the two best. Floor 0: the blend is forward 10/12, left 2/12.
        let params = LearnerParams {
            exploration_rate: 0.0,
            ..LearnerParams::default()
        };
        let mut learner = Learner::new(params, 4);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        learner.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
        for (action, value) in [
            (Action::Forward, 10.0),
            (Action::Backward, 9.0),
            (Action::Left, 2.0),
        ] {
            learner.q.set(0, action, value);
        }
        let matched = learner.perceive(&scan(&[1.0, 2.0, 3.0, 4.0]), true);
        let choice = learner.choose(&matched, true, &mut rng);
        assert_eq!(choice.reason, ChoiceReason::Blend);
        assert_eq!(choice.first.0, Action::Forward);
        assert!((choice.first.1 - 10.0 / 12.0).abs() < 1e-12);
        assert_eq!(choice.second.map(|(a, _)| a), Some(Action::Left));
        let discrete = Learner {
            params: LearnerParams {
                action_mode: ActionMode::Discrete,
                ..learner.params
            },
            ..learner.clone()
        };
        let mut picked = std::collections::BTreeSet::new();
        for _ in 0..40 {
            let choice = discrete.choose(&matched, true, &mut rng);
            assert_eq!(choice.reason, ChoiceReason::OppositePickOne);
            picked.insert(choice.first.0.index());
        }
        assert_eq!(
            picked.into_iter().collect::<Vec<_>>(),
            vec![Action::Forward.index(), Action::Backward.index()]
        );
    }

    /// A learner whose updates are easy to follow by hand: alpha 1, gamma
    /// 0.5 per control step, no trace decay carried over.
    fn one_step_learner() -> Learner {
        let params = LearnerParams {
            sarsa: SarsaParams {
                alpha: 1.0,
                gamma: 0.5,
                lambda: 0.0,
                min_trace: 1e-9,
                replacing_traces: false,
                cut_traces_after_random_actions: false,
                discount_by_duration: true,
                weighted_traces: false,
            },
            ..LearnerParams::default()
        };
        Learner::new(params, 4)
    }

    #[test]
    fn user_reward_joins_the_pending_step_before_its_update() {
        let mut learner = one_step_learner();
        let s0 = state_of(&mut learner, &[1.0, 2.0, 3.0, 4.0]);
        let forward = learner.commanded(Action::Forward);
        let mut memory = EpisodeMemory::new();
        memory.record_step(s0, forward, -1.0, 0, None);
        assert!(memory.add_user_reward(10.0, None));
        // Terminal: delta = (-1 + 10) + 0 - 0 = 9; alpha 1, e = 1: Q = 9.
        let delta = learner.learn(&mut memory, None).expect("pending step");
        assert!((delta - 9.0).abs() < 1e-12);
        assert!((learner.q.get(s0, Action::Forward) - 9.0).abs() < 1e-12);
        assert!(!memory.has_pending_step());
        assert!(!memory.add_user_reward(5.0, None));
    }

    #[test]
    fn a_blend_is_credited_by_its_weights_with_weighted_traces_and_by_one_without() {
        // A terminal blend of forward 0.75 and left 0.25 from Q = 0 earning
        // +8: delta = 8; alpha 1. Weighted: Q(forward) = 6, Q(left) = 2. The
        // paper's Eq. 8: both 8.
        for (weighted, expected) in [(true, (6.0, 2.0)), (false, (8.0, 8.0))] {
            let mut learner = one_step_learner();
            learner.params.sarsa.weighted_traces = weighted;
            let s0 = state_of(&mut learner, &[1.0, 2.0, 3.0, 4.0]);
            let velocities = learner.params.velocities;
            let blend = ActionChoice {
                first: (Action::Forward, 0.75),
                second: Some((Action::Left, 0.25)),
                velocity: blend_velocity(
                    &velocities,
                    (Action::Forward, 0.75),
                    (Action::Left, 0.25),
                ),
                reason: ChoiceReason::Blend,
            };
            let mut memory = EpisodeMemory::new();
            memory.record_step(s0, blend, 8.0, 0, None);
            let delta = learner.learn(&mut memory, None).expect("pending step");
            assert!((delta - 8.0).abs() < 1e-12);
            assert!((learner.q.get(s0, Action::Forward) - expected.0).abs() < 1e-12);
            assert!((learner.q.get(s0, Action::Left) - expected.1).abs() < 1e-12);
        }
    }

    #[test]
    fn a_held_decision_earns_its_steps_discounted_and_bootstraps_by_gamma_to_the_k() {
        let mut learner = one_step_learner();
        let s0 = state_of(&mut learner, &[1.0, 2.0, 3.0, 4.0]);
        let s1 = state_of(&mut learner, &[4.0, 1.0, 3.0, 2.0]);
        learner.q.set(s1, Action::Forward, 8.0);
        let forward = learner.commanded(Action::Forward);
        let mut memory = EpisodeMemory::new();
        memory.record_step(s0, forward, -1.0, 0, None);
        assert!(memory.continue_decision(-1.0, 0.5));
        assert!(memory.continue_decision(-1.0, 0.5));
        // Three steps: reward -1 - 0.5 - 0.25 = -1.75; next valued 0.5^3 * 8 = 1.
        // delta = -1.75 + 1 - 0 = -0.75; alpha 1, e = 1: Q(s0, forward) = -0.75.
        let delta = learner
            .learn(&mut memory, Some((s1, &forward)))
            .expect("pending");
        assert!((delta + 0.75).abs() < 1e-12, "{delta}");
        assert!((learner.q.get(s0, Action::Forward) + 0.75).abs() < 1e-12);
        assert!(
            !memory.continue_decision(-1.0, 0.5),
            "nothing pending after the update"
        );
    }

    /// A learner for hand-checked credit: alpha 0.5, gamma 0.5, no traces
    /// beyond the decision's own (lambda 0), increments of 1.
    fn credit_learner(credit: CreditRule) -> Learner {
        let mut learner = one_step_learner();
        learner.params.sarsa.alpha = 0.5;
        learner.params.credit = credit;
        learner
    }

    /// Three decisions: forward in s0 over steps 0-3 (0 to 1 s), left in s1
    /// over steps 4-5 (1 to 1.5 s), both updated, and forward in s2 from
    /// step 6, pending. Task rewards 0.
    fn three_decisions(learner: &mut Learner) -> (EpisodeMemory, [StateId; 3]) {
        let s0 = state_of(learner, &[1.0, 2.0, 3.0, 4.0]);
        let s1 = state_of(learner, &[4.0, 1.0, 3.0, 2.0]);
        let s2 = state_of(learner, &[2.0, 4.0, 1.0, 3.0]);
        let forward = ActionChoice::single(
            &learner.params.velocities,
            Action::Forward,
            ChoiceReason::Greedy,
        );
        let left = ActionChoice::single(
            &learner.params.velocities,
            Action::Left,
            ChoiceReason::Greedy,
        );
        let mut memory = EpisodeMemory::new();
        memory.record_step(s0, forward, 0.0, 0, None);
        for _ in 0..3 {
            memory.continue_decision(0.0, 1.0);
        }
        learner.learn(&mut memory, Some((s1, &left)));
        memory.record_step(s1, left, 0.0, 4, None);
        memory.continue_decision(0.0, 1.0);
        learner.learn(&mut memory, Some((s2, &forward)));
        memory.record_step(s2, forward, 0.0, 6, None);
        (memory, [s0, s1, s2])
    }

    #[test]
    fn a_late_qualifier_lands_on_the_decision_it_is_about() {
        // "Bad" (-10) heard at 2.0 s (step 8) is about a moment 0.5 to 1.6 s
        // earlier (5-95%): mostly the left turn of 1 to 1.5 s.
        let mut learner = credit_learner(CreditRule::default());
        let (mut memory, [s0, s1, s2]) = three_decisions(&mut learner);
        let before = learner.q.clone();
        let teaching = memory.begin_teaching(false);
        let timing = FeedbackTiming::Heard { heard_at_s: 2.0 };
        let credited = learner.credit_user_reward(&mut memory, -10.0, teaching, timing, 8, 0.25);
        assert_eq!(credited, -10.0);
        let shares = credit_shares(
            &CreditRule::default(),
            timing,
            &[(0.0, 1.0), (1.0, 1.5), (1.5, 2.0)],
        );
        assert!(
            shares[1] > 0.5 && shares[1] > shares[0] && shares[0] > shares[2],
            "{shares:?}"
        );
        // Updated decisions: Q moves by alpha * share * R_U.
        let moved = |state, action| learner.q.get(state, action) - before.get(state, action);
        assert!((moved(s1, Action::Left) - 0.5 * shares[1] * -10.0).abs() < 1e-12);
        assert!((moved(s0, Action::Forward) - 0.5 * shares[0] * -10.0).abs() < 1e-12);
        // The pending decision's share joins its reward: terminal, Q was 0,
        // so delta = share2 * -10 and Q(s2, forward) = 0.5 * delta.
        learner.learn(&mut memory, None);
        assert!((learner.q.get(s2, Action::Forward) - 0.5 * shares[2] * -10.0).abs() < 1e-12);

        // The paper's rule: everything to the decision running on arrival.
        let mut on_arrival = credit_learner(CreditRule::OnArrival);
        let (mut memory, [_, s1, s2]) = three_decisions(&mut on_arrival);
        let left_before = on_arrival.q.get(s1, Action::Left);
        let teaching = memory.begin_teaching(false);
        on_arrival.credit_user_reward(&mut memory, -10.0, teaching, timing, 8, 0.25);
        assert_eq!(on_arrival.q.get(s1, Action::Left), left_before);
        on_arrival.learn(&mut memory, None);
        assert!((on_arrival.q.get(s2, Action::Forward) - -5.0).abs() < 1e-12);
    }

    #[test]
    fn forgetting_a_mistaken_qualifier_gives_the_q_values_without_it() {
        // With the mistake and "forget", and without either, the same
        // decisions and updates follow; Q must come out the same.
        let run = |mistake_then_forget: bool| {
            let mut learner = credit_learner(CreditRule::default());
            let (mut memory, [s0, s1, s2]) = three_decisions(&mut learner);
            if mistake_then_forget {
                let teaching = memory.begin_teaching(false);
                let timing = FeedbackTiming::Heard { heard_at_s: 2.0 };
                learner.credit_user_reward(&mut memory, -50.0, teaching, timing, 8, 0.25);
                // Hand check of the mistake's effect on the left turn.
                let shares = credit_shares(
                    &learner.params.credit,
                    timing,
                    &[(0.0, 1.0), (1.0, 1.5), (1.5, 2.0)],
                );
                // Without it Q(s1, left) is 0: its update had no reward and
                // bootstrapped on Q(s2, forward) = 0.
                let left = learner.q.get(s1, Action::Left);
                assert!((left - 0.5 * shares[1] * -50.0).abs() < 1e-12);
                let forgotten = learner
                    .forget_last_teaching(&mut memory)
                    .expect("something to forget");
                assert!(!forgotten.was_command);
                assert!(
                    (forgotten.user_reward + 50.0).abs() < 1e-12,
                    "{forgotten:?}"
                );
                assert!(learner.forget_last_teaching(&mut memory).is_none());
            }
            // A good word later, and the episode goes on to its end.
            let teaching = memory.begin_teaching(false);
            learner.credit_user_reward(
                &mut memory,
                10.0,
                teaching,
                FeedbackTiming::Heard { heard_at_s: 2.4 },
                9,
                0.25,
            );
            let right = ActionChoice::single(
                &learner.params.velocities,
                Action::Right,
                ChoiceReason::Greedy,
            );
            learner.learn(&mut memory, Some((s0, &right)));
            memory.record_step(s0, right, -1.0, 10, None);
            learner.learn(&mut memory, None);
            let _ = s2;
            learner.q
        };
        let with = run(true);
        let without = run(false);
        for (row_with, row_without) in with.rows().iter().zip(without.rows()) {
            for (a, b) in row_with.iter().zip(row_without) {
                assert!((a - b).abs() < 1e-12, "{with:?} vs {without:?}");
            }
        }
    }

    #[test]
    fn forgetting_a_command_undoes_what_was_learned_from_it() {
        // A command made a decision that was updated, and its reward given;
        // "forget" takes the update back and drops the decision's traces.
        let mut learner = credit_learner(CreditRule::default());
        learner.params.sarsa.lambda = 0.9;
        let s0 = state_of(&mut learner, &[1.0, 2.0, 3.0, 4.0]);
        let s1 = state_of(&mut learner, &[4.0, 1.0, 3.0, 2.0]);
        learner.q.set(s1, Action::Forward, 4.0);
        let before = learner.q.clone();
        let mut memory = EpisodeMemory::new();
        let teaching = memory.begin_teaching(true);
        let back = learner.commanded(Action::Backward);
        memory.record_step(s0, back, -1.0, 0, Some(teaching));
        assert!(memory.add_user_reward(1.0, Some(teaching)));
        let forward = ActionChoice::single(
            &learner.params.velocities,
            Action::Forward,
            ChoiceReason::Greedy,
        );
        // delta = (-1 + 1) + 0.5 * 4 - 0 = 2: Q(s0, backward) = 0.5 * 2 = 1.
        learner.learn(&mut memory, Some((s1, &forward)));
        assert!((learner.q.get(s0, Action::Backward) - 1.0).abs() < 1e-12);
        assert!(memory.traces.get(s0, Action::Backward) > 0.0);
        let forgotten = learner
            .forget_last_teaching(&mut memory)
            .expect("the command");
        assert!(forgotten.was_command);
        assert!((forgotten.user_reward - 1.0).abs() < 1e-12);
        assert_eq!(learner.q, before);
        assert_eq!(memory.traces.get(s0, Action::Backward), 0.0);
    }
}
