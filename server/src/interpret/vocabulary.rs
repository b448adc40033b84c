//! Vocabularies: per-language data files that say which phrases mean which
//! command or qualifier, or "forget that". Spanish (the paper's language,
//! its Table 1), English and Korean are built in; any other file of the same
//! shape adds a language without code.
//!
//! ```toml
//! language = "es"
//! negations = ["no", "nunca"]      # optional; single words, see `interpret`
//! other_senses = ["no sé"]         # optional; phrases that mean nothing
//! [[entry]]
//! meaning = "forward"              # forward|backward|left|right|stop|excellent|good|bad|terrible|goal|forget
//! phrases = ["avanzar", "hacia adelante"]
//! [[entry]]
//! meaning = "good"
//! phrases = ["bien", "sigue así"]
//! reward = 10.0                    # optional, qualifiers only; default Qualifier::reward()
//! [[entry]]
//! meaning = "stop"
//! phrases = ["para"]
//! alone = true                     # optional: only as a whole utterance or clause
//! ```
//!
//! `other_senses` are phrases in which words of interest mean something else
//! ("right now", "back home"): they are matched like the entries' phrases,
//! longest first, and mean nothing, so "turn left right now" is left.
//!
//! Phrases are stored normalized ([`super::normalize()`]). The file struct below is
//! private and converted by hand, so the vocabulary itself never depends on serde.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::meaning::Meaning;
use super::normalize::normalize;

/// One phrase of a vocabulary and what it means.
#[derive(Clone, Debug, PartialEq)]
pub struct VocabularyPhrase {
    /// The phrase, normalized: lower case, no accents, words separated by one space.
    pub text: String,
    /// What the phrase means.
    pub meaning: Meaning,
    /// For a qualifier, its reward R_U: the file's override or the qualifier's
    /// default. `None` for a command or forget.
    pub reward: Option<f64>,
    /// Counts only when it is a whole utterance, or a whole clause of one.
    pub alone: bool,
}

/// The words of one language that the interpreter looks for.
#[derive(Clone, Debug)]
pub struct Vocabulary {
    language: String,
    /// The language's name in itself ("Español"); its code if the file gives none.
    name: String,
    /// Every distinct phrase, in file order.
    phrases: Vec<VocabularyPhrase>,
    /// Index into `phrases` by the phrase's words.
    phrase_by_words: HashMap<Vec<String>, usize>,
    /// The number of words of the longest phrase.
    max_phrase_words: usize,
    /// Normalized negation words.
    negations: HashSet<String>,
    /// Phrases that mean nothing, by their words, in file order.
    other_senses: Vec<String>,
    /// The words of each of `other_senses`.
    other_sense_words: HashSet<Vec<String>>,
}

/// What [`Vocabulary::longest_phrase_at`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum PhraseAt<'a> {
    /// A phrase with a meaning.
    Meaning(&'a VocabularyPhrase),
    /// One of the vocabulary's `other_senses`: its words mean nothing.
    OtherSense,
}

