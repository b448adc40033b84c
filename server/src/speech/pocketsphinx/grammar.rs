//! The JSGF grammar of one stream, generated from the session's phrases, and
//! the words it adds to the dictionary.
//!
//! ```text
//! #JSGF V1.0;
//! grammar teachbot;
//! <phrase> = turn left | good | that's it | ... ;
//! <noise> = _noise_ | _speech_ | _f_ | _s_ | _sh_ | _hh_ ;
//! public <utterance> = [ <phrase> ( _pause_ <phrase> )* ] | ( <noise> )+ ;
//! ```
//!
//! Why this shape:
//! - A sequence of phrases, so "good, turn left" is heard whole; the
//!   interpreter keeps the last command and the last qualifier.
//! - Phrases of a sequence are separated by `_pause_`, a word of five
//!   silence phones (at least 150 ms). Without it the decoder readily explains
//!   a drawn-out last syllable as one more phrase ("wrong" heard as "wrong
//!   awful"); with it a second phrase needs a real pause, as a comma gives.
//! - The whole utterance is optional, so silence and fillers alone decode to
//!   nothing instead of the nearest phrase.
//! - `<noise>`, a loop of noise-like phones, is the garbage alternative: hiss
//!   and rumble that the voice activity detector took for speech are
//!   explained by it rather than forced onto a phrase ("enough" ends in a
//!   hiss).

use super::dictionary::{phrase_words, Dictionary};

/// A word the grammar adds to the dictionary; never part of a result.
#[derive(Clone, Copy, Debug)]
pub(super) struct GrammarWord {
    /// How the grammar and the decoder's output spell it. The underscores
    /// keep it apart from every dictionary word.
    pub word: &'static str,
    /// Its phones, from the acoustic model's phone set.
    pub phones: &'static str,
}

/// The pause that separates two phrases of one utterance: five silence
/// phones, three frames each at least, so 150 ms or more.
pub(super) const PAUSE_WORD: GrammarWord = GrammarWord {
    word: "_pause_",
    phones: "SIL SIL SIL SIL SIL",
};

/// The garbage loop: the model's noise and speech-noise phones, and the
/// fricatives that white noise resembles most.
pub(super) const NOISE_WORDS: [GrammarWord; 6] = [
    GrammarWord {
        word: "_noise_",
        phones: "+NSN+",
    },
    GrammarWord {
        word: "_speech_",
        phones: "+SPN+",
    },
    GrammarWord {
        word: "_f_",
        phones: "F",
    },
    GrammarWord {
        word: "_s_",
        phones: "S",
    },
    GrammarWord {
        word: "_sh_",
        phones: "SH",
    },
    GrammarWord {
        word: "_hh_",
        phones: "HH",
    },
];

/// Every word the grammar adds.
pub(super) fn grammar_words() -> impl Iterator<Item = GrammarWord> {
    std::iter::once(PAUSE_WORD).chain(NOISE_WORDS)
}

/// Whether a word of the decoder's output is a spoken word to report: not a
/// filler (`<s>`, `</s>`, `<sil>`, `[NOISE]`, ...), not a word of this grammar,
/// not a null transition.
pub(super) fn is_spoken_word(word: &str) -> bool {
    let is_filler = (word.starts_with('<') && word.ends_with('>'))
        || (word.starts_with('[') && word.ends_with(']'))
        || word == "(NULL)";
    let is_grammar_word = grammar_words().any(|added| added.word == word);
    !word.is_empty() && !is_filler && !is_grammar_word
}

/// The phrases that can be recognized, each as its dictionary spellings, and
/// the words of the others that the dictionary lacks.
#[derive(Debug, Default, PartialEq)]
pub(super) struct RecognizablePhrases {
    /// Distinct phrases, in the order given, each as dictionary spellings.
    pub phrases: Vec<Vec<String>>,
    /// Distinct words missing from the dictionary, lower case, in the order met.
    pub unknown_words: Vec<String>,
}

/// Sorts `phrases` into those every word of which the dictionary knows, and
/// the words it does not.
pub(super) fn recognizable_phrases(
    dictionary: &Dictionary,
    phrases: &[String],
) -> RecognizablePhrases {
    let mut recognizable = RecognizablePhrases::default();
    for phrase in phrases {
        let words = phrase_words(phrase);
        if words.is_empty() {
            continue;
        }
        let n_words = words.len();
        let mut spellings = Vec::with_capacity(n_words);
        for word in words {
            match dictionary.spelling(&word) {
                Some(spelling) => spellings.push(spelling),
                None if !recognizable.unknown_words.contains(&word) => {
                    recognizable.unknown_words.push(word)
                }
                None => {}
            }
        }
        let all_known = spellings.len() == n_words;
        if all_known && !recognizable.phrases.contains(&spellings) {
            recognizable.phrases.push(spellings);
        }
    }
    recognizable
}

