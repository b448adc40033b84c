//! The modified SARSA(lambda) of the paper (Eqs. 6-9): the eligibility of both
//! component actions of a blend is raised, so two Q-values learn per step.

use super::action::{Action, N_ACTIONS};
use super::states::StateId;

/// Step size, discount and trace decay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SarsaParams {
    /// alpha: the step size of Eq. 6.
    pub alpha: f64,
    /// gamma: the discount rate of Eqs. 7-9, per decision (the paper), or per
    /// control step of 0.25 s with `discount_by_duration`.
    pub gamma: f64,
    /// lambda: the trace decay of Eqs. 8-9.
    pub lambda: f64,
    /// Traces below this are dropped; they would change Q by less than alpha times it.
    pub min_trace: f64,
    /// Eq. 8 accumulates: a pair visited again gains another 1. With this set,
    /// its trace is reset to 1 instead (a replacing trace, Singh and Sutton
    /// 1996), which keeps a robot that lingers in one state from piling up
    /// credit there.
    pub replacing_traces: bool,
    /// Clear every trace before the update of a step whose action was random
    /// (exploration, a new state, Q-values too alike to rank), as Watkins's
    /// Q(lambda) does. Plain SARSA(lambda) blames a random slip into a wall on
    /// the good actions that led there; with this, only the slip is blamed.
    pub cut_traces_after_random_actions: bool,
    /// Discount a decision that lasted k control steps by gamma^k, and its
    /// steps' rewards by gamma^j within it (the semi-Markov update, see
    /// [`decision_discount`]), instead of one gamma per decision. Off by
    /// default: it lets RL+T+F learn t3 in half the episodes and discrete
    /// actions learn t3/t4 for most seeds, but continuous actions then no
    /// longer give shorter paths than discrete ones (docs/learning.md, "Discounting by
    /// duration").
    pub discount_by_duration: bool,
    /// Eq. 8 raises the trace of each of a blend's two actions by its weight
    /// in the blend ([`trace_increment`]) instead of by 1. With the paper's 1,
    /// an action that made up a third of what the robot did earns as much
    /// credit as the main one, and a turn or a step back that rode along in
    /// good blends ends up nearly as valued as the move that did the work.
    /// Single actions (commands, random and discrete actions) weigh 1
    /// either way. On by default: RL+F learns in 1.6 to 2.8 times less
    /// simulated time (docs/learning.md, "Crediting a blend by its weights").
    pub weighted_traces: bool,
}

impl Default for SarsaParams {
    fn default() -> Self {
        SarsaParams {
            alpha: 0.2,
            gamma: 0.97,
            lambda: 0.9,
            min_trace: 1e-3,
            replacing_traces: false,
            cut_traces_after_random_actions: true,
            discount_by_duration: false,
            weighted_traces: true,
        }
    }
}

impl SarsaParams {
    /// The k of gamma^k for a decision that lasted `control_steps`: that
    /// many with `discount_by_duration`, else 1 (one step per decision).
    pub fn discounted_steps(&self, control_steps: u32) -> u32 {
        if self.discount_by_duration {
            control_steps.max(1)
        } else {
            1
        }
    }

    /// The discount between two control steps of one decision: gamma with
    /// `discount_by_duration`, else 1 (a decision earns the plain sum).
    pub fn within_decision_discount(&self) -> f64 {
        if self.discount_by_duration {
            self.gamma
        } else {
            1.0
        }
    }
}

/// One Q-value per state and action; rows grow as states are created.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QTable {
    rows: Vec<[f64; N_ACTIONS]>,
}

impl QTable {
    /// An empty table.
    pub fn new() -> QTable {
        QTable::default()
    }

    /// Makes sure `state` has a row; new rows start at 0.
    pub fn ensure_state(&mut self, state: StateId) {
        if self.rows.len() <= state {
            self.rows.resize(state + 1, [0.0; N_ACTIONS]);
        }
    }

    /// The row of `state` (zeros for a state with no row yet).
    pub fn row(&self, state: StateId) -> [f64; N_ACTIONS] {
        self.rows.get(state).copied().unwrap_or([0.0; N_ACTIONS])
    }

    /// Q(s, a).
    pub fn get(&self, state: StateId, action: Action) -> f64 {
        self.row(state)[action.index()]
    }

    /// Sets Q(s, a), growing the table if needed.
    pub fn set(&mut self, state: StateId, action: Action, value: f64) {
        self.ensure_state(state);
        self.rows[state][action.index()] = value;
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Every row, in state order.
    pub fn rows(&self) -> &[[f64; N_ACTIONS]] {
        &self.rows
    }
}

/// Eligibility traces, kept sparse: only pairs visited recently carry one.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EligibilityTraces {
    entries: Vec<(StateId, Action, f64)>,
}

