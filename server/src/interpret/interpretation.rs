//! One utterance interpreted in the light of the learning phase: what was said
//! (a command, a qualifier, both, "forget that", or nothing) and what the
//! episode should apply.

use crate::learn::{Qualifier, TeachingEvent};

use super::matching::{find_phrases, FoundPhrase};
use super::meaning::{CommandWord, Meaning};
use super::normalize::normalize;
use super::vocabulary::Vocabulary;

/// The stage of the learning process the words arrive in (the paper's
/// interpreter looks for words "considering the stage of the learning process").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Phase {
    /// No episode is running.
    Idle,
    /// The teacher drives the robot through an initial trace (Section 4.1).
    Trace,
    /// The robot learns by SARSA(lambda) while the teacher may correct and judge it.
    Learn,
    /// The robot runs its learned policy; nothing is learned.
    Evaluate,
}

impl Phase {
    /// Every phase.
    pub const ALL: [Phase; 4] = [Phase::Idle, Phase::Trace, Phase::Learn, Phase::Evaluate];

    /// Lower-case name, as used on the wire: `"idle"`, `"trace"`, `"learn"`, `"evaluate"`.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Idle => "idle",
            Phase::Trace => "trace",
            Phase::Learn => "learn",
            Phase::Evaluate => "evaluate",
        }
    }

    /// Parses a name given by [`Phase::name`].
    pub fn from_name(name: &str) -> Option<Phase> {
        Phase::ALL.into_iter().find(|phase| phase.name() == name)
    }
}

/// What an utterance turned out to be.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum InterpretationKind {
    /// A command was said (an action or stop), perhaps with a qualifier.
    Command,
    /// Only a qualifier was said.
    Qualifier,
    /// "forget that" was said: the teacher takes back their last word,
    /// perhaps before a new command ([`interpret`] has the rules).
    Forget,
    /// No word of interest was found.
    Unknown,
    /// Words of interest were heard, but the recognizer was not sure enough
    /// of them: nothing is applied, and [`Interpretation::guess`] says what
    /// they would have meant.
    Uncertain,
}

impl InterpretationKind {
    /// Every kind, in the order the wire documents them.
    pub const ALL: [InterpretationKind; 5] = [
        InterpretationKind::Command,
        InterpretationKind::Qualifier,
        InterpretationKind::Forget,
        InterpretationKind::Unknown,
        InterpretationKind::Uncertain,
    ];

    /// Lower-case name, as used on the wire: `"command"`, `"qualifier"`,
    /// `"forget"`, `"unknown"`, `"uncertain"`.
    pub fn name(self) -> &'static str {
        match self {
            InterpretationKind::Command => "command",
            InterpretationKind::Qualifier => "qualifier",
            InterpretationKind::Forget => "forget",
            InterpretationKind::Unknown => "unknown",
            InterpretationKind::Uncertain => "uncertain",
        }
    }
}

/// One utterance, interpreted.
#[derive(Clone, Debug, PartialEq)]
pub struct Interpretation {
    /// Command, qualifier, forget or unknown.
    pub kind: InterpretationKind,
    /// Every phrase found, normalized, in the order spoken, including any that a
    /// later one overrides; a negated qualifier appears with its negation
    /// ("no esta bien").
    pub words: Vec<String>,
    /// The command understood: the last one said (after "forget that",
    /// the one said after it, if any).
    pub action: Option<CommandWord>,
    /// The qualifier understood: the last one said; `None` in an utterance
    /// that says "forget that", which judges nothing.
    pub qualifier: Option<Qualifier>,
    /// The reward R_U of `qualifier`, from the vocabulary.
    pub reward: Option<f64>,
    /// What to apply to the episode, in order; empty when idle or evaluating.
    pub events: Vec<TeachingEvent>,
    /// For an [`InterpretationKind::Uncertain`] utterance, what it would have
    /// been had the recognizer been sure; `None` otherwise.
    pub guess: Option<Guess>,
}

