//! Continuous actions: the two actions with the largest Q-values blended into
//! one velocity (Eq. 5), with the paper's rules for opposite actions and for
//! Q-values too alike to rank.

use super::action::{Action, ActionVelocities, N_ACTIONS};
use crate::sim::Velocity;

/// How Eq. 5's weights are read from the two Q-values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlendRule {
    /// Weights proportional to the Q-values, as the paper's text says ("the
    /// combined action is proportional to the Q-values"; "if 'right' has the
    /// largest Q-value the robot goes more to the right than forward").
    Proportional,
    /// Eq. 5 exactly as printed: the lesser action gets Q1/Q2. This weights the
    /// lesser action more whenever Q1/Q2 > 1/2; kept for comparison.
    AsPrinted,
}

/// What a blend does when the two actions with the largest Q-values are
/// opposite (forward and backward, left and right), so that mixing them
/// would cancel out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OppositeRule {
    /// The paper: one of the two at random, however much better one is.
    Coin,
    /// Blend the best with the best action that is not its opposite (Eq. 5
    /// on the two best actions that can be mixed). The coin made a greedy
    /// robot step back and forth: one t2 evaluation spent 340 of its 538
    /// steps alternating forward and backward in a state where forward was
    /// worth 24 and backward 33. When that action sits at the row's minimum
    /// its weight is 0 and the blend would be the best action alone; then
    /// the coin stays, because a greedy robot that always turned the same
    /// way there was caught turning back and forth between two alike states
    /// until the step limit. Discrete actions, which never blend, keep the
    /// coin (docs/learning.md, "Opposite best actions").
    NextCompatible,
}

/// Tunables of the action choice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlendParams {
    /// Reading of Eq. 5.
    pub rule: BlendRule,
    /// What happens when the two best actions are opposite.
    pub opposite: OppositeRule,
    /// Q-values whose spread (largest minus smallest) is under this are "all
    /// similar": the paper picks an action at random then.
    pub similar_q_tolerance: f64,
}

impl Default for BlendParams {
    fn default() -> Self {
        BlendParams {
            rule: BlendRule::Proportional,
            opposite: OppositeRule::NextCompatible,
            similar_q_tolerance: 0.5,
        }
    }
}

/// The paper writes Eq. 5 for positive Q-values. Q-values under a -1 step
/// reward are mostly negative, so both are measured from the row's smallest
/// Q-value: a shift that keeps their order and makes the ratio meaningful.
fn shifted(q_row: &[f64; N_ACTIONS], q: f64) -> f64 {
    let floor = q_row.iter().copied().fold(f64::INFINITY, f64::min);
    q - floor
}

/// Eq. 5 of the paper: the weight of each of the two best actions in the
/// blended action, returned as (weight of the best, weight of the second best).
/// With Q(s,a1) < Q(s,a2):
/// va_r(s) = (Q(s,a1)/Q(s,a2)) va_1 + (1 - Q(s,a1)/Q(s,a2)) va_2.
/// Q-values are first shifted by the row's minimum (see [`BlendRule`] for the
/// two readings of which action gets which weight).
pub fn blend_weights_eq5(
    rule: BlendRule,
    q_row: &[f64; N_ACTIONS],
    best: Action,
    second: Action,
) -> (f64, f64) {
    let q_best = shifted(q_row, q_row[best.index()]);
    let q_second = shifted(q_row, q_row[second.index()]);
    if q_best <= 0.0 {
        // Both at the floor: nothing to prefer; split evenly.
        return (0.5, 0.5);
    }
    match rule {
        BlendRule::Proportional => {
            let total = q_best + q_second;
            (q_best / total, q_second / total)
        }
        BlendRule::AsPrinted => {
            let ratio = q_second / q_best;
            (1.0 - ratio, ratio)
        }
    }
}

/// Mixes two action velocities with the given weights.
pub fn blend_velocity(
    velocities: &ActionVelocities,
    first: (Action, f64),
    second: (Action, f64),
) -> Velocity {
    let a = velocities.of(first.0);
    let b = velocities.of(second.0);
    Velocity {
        linear_m_s: (first.1 as f32) * a.linear_m_s + (second.1 as f32) * b.linear_m_s,
        angular_rad_s: (first.1 as f32) * a.angular_rad_s + (second.1 as f32) * b.angular_rad_s,
    }
}