impl EligibilityTraces {
    /// No eligible pairs (the start of an episode).
    pub fn new() -> EligibilityTraces {
        EligibilityTraces::default()
    }

    /// e(s, a), 0 when absent.
    pub fn get(&self, state: StateId, action: Action) -> f64 {
        self.entries
            .iter()
            .find(|(s, a, _)| *s == state && *a == action)
            .map_or(0.0, |&(_, _, e)| e)
    }

    /// Every pair with a trace: (state, action, e).
    pub fn entries(&self) -> &[(StateId, Action, f64)] {
        &self.entries
    }

    /// Drops the trace of one pair.
    pub fn remove(&mut self, state: StateId, action: Action) {
        self.entries.retain(|&(s, a, _)| s != state || a != action);
    }

    /// Forgets every trace.
    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// Number of pairs with a trace.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no pair has a trace.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// The discount of a decision that lasted `control_steps` control steps:
/// gamma^k. The paper's Eqs. 7-9 take one step per decision; here a decision
/// lasts while the scan stays in the same state (up to `max_hold_steps`), and
/// with `discount_by_duration` the update is the semi-Markov one (Bradtke and Duff 1995; Sutton, Precup
/// and Singh 1999): the next decision's value, and every trace, is discounted
/// by the time that passed. Counting a held decision as one step would make
/// a long decision (driving ahead for 2 s) as cheap to wait through as a short
/// one (a turn that changes the scan at once), and the robot would learn that
/// turning in place costs less than driving to the goal.
pub fn decision_discount(gamma: f64, control_steps: u32) -> f64 {
    gamma.powi(control_steps.max(1) as i32)
}

/// Eq. 7 of the paper: the temporal-difference error
/// delta_t = r_{t+1} + gamma Q_t(s_{t+1}, a_{t+1}) - Q_t(s_t, a_t).
/// `q_next` is 0 after a terminal step.
pub fn td_error_eq7(reward: f64, gamma: f64, q_next: f64, q_current: f64) -> f64 {
    reward + gamma * q_next - q_current
}

/// What Eq. 8 adds to the trace of a component action of weight `weight` in
/// its blend: 1, as the paper says, or the weight with
/// [`SarsaParams::weighted_traces`].
pub fn trace_increment(params: &SarsaParams, weight: f64) -> f64 {
    if params.weighted_traces {
        weight
    } else {
        1.0
    }
}

/// Eqs. 8 and 9 of the paper: every trace decays by gamma lambda (Eq. 9), and
/// the pairs of the current state with either component action of the blend,
/// a_1t and a_2t, also gain 1, or their weight in the blend (Eq. 8, see
/// [`trace_increment`]). `components` pairs each action with its weight. The
/// decay is (gamma lambda)^k after a decision of k control steps
/// ([`decision_discount`]).
pub fn update_traces_eq8_eq9(
    params: &SarsaParams,
    traces: &mut EligibilityTraces,
    state: StateId,
    components: &[(Action, f64)],
    control_steps: u32,
) {
    let decay = decision_discount(params.gamma * params.lambda, control_steps);
    for entry in traces.entries.iter_mut() {
        entry.2 *= decay;
    }
    for &(action, weight) in components {
        let increment = trace_increment(params, weight);
        match traces
            .entries
            .iter_mut()
            .find(|(s, a, _)| *s == state && *a == action)
        {
            Some(entry) if params.replacing_traces => entry.2 = increment,
            Some(entry) => entry.2 += increment,
            None => traces.entries.push((state, action, increment)),
        }
    }
    traces.entries.retain(|&(_, _, e)| e >= params.min_trace);
}

/// Eq. 6 of the paper: Q_{t+1}(s, a) = Q_t(s, a) + alpha delta_t e_t(s, a), for
/// every pair with a trace.
pub fn apply_update_eq6(
    params: &SarsaParams,
    q: &mut QTable,
    traces: &EligibilityTraces,
    delta: f64,
) {
    for &(state, action, e) in &traces.entries {
        let value = q.get(state, action) + params.alpha * delta * e;
        q.set(state, action, value);
    }
}

/// The decision an update is for: where it was taken, its component actions,
/// how long it lasted and what it earned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecisionOutcome<'a> {
    /// s_t.
    pub state: StateId,
    /// a_1t and, for a blend, a_2t, each with its weight in the blend.
    pub components: &'a [(Action, f64)],
    /// Control steps the decision lasted (k >= 1).
    pub control_steps: u32,
    /// Its reward: the task's rewards of its steps, each discounted from the
    /// decision's start, plus any user reward (Eq. 10).
    pub reward: f64,
}