/// Why a vocabulary file could not be read. Every message names the file (or,
/// for text given directly, says so).
#[derive(Debug, thiserror::Error)]
pub enum VocabularyError {
    /// The file could not be read.
    #[error("cannot read vocabulary file {path}: {source}")]
    Unreadable {
        /// The path given.
        path: PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
    /// The text is not TOML, or not the shape of a vocabulary file.
    #[error("vocabulary {file} is not a valid vocabulary file: {source}")]
    BadToml {
        /// Which file.
        file: String,
        /// The parser's message, with line and column.
        source: toml::de::Error,
    },
    /// `language` is empty.
    #[error("vocabulary {file}: language must not be empty")]
    EmptyLanguage {
        /// Which file.
        file: String,
    },
    /// The file has no `[[entry]]`.
    #[error("vocabulary {file} has no [[entry]]")]
    NoEntries {
        /// Which file.
        file: String,
    },
    /// An entry's meaning is not one of [`Meaning::NAMES`].
    #[error("vocabulary {file}: unknown meaning {meaning:?}; expected one of {}", Meaning::NAMES.join(", "))]
    UnknownMeaning {
        /// Which file.
        file: String,
        /// The meaning as written.
        meaning: String,
    },
    /// An entry lists no phrases.
    #[error("vocabulary {file}: the entry for {meaning} lists no phrases")]
    NoPhrases {
        /// Which file.
        file: String,
        /// The entry's meaning.
        meaning: &'static str,
    },
    /// A phrase has no words once normalized (`""`, `"¡!"`).
    #[error("vocabulary {file}: the entry for {meaning} has an empty phrase {phrase:?}")]
    EmptyPhrase {
        /// Which file.
        file: String,
        /// The entry's meaning.
        meaning: &'static str,
        /// The phrase as written.
        phrase: String,
    },
    /// A command entry (or a forget entry) gives a reward; only qualifiers
    /// have one.
    #[error("vocabulary {file}: the entry for {meaning} gives a reward, but only qualifiers have rewards")]
    RewardOnCommand {
        /// Which file.
        file: String,
        /// The entry's meaning.
        meaning: &'static str,
    },
    /// A reward is not a finite number.
    #[error("vocabulary {file}: the entry for {meaning} has reward {reward}, which is not a finite number")]
    BadReward {
        /// Which file.
        file: String,
        /// The entry's meaning.
        meaning: &'static str,
        /// The reward given.
        reward: f64,
    },
    /// The same phrase (after normalization) is listed under two meanings.
    #[error("vocabulary {file}: phrase {phrase:?} is listed as both {first_meaning} and {second_meaning}")]
    PhraseWithTwoMeanings {
        /// Which file.
        file: String,
        /// The phrase, normalized.
        phrase: String,
        /// The meaning it was first listed with.
        first_meaning: &'static str,
        /// The meaning it was listed with again.
        second_meaning: &'static str,
    },
    /// A phrase is listed both as an entry's phrase and among `other_senses`.
    #[error(
        "vocabulary {file}: phrase {phrase:?} is listed both as {meaning} and among other_senses"
    )]
    OtherSenseWithMeaning {
        /// Which file.
        file: String,
        /// The phrase, normalized.
        phrase: String,
        /// The entry's meaning.
        meaning: &'static str,
    },
    /// An `other_senses` phrase has no words once normalized.
    #[error("vocabulary {file}: other_senses has an empty phrase {phrase:?}")]
    EmptyOtherSense {
        /// Which file.
        file: String,
        /// The phrase as written.
        phrase: String,
    },
    /// The same phrase is listed twice with one meaning but a different reward
    /// or `alone` setting.
    #[error("vocabulary {file}: phrase {phrase:?} is listed twice as {meaning} with a different reward or alone setting")]
    PhraseListedTwiceDifferently {
        /// Which file.
        file: String,
        /// The phrase, normalized.
        phrase: String,
        /// Its meaning.
        meaning: &'static str,
    },
    /// A negation is not exactly one word once normalized.
    #[error("vocabulary {file}: negation {negation:?} must be exactly one word")]
    NegationNotOneWord {
        /// Which file.
        file: String,
        /// The negation as written.
        negation: String,
    },
}

/// A vocabulary file as written; converted by hand into a [`Vocabulary`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct VocabularyFile {
    language: String,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    negations: Vec<String>,
    #[serde(default)]
    other_senses: Vec<String>,
    #[serde(default, rename = "entry")]
    entries: Vec<EntryFile>,
}

/// One `[[entry]]` of a vocabulary file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EntryFile {
    meaning: String,
    phrases: Vec<String>,
    reward: Option<f64>,
    #[serde(default)]
    alone: bool,
}

