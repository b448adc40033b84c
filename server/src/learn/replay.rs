//! Experience replay (Lin 1992): the decisions of past episodes, kept as
//! (state, actions, reward, next state), are replayed backward after each
//! episode. Not in the paper: its SARSA(lambda) lets a reward travel back only
//! as far as the traces reach, so a goal found once by exploration is soon
//! forgotten by the states far from it. Replaying the episode from its end to
//! its start carries the goal's reward along the whole path in one sweep,
//! and replaying older episodes ties the paths met so far into one value
//! function.

use std::collections::VecDeque;

use super::action::{Action, N_ACTIONS};
use super::sarsa::{decision_discount, td_error_eq7, trace_increment, QTable, SarsaParams};
use super::states::StateId;

/// How much is remembered and replayed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayParams {
    /// Backward sweeps over the whole memory after each episode; 0 (the
    /// default) turns replay off, the paper's learner. Off by default because
    /// the gain is not across the board: with 5 sweeps RL+F learns t1-t4 in
    /// 2-3 times fewer episodes, but discrete actions stop learning t3 and t4
    /// and the learned paths grow longer (README, "Experience replay").
    pub sweeps: u32,
    /// Decisions remembered; the oldest are forgotten first.
    pub capacity: usize,
}

impl Default for ReplayParams {
    fn default() -> Self {
        ReplayParams {
            sweeps: 0,
            capacity: 50_000,
        }
    }
}

/// One decision as replay needs it: 20 bytes, so a long-lived session's
/// memory stays small.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    state: u32,
    /// `u32::MAX` when the decision ended the episode.
    next_state: u32,
    reward: f32,
    /// The weight of the first component; the second has the rest.
    first_weight: f32,
    /// Control steps the decision lasted (gamma^k), saturating.
    control_steps: u16,
    /// The component actions (the second repeats the first for a single action).
    actions: [u8; 2],
}

const TERMINAL: u32 = u32::MAX;

impl Transition {
    /// A decision taken in `state` with `first` and maybe a `second`
    /// component (weighted as in the blend), lasting `control_steps` and
    /// earning `reward`, leading to `next_state` (`None`: the episode ended).
    pub fn new(
        state: StateId,
        first: (Action, f64),
        second: Option<(Action, f64)>,
        reward: f64,
        control_steps: u32,
        next_state: Option<StateId>,
    ) -> Transition {
        let (second_action, first_weight) = match second {
            Some((action, _)) => (action, first.1),
            None => (first.0, 1.0),
        };
        Transition {
            state: state as u32,
            next_state: next_state.map_or(TERMINAL, |s| s as u32),
            reward: reward as f32,
            first_weight: first_weight as f32,
            control_steps: control_steps.min(u32::from(u16::MAX)) as u16,
            actions: [first.0.index() as u8, second_action.index() as u8],
        }
    }
}

/// The remembered decisions, oldest first, episode after episode.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReplayMemory {
    transitions: VecDeque<Transition>,
}

impl ReplayMemory {
    /// Remembers one decision, forgetting the oldest beyond `capacity`.
    pub fn remember(&mut self, transition: Transition, capacity: usize) {
        if capacity == 0 {
            return;
        }
        while self.transitions.len() >= capacity {
            self.transitions.pop_front();
        }
        self.transitions.push_back(transition);
    }

    /// Decisions remembered.
    pub fn len(&self) -> usize {
        self.transitions.len()
    }

    /// Whether nothing is remembered.
    pub fn is_empty(&self) -> bool {
        self.transitions.is_empty()
    }

