//! Tests of the built-in vocabulary files through the interpreter: the paper's
//! Table 1 in Spanish, its English equivalents, and the rules on real phrases.

use super::*;
use crate::learn::{Action, Qualifier, TeachingEvent};

const FORWARD: Meaning = Meaning::Command(CommandWord::Action(Action::Forward));
const BACKWARD: Meaning = Meaning::Command(CommandWord::Action(Action::Backward));
const LEFT: Meaning = Meaning::Command(CommandWord::Action(Action::Left));
const RIGHT: Meaning = Meaning::Command(CommandWord::Action(Action::Right));
const STOP: Meaning = Meaning::Command(CommandWord::Stop);
const EXCELLENT: Meaning = Meaning::Qualifier(Qualifier::Excellent);
const GOOD: Meaning = Meaning::Qualifier(Qualifier::Good);
const BAD: Meaning = Meaning::Qualifier(Qualifier::Bad);
const TERRIBLE: Meaning = Meaning::Qualifier(Qualifier::Terrible);
const GOAL: Meaning = Meaning::Qualifier(Qualifier::Goal);

/// Table 1 of the paper, row by row: the word, its short phrase, and the
/// meaning of the row ("Fin, Final" is two words of one row).
const TABLE_1: [(&str, &str, Meaning); 10] = [
    ("Avanzar", "Hacia adelante", FORWARD),
    ("Regresar", "Hacia atrás", BACKWARD),
    ("Izquierda", "Gira a la izquierda", LEFT),
    ("Derecha", "Ve a tu derecha", RIGHT),
    ("Fin", "Para ahí", STOP),
    ("Bien", "Sigue así", GOOD),
    ("Mal", "Por ahí no", BAD),
    ("Excelente", "Muy bien", EXCELLENT),
    ("Terrible", "Así no", TERRIBLE),
    ("Objetivo", "Hasta ahí", GOAL),
];

/// The rough English translations of Table 1, and a few synonyms per meaning.
const ENGLISH: [(&str, Meaning); 30] = [
    ("Forward", FORWARD),
    ("Move forward", FORWARD),
    ("Go ahead", FORWARD),
    ("Backward", BACKWARD),
    ("Move backwards", BACKWARD),
    ("Go back", BACKWARD),
    ("Left", LEFT),
    ("Turn to your left", LEFT),
    ("Turn left", LEFT),
    ("Right", RIGHT),
    ("Go to your right", RIGHT),
    ("Turn right", RIGHT),
    ("End", STOP),
    ("Stop there", STOP),
    ("That's it", STOP),
    ("Good", GOOD),
    ("Keep like this", GOOD),
    ("Well done", GOOD),
    ("Bad", BAD),
    ("Not that way", BAD),
    ("Wrong", BAD),
    ("Excellent", EXCELLENT),
    ("Very good", EXCELLENT),
    ("Perfect", EXCELLENT),
    ("Terrible", TERRIBLE),
    ("Not like that", TERRIBLE),
    ("Awful", TERRIBLE),
    ("Goal", GOAL),
    ("Until there", GOAL),
    ("You made it", GOAL),
];

fn spanish() -> Vocabulary {
    Vocabulary::builtin("es").expect("Spanish is built in")
}

fn english() -> Vocabulary {
    Vocabulary::builtin("en").expect("English is built in")
}

/// The meaning `text` is understood to have: the command if there is one, else
/// the qualifier.
fn meaning_of(vocabulary: &Vocabulary, text: &str) -> Option<Meaning> {
    let heard = interpret(vocabulary, text, Phase::Learn);
    match (heard.action, heard.qualifier) {
        (Some(command), _) => Some(Meaning::Command(command)),
        (None, Some(qualifier)) => Some(Meaning::Qualifier(qualifier)),
        (None, None) => None,
    }
}

fn assert_meaning(vocabulary: &Vocabulary, text: &str, expected: Meaning) {
    assert_eq!(
        meaning_of(vocabulary, text),
        Some(expected),
        "{:?} should mean {}",
        text,
        expected.name()
    );
}

#[test]
fn every_word_and_short_phrase_of_table_1_means_its_row() {
    let spanish = spanish();
    for (word, phrase, meaning) in TABLE_1 {
        assert_meaning(&spanish, word, meaning);
        assert_meaning(&spanish, phrase, meaning);
    }
    // The second word of the "Fin, Final" row.
    assert_meaning(&spanish, "Final", STOP);
}