impl Vocabulary {
    /// Codes of the built-in vocabularies: Spanish, the paper's language, then English.
    pub const BUILTIN_LANGUAGES: &'static [&'static str] = &["es", "en", "ko"];

    /// The built-in vocabulary of `language` (one of
    /// [`Vocabulary::BUILTIN_LANGUAGES`]), or `None` for any other code.
    pub fn builtin(language: &str) -> Option<Vocabulary> {
        let text = builtin_vocabulary_toml(language)?;
        let vocabulary = parse_vocabulary_named(text, &format!("built-in {language}"))
            // The texts are compiled in and every one is parsed by the tests, so a
            // failure here is a bug in this crate, not something a user can cause.
            .expect("built-in vocabulary files are valid");
        Some(vocabulary)
    }

    /// Parses the text of a vocabulary file.
    pub fn parse(text: &str) -> Result<Vocabulary, VocabularyError> {
        parse_vocabulary_named(text, "(given as text)")
    }

    /// Reads and parses the vocabulary file at `path`.
    pub fn load_file(path: &Path) -> Result<Vocabulary, VocabularyError> {
        let text = std::fs::read_to_string(path).map_err(|source| VocabularyError::Unreadable {
            path: path.to_owned(),
            source,
        })?;
        parse_vocabulary_named(&text, &path.display().to_string())
    }

    /// The language code the file gives (`"es"`, `"en"`, ...).
    pub fn language(&self) -> &str {
        &self.language
    }

    /// The language's name in itself, for people choosing one (`name` in
    /// the file; its code when the file gives none).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Every distinct phrase, in file order.
    pub fn phrases(&self) -> &[VocabularyPhrase] {
        &self.phrases
    }

    /// The phrases that mean nothing (`other_senses`), normalized.
    pub fn other_senses(&self) -> &[String] {
        &self.other_senses
    }

    /// Every phrase's text once, sorted: a recognizer's grammar. The
    /// `other_senses` are in it too, so that a recognizer can hear "right
    /// now" as said rather than force it onto "right".
    pub fn grammar_phrases(&self) -> Vec<String> {
        let mut phrases: Vec<String> = self
            .phrases
            .iter()
            .map(|phrase| phrase.text.clone())
            .chain(self.other_senses.iter().cloned())
            .collect();
        phrases.sort();
        phrases.dedup();
        phrases
    }

    /// Whether `word` (normalized) is one of the vocabulary's negations.
    pub fn is_negation(&self, word: &str) -> bool {
        self.negations.contains(word)
    }

    /// The longest phrase that starts at word `start` of `clause`, with its
    /// length in words: an entry's phrase or one of `other_senses`. A phrase
    /// marked `alone` fits only if it is the whole clause.
    pub(super) fn longest_phrase_at(
        &self,
        clause: &[String],
        start: usize,
    ) -> Option<(usize, PhraseAt<'_>)> {
        let remaining_words = clause.len().saturating_sub(start);
        (1..=self.max_phrase_words.min(remaining_words))
            .rev()
            .find_map(|n_words| {
                let words = &clause[start..start + n_words];
                if self.other_sense_words.contains(words) {
                    return Some((n_words, PhraseAt::OtherSense));
                }
                let phrase_idx = *self.phrase_by_words.get(words)?;
                let phrase = &self.phrases[phrase_idx];
                let is_whole_clause = start == 0 && n_words == clause.len();
                (!phrase.alone || is_whole_clause).then_some((n_words, PhraseAt::Meaning(phrase)))
            })
    }
}

/// The text of a built-in vocabulary file.
fn builtin_vocabulary_toml(language: &str) -> Option<&'static str> {
    match language {
        "es" => Some(include_str!("../../vocab/es.toml")),
        "en" => Some(include_str!("../../vocab/en.toml")),
        "ko" => Some(include_str!("../../vocab/ko.toml")),
        _ => None,
    }
}