/// What an uncertain utterance would have meant.
#[derive(Clone, Debug, PartialEq)]
pub struct Guess {
    /// Command, qualifier or forget.
    pub kind: InterpretationKind,
    /// The command it would have been.
    pub action: Option<CommandWord>,
    /// The qualifier it would have been.
    pub qualifier: Option<Qualifier>,
    /// The lowest confidence among the words of interest, in [0, 1].
    pub confidence: f64,
}

/// One word as a speech recognizer heard it.
#[derive(Clone, Debug, PartialEq)]
pub struct HeardWord {
    /// The word as the recognizer spells it.
    pub text: String,
    /// The recognizer's confidence in it, in [0, 1].
    pub confidence: f64,
}

/// Interprets what a recognizer heard: `text` and its `words` with their
/// confidences, as [`interpret`] does, but a result is applied only when the
/// recognizer is sure of the words of interest in it. When the lowest
/// confidence among them is below `min_confidence`, the interpretation is
/// [`InterpretationKind::Uncertain`]: it keeps the words found, has no
/// action, qualifier, reward or events, and its [`Interpretation::guess`]
/// holds what it would have been.
///
/// A recognized word belongs to the words of interest when its normalized
/// form is one of the found phrases' words. A word said twice, once inside a
/// phrase and once outside, counts at its lower confidence: the rule errs
/// towards asking again rather than applying a misheard word.
pub fn interpret_heard(
    vocabulary: &Vocabulary,
    text: &str,
    words: &[HeardWord],
    phase: Phase,
    min_confidence: f64,
) -> Interpretation {
    let interpretation = interpret(vocabulary, text, phase);
    if interpretation.kind == InterpretationKind::Unknown {
        return interpretation;
    }
    let words_of_interest: Vec<&str> = interpretation
        .words
        .iter()
        .flat_map(|phrase| phrase.split_whitespace())
        .collect();
    let confidence = words
        .iter()
        .filter(|word| {
            let normalized = normalize(&word.text);
            normalized
                .split_whitespace()
                .any(|part| words_of_interest.contains(&part))
        })
        .map(|word| word.confidence)
        .fold(f64::INFINITY, f64::min);
    // A transcript without word timings (none matched) is taken at its word.
    if !confidence.is_finite() || confidence >= min_confidence {
        return interpretation;
    }
    Interpretation {
        kind: InterpretationKind::Uncertain,
        words: interpretation.words,
        action: None,
        qualifier: None,
        reward: None,
        events: Vec::new(),
        guess: Some(Guess {
            kind: interpretation.kind,
            action: interpretation.action,
            qualifier: interpretation.qualifier,
            confidence,
        }),
    }
}

