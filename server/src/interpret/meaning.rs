//! What a phrase of a vocabulary can mean: a command (one of the four actions,
//! or stop) or a qualifier (the paper's two kinds of words, Section 3), or
//! "forget that", which takes the teacher's last word back (not in the paper).

use crate::learn::{Action, Qualifier};

/// A spoken command: drive one of the four discrete actions, or stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CommandWord {
    /// "avanzar", "izquierda", ...: do this action.
    Action(Action),
    /// "fin", "para ahí": stop; ends a trace.
    Stop,
}

impl CommandWord {
    /// Every command word, the four actions in Q-table order and then stop.
    pub const ALL: [CommandWord; 5] = [
        CommandWord::Action(Action::Forward),
        CommandWord::Action(Action::Backward),
        CommandWord::Action(Action::Left),
        CommandWord::Action(Action::Right),
        CommandWord::Stop,
    ];

    /// Lower-case English name, as used in vocabulary files and on the wire:
    /// `"forward"`, `"backward"`, `"left"`, `"right"` or `"stop"`.
    pub fn name(self) -> &'static str {
        match self {
            CommandWord::Action(action) => action.name(),
            CommandWord::Stop => "stop",
        }
    }

    /// Parses a name given by [`CommandWord::name`].
    pub fn from_name(name: &str) -> Option<CommandWord> {
        CommandWord::ALL
            .into_iter()
            .find(|command| command.name() == name)
    }
}

/// The meaning of a phrase of a vocabulary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Meaning {
    /// The phrase commands an action, or stop.
    Command(CommandWord),
    /// The phrase judges what the robot did.
    Qualifier(Qualifier),
    /// "forget that", "olvida eso": the teacher takes back their last word
    /// (`TeachingEvent::Forget`; the rules are `interpret`'s).
    Forget,
}

impl Meaning {
    /// Every meaning, commands first, then qualifiers, then forget, in the
    /// order of the names of [`Meaning::NAMES`].
    pub const ALL: [Meaning; 11] = [
        Meaning::Command(CommandWord::Action(Action::Forward)),
        Meaning::Command(CommandWord::Action(Action::Backward)),
        Meaning::Command(CommandWord::Action(Action::Left)),
        Meaning::Command(CommandWord::Action(Action::Right)),
        Meaning::Command(CommandWord::Stop),
        Meaning::Qualifier(Qualifier::Excellent),
        Meaning::Qualifier(Qualifier::Good),
        Meaning::Qualifier(Qualifier::Bad),
        Meaning::Qualifier(Qualifier::Terrible),
        Meaning::Qualifier(Qualifier::Goal),
        Meaning::Forget,
    ];

    /// The names a vocabulary file may give as `meaning`.
    pub const NAMES: [&'static str; 11] = [
        "forward",
        "backward",
        "left",
        "right",
        "stop",
        "excellent",
        "good",
        "bad",
        "terrible",
        "goal",
        "forget",
    ];

    /// Lower-case English name: a [`CommandWord::name`], a
    /// [`Qualifier::name`], or `"forget"`.
    pub fn name(self) -> &'static str {
        match self {
            Meaning::Command(command) => command.name(),
            Meaning::Qualifier(qualifier) => qualifier.name(),
            Meaning::Forget => "forget",
        }
    }

    /// Parses one of [`Meaning::NAMES`].
    pub fn from_name(name: &str) -> Option<Meaning> {
        Meaning::ALL
            .into_iter()
            .find(|meaning| meaning.name() == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_meaning_round_trips_through_its_name_in_the_listed_order() {
        for (meaning, name) in Meaning::ALL.into_iter().zip(Meaning::NAMES) {
            assert_eq!(meaning.name(), name);
            assert_eq!(Meaning::from_name(name), Some(meaning));
        }
        assert_eq!(Meaning::from_name("forget"), Some(Meaning::Forget));
        assert_eq!(Meaning::from_name("sideways"), None);
        assert_eq!(Meaning::from_name("Forward"), None);
    }

    #[test]
    fn command_words_are_named_like_actions_plus_stop() {
        assert_eq!(CommandWord::Action(Action::Left).name(), "left");
        assert_eq!(CommandWord::Stop.name(), "stop");
        assert_eq!(
            CommandWord::from_name("backward"),
            Some(CommandWord::Action(Action::Backward))
        );
        assert_eq!(CommandWord::from_name("good"), None);
    }
}
