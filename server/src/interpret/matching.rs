//! Finding the phrases of a vocabulary inside an utterance, the paper's
//! "interpreter designed to look for words of interest" (Section 3).
//!
//! Rules, applied to each clause of the normalized text:
//! - Whole words only: a phrase matches a run of whole words, so "bien" is not
//!   found in "bienvenido" nor "left" in "leftover".
//! - Left to right, longest first: at each word the longest phrase that starts
//!   there is taken and its words are consumed; where none starts, the word is
//!   skipped. So "muy bien" is excellent (not "muy" + good) and "por ahí no" is
//!   bad (not "no" alone).
//! - Negation: a negation word of the vocabulary that comes before a positive
//!   qualifier in the same clause, with at most [`NEGATION_MAX_GAP_WORDS`]
//!   words and no other phrase between them, negates it; so does a qualifier
//!   phrase that ends in a negation word ("eso no" in "eso no está bien"), which
//!   the negated phrase then takes in. A negated "good" or
//!   "excellent" becomes "bad" with the default reward of bad ("no está bien",
//!   "not very good": falling short of praise is a mild fault, not a terrible
//!   one). A negated "goal" is dropped ("todavía no es el objetivo" must not pay
//!   +100). The negation word is consumed with it, even where it is a phrase of
//!   its own ("no" is also bad), so one utterance does not count twice. Negative qualifiers and commands are never
//!   negated: "no, a la derecha" is how a teacher corrects the robot, and
//!   double negatives that mean praise ("no está mal", "not bad") are phrases
//!   of their own in the vocabulary files.
//! - Other senses: the vocabulary's `other_senses` ("right now", "back home",
//!   "no sé") are matched like phrases, longest first, and mean nothing.
//! - Self-correction: a "bad" qualifier between two commands of one
//!   utterance ("go forward, no, left") is dropped; the later command wins.
//! - "forget that" phrases are found like commands and are never negated;
//!   what they take back is [`super::interpretation`]'s rule.

use crate::learn::Qualifier;

use super::meaning::Meaning;
use super::normalize::split_clauses;
use super::vocabulary::{PhraseAt, Vocabulary};

/// The most words that may stand between a negation and the qualifier it
/// negates: three reaches "no lo estás haciendo bien".
pub const NEGATION_MAX_GAP_WORDS: usize = 3;

/// A phrase found in an utterance.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct FoundPhrase {
    /// The words matched, normalized and joined by single spaces; for a negated
    /// qualifier, from the negation to the end of the qualifier.
    pub words: String,
    /// What the words mean.
    pub meaning: Meaning,
    /// The qualifier's reward R_U; `None` for a command.
    pub reward: Option<f64>,
}

/// A found phrase and where it sits in its clause, in word indices.
struct Placed {
    found: FoundPhrase,
    start: usize,
    end: usize,
}

/// Every phrase of `vocabulary` found in `text`, in the order spoken, less
/// the teacher's corrections of their own words ([`without_self_corrections`]).
pub(super) fn find_phrases(vocabulary: &Vocabulary, text: &str) -> Vec<FoundPhrase> {
    let found: Vec<FoundPhrase> = split_clauses(text)
        .iter()
        .flat_map(|clause| find_phrases_in_clause(vocabulary, clause))
        .map(|placed| placed.found)
        .collect();
    without_self_corrections(found)
}

/// `found` without the "bad" qualifiers that stand between two commands:
/// in "go forward, no, left" the "no" corrects the teacher's own words, not
/// the robot, which has done nothing yet; the later command wins (the
/// interpreter keeps the last one) and no reward is given. A "no" after the
/// last command, or before the only one ("no, a la derecha"), still judges
/// the robot.
fn without_self_corrections(found: Vec<FoundPhrase>) -> Vec<FoundPhrase> {
    let is_command = |phrase: &FoundPhrase| matches!(phrase.meaning, Meaning::Command(_));
    let mut kept = Vec::with_capacity(found.len());
    for (phrase_idx, phrase) in found.iter().enumerate() {
        let corrects_own_words = phrase.meaning == Meaning::Qualifier(Qualifier::Bad)
            && found[..phrase_idx].iter().any(is_command)
            && found[phrase_idx + 1..].iter().any(is_command);
        if !corrects_own_words {
            kept.push(phrase.clone());
        }
    }
    kept
}