/// The JSGF text for `phrases` (non-empty, words as the dictionary spells
/// them), in the shape the module describes.
pub(super) fn jsgf(phrases: &[Vec<String>]) -> String {
    let alternatives: Vec<String> = phrases.iter().map(|words| words.join(" ")).collect();
    let noise: Vec<&str> = NOISE_WORDS.iter().map(|added| added.word).collect();
    format!(
        "#JSGF V1.0;\n\
         grammar teachbot;\n\
         <phrase> = {};\n\
         <noise> = {};\n\
         public <utterance> = [ <phrase> ( {} <phrase> )* ] | ( <noise> )+ ;\n",
        alternatives.join("\n    | "),
        noise.join(" | "),
        PAUSE_WORD.word,
    )
}

/// The dictionary a stream's decoder loads: the words of `phrases`, with
/// every pronunciation, and the grammar's own words.
pub(super) fn dictionary_text(dictionary: &Dictionary, phrases: &[Vec<String>]) -> String {
    let mut words: Vec<&str> = phrases.iter().flatten().map(String::as_str).collect();
    words.sort_unstable();
    words.dedup();
    let mut text = dictionary.entries_of(words);
    for added in grammar_words() {
        text.push_str(&format!("{} {}\n", added.word, added.phones));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dictionary() -> Dictionary {
        Dictionary::parse(
            "turn T ER N\nleft L EH F T\ngood G UH D\nthat's DH AE T S\nit IH T\n\
             don't D OW N T\ndon't(2) D OW N\nstop S T AA P\n",
        )
    }

    fn strings(texts: &[&str]) -> Vec<String> {
        texts.iter().map(|text| (*text).to_owned()).collect()
    }

    #[test]
    fn phrases_with_a_word_missing_from_the_dictionary_are_dropped_and_the_word_reported() {
        let recognizable = recognizable_phrases(
            &dictionary(),
            &strings(&[
                "Turn left",
                "good",
                "flibbertigibbet",
                "good flibbertigibbet",
            ]),
        );
        assert_eq!(
            recognizable.phrases,
            vec![strings(&["turn", "left"]), strings(&["good"])]
        );
        assert_eq!(recognizable.unknown_words, strings(&["flibbertigibbet"]));
    }

    #[test]
    fn normalized_phrases_find_their_apostrophe_spelling() {
        // The vocabulary stores "that's it" as "thats it" and "don't stop" as "dont stop".
        let recognizable = recognizable_phrases(
            &dictionary(),
            &strings(&["thats it", "dont stop", "That\u{2019}s it"]),
        );
        assert_eq!(
            recognizable.phrases,
            vec![strings(&["that's", "it"]), strings(&["don't", "stop"])]
        );
        assert!(recognizable.unknown_words.is_empty());
    }

    #[test]
    fn the_grammar_lists_each_phrase_once_with_pauses_between_phrases_and_a_noise_loop() {
        let text = jsgf(&[strings(&["turn", "left"]), strings(&["good"])]);
        assert_eq!(
            text,
            "#JSGF V1.0;\ngrammar teachbot;\n<phrase> = turn left\n    | good;\n\
             <noise> = _noise_ | _speech_ | _f_ | _s_ | _sh_ | _hh_;\n\
             public <utterance> = [ <phrase> ( _pause_ <phrase> )* ] | ( <noise> )+ ;\n"
        );
    }

    #[test]
    fn the_stream_dictionary_holds_every_pronunciation_of_its_words_and_the_grammar_words() {
        let text = dictionary_text(
            &dictionary(),
            &[strings(&["don't", "stop"]), strings(&["stop"])],
        );
        assert_eq!(
            text,
            "don't D OW N T\ndon't(2) D OW N\nstop S T AA P\n\
             _pause_ SIL SIL SIL SIL SIL\n_noise_ +NSN+\n_speech_ +SPN+\n\
             _f_ F\n_s_ S\n_sh_ SH\n_hh_ HH\n"
        );
    }

    #[test]
    fn fillers_grammar_words_and_null_transitions_are_not_spoken_words() {
        for word in [
            "<s>", "</s>", "<sil>", "[NOISE]", "[SPEECH]", "(NULL)", "_pause_", "_f_", "",
        ] {
            assert!(!is_spoken_word(word), "{word}");
        }
        for word in ["left", "that's", "don't"] {
            assert!(is_spoken_word(word), "{word}");
        }
    }
}