    /// Replays every remembered decision from the newest to the oldest,
    /// `sweeps` times, with `sarsa`'s alpha and gamma. The next state is
    /// valued by `greedy_value`, the value of what the greedy policy would do
    /// there (a blend is worth its weighted mix), not by its best single
    /// action: both components of a blend move by alpha delta times what
    /// Eq. 8 adds to their traces (1 each, or their weights with
    /// `weighted_traces`), so a max target would raise the pair forever while
    /// the gap between them stays (a replay that diverged that way was seen).
    pub fn replay(
        &self,
        q: &mut QTable,
        sarsa: &SarsaParams,
        sweeps: u32,
        greedy_value: impl Fn(&[f64; N_ACTIONS]) -> f64,
    ) {
        for _ in 0..sweeps {
            for transition in self.transitions.iter().rev() {
                let state = transition.state as StateId;
                let q_next = if transition.next_state == TERMINAL {
                    0.0
                } else {
                    greedy_value(&q.row(transition.next_state as StateId))
                };
                let row = q.row(state);
                let [first, second] = transition.actions.map(usize::from);
                // Q of the decision as the learner values it (ActionChoice::q_value).
                let weight = f64::from(transition.first_weight);
                let q_current = if first == second {
                    row[first]
                } else {
                    weight * row[first] + (1.0 - weight) * row[second]
                };
                let discount = decision_discount(sarsa.gamma, u32::from(transition.control_steps));
                let delta = td_error_eq7(f64::from(transition.reward), discount, q_next, q_current);
                let step = sarsa.alpha * delta;
                if second == first {
                    q.set(state, Action::ALL[first], row[first] + step);
                } else {
                    let first_step = step * trace_increment(sarsa, weight);
                    let second_step = step * trace_increment(sarsa, 1.0 - weight);
                    q.set(state, Action::ALL[first], row[first] + first_step);
                    q.set(state, Action::ALL[second], row[second] + second_step);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn best_value(row: &[f64; N_ACTIONS]) -> f64 {
        row.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }

    #[test]
    fn one_backward_sweep_carries_the_goal_reward_to_the_first_state() {
        // A chain 0 -> 1 -> 2 -> goal, -1 per decision and +100 at the goal.
        let mut q = QTable::new();
        for state in 0..3 {
            q.ensure_state(state);
        }
        let mut memory = ReplayMemory::default();
        memory.remember(
            Transition::new(0, (Action::Forward, 1.0), None, -1.0, 1, Some(1)),
            10,
        );
        memory.remember(
            Transition::new(1, (Action::Forward, 1.0), None, -1.0, 2, Some(2)),
            10,
        );
        memory.remember(
            Transition::new(2, (Action::Forward, 1.0), None, 100.0, 1, None),
            10,
        );
        let sarsa = SarsaParams {
            alpha: 1.0,
            gamma: 0.5,
            ..SarsaParams::default()
        };
        memory.replay(&mut q, &sarsa, 1, best_value);
        // Backward, alpha 1: Q(2) = 100; state 1's decision lasted 2 steps, so
        // Q(1) = -1 + 0.5^2 * 100 = 24; Q(0) = -1 + 0.5 * 24 = 11. A forward
        // sweep would leave Q(0) = -1.
        assert_eq!(q.get(2, Action::Forward), 100.0);
        assert_eq!(q.get(1, Action::Forward), 24.0);
        assert_eq!(q.get(0, Action::Forward), 11.0);
        assert_eq!(std::mem::size_of::<Transition>(), 20);
        assert_eq!(q.get(0, Action::Left), 0.0);
    }

    #[test]
    fn a_blend_moves_its_components_as_eq8_credits_them() {
        let mut q = QTable::new();
        q.set(0, Action::Forward, 4.0);
        q.set(0, Action::Left, 2.0);
        let mut memory = ReplayMemory::default();
        memory.remember(
            Transition::new(
                0,
                (Action::Forward, 0.75),
                Some((Action::Left, 0.25)),
                7.0,
                1,
                None,
            ),
            10,
        );
        // delta = 7 - (0.75 * 4 + 0.25 * 2) = 3.5; alpha 0.5 moves each by
        // 1.75 with the paper's Eq. 8, or by 1.75 * 0.75 and 1.75 * 0.25 with
        // weighted traces.
        let paper = SarsaParams {
            alpha: 0.5,
            gamma: 0.9,
            weighted_traces: false,
            ..SarsaParams::default()
        };
        let mut weighted_q = q.clone();
        memory.replay(&mut q, &paper, 1, best_value);
        assert_eq!(q.get(0, Action::Forward), 5.75);
        assert_eq!(q.get(0, Action::Left), 3.75);
        let weighted = SarsaParams {
            weighted_traces: true,
            ..paper
        };
        memory.replay(&mut weighted_q, &weighted, 1, best_value);
        assert_eq!(weighted_q.get(0, Action::Forward), 4.0 + 1.3125);
        assert_eq!(weighted_q.get(0, Action::Left), 2.0 + 0.4375);
    }

    #[test]
    fn the_oldest_decisions_are_forgotten_beyond_capacity() {
        let mut memory = ReplayMemory::default();
        for state in 0..5 {
            memory.remember(
                Transition::new(state, (Action::Right, 1.0), None, -1.0, 1, None),
                3,
            );
        }
        assert_eq!(memory.len(), 3);
        assert_eq!(memory.transitions[0].state, 2);
    }
}
