//! Vosk through the `vosk` crate: any language with a Vosk model folder (the
//! tests use the small Korean model that `scripts/setup.sh` unpacks).
//!
//! A [`VoskEngine`] loads the model once; every recognizer it makes decodes
//! with a grammar of the session's phrases plus `[unk]`, so speech outside the
//! vocabulary can come out as `[unk]` (dropped from the results) rather than
//! always being forced onto the nearest phrase. Vosk lets the words of the
//! grammar follow one another in any order, and silently leaves out words the
//! model does not know: [`Engine::unknown_words`] says which those are.
//!
//! Invariant: no `unsafe` here; the `vosk` crate wraps the C library, and its
//! `Model` and `Recognizer` are already `Send` (and `Sync`).

use std::fmt;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use super::{
    Engine, FinalResult, ListenMode, Recognition, RecognizedWord, Recognizer, SpeechError,
    SAMPLE_RATE_HZ,
};

/// The engine's name, as [`Engine::name`] gives it and errors cite it.
const ENGINE_NAME: &str = "vosk";

/// What a Vosk grammar recognizes for speech that is none of its phrases.
const UNKNOWN_WORD: &str = "[unk]";

/// The `conf` words of interest need with the button held. Swept with
/// `teachbot speech-report --language ko --limit 40` (docs/speech.md): 0.5,
/// 0.7 and 0.9 understood 80%, 78% and 74% of the phrases alone, with 26,
/// 15 and 5 false events a minute of other speech. A missed command is
/// said again; a false one teaches the robot wrong, so fewer of those is
/// worth a few more misses.
const PUSH_TO_TALK_MIN_CONFIDENCE: f64 = 0.7;

/// The `conf` words of interest need while listening continuously, when
/// the person may be talking to someone else: stricter. Swept as above:
/// 0.7, 0.9 and 0.99 understood 78%, 74% and 73% of the phrases, with 15,
/// 5.4 and 4.8 false events a minute.
const CONTINUOUS_MIN_CONFIDENCE: f64 = 0.9;

/// A loaded Vosk model for one language.
pub struct VoskEngine {
    language: String,
    model_dir: PathBuf,
    /// Shared by the engine and every recognizer it made. The lock exists only
    /// because `vosk::Model::find_word` takes `&mut self`: the model is static
    /// data the C library never changes, and recognizers take it by `&`.
    model: Arc<Mutex<vosk::Model>>,
}

impl VoskEngine {
    /// Loads the Vosk model in `model_dir` (a folder holding `am/`, `conf/`,
    /// `graph/`, ...) to serve `language` (a code such as `ko`).
    ///
    /// Also lowers Vosk's own logging, process-wide, to errors only: by default
    /// it prints a line for every model file and every word of a grammar it
    /// does not know.
    pub fn load(language: &str, model_dir: &Path) -> Result<VoskEngine, SpeechError> {
        let model_load_error = |reason: String| SpeechError::ModelLoad {
            engine: ENGINE_NAME,
            path: model_dir.display().to_string(),
            reason,
        };
        if !model_dir.is_dir() {
            return Err(model_load_error(
                "no such folder (a Vosk model is a folder holding am/, conf/ and graph/)"
                    .to_owned(),
            ));
        }
        let model_path = model_dir.to_str().ok_or_else(|| {
            model_load_error("the path is not valid UTF-8, which Vosk requires".to_owned())
        })?;
        vosk::set_log_level(vosk::LogLevel::Error);
        let model = vosk::Model::new(model_path).ok_or_else(|| {
            model_load_error(
                "Vosk could not load it (is it a complete Vosk model folder?)".to_owned(),
            )
        })?;
        Ok(VoskEngine {
            language: language.to_owned(),
            model_dir: model_dir.to_owned(),
            model: Arc::new(Mutex::new(model)),
        })
    }

    /// The model, locked. A panic while the lock was held cannot have left the
    /// model half-changed (nothing changes it), so a poisoned lock is used as is.
    fn lock_model(&self) -> MutexGuard<'_, vosk::Model> {
        self.model.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl fmt::Debug for VoskEngine {
    fn fmt(&self, formatter: &mut fmt::Formatter<'_>) -> fmt::Result {
        formatter
            .debug_struct("VoskEngine")
            .field("language", &self.language)
            .field("model_dir", &self.model_dir)
            .finish_non_exhaustive()
    }
}

impl Engine for VoskEngine {
    fn name(&self) -> &'static str {
        ENGINE_NAME
    }

    fn language(&self) -> &str {
        &self.language
    }

    fn recognizer(&self, phrases: &[String]) -> Result<Box<dyn Recognizer>, SpeechError> {
        let grammar = grammar_of(phrases)?;
        let mut recognizer = {
            let model = self.lock_model();
            vosk::Recognizer::new_with_grammar(&model, SAMPLE_RATE_HZ as f32, &grammar)
        }
        .ok_or_else(|| SpeechError::Grammar {
            engine: ENGINE_NAME,
            reason: format!(
                "Vosk could not make a recognizer for the {} phrases given",
                phrases.len()
            ),
        })?;
        recognizer.set_words(true);
        Ok(Box::new(VoskRecognizer {
            recognizer,
            _model: Arc::clone(&self.model),
        }))
    }

