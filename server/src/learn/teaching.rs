//! What the teacher says, as the learner sees it: plain events, already
//! interpreted (the speech interpreter turns words into these).
//!
//! Feedback is designed to arrive late and sometimes wrong (TAMER, COACH, policy
//! shaping): the learner credits a reward to the decisions it is about by its
//! timing ([`super::credit`]), and "forget that" undoes the last event.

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
    /// "olvida eso" / "forget that": undo the last teaching event (its
    /// reward, or the command and what was learned from it; the rule is
    /// [`super::Learner::forget_last_teaching`]'s).
    Forget,
}