/// The two actions with the largest Q-values, best first. Among actions tied
/// for second place, one that is not opposite to the best is taken: untried
/// actions all sit at 0, and column order alone would pair "forward" with
/// "backward" and trigger the opposite-actions rule for no reason.
pub fn two_best_actions(q_row: &[f64; N_ACTIONS]) -> (Action, Action) {
    let mut order = Action::ALL;
    order.sort_by(|a, b| q_row[b.index()].total_cmp(&q_row[a.index()]));
    let best = order[0];
    let second_value = q_row[order[1].index()];
    let second = order[1..]
        .iter()
        .copied()
        .filter(|a| q_row[a.index()] == second_value)
        .find(|a| *a != best.opposite())
        .unwrap_or(order[1]);
    (best, second)
}

/// The action with the largest Q-value among the two that are neither
/// `best` nor its opposite (the first in column order on a tie).
pub fn best_compatible_action(q_row: &[f64; N_ACTIONS], best: Action) -> Action {
    let mut compatible = Action::ALL
        .into_iter()
        .filter(|action| *action != best && *action != best.opposite());
    let first = compatible.next().unwrap_or(best);
    compatible.fold(first, |kept, action| {
        if q_row[action.index()] > q_row[kept.index()] {
            action
        } else {
            kept
        }
    })
}

/// What the blend rules decide for one Q-table row before any randomness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BlendDecision {
    /// Blend the best and the second best with these weights.
    Blend {
        /// Best action and its weight.
        best: (Action, f64),
        /// Second-best action and its weight.
        second: (Action, f64),
    },
    /// The two best are opposite: pick one of them at random.
    OppositePickOne(Action, Action),
    /// The two best are opposite, under [`OppositeRule::NextCompatible`]:
    /// blends mix the best with the best action that is not its opposite;
    /// discrete actions pick one of `pair` at random.
    OppositeBlendNext {
        /// Best action and its weight.
        best: (Action, f64),
        /// The best action that is not the best's opposite, and its weight.
        second: (Action, f64),
        /// The two opposite best actions, best first.
        pair: (Action, Action),
    },
    /// All Q-values are alike: pick any action at random.
    AllSimilarPickAny,
}