#[test]
fn table_1_qualifiers_carry_the_papers_rewards() {
    let spanish = spanish();
    for (text, reward) in [
        ("Excelente", 50.0),
        ("Muy bien", 50.0),
        ("Bien", 10.0),
        ("Sigue así", 10.0),
        ("Mal", -10.0),
        ("Por ahí no", -10.0),
        ("Terrible", -50.0),
        ("Así no", -50.0),
        ("Objetivo", 100.0),
        ("Hasta ahí", 100.0),
    ] {
        assert_eq!(
            interpret(&spanish, text, Phase::Learn).reward,
            Some(reward),
            "{text}"
        );
    }
}

#[test]
fn every_table_1_entry_is_found_inside_a_longer_sentence() {
    let spanish = spanish();
    for (word, phrase, meaning) in TABLE_1 {
        for said in [word, phrase] {
            let sentence = format!("bueno, ahora {} por favor", said.to_lowercase());
            assert_meaning(&spanish, &sentence, meaning);
        }
    }
    let heard = interpret(
        &spanish,
        "bueno, ahora gira a la izquierda por favor",
        Phase::Learn,
    );
    assert_eq!(heard.words, ["gira a la izquierda"]);
    assert_eq!(heard.qualifier, None);
}

#[test]
fn table_1_matches_with_or_without_accents_and_in_any_case() {
    let spanish = spanish();
    for (text, meaning) in [
        ("hacia atras", BACKWARD),
        ("HACIA ATRÁS", BACKWARD),
        ("atras", BACKWARD),
        ("atrás", BACKWARD),
        ("para ahi", STOP),
        ("sigue asi", GOOD),
        ("por ahi no", BAD),
        ("asi no", TERRIBLE),
        ("hasta ahi", GOAL),
        ("¡Párate!", STOP),
        ("parate", STOP),
    ] {
        assert_meaning(&spanish, text, meaning);
    }
}

#[test]
fn english_equivalents_of_table_1_mean_the_same() {
    let english = english();
    for (text, meaning) in ENGLISH {
        assert_meaning(&english, text, meaning);
        let sentence = format!("okay now {} please", text.to_lowercase());
        assert_meaning(&english, &sentence, meaning);
    }
}

#[test]
fn the_longest_phrase_wins_where_phrases_overlap() {
    let spanish = spanish();
    let heard = interpret(&spanish, "muy bien", Phase::Learn);
    assert_eq!(heard.qualifier, Some(Qualifier::Excellent));
    assert_eq!(heard.reward, Some(50.0));
    assert_eq!(heard.words, ["muy bien"]);
    assert_eq!(
        interpret(&spanish, "hacia atrás", Phase::Learn).words,
        ["hacia atras"]
    );
    assert_eq!(
        interpret(&spanish, "por ahí no", Phase::Learn).words,
        ["por ahi no"]
    );

    let english = english();
    assert_meaning(&english, "very good", EXCELLENT);
    assert_meaning(&english, "that's right", GOOD);
    assert_meaning(&english, "not bad", GOOD);
    // "eso es" is praise, "eso es todo" ends the lesson.
    assert_meaning(&spanish, "eso es", GOOD);
    assert_meaning(&spanish, "eso es todo", STOP);
    assert_meaning(&english, "that's all", STOP);
}

#[test]
fn negative_phrases_stay_negative() {
    let spanish = spanish();
    assert_meaning(&spanish, "no", BAD);
    assert_meaning(&spanish, "¡No!", BAD);
    assert_meaning(&spanish, "así no", TERRIBLE);
    assert_meaning(&spanish, "por ahí no", BAD);
    // "muy mal" holds nothing good: it is terrible, never "muy" + good.
    let heard = interpret(&spanish, "muy mal", Phase::Learn);
    assert_eq!(heard.qualifier, Some(Qualifier::Terrible));
    assert_eq!(heard.reward, Some(-50.0));
}