/// One full update of the modified SARSA(lambda): Eq. 7, then Eqs. 8-9 for the
/// decision's components, then Eq. 6, with gamma^k for a decision of k
/// control steps. Returns delta.
pub fn sarsa_lambda_update(
    params: &SarsaParams,
    q: &mut QTable,
    traces: &mut EligibilityTraces,
    decision: DecisionOutcome,
    q_current: f64,
    q_next: f64,
) -> f64 {
    let discount = decision_discount(params.gamma, decision.control_steps);
    let delta = td_error_eq7(decision.reward, discount, q_next, q_current);
    update_traces_eq8_eq9(
        params,
        traces,
        decision.state,
        decision.components,
        decision.control_steps,
    );
    apply_update_eq6(params, q, traces, delta);
    delta
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parameters of the worked examples: alpha 0.5, gamma 0.9 and
    /// `lambda`, accumulating traces discounted by duration, none of the
    /// other options.
    fn hand_worked_params(lambda: f64) -> SarsaParams {
        SarsaParams {
            alpha: 0.5,
            gamma: 0.9,
            lambda,
            min_trace: 1e-6,
            replacing_traces: false,
            cut_traces_after_random_actions: false,
            discount_by_duration: true,
            weighted_traces: false,
        }
    }

    /// Fails unless `actual` is `expected` to 1e-12, as hand-computed
    /// values are.
    fn assert_near(actual: f64, expected: f64) {
        assert!(
            (actual - expected).abs() < 1e-12,
            "{actual} is not {expected}"
        );
    }

    #[test]
    fn one_update_by_hand() {
        // alpha 0.5, gamma 0.9, lambda 0.8. Before the step:
        //   Q(0, forward) = 2, Q(0, left) = 1, e(1, right) = 1 from an earlier step.
        // The step in state 0 blends forward (0.6) and left (0.4): Q(s,a) = 0.6*2 + 0.4*1 = 1.6.
        // r = -1 and Q(s', a') = 3: delta = -1 + 0.9*3 - 1.6 = 0.1.
        // Traces: e(1, right) = 0.72; e(0, forward) = e(0, left) = 1.
        // Q(0, forward) = 2 + 0.5*0.1*1 = 2.05; Q(0, left) = 1.05; Q(1, right) = 0 + 0.5*0.1*0.72 = 0.036.
        let params = hand_worked_params(0.8);
        let mut q = QTable::new();
        q.set(0, Action::Forward, 2.0);
        q.set(0, Action::Left, 1.0);
        q.ensure_state(1);
        let mut traces = EligibilityTraces::new();
        update_traces_eq8_eq9(
            &SarsaParams {
                gamma: 1.0,
                lambda: 1.0,
                ..params
            },
            &mut traces,
            1,
            &[(Action::Right, 1.0)],
            1,
        );
        let q_current = 0.6 * 2.0 + 0.4 * 1.0;
        let decision = DecisionOutcome {
            state: 0,
            components: &[(Action::Forward, 0.6), (Action::Left, 0.4)],
            control_steps: 1,
            reward: -1.0,
        };
        let delta = sarsa_lambda_update(&params, &mut q, &mut traces, decision, q_current, 3.0);
        assert_near(delta, 0.1);
        assert_near(traces.get(1, Action::Right), 0.72);
        assert_near(traces.get(0, Action::Forward), 1.0);
        assert_near(q.get(0, Action::Forward), 2.05);
        assert_near(q.get(0, Action::Left), 1.05);
        assert_near(q.get(1, Action::Right), 0.036);
        assert_eq!(q.get(0, Action::Backward), 0.0);
    }

    #[test]
    fn a_decision_held_for_three_steps_is_discounted_by_gamma_cubed() {
        // alpha 0.5, gamma 0.9, lambda 0.5; e(1, right) = 1 from an earlier decision.
        // The decision: forward alone in state 0 for 3 control steps, Q = 2.
        // Its reward, each step's -1 discounted from its start: -1 - 0.9 - 0.81 = -2.71.
        // Q(s', a') = 10: delta = -2.71 + 0.9^3 * 10 - 2 = -2.71 + 7.29 - 2 = 2.58.
        // Traces decay by (0.9 * 0.5)^3 = 0.091125: e(1, right) = 0.091125; e(0, forward) = 1.
        // Q(0, forward) = 2 + 0.5 * 2.58 = 3.29; Q(1, right) = 0.5 * 2.58 * 0.091125 = 0.11755125.
        let params = hand_worked_params(0.5);
        assert_near(decision_discount(0.9, 3), 0.729);
        assert_eq!(
            decision_discount(0.9, 0),
            0.9,
            "a decision lasts at least one step"
        );
        let mut q = QTable::new();
        q.set(0, Action::Forward, 2.0);
        q.ensure_state(1);
        let mut traces = EligibilityTraces::new();
        update_traces_eq8_eq9(&params, &mut traces, 1, &[(Action::Right, 1.0)], 1);
        let decision = DecisionOutcome {
            state: 0,
            components: &[(Action::Forward, 1.0)],
            control_steps: 3,
            reward: -1.0 - 0.9 - 0.81,
        };
        let delta = sarsa_lambda_update(&params, &mut q, &mut traces, decision, 2.0, 10.0);
        assert_near(delta, 2.58);
        assert_near(traces.get(1, Action::Right), 0.091125);
        assert_near(q.get(0, Action::Forward), 3.29);
        assert_near(q.get(1, Action::Right), 0.11755125);
    }

    #[test]
    fn weighted_traces_credit_a_blend_by_its_weights() {
        // alpha 0.5, gamma 0.9, lambda 0.8, weighted traces. Q(0, forward) = 2,
        // Q(0, left) = 1; the blend is forward 0.75, left 0.25:
        // Q(s,a) = 0.75*2 + 0.25*1 = 1.75. r = -1, Q(s', a') = 3:
        // delta = -1 + 0.9*3 - 1.75 = -0.05.
        // Traces: e(0, forward) = 0.75, e(0, left) = 0.25 (the paper: 1 and 1).
        // Q(0, forward) = 2 + 0.5*-0.05*0.75 = 1.98125; Q(0, left) = 1 + 0.5*-0.05*0.25 = 0.99375.
        let params = SarsaParams {
            discount_by_duration: false,
            weighted_traces: true,
            ..hand_worked_params(0.8)
        };
        assert_eq!(trace_increment(&params, 0.25), 0.25);
        assert_eq!(
            trace_increment(
                &SarsaParams {
                    weighted_traces: false,
                    ..params
                },
                0.25
            ),
            1.0
        );
        let mut q = QTable::new();
        q.set(0, Action::Forward, 2.0);
        q.set(0, Action::Left, 1.0);
        let mut traces = EligibilityTraces::new();
        let decision = DecisionOutcome {
            state: 0,
            components: &[(Action::Forward, 0.75), (Action::Left, 0.25)],
            control_steps: 1,
            reward: -1.0,
        };
        let delta = sarsa_lambda_update(&params, &mut q, &mut traces, decision, 1.75, 3.0);
        assert_near(delta, -0.05);
        assert_near(traces.get(0, Action::Forward), 0.75);
        assert_near(traces.get(0, Action::Left), 0.25);
        assert_near(q.get(0, Action::Forward), 1.98125);
        assert_near(q.get(0, Action::Left), 0.99375);
        // A replacing trace is reset to the weight, not to 1.
        let replacing = SarsaParams {
            replacing_traces: true,
            ..params
        };
        update_traces_eq8_eq9(&replacing, &mut traces, 0, &[(Action::Left, 0.4)], 1);
        assert_near(traces.get(0, Action::Left), 0.4);
    }

    #[test]
    fn revisiting_a_pair_accumulates_its_trace() {
        let params = SarsaParams {
            gamma: 0.5,
            lambda: 0.5,
            ..SarsaParams::default()
        };
        let mut traces = EligibilityTraces::new();
        update_traces_eq8_eq9(&params, &mut traces, 3, &[(Action::Left, 1.0)], 1);
        update_traces_eq8_eq9(&params, &mut traces, 3, &[(Action::Left, 1.0)], 1);
        // 1 * 0.25 + 1.
        assert_near(traces.get(3, Action::Left), 1.25);
    }

    #[test]
    fn tiny_traces_are_dropped() {
        let params = SarsaParams {
            gamma: 0.1,
            lambda: 0.1,
            min_trace: 0.05,
            ..SarsaParams::default()
        };
        let mut traces = EligibilityTraces::new();
        update_traces_eq8_eq9(&params, &mut traces, 0, &[(Action::Forward, 1.0)], 1);
        update_traces_eq8_eq9(&params, &mut traces, 1, &[(Action::Forward, 1.0)], 1);
        // 1 * 0.01 < 0.05: state 0's trace is gone.
        assert_eq!(traces.len(), 1);
        assert_eq!(traces.get(0, Action::Forward), 0.0);
    }
}
