//! The two learners a run or a session can use: teachbot's own, the same in
//! every teaching mode, and the paper's algorithm as printed.

use super::blend::{BlendParams, BlendRule, OppositeRule};
use super::credit::CreditRule;
use super::novelty::NoveltyParams;
use super::reward::RewardParams;
use super::sarsa::SarsaParams;
use super::shield::ShieldParams;
use super::states::StateRepresentation;
use super::LearnerParams;

/// A named learner: its parameters and how long a decision may be held.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LearnerProfile {
    /// teachbot's learner, chosen by measurement under the human-paced
    /// teacher (docs/learning.md), the same for RL, RL+F and RL+T+F.
    Teachbot,
    /// The paper's algorithm as printed (Sections 4.1-4.2), with only the
    /// interpretations it cannot do without (ARCHITECTURE.md).
    Paper,
}

impl LearnerProfile {
    /// Every profile.
    pub const ALL: [LearnerProfile; 2] = [LearnerProfile::Teachbot, LearnerProfile::Paper];

    /// The names of [`LearnerProfile::ALL`], in its order.
    pub const NAMES: [&'static str; 2] = ["teachbot", "paper"];

    /// The name on the command line, in summaries and in session parameters.
    pub fn name(self) -> &'static str {
        match self {
            LearnerProfile::Teachbot => "teachbot",
            LearnerProfile::Paper => "paper",
        }
    }

    /// Parses a name given by [`LearnerProfile::name`].
    pub fn from_name(name: &str) -> Option<LearnerProfile> {
        LearnerProfile::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The learner's parameters.
    ///
    /// teachbot's: coarse Pearson states (0.3, no gate on the nearest
    /// reading: about 15-50 states a world, so what is learned in one place
    /// carries to the places alike), a step size of 0.4, no near-wall
    /// reward, +1 for a commanded step, decisions discounted by their duration (gamma 0.98 a control
    /// step), traces kept across random actions, the
    /// paper's +1 per component in Eq. 8, exploration 0.3 directed to the
    /// least visited place, the full shield, and late words credited by the
    /// teacher's delay (docs/learning.md has the measurements).
    ///
    /// Why no near-wall reward: with -100 for passing close to a wall and
    /// coarse states that alias a doorway with open floor, the greedy policy
    /// learned that dithering between two states forever (worth -1/(1 -
    /// gamma) = -50) beats any way through a doorway; it failed its
    /// evaluations at the step limit while its training episodes reached the
    /// goal. The shield keeps the robot off walls and a collision still
    /// costs -100. Why 0.4: with 15-50 states a world each is visited often
    /// enough that larger steps do not overshoot, and values along a long
    /// route are learned sooner. Why +1 for a commanded step (not 5): it
    /// offsets the step's -1, so what the teacher commands is preferred,
    /// without the +5 a step of a trace's commands piles onto a coarse state
    /// that the places alike then follow (RL+T+F learned t3 for 70% of 20
    /// seeds with 5, 85% with 1; docs/learning.md).
    ///
    /// The paper's: Pearson states at 0.7 without the gate, Eq. 5's blend as
    /// printed with the coin between opposite best actions, Eq. 8's +1, one
    /// gamma per decision and a decision per control step, uniform random
    /// actions with epsilon 0.05, traces kept across random actions, no user
    /// reward for commanded steps beyond the teacher's words, and each word
    /// credited to the decision running when it arrives (Eq. 10).
    pub fn learner(self) -> LearnerParams {
        let base = LearnerParams::default();
        match self {
            LearnerProfile::Teachbot => LearnerParams {
                representation: StateRepresentation::Pearson {
                    threshold: 0.3,
                    nearest_reading_tolerance: None,
                },
                sarsa: SarsaParams {
                    alpha: 0.4,
                    gamma: 0.98,
                    discount_by_duration: true,
                    cut_traces_after_random_actions: false,
                    weighted_traces: false,
                    ..base.sarsa
                },
                exploration_rate: 0.3,
                rewards: RewardParams {
                    near_wall_clearance_m: 0.0,
                    commanded_step: 1.0,
                    ..base.rewards
                },
                novelty: Some(NoveltyParams::default()),
                shield: Some(ShieldParams {
                    chosen_actions: true,
                    ..ShieldParams::default()
                }),
                credit: CreditRule::default(),
                ..base
            },
            LearnerProfile::Paper => LearnerParams {
                representation: StateRepresentation::Pearson {
                    threshold: 0.7,
                    nearest_reading_tolerance: None,
                },
                sarsa: SarsaParams {
                    discount_by_duration: false,
                    cut_traces_after_random_actions: false,
                    weighted_traces: false,
                    replacing_traces: false,
                    ..base.sarsa
                },
                blend: BlendParams {
                    rule: BlendRule::AsPrinted,
                    opposite: OppositeRule::Coin,
                    ..base.blend
                },
                exploration_rate: 0.05,
                rewards: RewardParams {
                    commanded_step: 0.0,
                    ..base.rewards
                },
                shield: None,
                novelty: None,
                credit: CreditRule::OnArrival,
                ..base
            },
        }
    }

    /// Control steps a decision may last while the scan stays in one state.
    /// teachbot: 12 (3 s), so a coarse state is crossed in one or two
    /// decisions; the paper: 1, a decision at every control step.
    pub fn max_hold_steps(self) -> u32 {
        match self {
            LearnerProfile::Teachbot => 12,
            LearnerProfile::Paper => 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_the_profiles_differ() {
        for (profile, name) in LearnerProfile::ALL.into_iter().zip(LearnerProfile::NAMES) {
            assert_eq!(LearnerProfile::from_name(profile.name()), Some(profile));
            assert_eq!(profile.name(), name);
        }
        assert_eq!(LearnerProfile::from_name("alone"), None);
        assert_ne!(
            LearnerProfile::Teachbot.learner(),
            LearnerProfile::Paper.learner()
        );
        assert_eq!(
            LearnerProfile::Paper.learner().credit,
            CreditRule::OnArrival
        );
        assert!(LearnerProfile::Paper.learner().shield.is_none());
    }
}