#[test]
fn a_negation_before_praise_is_read_as_bad() {
    let spanish = spanish();
    for text in [
        "no está bien",
        "eso no está bien",
        "no lo estás haciendo bien",
        "no muy bien",
        "nunca bien",
    ] {
        let heard = interpret(&spanish, text, Phase::Learn);
        assert_eq!(heard.qualifier, Some(Qualifier::Bad), "{text}");
        assert_eq!(heard.reward, Some(-10.0), "{text}");
    }
    assert_eq!(
        interpret(&spanish, "no está bien", Phase::Learn).words,
        ["no esta bien"]
    );

    let english = english();
    for text in [
        "not good",
        "that's not good",
        "not very good",
        "it isn't good",
    ] {
        assert_meaning(&english, text, BAD);
    }
    // A double negative that means praise is a phrase of its own.
    assert_meaning(&spanish, "no está mal", GOOD);
}

#[test]
fn a_negated_goal_pays_nothing() {
    let spanish = spanish();
    let heard = interpret(&spanish, "todavía no es el objetivo", Phase::Learn);
    assert_eq!(heard.kind, InterpretationKind::Unknown);
    assert!(heard.events.is_empty());
}

#[test]
fn words_of_interest_inside_other_words_are_not_found() {
    let spanish = spanish();
    for text in [
        "bienvenido",
        "malvado",
        "finalmente",
        "izquierdista",
        "objetivamente",
    ] {
        assert_eq!(
            interpret(&spanish, text, Phase::Learn).kind,
            InterpretationKind::Unknown,
            "{text}"
        );
    }
    let english = english();
    for text in [
        "leftover",
        "goodbye",
        "badge",
        "stopwatch",
        "backpack",
        "greatness",
    ] {
        assert_eq!(
            interpret(&english, text, Phase::Learn).kind,
            InterpretationKind::Unknown,
            "{text}"
        );
    }
}

#[test]
fn para_and_alto_mean_stop_only_on_their_own() {
    let spanish = spanish();
    assert_meaning(&spanish, "¡Para!", STOP);
    assert_meaning(&spanish, "alto", STOP);
    assert_meaning(&spanish, "gira a la derecha para entrar", RIGHT);
    assert_eq!(
        interpret(&spanish, "habla más alto", Phase::Learn).kind,
        InterpretationKind::Unknown
    );
    // "para" inside a longer phrase still counts as that phrase.
    assert_meaning(&spanish, "para atrás", BACKWARD);
    // A filler word is not praise.
    let heard = interpret(&spanish, "bueno, avanza", Phase::Learn);
    assert_eq!(heard.qualifier, None);
}

#[test]
fn a_command_with_a_qualifier_while_learning_carries_both() {
    let heard = interpret(&spanish(), "bien, a la izquierda", Phase::Learn);
    assert_eq!(heard.kind, InterpretationKind::Command);
    assert_eq!(
        heard.events,
        [TeachingEvent::Command {
            action: Action::Left,
            qualifier: Some(Qualifier::Good),
        }]
    );
}

#[test]
fn stop_words_end_a_trace() {
    let spanish = spanish();
    for text in ["fin", "final", "para ahí", "detente", "basta", "para"] {
        let heard = interpret(&spanish, text, Phase::Trace);
        assert_eq!(heard.action, Some(CommandWord::Stop), "{text}");
        assert_eq!(heard.events, [TeachingEvent::Stop], "{text}");
    }
    let heard = interpret(&english(), "stop there", Phase::Trace);
    assert_eq!(heard.events, [TeachingEvent::Stop]);
}

#[test]
fn a_goal_during_a_trace_is_a_qualify_event_worth_one_hundred() {
    let heard = interpret(&spanish(), "¡hasta ahí!", Phase::Trace);
    assert_eq!(heard.kind, InterpretationKind::Qualifier);
    assert_eq!(
        heard.events,
        [TeachingEvent::Qualify {
            qualifier: Qualifier::Goal,
            reward: 100.0,
        }]
    );
}

#[test]
fn nothing_is_learned_while_evaluating() {
    for text in ["muy bien, avanza", "terrible", "fin"] {
        let heard = interpret(&spanish(), text, Phase::Evaluate);
        assert_ne!(heard.kind, InterpretationKind::Unknown, "{text}");
        assert!(
            !heard
                .events
                .iter()
                .any(|event| matches!(event, TeachingEvent::Qualify { .. })
                    || matches!(
                        event,
                        TeachingEvent::Command {
                            qualifier: Some(_),
                            ..
                        }
                    )),
            "{text}: {:?}",
            heard.events
        );
    }
}