/// [`Vocabulary::parse`] with the label used in error messages.
fn parse_vocabulary_named(text: &str, file: &str) -> Result<Vocabulary, VocabularyError> {
    let parsed: VocabularyFile =
        toml::from_str(text).map_err(|source| VocabularyError::BadToml {
            file: file.to_owned(),
            source,
        })?;

    let language = parsed.language.trim().to_owned();
    if language.is_empty() {
        return Err(VocabularyError::EmptyLanguage {
            file: file.to_owned(),
        });
    }
    if parsed.entries.is_empty() {
        return Err(VocabularyError::NoEntries {
            file: file.to_owned(),
        });
    }

    let mut negations = HashSet::new();
    for negation in &parsed.negations {
        let words = normalize(negation);
        if words.is_empty() || words.contains(' ') {
            return Err(VocabularyError::NegationNotOneWord {
                file: file.to_owned(),
                negation: negation.clone(),
            });
        }
        negations.insert(words);
    }

    let mut phrases: Vec<VocabularyPhrase> = Vec::new();
    let mut phrase_by_words: HashMap<Vec<String>, usize> = HashMap::new();
    for entry in &parsed.entries {
        for phrase in entry_phrases(entry, file)? {
            let words: Vec<String> = phrase.text.split(' ').map(str::to_owned).collect();
            match phrase_by_words.get(&words) {
                None => {
                    phrase_by_words.insert(words, phrases.len());
                    phrases.push(phrase);
                }
                Some(&earlier_idx) => check_repeated_phrase(&phrases[earlier_idx], &phrase, file)?,
            }
        }
    }
    let mut other_senses: Vec<String> = Vec::new();
    let mut other_sense_words: HashSet<Vec<String>> = HashSet::new();
    for other_sense in &parsed.other_senses {
        let text = normalize(other_sense);
        if text.is_empty() {
            return Err(VocabularyError::EmptyOtherSense {
                file: file.to_owned(),
                phrase: other_sense.clone(),
            });
        }
        let words: Vec<String> = text.split(' ').map(str::to_owned).collect();
        if let Some(&phrase_idx) = phrase_by_words.get(&words) {
            return Err(VocabularyError::OtherSenseWithMeaning {
                file: file.to_owned(),
                phrase: text,
                meaning: phrases[phrase_idx].meaning.name(),
            });
        }
        if other_sense_words.insert(words) {
            other_senses.push(text);
        }
    }
    let max_phrase_words = phrase_by_words
        .keys()
        .chain(other_sense_words.iter())
        .map(Vec::len)
        .max()
        .unwrap_or(0);

    Ok(Vocabulary {
        name: parsed
            .name
            .as_deref()
            .map(str::trim)
            .filter(|name| !name.is_empty())
            .map_or_else(|| language.clone(), str::to_owned),
        language,
        phrases,
        phrase_by_words,
        max_phrase_words,
        negations,
        other_senses,
        other_sense_words,
    })
}

/// The phrases of one entry, normalized and checked.
fn entry_phrases(entry: &EntryFile, file: &str) -> Result<Vec<VocabularyPhrase>, VocabularyError> {
    let meaning = Meaning::from_name(entry.meaning.trim()).ok_or_else(|| {
        VocabularyError::UnknownMeaning {
            file: file.to_owned(),
            meaning: entry.meaning.clone(),
        }
    })?;
    let reward = match (meaning, entry.reward) {
        (Meaning::Command(_) | Meaning::Forget, None) => None,
        (Meaning::Command(_) | Meaning::Forget, Some(_)) => {
            return Err(VocabularyError::RewardOnCommand {
                file: file.to_owned(),
                meaning: meaning.name(),
            })
        }
        (Meaning::Qualifier(_), Some(reward)) if !reward.is_finite() => {
            return Err(VocabularyError::BadReward {
                file: file.to_owned(),
                meaning: meaning.name(),
                reward,
            })
        }
        (Meaning::Qualifier(_), Some(reward)) => Some(reward),
        (Meaning::Qualifier(qualifier), None) => Some(qualifier.reward()),
    };
    if entry.phrases.is_empty() {
        return Err(VocabularyError::NoPhrases {
            file: file.to_owned(),
            meaning: meaning.name(),
        });
    }
    entry
        .phrases
        .iter()
        .map(|phrase| {
            let text = normalize(phrase);
            if text.is_empty() {
                return Err(VocabularyError::EmptyPhrase {
                    file: file.to_owned(),
                    meaning: meaning.name(),
                    phrase: phrase.clone(),
                });
            }
            Ok(VocabularyPhrase {
                text,
                meaning,
                reward,
                alone: entry.alone,
            })
        })
        .collect()
}

