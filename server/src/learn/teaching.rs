//! What the teacher says, as the learner sees it: plain events, already
//! interpreted (the speech interpreter turns words into these).
//!
//! Feedback is designed to arrive late and sometimes wrong (TAMER, COACH, policy
//! shaping): every event names the step it is about, so a later credit-assignment
//! rule can spread or discount it without changing this type. Today the learner
//! applies each reward to the step it arrives on, as the paper does (Eq. 10).

use super::action::Action;

/// A word that qualifies what the robot just did, with its reward R_U.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Qualifier {
    /// "excelente": +50.
    Excellent,
    /// "bien": +10.
    Good,
    /// "mal": -10.
    Bad,
    /// "terrible": -50.
    Terrible,
    /// "objetivo": +100, the teacher says the goal is reached.
    Goal,
}

impl Qualifier {
    /// Every qualifier.
    pub const ALL: [Qualifier; 5] = [
        Qualifier::Excellent,
        Qualifier::Good,
        Qualifier::Bad,
        Qualifier::Terrible,
        Qualifier::Goal,
    ];

    /// The user reward R_U of this qualifier, with the paper's values (Section 5).
    pub fn reward(self) -> f64 {
        match self {
            Qualifier::Excellent => 50.0,
            Qualifier::Good => 10.0,
            Qualifier::Bad => -10.0,
            Qualifier::Terrible => -50.0,
            Qualifier::Goal => 100.0,
        }
    }

    /// Lower-case English name.
    pub fn name(self) -> &'static str {
        match self {
            Qualifier::Excellent => "excellent",
            Qualifier::Good => "good",
            Qualifier::Bad => "bad",
            Qualifier::Terrible => "terrible",
            Qualifier::Goal => "goal",
        }
    }
}

/// One interpreted utterance of the teacher.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TeachingEvent {
    /// Do this action now (and, during a trace, keep doing it).
    Command {
        /// The commanded action.
        action: Action,
        /// An optional qualifier said with it ("bien, a la izquierda").
        qualifier: Option<Qualifier>,
    },
    /// A judgement of the robot's behaviour, worth `reward` (R_U).
    Qualify {
        /// Which word was said.
        qualifier: Qualifier,
        /// The reward it adds; the qualifier's default unless a vocabulary overrides it.
        reward: f64,
    },
    /// "fin"/"para": stop; ends a trace.
    Stop,
}

/// A teaching event stamped with the step it was given on and the step it is
/// about (equal today; a delayed-feedback model may set `about_step` earlier).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedTeachingEvent {
    /// The event itself.
    pub event: TeachingEvent,
    /// Step number of the episode at which it arrived.
    pub given_at_step: u32,
    /// Step number the teacher meant.
    pub about_step: u32,
}