#[test]
fn the_last_command_said_wins() {
    let heard = interpret(
        &spanish(),
        "a la izquierda, no, no, a la derecha",
        Phase::Learn,
    );
    assert_eq!(heard.action, Some(CommandWord::Action(Action::Right)));
    // The teacher corrected their own words: no judgement of the robot.
    assert_eq!(heard.qualifier, None);
    let heard = interpret(
        &english(),
        "turn left... no wait, go straight",
        Phase::Learn,
    );
    assert_eq!(heard.action, Some(CommandWord::Action(Action::Forward)));
}

#[test]
fn a_vocabulary_in_another_script_works_without_code() {
    let korean = Vocabulary::parse(
        r#"
        language = "ko"
        negations = ["안"]
        [[entry]]
        meaning = "forward"
        phrases = ["앞으로"]
        [[entry]]
        meaning = "left"
        phrases = ["왼쪽으로"]
        [[entry]]
        meaning = "good"
        phrases = ["좋아"]
        [[entry]]
        meaning = "stop"
        phrases = ["그만"]
        "#,
    )
    .expect("valid Korean vocabulary");
    assert_eq!(korean.language(), "ko");

    let heard = interpret(&korean, "좋아, 이제 앞으로 가!", Phase::Learn);
    assert_eq!(heard.kind, InterpretationKind::Command);
    assert_eq!(heard.words, ["좋아", "앞으로"]);
    assert_eq!(
        heard.events,
        [TeachingEvent::Command {
            action: Action::Forward,
            qualifier: Some(Qualifier::Good),
        }]
    );
    assert_meaning(&korean, "왼쪽으로", LEFT);
    assert_meaning(&korean, "좋아", GOOD);
    // A negation word is a whole word here too: "안 좋아" (not good) is bad.
    assert_meaning(&korean, "안 좋아", BAD);
    assert_eq!(
        interpret(&korean, "그만", Phase::Trace).events,
        [TeachingEvent::Stop]
    );
    // Whole words only: "좋아요" is a different word in this vocabulary.
    assert_eq!(
        interpret(&korean, "좋아요", Phase::Learn).kind,
        InterpretationKind::Unknown
    );
}

/// The action and qualifier `text` means in a learning episode.
fn action_and_qualifier(
    vocabulary: &Vocabulary,
    text: &str,
) -> (Option<CommandWord>, Option<Qualifier>) {
    let heard = interpret(vocabulary, text, Phase::Learn);
    (heard.action, heard.qualifier)
}

#[test]
fn words_of_interest_in_other_senses_mean_nothing() {
    let english = english();
    let left = Some(CommandWord::Action(Action::Left));
    let stop = Some(CommandWord::Stop);
    assert_eq!(
        action_and_qualifier(&english, "turn left right now"),
        (left, None)
    );
    assert_eq!(action_and_qualifier(&english, "right now"), (None, None));
    assert_eq!(
        action_and_qualifier(&english, "I'm going back home"),
        (None, None)
    );
    assert_eq!(
        action_and_qualifier(&english, "all right, turn left"),
        (left, None)
    );
    assert_eq!(
        action_and_qualifier(&english, "stop right there"),
        (stop, None)
    );
    // "Right" alone and "turn right" are still the action.
    assert_eq!(
        action_and_qualifier(&english, "turn right"),
        (Some(CommandWord::Action(Action::Right)), None)
    );
    let spanish = spanish();
    assert_eq!(action_and_qualifier(&spanish, "no sé"), (None, None));
    assert_eq!(
        action_and_qualifier(&spanish, "no sé, gira a la izquierda"),
        (left, None)
    );
}

#[test]
fn good_enough_never_stops_the_robot() {
    let english = english();
    assert_eq!(
        action_and_qualifier(&english, "that's not good enough"),
        (None, None)
    );
    assert_eq!(
        action_and_qualifier(&english, "that's not good enough, go left"),
        (Some(CommandWord::Action(Action::Left)), None)
    );
    assert_eq!(
        action_and_qualifier(&english, "that's good enough"),
        (None, None)
    );
    // "That's enough" still stops.
    assert_eq!(
        action_and_qualifier(&english, "that's enough"),
        (Some(CommandWord::Stop), None)
    );
}