/// A phrase listed again ("atrás" and "atras" normalize alike) is fine if it
/// says the same thing; anything else is an error, since the interpreter could
/// only pick one reading.
fn check_repeated_phrase(
    earlier: &VocabularyPhrase,
    again: &VocabularyPhrase,
    file: &str,
) -> Result<(), VocabularyError> {
    if earlier.meaning != again.meaning {
        return Err(VocabularyError::PhraseWithTwoMeanings {
            file: file.to_owned(),
            phrase: again.text.clone(),
            first_meaning: earlier.meaning.name(),
            second_meaning: again.meaning.name(),
        });
    }
    if earlier != again {
        return Err(VocabularyError::PhraseListedTwiceDifferently {
            file: file.to_owned(),
            phrase: again.text.clone(),
            meaning: again.meaning.name(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::{Action, Qualifier};

    use super::super::meaning::CommandWord;

    fn parse_error(text: &str) -> VocabularyError {
        match Vocabulary::parse(text) {
            Ok(_) => panic!("expected an error for:\n{text}"),
            Err(error) => error,
        }
    }

    /// Fails unless parsing `text` fails with an error that matches
    /// `pattern`; the message names the error it got.
    macro_rules! assert_rejected {
        ($text:expr, $pattern:pat) => {{
            let error = parse_error($text);
            assert!(matches!(error, $pattern), "{error}");
        }};
    }

    #[test]
    fn every_builtin_vocabulary_parses_and_names_its_own_language() {
        for &language in Vocabulary::BUILTIN_LANGUAGES {
            let vocabulary = Vocabulary::builtin(language).expect("built-in language");
            assert_eq!(vocabulary.language(), language);
            // Every meaning has at least one phrase.
            for meaning in Meaning::ALL {
                assert!(
                    vocabulary.phrases().iter().any(|p| p.meaning == meaning),
                    "{language} has no phrase for {}",
                    meaning.name()
                );
            }
        }
        assert!(Vocabulary::builtin("xx").is_none());
    }

    #[test]
    fn a_vocabulary_names_its_language_in_itself_or_by_its_code() {
        let names: Vec<String> = Vocabulary::BUILTIN_LANGUAGES
            .iter()
            .map(|language| {
                Vocabulary::builtin(language)
                    .expect("built in")
                    .name()
                    .to_string()
            })
            .collect();
        assert_eq!(names, ["Español", "English", "한국어"]);
        let unnamed = Vocabulary::parse(
            "language = \"fr\"\n[[entry]]\nmeaning = \"forward\"\nphrases = [\"avance\"]\n",
        )
        .expect("a vocabulary");
        assert_eq!(unnamed.name(), "fr");
    }

    #[test]
    fn no_builtin_phrase_is_listed_under_two_meanings() {
        // Parsing already rejects it; this checks the raw files too, so two
        // spellings that normalize alike cannot hide a conflict.
        for &language in Vocabulary::BUILTIN_LANGUAGES {
            let text = builtin_vocabulary_toml(language).expect("built-in text");
            let parsed: VocabularyFile = toml::from_str(text).expect("valid TOML");
            let mut meaning_of: HashMap<String, &str> = HashMap::new();
            for entry in &parsed.entries {
                for phrase in &entry.phrases {
                    let earlier = meaning_of.insert(normalize(phrase), &entry.meaning);
                    if let Some(earlier) = earlier {
                        assert_eq!(
                            earlier, entry.meaning,
                            "{language}: {phrase:?} is both {earlier} and {}",
                            entry.meaning
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn parses_a_small_file_with_defaults_and_an_override() {
        let vocabulary = Vocabulary::parse(
            r#"
            language = "xx"
            negations = ["Nié"]
            [[entry]]
            meaning = "left"
            phrases = ["Links", "nach links"]
            [[entry]]
            meaning = "good"
            phrases = ["gut"]
            [[entry]]
            meaning = "excellent"
            phrases = ["super"]
            reward = 30.0
            "#,
        )
        .expect("valid vocabulary");
        assert_eq!(vocabulary.language(), "xx");
        assert!(vocabulary.is_negation("nie"));
        let texts: Vec<&str> = vocabulary
            .phrases()
            .iter()
            .map(|p| p.text.as_str())
            .collect();
        assert_eq!(texts, ["links", "nach links", "gut", "super"]);
        assert_eq!(
            vocabulary.phrases()[0].meaning,
            Meaning::Command(CommandWord::Action(Action::Left))
        );
        assert_eq!(vocabulary.phrases()[0].reward, None);
        assert_eq!(
            vocabulary.phrases()[2].reward,
            Some(Qualifier::Good.reward())
        );
        assert_eq!(vocabulary.phrases()[3].reward, Some(30.0));
    }

    #[test]
    fn a_phrase_spelled_twice_with_one_meaning_is_kept_once() {
        let vocabulary = Vocabulary::parse(
            r#"
            language = "es"
            [[entry]]
            meaning = "backward"
            phrases = ["atrás", "atras", "ATRÁS"]
            "#,
        )
        .expect("valid vocabulary");
        assert_eq!(vocabulary.phrases().len(), 1);
    }

    #[test]
    fn rejects_an_unknown_meaning_and_names_the_choices() {
        let error = parse_error(
            r#"
            language = "es"
            [[entry]]
            meaning = "sideways"
            phrases = ["de lado"]
            "#,
        );
        assert!(
            matches!(&error, VocabularyError::UnknownMeaning { meaning, .. } if meaning == "sideways")
        );
        let message = error.to_string();
        assert!(message.contains("\"sideways\""), "{message}");
        assert!(
            message.contains("forward, backward, left, right, stop"),
            "{message}"
        );
    }

    #[test]
    fn rejects_an_empty_phrase_and_a_phrase_of_only_punctuation() {
        for phrase in ["", "  ", "¡!"] {
            assert_rejected!(
                &format!(
                    "language = \"es\"\n[[entry]]\nmeaning = \"good\"\nphrases = [\"bien\", \"{phrase}\"]\n"
                ),
                VocabularyError::EmptyPhrase {
                    meaning: "good",
                    ..
                }
            );
        }
    }

    #[test]
    fn rejects_one_phrase_under_two_meanings_even_when_spelled_differently() {
        let error = parse_error(
            r#"
            language = "es"
            [[entry]]
            meaning = "good"
            phrases = ["así sí"]
            [[entry]]
            meaning = "bad"
            phrases = ["Asi si"]
            "#,
        );
        match error {
            VocabularyError::PhraseWithTwoMeanings {
                phrase,
                first_meaning,
                second_meaning,
                ..
            } => {
                assert_eq!(phrase, "asi si");
                assert_eq!((first_meaning, second_meaning), ("good", "bad"));
            }
            other => panic!("unexpected error {other}"),
        }
    }

    #[test]
    fn rejects_one_phrase_listed_twice_with_different_rewards() {
        assert_rejected!(
            r#"
            language = "es"
            [[entry]]
            meaning = "good"
            phrases = ["bien"]
            [[entry]]
            meaning = "good"
            phrases = ["bien"]
            reward = 5.0
            "#,
            VocabularyError::PhraseListedTwiceDifferently { .. }
        );
    }

    #[test]
    fn rejects_a_reward_on_a_command_and_a_reward_that_is_not_finite() {
        assert_rejected!(
            r#"
            language = "es"
            [[entry]]
            meaning = "stop"
            phrases = ["fin"]
            reward = 10.0
            "#,
            VocabularyError::RewardOnCommand {
                meaning: "stop",
                ..
            }
        );
        assert_rejected!(
            r#"
            language = "es"
            [[entry]]
            meaning = "good"
            phrases = ["bien"]
            reward = nan
            "#,
            VocabularyError::BadReward {
                meaning: "good",
                ..
            }
        );
    }

    #[test]
    fn rejects_malformed_files_with_the_parsers_message() {
        for text in [
            // Not TOML at all.
            "language = ",
            // A misspelt key is an error rather than silently ignored.
            "language = \"es\"\n[[entry]]\nmeaning = \"good\"\nphrase = [\"bien\"]\n",
            // No language.
            "[[entry]]\nmeaning = \"good\"\nphrases = [\"bien\"]\n",
        ] {
            assert_rejected!(text, VocabularyError::BadToml { .. });
        }
    }

    #[test]
    fn rejects_an_empty_language_no_entries_no_phrases_and_multiword_negations() {
        assert_rejected!(
            "language = \" \"\n[[entry]]\nmeaning = \"good\"\nphrases = [\"bien\"]\n",
            VocabularyError::EmptyLanguage { .. }
        );
        assert_rejected!("language = \"es\"\n", VocabularyError::NoEntries { .. });
        assert_rejected!(
            "language = \"es\"\n[[entry]]\nmeaning = \"good\"\nphrases = []\n",
            VocabularyError::NoPhrases {
                meaning: "good",
                ..
            }
        );
        assert_rejected!(
            "language = \"es\"\nnegations = [\"de ninguna manera\"]\n[[entry]]\nmeaning = \"good\"\nphrases = [\"bien\"]\n",
            VocabularyError::NegationNotOneWord { .. }
        );
    }

    /// Writes `text` to the file `name` in `dir` and returns its path.
    fn write_vocabulary_file(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
        let path = dir.path().join(name);
        std::fs::write(&path, text).expect("write vocabulary");
        path
    }

    #[test]
    fn loads_a_file_from_a_path_and_names_a_missing_one() {
        let dir = tempfile::tempdir().expect("temporary directory");
        let path = write_vocabulary_file(
            &dir,
            "fr.toml",
            "language = \"fr\"\n[[entry]]\nmeaning = \"left\"\nphrases = [\"à gauche\"]\n",
        );
        let vocabulary = Vocabulary::load_file(&path).expect("valid vocabulary");
        assert_eq!(vocabulary.language(), "fr");
        assert_eq!(vocabulary.phrases()[0].text, "a gauche");

        let missing = dir.path().join("missing.toml");
        let error = Vocabulary::load_file(&missing).expect_err("no such file");
        assert!(matches!(error, VocabularyError::Unreadable { .. }));
        assert!(error.to_string().contains("missing.toml"), "{error}");
    }

    #[test]
    fn errors_in_a_loaded_file_name_the_file() {
        let dir = tempfile::tempdir().expect("temporary directory");
        let path = write_vocabulary_file(
            &dir,
            "bad.toml",
            "language = \"es\"\n[[entry]]\nmeaning = \"up\"\nphrases = [\"arriba\"]\n",
        );
        let error = Vocabulary::load_file(&path).expect_err("unknown meaning");
        assert!(error.to_string().contains("bad.toml"), "{error}");
    }

    #[test]
    fn the_longest_phrase_at_a_word_wins_and_alone_phrases_need_the_whole_clause() {
        let vocabulary = Vocabulary::parse(
            r#"
            language = "es"
            [[entry]]
            meaning = "good"
            phrases = ["bien"]
            [[entry]]
            meaning = "excellent"
            phrases = ["muy bien"]
            [[entry]]
            meaning = "stop"
            phrases = ["para"]
            alone = true
            "#,
        )
        .expect("valid vocabulary");
        let words = |text: &str| -> Vec<String> { text.split(' ').map(str::to_owned).collect() };
        let text_at = |clause: &[String], start: usize| match vocabulary
            .longest_phrase_at(clause, start)
        {
            Some((n_words, PhraseAt::Meaning(phrase))) => Some((n_words, phrase.text.clone())),
            Some((n_words, PhraseAt::OtherSense)) => Some((n_words, "(other sense)".to_owned())),
            None => None,
        };
        let clause = words("muy bien para");
        assert_eq!(text_at(&clause, 0), Some((2, "muy bien".to_owned())));
        assert_eq!(text_at(&clause, 1), Some((1, "bien".to_owned())));
        assert!(vocabulary.longest_phrase_at(&clause, 2).is_none());
        assert!(vocabulary.longest_phrase_at(&clause, 3).is_none());
        let Some((_, PhraseAt::Meaning(phrase))) = vocabulary.longest_phrase_at(&words("para"), 0)
        else {
            panic!("para alone is a phrase");
        };
        assert_eq!(phrase.meaning, Meaning::Command(CommandWord::Stop));
    }

    /// A vocabulary of one English entry, "right", whose `other_senses` are
    /// the TOML list `other_senses`.
    fn right_with_other_senses(other_senses: &str) -> String {
        format!(
            "language = \"en\"\nother_senses = {other_senses}\n[[entry]]\nmeaning = \"right\"\nphrases = [\"right\"]\n"
        )
    }

    #[test]
    fn other_senses_are_matched_longest_first_and_must_not_be_phrases() {
        let vocabulary =
            Vocabulary::parse(&right_with_other_senses(r#"["right now", "Right now!"]"#))
                .expect("valid vocabulary");
        assert_eq!(vocabulary.other_senses(), ["right now"]);
        let clause: Vec<String> = ["right", "now"].map(str::to_owned).to_vec();
        assert_eq!(
            vocabulary.longest_phrase_at(&clause, 0),
            Some((2, PhraseAt::OtherSense))
        );
        assert!(vocabulary
            .grammar_phrases()
            .contains(&"right now".to_owned()));
        assert_rejected!(
            &right_with_other_senses(r#"["right"]"#),
            VocabularyError::OtherSenseWithMeaning { .. }
        );
        assert_rejected!(
            &right_with_other_senses(r#"["¡!"]"#),
            VocabularyError::EmptyOtherSense { .. }
        );
    }
}