/// Interprets the teacher's `text` with `vocabulary` during `phase`.
///
/// The phrases are found as [`super::matching`] describes. Then:
/// - One utterance yields at most one command and at most one qualifier. If
///   several commands are said the last wins ("izquierda... no, derecha" is
///   right: the teacher corrected themselves); likewise for qualifiers.
/// - "forget that" takes the teacher's last word back. Said after a command
///   of the same utterance ("go left... forget that"), it takes back that
///   command, which is dropped, and nothing earlier is undone. Otherwise
///   ("forget that", "no, forget that", "forget that, go left") it undoes the
///   last teaching event already applied: a [`TeachingEvent::Forget`], which
///   comes first, before the command said after it. Qualifiers in an
///   utterance that says "forget that" are dropped (a retraction is not a
///   judgement: "no, forget that" must not punish the robot), and saying it
///   twice in a row is said once: one utterance undoes at most one event.
/// - Kind is [`InterpretationKind::Forget`] when "forget that" was said,
///   else [`InterpretationKind::Command`] when there is a command (stop
///   included), [`InterpretationKind::Qualifier`] when there is only a
///   qualifier, [`InterpretationKind::Unknown`] when nothing was found.
/// - In [`Phase::Trace`] and [`Phase::Learn`] the events are: for an action,
///   `Command { action, qualifier }`; for stop, `Stop`, preceded by
///   `Qualify { qualifier, reward }` if a qualifier was said too (the judgement
///   is of the last step, before the episode ends); for a lone qualifier,
///   `Qualify { qualifier, reward }`. A `Command` event can only carry the
///   qualifier's default reward, so when the vocabulary overrides it the
///   qualifier goes out as a `Qualify` with its reward, just before a `Command`
///   without qualifier.
/// - In [`Phase::Evaluate`] only the command goes out (`Command` without
///   qualifier, or `Stop`), after a `Forget` if one was said: nothing is
///   learned, but the robot still obeys, and a command it was given can be
///   taken back (the episode then returns to its policy).
/// - In [`Phase::Idle`] everything above is reported but there are no events.
pub fn interpret(vocabulary: &Vocabulary, text: &str, phase: Phase) -> Interpretation {
    let found = find_phrases(vocabulary, text);
    let said = weigh_phrases(&found);
    let kind = match (said.forget_said, said.action, said.judged) {
        (true, _, _) => InterpretationKind::Forget,
        (false, Some(_), _) => InterpretationKind::Command,
        (false, None, Some(_)) => InterpretationKind::Qualifier,
        (false, None, None) => InterpretationKind::Unknown,
    };
    let forget = said.forgets_earlier.then_some(TeachingEvent::Forget);
    let events = match phase {
        Phase::Trace | Phase::Learn => forget
            .into_iter()
            .chain(teaching_events(said.action, said.judged))
            .collect(),
        // Evaluation learns nothing, but a robot obeys "stop" and a command,
        // and a command can be taken back.
        Phase::Evaluate => forget
            .into_iter()
            .chain(teaching_events(said.action, None))
            .collect(),
        Phase::Idle => Vec::new(),
    };
    Interpretation {
        kind,
        words: found.into_iter().map(|phrase| phrase.words).collect(),
        action: said.action,
        qualifier: said.judged.map(|(qualifier, _)| qualifier),
        reward: said.judged.map(|(_, reward)| reward),
        events,
        guess: None,
    }
}

/// What an utterance's phrases come to, by [`interpret`]'s rules.
struct Said {
    /// The command that stands.
    action: Option<CommandWord>,
    /// The qualifier that stands, with its reward.
    judged: Option<(Qualifier, f64)>,
    /// A "forget that" phrase was said.
    forget_said: bool,
    /// It takes back an event already applied (not a command of its own
    /// utterance).
    forgets_earlier: bool,
}

/// Weighs the phrases found, in the order spoken: the last command and the
/// last qualifier, unless "forget that" was said; then the command said
/// before it is taken back, or else an earlier event, and no qualifier stands.
fn weigh_phrases(found: &[FoundPhrase]) -> Said {
    let forget_said = found.iter().any(|phrase| phrase.meaning == Meaning::Forget);
    if !forget_said {
        let action = found.iter().rev().find_map(|phrase| match phrase.meaning {
            Meaning::Command(command) => Some(command),
            Meaning::Qualifier(_) | Meaning::Forget => None,
        });
        let judged = found.iter().rev().find_map(|phrase| match phrase.meaning {
            Meaning::Qualifier(qualifier) => {
                Some((qualifier, phrase.reward.unwrap_or(qualifier.reward())))
            }
            Meaning::Command(_) | Meaning::Forget => None,
        });
        return Said {
            action,
            judged,
            forget_said,
            forgets_earlier: false,
        };
    }
    let mut action = None;
    let mut forgets_earlier = false;
    let mut last_was_forget = false;
    for phrase in found {
        match phrase.meaning {
            Meaning::Command(command) => {
                action = Some(command);
                last_was_forget = false;
            }
            // "forget that, forget it" is said once.
            Meaning::Forget if last_was_forget => {}
            Meaning::Forget => {
                if action.take().is_none() {
                    forgets_earlier = true;
                }
                last_was_forget = true;
            }
            Meaning::Qualifier(_) => {}
        }
    }
    Said {
        action,
        judged: None,
        forget_said,
        forgets_earlier,
    }
}