fn find_phrases_in_clause(vocabulary: &Vocabulary, clause: &[String]) -> Vec<Placed> {
    let mut placed: Vec<Placed> = Vec::new();
    let mut word_idx = 0;
    while word_idx < clause.len() {
        let Some((n_words, phrase_at)) = vocabulary.longest_phrase_at(clause, word_idx) else {
            word_idx += 1;
            continue;
        };
        let start = word_idx;
        let end = word_idx + n_words;
        word_idx = end;
        let PhraseAt::Meaning(phrase) = phrase_at else {
            // Words of interest in another sense ("right now"): nothing.
            continue;
        };
        let found = FoundPhrase {
            words: clause[start..end].join(" "),
            meaning: phrase.meaning,
            reward: phrase.reward,
        };

        let effect = match phrase.meaning {
            Meaning::Qualifier(qualifier) => negation_effect(qualifier),
            Meaning::Command(_) | Meaning::Forget => NegationEffect::Unaffected,
        };
        let negation = match effect {
            NegationEffect::Unaffected => None,
            NegationEffect::Becomes(_) | NegationEffect::Dropped => {
                negation_before(vocabulary, clause, start, placed.last())
            }
        };
        let Some(negation) = negation else {
            placed.push(Placed { found, start, end });
            continue;
        };
        if negation.absorbs_previous {
            placed.pop();
        }
        if let NegationEffect::Becomes(negated) = effect {
            placed.push(Placed {
                found: FoundPhrase {
                    words: clause[negation.start..end].join(" "),
                    meaning: Meaning::Qualifier(negated),
                    reward: Some(negated.reward()),
                },
                start: negation.start,
                end,
            });
        }
    }
    placed
}

/// A negation found before a qualifier.
struct Negation {
    /// Index in the clause of the first word the negated qualifier spans: the
    /// negation word, or the start of the phrase that ends in it.
    start: usize,
    /// The negation word ends the previous found phrase ("no", "eso no"), which
    /// the negated qualifier replaces.
    absorbs_previous: bool,
}

/// The nearest negation before word `qualifier_start`: looks back at most
/// [`NEGATION_MAX_GAP_WORDS`] + 1 words and stops at the previous found phrase,
/// which supplies the negation only if it is a qualifier ending in a negation
/// word.
fn negation_before(
    vocabulary: &Vocabulary,
    clause: &[String],
    qualifier_start: usize,
    previous: Option<&Placed>,
) -> Option<Negation> {
    let earliest = qualifier_start.saturating_sub(NEGATION_MAX_GAP_WORDS + 1);
    for word_idx in (earliest..qualifier_start).rev() {
        let is_negation = vocabulary.is_negation(&clause[word_idx]);
        if let Some(previous) = previous.filter(|previous| word_idx < previous.end) {
            let ends_in_negation = is_negation && word_idx + 1 == previous.end;
            let is_qualifier = matches!(previous.found.meaning, Meaning::Qualifier(_));
            return (ends_in_negation && is_qualifier).then_some(Negation {
                start: previous.start,
                absorbs_previous: true,
            });
        }
        if is_negation {
            return Some(Negation {
                start: word_idx,
                absorbs_previous: false,
            });
        }
    }
    None
}

/// What a negation before a qualifier does to it.
#[derive(Clone, Copy, Debug, PartialEq)]
enum NegationEffect {
    /// The qualifier is replaced by this one.
    Becomes(Qualifier),
    /// The qualifier is dropped.
    Dropped,
    /// A negation does not change it; none is looked for.
    Unaffected,
}