    fn min_confidence(&self, mode: ListenMode) -> f64 {
        match mode {
            ListenMode::PushToTalk => PUSH_TO_TALK_MIN_CONFIDENCE,
            ListenMode::Continuous => CONTINUOUS_MIN_CONFIDENCE,
        }
    }

    fn unknown_words(&self, phrases: &[String]) -> Vec<String> {
        let mut model = self.lock_model();
        let mut unknown: Vec<String> = Vec::new();
        for word in phrases.iter().flat_map(|phrase| phrase.split_whitespace()) {
            if !unknown.iter().any(|seen| seen == word) && model.find_word(word).is_none() {
                unknown.push(word.to_owned());
            }
        }
        unknown
    }
}

/// The grammar of a recognizer: the phrases, one space between words, then
/// `[unk]`.
///
/// The `vosk` crate writes the grammar as a JSON list by quoting each phrase
/// without escaping it, so a phrase holding a quote, a backslash or a control
/// character is refused here rather than handed over as broken JSON.
fn grammar_of(phrases: &[String]) -> Result<Vec<String>, SpeechError> {
    let mut grammar = Vec::with_capacity(phrases.len() + 1);
    for phrase in phrases {
        if phrase
            .chars()
            .any(|c| c == '"' || c == '\\' || c.is_control())
        {
            return Err(SpeechError::Grammar {
                engine: ENGINE_NAME,
                reason: format!(
                    "phrase {phrase:?} holds a quote, a backslash or a control character"
                ),
            });
        }
        let words = phrase.split_whitespace().collect::<Vec<&str>>().join(" ");
        if !words.is_empty() {
            grammar.push(words);
        }
    }
    grammar.push(UNKNOWN_WORD.to_owned());
    Ok(grammar)
}

/// One stream's Vosk decoder, restricted to a grammar.
struct VoskRecognizer {
    recognizer: vosk::Recognizer,
    /// Keeps the model alive as long as the recognizer (the C library counts
    /// its own references too; this makes the Rust side say the same).
    _model: Arc<Mutex<vosk::Model>>,
}

impl Recognizer for VoskRecognizer {
    fn accept(&mut self, samples: &[i16]) -> Result<Recognition, SpeechError> {
        let state = self
            .recognizer
            .accept_waveform(samples)
            .map_err(|error| decode_error(error.to_string()))?;
        match state {
            vosk::DecodingState::Finalized => {
                let recognizer = &mut self.recognizer;
                read_result(|| final_result_of(recognizer.result()))?.map(Recognition::Final)
            }
            vosk::DecodingState::Running => {
                let recognizer = &mut self.recognizer;
                read_result(|| without_unknown_words(recognizer.partial_result().partial))
                    .map(Recognition::Partial)
            }
            vosk::DecodingState::Failed => Err(decode_error(format!(
                "Vosk failed to decode a frame of {} samples",
                samples.len()
            ))),
        }
    }

    fn finish(&mut self) -> Result<FinalResult, SpeechError> {
        let recognizer = &mut self.recognizer;
        let result = read_result(|| final_result_of(recognizer.final_result()));
        // `final_result` already ends the utterance; the reset makes the next
        // one start clean whatever state the decoder was left in.
        self.recognizer.reset();
        result?
    }
}

/// Runs `read`, which parses a result Vosk returned as JSON. The `vosk` crate
/// panics if that JSON is malformed; Vosk never writes such JSON, but should
/// it, the stream gets a [`SpeechError::Decode`] rather than a dead thread.
/// The panic can only come after the C call returned, while parsing its text,
/// so the recognizer is in the state the C library left it in.
fn read_result<T>(read: impl FnOnce() -> T) -> Result<T, SpeechError> {
    catch_unwind(AssertUnwindSafe(read))
        .map_err(|_| decode_error("Vosk returned a result that is not valid JSON".to_owned()))
}

/// A final result in this crate's terms, `[unk]` dropped from text and words.
fn final_result_of(result: vosk::CompleteResult<'_>) -> Result<FinalResult, SpeechError> {
    let single = result.single().ok_or_else(|| {
        decode_error("Vosk returned alternatives where one result was expected".to_owned())
    })?;
    let words = single
        .result
        .iter()
        .filter(|word| word.word != UNKNOWN_WORD)
        .map(|word| RecognizedWord {
            word: word.word.to_owned(),
            start_s: f64::from(word.start),
            end_s: f64::from(word.end),
            confidence: f64::from(word.conf),
        })
        .collect();
    Ok(FinalResult {
        text: without_unknown_words(single.text),
        words,
    })
}

/// `text` without its `[unk]` words, one space between the rest.
fn without_unknown_words(text: &str) -> String {
    text.split_whitespace()
        .filter(|word| *word != UNKNOWN_WORD)
        .collect::<Vec<&str>>()
        .join(" ")
}

fn decode_error(reason: String) -> SpeechError {
    SpeechError::Decode {
        engine: ENGINE_NAME,
        reason,
    }
}

#[cfg(test)]
#[path = "vosk_tests.rs"]
mod tests;