/// Applies Eq. 5 and the paper's two exception rules to one Q-table row.
pub fn decide_blend(params: &BlendParams, q_row: &[f64; N_ACTIONS]) -> BlendDecision {
    let max = q_row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = q_row.iter().copied().fold(f64::INFINITY, f64::min);
    if max - min < params.similar_q_tolerance {
        return BlendDecision::AllSimilarPickAny;
    }
    let (best, second) = two_best_actions(q_row);
    if best.opposite() == second {
        return match params.opposite {
            OppositeRule::Coin => BlendDecision::OppositePickOne(best, second),
            OppositeRule::NextCompatible => {
                let compatible = best_compatible_action(q_row, best);
                let (w_best, w_compatible) =
                    blend_weights_eq5(params.rule, q_row, best, compatible);
                if w_compatible <= 0.0 {
                    // Nothing to mix in: the blend would be the best action
                    // alone, and a greedy robot turning in place that way
                    // between two alike states never gets out. The coin does.
                    BlendDecision::OppositePickOne(best, second)
                } else {
                    BlendDecision::OppositeBlendNext {
                        best: (best, w_best),
                        second: (compatible, w_compatible),
                        pair: (best, second),
                    }
                }
            }
        };
    }
    let (w_best, w_second) = blend_weights_eq5(params.rule, q_row, best, second);
    BlendDecision::Blend {
        best: (best, w_best),
        second: (second, w_second),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Column order: forward, backward, left, right.

    #[test]
    fn proportional_blend_of_forward_and_right() {
        // Q = [4, -2, -1, 10]: floor -2, shifted forward 6, right 12.
        // Weights: right 12/18 = 2/3, forward 6/18 = 1/3.
        let q = [4.0, -2.0, -1.0, 10.0];
        let decision = decide_blend(&BlendParams::default(), &q);
        let BlendDecision::Blend { best, second } = decision else {
            panic!("expected a blend, got {decision:?}");
        };
        assert_eq!(best.0, Action::Right);
        assert_eq!(second.0, Action::Forward);
        assert!((best.1 - 2.0 / 3.0).abs() < 1e-12 && (second.1 - 1.0 / 3.0).abs() < 1e-12);
        // Velocity: 1/3 * 0.5 m/s forward, 2/3 * 60 deg/s to the right = 40 deg/s.
        let v = blend_velocity(&ActionVelocities::default(), best, second);
        assert!((v.linear_m_s - 0.5 / 3.0).abs() < 1e-6);
        assert!((v.angular_rad_s + 40f32.to_radians()).abs() < 1e-5);
    }

    #[test]
    fn as_printed_blend_gives_the_lesser_action_the_ratio() {
        // Same row: Q1/Q2 = 6/12 = 0.5 for forward, 1 - 0.5 for right.
        let q = [4.0, -2.0, -1.0, 10.0];
        let (w_best, w_second) =
            blend_weights_eq5(BlendRule::AsPrinted, &q, Action::Right, Action::Forward);
        assert!((w_best - 0.5).abs() < 1e-12 && (w_second - 0.5).abs() < 1e-12);
        // Q = [9, 0, 0, 10] (floor 0): forward gets 0.9, right 0.1 as printed.
        let q = [9.0, 0.0, 0.0, 10.0];
        let (w_best, w_second) =
            blend_weights_eq5(BlendRule::AsPrinted, &q, Action::Right, Action::Forward);
        assert!((w_best - 0.1).abs() < 1e-12 && (w_second - 0.9).abs() < 1e-12);
    }

    #[test]
    fn opposite_best_actions_are_not_blended() {
        let coin = BlendParams {
            opposite: OppositeRule::Coin,
            ..BlendParams::default()
        };
        let q = [5.0, 4.0, -3.0, -3.0];
        assert_eq!(
            decide_blend(&coin, &q),
            BlendDecision::OppositePickOne(Action::Forward, Action::Backward)
        );
        let q = [-3.0, -3.0, 2.0, 1.0];
        assert_eq!(
            decide_blend(&coin, &q),
            BlendDecision::OppositePickOne(Action::Left, Action::Right)
        );
    }

    #[test]
    fn opposite_best_actions_blend_the_best_with_the_next_compatible_one() {
        // Q = [5, 4, -3, -1]: forward best, backward (opposite) second; the
        // best of left and right is right (-1). Floor -3: forward 8, right 2,
        // so weights 0.8 and 0.2.
        let q = [5.0, 4.0, -3.0, -1.0];
        let BlendDecision::OppositeBlendNext { best, second, pair } =
            decide_blend(&BlendParams::default(), &q)
        else {
            panic!("expected a blend past the opposite action");
        };
        assert_eq!(pair, (Action::Forward, Action::Backward));
        assert_eq!(best.0, Action::Forward);
        assert_eq!(second.0, Action::Right);
        assert!((best.1 - 0.8).abs() < 1e-12 && (second.1 - 0.2).abs() < 1e-12);
        // Left best, right second: forward (0) beats backward (-2). Floor -2:
        // left 5, forward 2, so 5/7 and 2/7.
        let q = [0.0, -2.0, 3.0, 2.5];
        let BlendDecision::OppositeBlendNext { best, second, .. } =
            decide_blend(&BlendParams::default(), &q)
        else {
            panic!("expected a blend past the opposite action");
        };
        assert_eq!((best.0, second.0), (Action::Left, Action::Forward));
        assert!((best.1 - 5.0 / 7.0).abs() < 1e-12 && (second.1 - 2.0 / 7.0).abs() < 1e-12);
        assert_eq!(
            best_compatible_action(&[1.0, 1.0, 0.0, 0.0], Action::Forward),
            Action::Left,
            "a tie goes to the first in column order"
        );
        // Left and right best, forward and backward at the floor: a blend
        // would be left alone, so the paper's coin.
        assert_eq!(
            decide_blend(&BlendParams::default(), &[0.0, 0.0, 15.3, 12.9]),
            BlendDecision::OppositePickOne(Action::Left, Action::Right)
        );
    }

    #[test]
    fn a_tie_for_second_place_avoids_the_opposite_action() {
        // Backward, left and right all untried at 0: forward pairs with left, not backward.
        assert_eq!(
            two_best_actions(&[9.6, 0.0, 0.0, 0.0]),
            (Action::Forward, Action::Left)
        );
        // Left best, the rest tied: pairs with forward, not right.
        assert_eq!(
            two_best_actions(&[0.0, 0.0, 3.0, 0.0]),
            (Action::Left, Action::Forward)
        );
        // A real second place is kept even when opposite.
        assert_eq!(
            two_best_actions(&[5.0, 4.0, 0.0, 0.0]),
            (Action::Forward, Action::Backward)
        );
    }

    #[test]
    fn similar_q_values_pick_any_action() {
        let q = [-1.0, -1.2, -0.9, -1.1];
        assert_eq!(
            decide_blend(&BlendParams::default(), &q),
            BlendDecision::AllSimilarPickAny
        );
        // Spread 0.6 is above the 0.5 tolerance: ranked and blended.
        let q = [-0.4, -1.0, -0.5, -1.0];
        assert!(matches!(
            decide_blend(&BlendParams::default(), &q),
            BlendDecision::Blend { .. }
        ));
    }
}