/// Praise negated is bad, a negated goal is dropped, and negative qualifiers
/// stay as they are.
fn negation_effect(qualifier: Qualifier) -> NegationEffect {
    match qualifier {
        Qualifier::Excellent | Qualifier::Good => NegationEffect::Becomes(Qualifier::Bad),
        Qualifier::Goal => NegationEffect::Dropped,
        Qualifier::Bad | Qualifier::Terrible => NegationEffect::Unaffected,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interpret::CommandWord;
    use crate::learn::Action;

    /// A small vocabulary for the rules, independent of the built-in files.
    fn vocabulary() -> Vocabulary {
        Vocabulary::parse(
            r#"
            language = "es"
            negations = ["no", "nunca"]
            [[entry]]
            meaning = "left"
            phrases = ["izquierda", "a la izquierda"]
            [[entry]]
            meaning = "good"
            phrases = ["bien", "no está mal"]
            [[entry]]
            meaning = "excellent"
            phrases = ["muy bien"]
            [[entry]]
            meaning = "bad"
            phrases = ["mal", "no", "por ahí no"]
            [[entry]]
            meaning = "goal"
            phrases = ["objetivo"]
            "#,
        )
        .expect("valid vocabulary")
    }

    fn found(text: &str) -> Vec<(String, &'static str)> {
        find_phrases(&vocabulary(), text)
            .into_iter()
            .map(|phrase| (phrase.words, phrase.meaning.name()))
            .collect()
    }

    fn pairs(expected: &[(&str, &'static str)]) -> Vec<(String, &'static str)> {
        expected
            .iter()
            .map(|&(words, meaning)| (words.to_owned(), meaning))
            .collect()
    }

    #[test]
    fn finds_phrases_in_order_and_skips_other_words() {
        assert_eq!(
            found("bueno, ahora a la izquierda, muy bien"),
            pairs(&[("a la izquierda", "left"), ("muy bien", "excellent")])
        );
    }

    #[test]
    fn matches_whole_words_only() {
        assert!(found("bienvenido izquierdas").is_empty());
    }

    #[test]
    fn the_longest_phrase_wins_and_consumes_its_words() {
        assert_eq!(found("por ahí no"), pairs(&[("por ahi no", "bad")]));
        assert_eq!(found("muy bien"), pairs(&[("muy bien", "excellent")]));
    }

    #[test]
    fn a_negation_before_praise_makes_it_bad_with_the_default_reward() {
        let phrases = find_phrases(&vocabulary(), "no está bien");
        assert_eq!(
            phrases,
            [FoundPhrase {
                words: "no esta bien".to_owned(),
                meaning: Meaning::Qualifier(Qualifier::Bad),
                reward: Some(-10.0),
            }]
        );
        assert_eq!(found("nunca muy bien"), pairs(&[("nunca muy bien", "bad")]));
        assert_eq!(
            found("no lo estás haciendo bien"),
            pairs(&[("no lo estas haciendo bien", "bad")])
        );
    }

    #[test]
    fn a_negation_too_far_away_or_behind_another_phrase_does_not_count() {
        // Four words between "no" and "bien".
        assert_eq!(
            found("no sé si lo haces bien"),
            pairs(&[("no", "bad"), ("bien", "good")])
        );
        // A command stands between them.
        assert_eq!(
            found("no a la izquierda bien"),
            pairs(&[("no", "bad"), ("a la izquierda", "left"), ("bien", "good")])
        );
        // A negation inside a longer phrase, not at its end, does not count.
        assert_eq!(
            found("no está mal bien"),
            pairs(&[("no esta mal", "good"), ("bien", "good")])
        );
    }

    #[test]
    fn a_qualifier_phrase_ending_in_a_negation_negates_the_praise_after_it() {
        assert_eq!(
            found("por ahí no bien"),
            pairs(&[("por ahi no bien", "bad")])
        );
    }

    #[test]
    fn a_negation_does_not_reach_across_punctuation() {
        assert_eq!(found("no, bien"), pairs(&[("no", "bad"), ("bien", "good")]));
    }

    #[test]
    fn a_negated_goal_is_dropped_with_its_negation() {
        assert!(found("todavía no es el objetivo").is_empty());
        assert_eq!(found("objetivo"), pairs(&[("objetivo", "goal")]));
    }

    #[test]
    fn negative_qualifiers_and_commands_are_not_negated() {
        assert_eq!(found("no mal"), pairs(&[("no", "bad"), ("mal", "bad")]));
        assert_eq!(found("no está mal"), pairs(&[("no esta mal", "good")]));
        let phrases = find_phrases(&vocabulary(), "no izquierda");
        assert_eq!(
            phrases[1].meaning,
            Meaning::Command(CommandWord::Action(Action::Left))
        );
    }
}