/// The events of a command and a qualifier with its reward, as [`interpret`]
/// describes for a phase that teaches.
fn teaching_events(
    action: Option<CommandWord>,
    judged: Option<(Qualifier, f64)>,
) -> Vec<TeachingEvent> {
    let qualify =
        |(qualifier, reward): (Qualifier, f64)| TeachingEvent::Qualify { qualifier, reward };
    match (action, judged) {
        (Some(CommandWord::Action(action)), Some((qualifier, reward)))
            if reward != qualifier.reward() =>
        {
            vec![
                qualify((qualifier, reward)),
                TeachingEvent::Command {
                    action,
                    qualifier: None,
                },
            ]
        }
        (Some(CommandWord::Action(action)), judged) => vec![TeachingEvent::Command {
            action,
            qualifier: judged.map(|(qualifier, _)| qualifier),
        }],
        (Some(CommandWord::Stop), judged) => judged
            .map(qualify)
            .into_iter()
            .chain([TeachingEvent::Stop])
            .collect(),
        (None, judged) => judged.map(qualify).into_iter().collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::Action;

    /// A small vocabulary for the rules, independent of the built-in files.
    fn vocabulary() -> Vocabulary {
        Vocabulary::parse(
            r#"
            language = "es"
            negations = ["no"]
            [[entry]]
            meaning = "left"
            phrases = ["izquierda"]
            [[entry]]
            meaning = "right"
            phrases = ["derecha"]
            [[entry]]
            meaning = "stop"
            phrases = ["fin"]
            [[entry]]
            meaning = "good"
            phrases = ["bien"]
            [[entry]]
            meaning = "bad"
            phrases = ["mal", "no"]
            [[entry]]
            meaning = "excellent"
            phrases = ["genial"]
            reward = 30.0
            [[entry]]
            meaning = "goal"
            phrases = ["objetivo"]
            [[entry]]
            meaning = "forget"
            phrases = ["olvida eso", "olvídalo"]
            "#,
        )
        .expect("valid vocabulary")
    }

    #[test]
    fn a_command_with_a_qualifier_while_learning_is_one_command_event() {
        let heard = interpret(&vocabulary(), "bien, a la izquierda", Phase::Learn);
        assert_eq!(heard.kind, InterpretationKind::Command);
        assert_eq!(heard.words, ["bien", "izquierda"]);
        assert_eq!(heard.action, Some(CommandWord::Action(Action::Left)));
        assert_eq!(heard.qualifier, Some(Qualifier::Good));
        assert_eq!(heard.reward, Some(10.0));
        assert_eq!(
            heard.events,
            [TeachingEvent::Command {
                action: Action::Left,
                qualifier: Some(Qualifier::Good),
            }]
        );
    }

    #[test]
    fn a_lone_qualifier_while_learning_is_a_qualify_event_with_its_reward() {
        let heard = interpret(&vocabulary(), "mal", Phase::Learn);
        assert_eq!(heard.kind, InterpretationKind::Qualifier);
        assert_eq!(heard.action, None);
        assert_eq!(
            heard.events,
            [TeachingEvent::Qualify {
                qualifier: Qualifier::Bad,
                reward: -10.0,
            }]
        );
    }

    #[test]
    fn the_goal_is_a_qualify_event_worth_one_hundred() {
        let heard = interpret(&vocabulary(), "objetivo", Phase::Learn);
        assert_eq!(
            heard.events,
            [TeachingEvent::Qualify {
                qualifier: Qualifier::Goal,
                reward: 100.0,
            }]
        );
    }

    #[test]
    fn stop_during_a_trace_ends_it_and_a_qualifier_said_with_it_comes_first() {
        let heard = interpret(&vocabulary(), "fin", Phase::Trace);
        assert_eq!(heard.kind, InterpretationKind::Command);
        assert_eq!(heard.action, Some(CommandWord::Stop));
        assert_eq!(heard.events, [TeachingEvent::Stop]);

        let heard = interpret(&vocabulary(), "fin, bien", Phase::Trace);
        assert_eq!(
            heard.events,
            [
                TeachingEvent::Qualify {
                    qualifier: Qualifier::Good,
                    reward: 10.0,
                },
                TeachingEvent::Stop,
            ]
        );
    }

    #[test]
    fn a_lone_qualifier_during_a_trace_is_still_a_qualify_event() {
        let heard = interpret(&vocabulary(), "bien", Phase::Trace);
        assert_eq!(heard.kind, InterpretationKind::Qualifier);
        assert_eq!(
            heard.events,
            [TeachingEvent::Qualify {
                qualifier: Qualifier::Good,
                reward: 10.0,
            }]
        );
    }

    #[test]
    fn a_command_during_a_trace_is_a_command_event() {
        let heard = interpret(&vocabulary(), "derecha", Phase::Trace);
        assert_eq!(
            heard.events,
            [TeachingEvent::Command {
                action: Action::Right,
                qualifier: None,
            }]
        );
    }

    #[test]
    fn words_are_interpreted_but_yield_no_events_when_idle() {
        let heard = interpret(&vocabulary(), "bien, izquierda", Phase::Idle);
        assert_eq!(heard.kind, InterpretationKind::Command);
        assert_eq!(heard.action, Some(CommandWord::Action(Action::Left)));
        assert_eq!(heard.qualifier, Some(Qualifier::Good));
        assert_eq!(heard.reward, Some(10.0));
        assert!(heard.events.is_empty());
        let heard = interpret(&vocabulary(), "fin", Phase::Idle);
        assert_eq!(heard.action, Some(CommandWord::Stop));
        assert!(heard.events.is_empty());
    }

    #[test]
    fn an_evaluated_robot_obeys_commands_but_learns_no_rewards() {
        let heard = interpret(&vocabulary(), "bien, izquierda", Phase::Evaluate);
        assert_eq!(heard.qualifier, Some(Qualifier::Good));
        assert_eq!(
            heard.events,
            [TeachingEvent::Command {
                action: Action::Left,
                qualifier: None,
            }]
        );
        let heard = interpret(&vocabulary(), "fin", Phase::Evaluate);
        assert_eq!(heard.events, [TeachingEvent::Stop]);
        let heard = interpret(&vocabulary(), "bien", Phase::Evaluate);
        assert!(heard.events.is_empty());
    }

    #[test]
    fn the_last_command_and_the_last_qualifier_win() {
        // The "no" between the two commands corrects the teacher's own
        // words: it is dropped, not a judgement of the robot.
        let heard = interpret(&vocabulary(), "izquierda, no, derecha", Phase::Learn);
        assert_eq!(heard.words, ["izquierda", "derecha"]);
        assert_eq!(heard.action, Some(CommandWord::Action(Action::Right)));
        assert_eq!(heard.qualifier, None);
        assert_eq!(
            heard.events,
            [TeachingEvent::Command {
                action: Action::Right,
                qualifier: None,
            }]
        );
        let heard = interpret(&vocabulary(), "mal... bien", Phase::Learn);
        assert_eq!(heard.qualifier, Some(Qualifier::Good));
        assert_eq!(heard.reward, Some(10.0));
    }

    #[test]
    fn stop_said_last_overrides_an_earlier_action() {
        let heard = interpret(&vocabulary(), "izquierda fin", Phase::Trace);
        assert_eq!(heard.action, Some(CommandWord::Stop));
        assert_eq!(heard.events, [TeachingEvent::Stop]);
    }

    #[test]
    fn an_overridden_reward_said_with_a_command_goes_out_as_its_own_qualify_event() {
        let heard = interpret(&vocabulary(), "genial, izquierda", Phase::Learn);
        assert_eq!(heard.qualifier, Some(Qualifier::Excellent));
        assert_eq!(heard.reward, Some(30.0));
        assert_eq!(
            heard.events,
            [
                TeachingEvent::Qualify {
                    qualifier: Qualifier::Excellent,
                    reward: 30.0,
                },
                TeachingEvent::Command {
                    action: Action::Left,
                    qualifier: None,
                },
            ]
        );
    }

    const LEFT: TeachingEvent = TeachingEvent::Command {
        action: Action::Left,
        qualifier: None,
    };

    #[test]
    fn forget_alone_is_one_forget_event_that_judges_nothing() {
        for phase in [Phase::Trace, Phase::Learn] {
            let heard = interpret(&vocabulary(), "¡Olvídalo!", phase);
            assert_eq!(heard.kind, InterpretationKind::Forget);
            assert_eq!(heard.words, ["olvidalo"]);
            assert_eq!(
                (heard.action, heard.qualifier, heard.reward),
                (None, None, None)
            );
            assert_eq!(heard.events, [TeachingEvent::Forget]);
        }
    }

    #[test]
    fn a_qualifier_said_with_forget_is_dropped_so_no_forget_that_does_not_punish() {
        for text in [
            "no, olvida eso",
            "olvida eso, bien",
            "mal... olvídalo, genial",
        ] {
            let heard = interpret(&vocabulary(), text, Phase::Learn);
            assert_eq!(heard.kind, InterpretationKind::Forget, "{text:?}");
            assert_eq!((heard.qualifier, heard.reward), (None, None), "{text:?}");
            assert_eq!(heard.events, [TeachingEvent::Forget], "{text:?}");
        }
        // The words are still reported as heard.
        let heard = interpret(&vocabulary(), "no, olvida eso", Phase::Learn);
        assert_eq!(heard.words, ["no", "olvida eso"]);
    }

    #[test]
    fn a_command_after_forget_applies_after_it() {
        let heard = interpret(&vocabulary(), "olvida eso, a la izquierda", Phase::Trace);
        assert_eq!(heard.kind, InterpretationKind::Forget);
        assert_eq!(heard.action, Some(CommandWord::Action(Action::Left)));
        assert_eq!(heard.events, [TeachingEvent::Forget, LEFT]);
        let heard = interpret(&vocabulary(), "olvida eso, bien, fin", Phase::Learn);
        assert_eq!(heard.action, Some(CommandWord::Stop));
        assert_eq!(heard.events, [TeachingEvent::Forget, TeachingEvent::Stop]);
    }

    #[test]
    fn forget_after_a_command_of_its_utterance_takes_back_that_command_only() {
        // Nothing earlier is undone, and the command is not applied.
        let heard = interpret(&vocabulary(), "derecha... no, olvídalo", Phase::Trace);
        assert_eq!(heard.kind, InterpretationKind::Forget);
        assert_eq!(heard.action, None);
        assert!(heard.events.is_empty(), "{:?}", heard.events);
        // A command after the retraction still goes out, alone.
        let heard = interpret(
            &vocabulary(),
            "derecha, olvida eso, izquierda",
            Phase::Trace,
        );
        assert_eq!(heard.action, Some(CommandWord::Action(Action::Left)));
        assert_eq!(heard.events, [LEFT]);
        // A forget before the command and one after: the first undoes an
        // earlier event, the second takes the command back.
        let heard = interpret(
            &vocabulary(),
            "olvida eso, izquierda, olvídalo",
            Phase::Trace,
        );
        assert_eq!(heard.action, None);
        assert_eq!(heard.events, [TeachingEvent::Forget]);
    }

    #[test]
    fn forget_said_twice_in_a_row_undoes_one_event() {
        let heard = interpret(&vocabulary(), "olvida eso, olvídalo", Phase::Learn);
        assert_eq!(heard.words, ["olvida eso", "olvidalo"]);
        assert_eq!(heard.events, [TeachingEvent::Forget]);
        let heard = interpret(&vocabulary(), "olvida eso, no, olvida eso", Phase::Learn);
        assert_eq!(heard.events, [TeachingEvent::Forget]);
    }

    #[test]
    fn an_evaluated_robot_can_forget_a_command_and_an_idle_one_applies_nothing() {
        let heard = interpret(&vocabulary(), "bien, olvida eso", Phase::Evaluate);
        assert_eq!(heard.kind, InterpretationKind::Forget);
        assert_eq!(heard.events, [TeachingEvent::Forget]);
        let heard = interpret(&vocabulary(), "olvida eso, izquierda", Phase::Evaluate);
        assert_eq!(heard.events, [TeachingEvent::Forget, LEFT]);
        let heard = interpret(&vocabulary(), "olvida eso, izquierda", Phase::Idle);
        assert_eq!(heard.kind, InterpretationKind::Forget);
        assert_eq!(heard.action, Some(CommandWord::Action(Action::Left)));
        assert!(heard.events.is_empty());
    }

    #[test]
    fn a_forget_heard_below_the_threshold_is_uncertain_and_undoes_nothing() {
        let words = heard(&[("olvida", 0.3), ("eso", 0.9)]);
        let heard = interpret_heard(&vocabulary(), "olvida eso", &words, Phase::Learn, 0.5);
        assert_eq!(heard.kind, InterpretationKind::Uncertain);
        assert!(heard.events.is_empty());
        let guess = heard.guess.expect("a guess");
        assert_eq!(guess.kind, InterpretationKind::Forget);
        assert_eq!(guess.confidence, 0.3);
    }

    #[test]
    fn nothing_of_interest_is_unknown_with_no_events() {
        let heard = interpret(&vocabulary(), "¿qué hora es?", Phase::Learn);
        assert_eq!(heard.kind, InterpretationKind::Unknown);
        assert!(heard.words.is_empty());
        assert_eq!(
            (heard.action, heard.qualifier, heard.reward),
            (None, None, None)
        );
        assert!(heard.events.is_empty());
        assert_eq!(
            interpret(&vocabulary(), "", Phase::Trace).kind,
            InterpretationKind::Unknown
        );
    }

    fn heard(words: &[(&str, f64)]) -> Vec<HeardWord> {
        words
            .iter()
            .map(|(text, confidence)| HeardWord {
                text: (*text).to_owned(),
                confidence: *confidence,
            })
            .collect()
    }

    #[test]
    fn a_word_of_interest_heard_below_the_threshold_is_uncertain_and_applies_nothing() {
        let words = heard(&[("ahora", 0.9), ("izquierda", 0.4)]);
        let heard = interpret_heard(&vocabulary(), "ahora izquierda", &words, Phase::Learn, 0.5);
        assert_eq!(heard.kind, InterpretationKind::Uncertain);
        assert_eq!(heard.words, ["izquierda"]);
        assert_eq!(
            (heard.action, heard.qualifier, heard.reward),
            (None, None, None)
        );
        assert!(heard.events.is_empty());
        assert_eq!(
            heard.guess,
            Some(Guess {
                kind: InterpretationKind::Command,
                action: Some(CommandWord::Action(Action::Left)),
                qualifier: None,
                confidence: 0.4,
            })
        );
    }

    #[test]
    fn words_of_interest_heard_at_or_above_the_threshold_apply_as_a_transcript_would() {
        // The low confidence of "ahora", no word of interest, does not matter.
        let words = heard(&[("ahora", 0.1), ("bien", 0.5), ("izquierda", 0.8)]);
        let text = "ahora bien izquierda";
        let heard = interpret_heard(&vocabulary(), text, &words, Phase::Learn, 0.5);
        assert_eq!(heard, interpret(&vocabulary(), text, Phase::Learn));
        assert_eq!(heard.guess, None);
    }

    #[test]
    fn the_least_sure_word_of_interest_decides() {
        let words = heard(&[("bien", 0.95), ("izquierda", 0.3)]);
        let heard = interpret_heard(&vocabulary(), "bien izquierda", &words, Phase::Learn, 0.5);
        assert_eq!(heard.kind, InterpretationKind::Uncertain);
        let guess = heard.guess.expect("a guess");
        assert_eq!(guess.qualifier, Some(Qualifier::Good));
        assert_eq!(guess.confidence, 0.3);
    }

    #[test]
    fn an_unsure_utterance_without_words_of_interest_stays_unknown() {
        let words = heard(&[("hola", 0.1)]);
        let heard = interpret_heard(&vocabulary(), "hola", &words, Phase::Learn, 0.5);
        assert_eq!(heard.kind, InterpretationKind::Unknown);
        assert_eq!(heard.guess, None);
    }

    #[test]
    fn phases_and_kinds_have_wire_names() {
        for phase in Phase::ALL {
            assert_eq!(Phase::from_name(phase.name()), Some(phase));
        }
        assert_eq!(InterpretationKind::Command.name(), "command");
        assert_eq!(InterpretationKind::Qualifier.name(), "qualifier");
        assert_eq!(InterpretationKind::Forget.name(), "forget");
        assert_eq!(InterpretationKind::Unknown.name(), "unknown");
        assert_eq!(InterpretationKind::Uncertain.name(), "uncertain");
    }
}