#[test]
fn a_correction_between_two_commands_makes_the_later_win_without_judging_the_robot() {
    let english = english();
    let spanish = spanish();
    let left = Some(CommandWord::Action(Action::Left));
    assert_eq!(
        action_and_qualifier(&english, "go forward, no, left"),
        (left, None)
    );
    assert_eq!(
        interpret(&english, "go forward, no, left", Phase::Learn).events,
        [TeachingEvent::Command {
            action: Action::Left,
            qualifier: None
        }]
    );
    assert_eq!(
        action_and_qualifier(&spanish, "avanza, no, a la izquierda"),
        (left, None)
    );
    // A "no" before the only command, or after the last, judges the robot.
    assert_eq!(
        action_and_qualifier(&spanish, "no, a la derecha"),
        (
            Some(CommandWord::Action(Action::Right)),
            Some(Qualifier::Bad)
        )
    );
    assert_eq!(
        action_and_qualifier(&english, "turn left, no"),
        (left, Some(Qualifier::Bad))
    );
}

fn korean() -> Vocabulary {
    Vocabulary::builtin("ko").expect("Korean is built in")
}

/// The kind and events of `text` in a learning episode.
fn kind_and_events(
    vocabulary: &Vocabulary,
    text: &str,
) -> (InterpretationKind, Vec<TeachingEvent>) {
    let heard = interpret(vocabulary, text, Phase::Learn);
    (heard.kind, heard.events)
}

/// What a forget phrase followed by the unqualified command `action`
/// yields: the forget, then the command.
fn forget_then_command(action: Action) -> (InterpretationKind, Vec<TeachingEvent>) {
    (
        InterpretationKind::Forget,
        vec![
            TeachingEvent::Forget,
            TeachingEvent::Command {
                action,
                qualifier: None,
            },
        ],
    )
}

#[test]
fn every_forget_phrase_of_every_language_undoes_the_last_event() {
    let forget = (InterpretationKind::Forget, vec![TeachingEvent::Forget]);
    for (vocabulary, phrases, n_listed) in [
        (
            english(),
            &["Forget that", "forget it", "Undo that.", "scratch that"][..],
            4,
        ),
        (
            spanish(),
            &["Olvida eso", "olvídalo", "olvidalo", "Deshaz eso"][..],
            3,
        ),
        (korean(), &["잊어버려"][..], 1),
    ] {
        for phrase in phrases {
            assert_eq!(
                kind_and_events(&vocabulary, phrase),
                forget,
                "{}: {phrase:?}",
                vocabulary.language()
            );
        }
        let listed = vocabulary
            .phrases()
            .iter()
            .filter(|phrase| phrase.meaning == Meaning::Forget)
            .count();
        assert_eq!(listed, n_listed, "{}", vocabulary.language());
    }
}

#[test]
fn olvida_eso_inside_a_sentence_is_found_and_a_command_after_it_follows() {
    let spanish = spanish();
    let forget = (InterpretationKind::Forget, vec![TeachingEvent::Forget]);
    assert_eq!(kind_and_events(&spanish, "vale, olvida eso"), forget);
    assert_eq!(kind_and_events(&spanish, "no, no, olvídalo"), forget);
    assert_eq!(
        kind_and_events(&spanish, "olvida eso y gira a la izquierda"),
        forget_then_command(Action::Left)
    );
    // A command said just before is what it takes back.
    assert_eq!(
        kind_and_events(&spanish, "a la derecha... olvídalo"),
        (InterpretationKind::Forget, Vec::new())
    );
}

#[test]
fn forget_that_in_english_and_korean_follows_the_same_rules() {
    let english = english();
    let forget = (InterpretationKind::Forget, vec![TeachingEvent::Forget]);
    assert_eq!(kind_and_events(&english, "no no no, forget that"), forget);
    assert_eq!(
        kind_and_events(&english, "scratch that, turn right"),
        forget_then_command(Action::Right)
    );
    assert_eq!(
        kind_and_events(&english, "turn left... forget it"),
        (InterpretationKind::Forget, Vec::new())
    );
    // "don't forget" means nothing.
    assert_eq!(
        kind_and_events(&english, "don't forget that"),
        (InterpretationKind::Unknown, Vec::new())
    );
    let korean = korean();
    assert_eq!(kind_and_events(&korean, "아니야, 잊어버려"), forget);
    assert_eq!(
        kind_and_events(&korean, "잊어버려, 왼쪽"),
        forget_then_command(Action::Left)
    );
}
