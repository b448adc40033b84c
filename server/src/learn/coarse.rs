//! A second, coarser level of states (not in the paper). Every state of the
//! learner belongs to one coarse state, found once when the state is created
//! by matching its prototype against coarse prototypes at a low similarity
//! threshold; an action's value is the sum of the state's Q and its coarse
//! state's Q, and the update moves both by half (two overlapping "tilings"
//! of the scans, as in tile coding).
//!
//! Why: a few coarse states learn fast, since every place alike shares what
//! was learned in any of them, but they cannot tell apart places that need
//! different actions; many fine states can, but each must be learned on its
//! own. The sum learns first what the coarse level can express and lets the
//! fine level correct it where the teacher or the task shows a difference.
//!
//! Invariant: the coarse level only grows when a fine state is created, from
//! that state's prototype, so it is a function of the fine states in
//! creation order.

use super::action::{Action, N_ACTIONS};
use super::sarsa::{sarsa_lambda_update, DecisionOutcome, EligibilityTraces, QTable, SarsaParams};
use super::states::{StateId, StateRepresentation, StateStore};

/// The coarse level's states.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoarseParams {
    /// Pearson similarity at which a fine state's prototype joins a coarse state.
    pub threshold: f64,
    /// The nearest-reading gate of the coarse states (a ratio), so "about to
    /// touch a wall" and "far from it" stay apart even when coarse.
    pub nearest_reading_tolerance: f32,
}

impl Default for CoarseParams {
    fn default() -> Self {
        CoarseParams {
            threshold: 0.3,
            nearest_reading_tolerance: 0.5,
        }
    }
}

/// The coarse states, their Q-values, and the coarse state of each fine state.
#[derive(Clone, Debug, PartialEq)]
pub struct CoarseLevel {
    states: StateStore,
    q: QTable,
    coarse_of_fine: Vec<StateId>,
}

impl CoarseLevel {
    /// An empty level for scans of `n_beams` readings.
    pub fn new(params: CoarseParams, n_beams: usize) -> CoarseLevel {
        let representation = StateRepresentation::Pearson {
            threshold: params.threshold,
            nearest_reading_tolerance: Some(params.nearest_reading_tolerance),
        };
        CoarseLevel {
            states: StateStore::new(representation, n_beams),
            q: QTable::new(),
            coarse_of_fine: Vec::new(),
        }
    }

    /// Files the fine state `fine`, just created from `prototype`, under its
    /// coarse state (creating one if none is similar enough). Fine states
    /// must be filed in creation order.
    pub fn file_new_state(&mut self, fine: StateId, prototype: &[f32]) {
        debug_assert_eq!(fine, self.coarse_of_fine.len(), "fine states in order");
        // match_or_insert always names a state: the one matched or the one
        // it just stored.
        let matched = self.states.match_or_insert(prototype);
        let coarse = matched.state.unwrap_or(self.states.len().saturating_sub(1));
        self.q.ensure_state(coarse);
        self.coarse_of_fine.push(coarse);
    }

    /// The coarse state of a filed fine state.
    pub fn coarse_state(&self, fine: StateId) -> Option<StateId> {
        self.coarse_of_fine.get(fine).copied()
    }

    /// Coarse states so far.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Whether no state is filed yet.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// Adds the coarse Q-values of `fine`'s coarse state to `row`.
    pub fn add_to_row(&self, fine: StateId, row: &mut [f64; N_ACTIONS]) {
        if let Some(coarse) = self.coarse_state(fine) {
            let coarse_row = self.q.row(coarse);
            for (value, coarse_value) in row.iter_mut().zip(coarse_row) {
                *value += coarse_value;
            }
        }
    }

    /// Q(coarse state of `fine`, `action`).
    pub fn q(&self, fine: StateId, action: Action) -> f64 {
        self.coarse_state(fine)
            .map_or(0.0, |coarse| self.q.get(coarse, action))
    }

    /// The coarse half of an update: the same delta (computed from the summed
    /// values) with the coarse state's own traces. `params.alpha` is the
    /// coarse level's share of the step.
    pub fn update(
        &mut self,
        params: &SarsaParams,
        traces: &mut EligibilityTraces,
        decision: DecisionOutcome,
        q_current: f64,
        q_next: f64,
    ) {
        if let Some(coarse) = self.coarse_state(decision.state) {
            let coarse_decision = DecisionOutcome {
                state: coarse,
                ..decision
            };
            sarsa_lambda_update(
                params,
                &mut self.q,
                traces,
                coarse_decision,
                q_current,
                q_next,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall_ahead(distance_m: f32) -> Vec<f32> {
        // A flat wall in front: ranges grow as 1/cos away from the centre beam.
        (0..9)
            .map(|beam| {
                let angle = (beam as f32 - 4.0) * 10f32.to_radians();
                distance_m / angle.cos()
            })
            .collect()
    }

    fn corridor() -> Vec<f32> {
        vec![1.0, 1.1, 1.5, 3.0, 8.0, 3.0, 1.5, 1.1, 1.0]
    }

    #[test]
    fn alike_fine_states_share_one_coarse_state_and_its_values() {
        let mut level = CoarseLevel::new(CoarseParams::default(), 9);
        level.file_new_state(0, &wall_ahead(2.0));
        level.file_new_state(1, &wall_ahead(2.5));
        level.file_new_state(2, &corridor());
        assert_eq!(level.coarse_state(0), level.coarse_state(1));
        assert_ne!(level.coarse_state(0), level.coarse_state(2));
        assert_eq!(level.len(), 2);
        assert_eq!(level.coarse_state(3), None);

        // Learning in fine state 0 moves the value fine state 1 sees.
        let params = SarsaParams {
            alpha: 0.5,
            gamma: 0.9,
            lambda: 0.0,
            min_trace: 1e-9,
            replacing_traces: false,
            cut_traces_after_random_actions: false,
            discount_by_duration: false,
            weighted_traces: false,
        };
        let mut traces = EligibilityTraces::new();
        let decision = DecisionOutcome {
            state: 0,
            components: &[(Action::Backward, 1.0)],
            control_steps: 1,
            reward: -10.0,
        };
        // delta = -10 + 0 - 0; coarse Q += 0.5 * -10.
        level.update(&params, &mut traces, decision, 0.0, 0.0);
        assert_eq!(level.q(1, Action::Backward), -5.0);
        assert_eq!(level.q(2, Action::Backward), 0.0);
        let mut row = [1.0, 2.0, 3.0, 4.0];
        level.add_to_row(1, &mut row);
        assert_eq!(row, [1.0, -3.0, 3.0, 4.0]);
    }

    #[test]
    fn the_gate_keeps_a_wall_about_to_be_touched_apart_from_a_far_one() {
        let mut level = CoarseLevel::new(CoarseParams::default(), 9);
        level.file_new_state(0, &wall_ahead(3.0));
        level.file_new_state(1, &wall_ahead(0.3));
        assert_ne!(level.coarse_state(0), level.coarse_state(1));
    }
}
