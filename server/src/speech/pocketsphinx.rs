//! PocketSphinx through Debian's libpocketsphinx (0.8+5prealpha): English,
//! offline. Each stream decodes its audio twice, at once:
//!
//! - the *command* decoder, restricted to the session's phrases by a JSGF
//!   grammar: it hears a command spoken alone well, but maps every sound to
//!   some phrase ("ten of clubs" comes out as "enough awesome");
//! - the *dictation* decoder, with Debian's general English trigram model
//!   (`en-us.lm.bin`) over its 20,000 most frequent words and the stream's
//!   phrase words ([`ENGLISH_DICTATION_WORDS`]): it hears what was really
//!   said, with real word posteriors, in which the interpreter then looks
//!   for words of interest (the paper's design).
//!
//! Which one speaks for the utterance is decided by comparing their path
//! scores per frame ([`grammar_confidence`]): free speech explains a
//! command said alone about as well as the grammar does, and speech that is
//! no command far better. The dictation decoder is the grammar's background
//! model; no phone loop is needed (measured: a phone loop beats the words
//! of the vocabulary as often as it beats other speech).
//!
//! Read in this order: [`PocketSphinxEngine`] (the loaded model: paths and
//! the pronunciation dictionary), then the recognizer it makes per stream
//! (endpointing and results, below), then the private modules: `grammar` (the
//! JSGF text and the words it adds), `dictionary` (CMUdict, spellings, the
//! per-stream dictionary file) and `ffi` (the C functions and the one safe
//! owner of a decoder).
//!
//! Invariant: only `ffi` uses `unsafe`. A decoder is not thread-safe, so each
//! stream gets its own (about 20 ms to create: the acoustic model is
//! memory-mapped, and the stream's dictionary holds only its phrases' words);
//! the engine itself holds no decoder and is freely shared.
//!
//! Endpointing: PocketSphinx's voice activity detector drops silence before
//! the decoder sees it and keeps reporting speech for half a second (50
//! frames of `-vad_postspeech`) after speech stops. Once it has heard speech
//! and then reports none, the utterance ends and its result is final.
//!
//! Timing: the decoder numbers frames (100 a second) from the start of the
//! stream, silence it dropped included, so a word's frames give its time in
//! the stream directly.

mod dictionary;
mod ffi;
mod grammar;
mod spanish;
#[cfg(test)]
mod tests;

use std::borrow::Cow;
use std::collections::{HashSet, VecDeque};
use std::path::{Path, PathBuf};

use self::dictionary::{base_word, phrase_words, Dictionary, TemporaryModelFile};
use self::ffi::{Decoder, DecoderSettings, Segment};
use self::grammar::{
    dictionary_text, grammar_words, is_spoken_word, jsgf, recognizable_phrases, PAUSE_WORD,
};
use super::{
    Engine, FinalResult, ListenMode, Recognition, RecognizedWord, Recognizer, SpeechError,
};

/// Debian's English model folder (package `pocketsphinx-en-us`): the acoustic
/// model in `en-us/` and the dictionary `cmudict-en-us.dict`.
pub const DEBIAN_EN_US_MODEL: &str = "/usr/share/pocketsphinx/model/en-us";

/// The engine's name, as [`Engine::name`] reports it.
const ENGINE_NAME: &str = "pocketsphinx";

/// The language of the model.
const LANGUAGE: &str = "en";

/// The language served on the same acoustic model by spelling rules.
const SPANISH_LANGUAGE: &str = "es";

/// The acoustic model's folder inside the model folder.
const ACOUSTIC_MODEL_DIR_NAME: &str = "en-us";

/// The pronunciation dictionary inside the model folder.
const DICTIONARY_FILE_NAME: &str = "cmudict-en-us.dict";

/// The general English trigram model inside the model folder, which the
/// dictation decoder searches with.
const LANGUAGE_MODEL_FILE_NAME: &str = "en-us.lm.bin";

/// How many of the general model's most frequent words the English
/// dictation decoder searches, of its 72,547 (the dictionary has 134,723
/// entries). Its search over every word was the cost of English decoding
/// (real-time factor 0.28, against 0.04 for the grammar): microphone streams
/// fell behind from four at once on two cores. Measured at 3abd887
/// (`teachbot speech-report --language en --limit 20`, docs/speech.md): at
/// 20,000 the report's phrases alone, embedded commands and false events are
/// the same as with every word, for 55% of its CPU time; 10,000 and 5,000
/// lose embedded commands (55% and 50% of them with the button held,
/// against 60%).
const ENGLISH_DICTATION_WORDS: usize = 20_000;

/// The scale of [`grammar_confidence`]: by how much, per 10 ms frame, the
/// grammar's path may score below free speech's before its confidence falls
/// by a factor e. It only maps the score difference onto [0, 1]; the
/// thresholds below carry the decisions.
const GRAMMAR_SCORE_SCALE_PER_FRAME: f64 = 4.0;

/// The worst acoustic score per frame (the decoder's log base) that a
/// pause between two phrases may have and still be taken for silence; see
/// [`pauses_are_silent`]. The test
/// `two_phrases_with_a_real_pause_between_them_are_heard_as_one_utterance_of_both`
/// keeps a real pause above it.
const WORST_PAUSE_SCORE_PER_FRAME: f64 = -60.0;

/// The grammar's result speaks for an utterance when its confidence is at
/// least this; below it, the dictation's transcript does. Set between what
/// was seen (docs/speech.md): the real recordings of people that hold no
/// command score 0.01-0.12, espeak-ng's `en-us` "turn left" 0.17-0.27.
const GRAMMAR_MIN_CONFIDENCE: f64 = 0.15;

/// The confidence words of interest need with the button held: the
/// grammar's own threshold, so a command the grammar is taken for applies.
const PUSH_TO_TALK_MIN_CONFIDENCE: f64 = 0.15;

/// The confidence words of interest need in English while listening
/// continuously, when the person may be talking to someone else. Swept from
/// 0.15 to 0.9 (`teachbot speech-report --language en --limit 40`,
/// docs/speech.md): the one with the fewest false events whose phrases said
/// alone stay at 80% or more. Against the first setting, 0.5: false events
/// 0.59 a minute to none in the sample, phrases alone 83.8% to 80.0%,
/// embedded commands 37.5% to 27.5%.
const ENGLISH_CONTINUOUS_MIN_CONFIDENCE: f64 = 0.9;

/// The same for Spanish, by the same rule: against 0.5, false events 2.86 a
/// minute to 2.29, phrases alone 83.1% to 80.0%, embedded 45.0% to 35.0%.
const SPANISH_CONTINUOUS_MIN_CONFIDENCE: f64 = 0.7;

/// Files the acoustic model cannot do without (PocketSphinx would only log
/// their absence and fail without saying why).
const ACOUSTIC_MODEL_FILES: [&str; 5] = [
    "mdef",
    "means",
    "variances",
    "transition_matrices",
    "feat.params",
];

/// The mixture weights, in either of the two forms a model ships them.
const MIXTURE_WEIGHT_FILES: [&str; 2] = ["sendump", "mixture_weights"];

/// Decoder frames per second (`-frate`, PocketSphinx's default).
const FRAMES_PER_SECOND: f64 = 100.0;

/// How many samples are fed between two looks at the voice activity
/// detector: an utterance's end is found within 50 ms.
const ENDPOINT_CHECK_SAMPLES: usize = 800;

/// The longest utterance, in samples of speech: 30 s. Noise that the detector
/// takes for speech would otherwise grow one utterance without end.
const MAX_UTTERANCE_SAMPLES: usize = 30 * super::SAMPLE_RATE_HZ as usize;

/// The command decoder's search beams and penalties. Chosen on the English
/// vocabulary spoken by espeak-ng (the tests' audio), with this module's
/// grammar: PocketSphinx's defaults (`-beam 1e-48 -pbeam 1e-48 -wbeam 7e-29
/// -topn 4 -pip 1`) understood 89.6% of the phrases in one stream (75.0% with
/// a fresh stream each) at 0.016 of real time; these wider beams, eight
/// Gaussians per codebook and a phone insertion penalty of 0.5 understand
/// 96.9% (86.5%) at about 0.04.
const COMMAND_DECODER_ARGUMENTS: [(&str, &str); 5] = [
    ("-beam", "1e-80"),
    ("-pbeam", "1e-80"),
    ("-wbeam", "1e-60"),
    ("-topn", "8"),
    ("-pip", "0.5"),
];

/// The dictation decoder's: PocketSphinx's own beams; the command decoder's
/// wide ones make a search over 134,000 words many times slower. Measured
/// and not kept (`teachbot speech-report --language en --limit 25`): no
/// second, flat-lexicon pass (`-fwdflat no`: real-time factor 0.23 instead of
/// 0.28, but 9.8 false events a minute instead of 1.4, as its scores no
/// longer compare with the grammar's) and narrower histograms (`-maxhmmpf
/// 3000 -maxwpf 10`: 0.21, and 84% of the phrases alone either way).
const DICTATION_DECODER_ARGUMENTS: [(&str, &str); 0] = [];

/// Where a language's pronunciations come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Pronunciations {
    /// The model's dictionary (English: CMUdict); a word it lacks cannot be
    /// recognized.
    Dictionary,
    /// Spanish spelling rules: every Spanish word has a pronunciation.
    SpanishRules,
}

/// A PocketSphinx language, loaded: where the acoustic model is, the
/// background's pronunciation dictionary and language model. Each stream
/// gets a recognizer of its own from [`Engine::recognizer`].
#[derive(Debug)]
pub struct PocketSphinxEngine {
    /// The language served, `en` or `es`.
    language: &'static str,
    /// How the words of a session's phrases are pronounced.
    pronunciations: Pronunciations,
    /// The acoustic model folder (`-hmm`), checked to exist.
    acoustic_model_dir: String,
    /// Every word the model can recognize, with its pronunciations.
    dictionary: Dictionary,
    /// The dictation decoder's dictionary file: English's most frequent
    /// words ([`ENGLISH_DICTATION_WORDS`]), Spanish's background words.
    dictation_dictionary_path: String,
    /// English: the words of that file, to which a stream adds the words of
    /// its phrases it lacks (so a command inside a sentence can still be
    /// transcribed: the general model knows them). `None` for Spanish, whose
    /// background language model knows only its own words.
    dictation_words: Option<DictationVocabulary>,
    /// The general language model's file.
    language_model_path: String,
    /// Spanish: the background's dictionary and language model, made at
    /// load and deleted with the engine.
    _generated_files: Vec<TemporaryModelFile>,
}

/// A [`SpeechError::ModelLoad`] for `path`.
fn model_load_error(path: &Path, reason: impl Into<String>) -> SpeechError {
    SpeechError::ModelLoad {
        engine: ENGINE_NAME,
        path: path.display().to_string(),
        reason: reason.into(),
    }
}

/// A [`SpeechError::Decode`].
fn decode_error(reason: impl Into<String>) -> SpeechError {
    SpeechError::Decode {
        engine: ENGINE_NAME,
        reason: reason.into(),
    }
}

/// `path` as UTF-8, which PocketSphinx's arguments must be here.
fn utf8_path(path: &Path) -> Result<&str, SpeechError> {
    path.to_str()
        .ok_or_else(|| model_load_error(path, "the path is not valid UTF-8"))
}

/// Checks that `model_dir` holds an acoustic model folder with every file
/// PocketSphinx needs, and returns that folder.
fn checked_acoustic_model_dir(model_dir: &Path) -> Result<PathBuf, SpeechError> {
    let acoustic_model_dir = model_dir.join(ACOUSTIC_MODEL_DIR_NAME);
    if !acoustic_model_dir.is_dir() {
        return Err(model_load_error(
            model_dir,
            format!(
                "no acoustic model folder {ACOUSTIC_MODEL_DIR_NAME}/ (expected the layout of \
                 {DEBIAN_EN_US_MODEL}, from Debian's pocketsphinx-en-us)"
            ),
        ));
    }
    let missing_files: Vec<&str> = ACOUSTIC_MODEL_FILES
        .into_iter()
        .filter(|file| !acoustic_model_dir.join(file).is_file())
        .collect();
    if !missing_files.is_empty() {
        return Err(model_load_error(
            &acoustic_model_dir,
            format!("the acoustic model lacks {}", missing_files.join(", ")),
        ));
    }
    if !MIXTURE_WEIGHT_FILES
        .iter()
        .any(|file| acoustic_model_dir.join(file).is_file())
    {
        return Err(model_load_error(
            &acoustic_model_dir,
            format!(
                "the acoustic model has no mixture weights ({})",
                MIXTURE_WEIGHT_FILES.join(" or ")
            ),
        ));
    }
    Ok(acoustic_model_dir)
}

/// Fails if the dictionary has a word the grammar reserves for itself.
fn check_no_grammar_word(
    dictionary: &Dictionary,
    dictionary_path: &Path,
) -> Result<(), SpeechError> {
    match grammar_words().find(|added| dictionary.contains(added.word)) {
        Some(clash) => Err(model_load_error(
            dictionary_path,
            format!(
                "the dictionary has a word {:?}, which the grammar reserves for itself",
                clash.word
            ),
        )),
        None => Ok(()),
    }
}

impl PocketSphinxEngine {
    /// Loads the English model folder `model_dir` ([`DEBIAN_EN_US_MODEL`] on
    /// Debian): checks the acoustic model's files, reads the dictionary, and
    /// creates one decoder to be sure PocketSphinx accepts them. Every
    /// failure is a [`SpeechError::ModelLoad`] that names what is missing.
    pub fn load(model_dir: &Path) -> Result<PocketSphinxEngine, SpeechError> {
        let acoustic_model_dir = checked_acoustic_model_dir(model_dir)?;
        let dictionary_path = model_dir.join(DICTIONARY_FILE_NAME);
        let dictionary = Dictionary::load(&dictionary_path).map_err(|error| {
            model_load_error(
                &dictionary_path,
                format!("cannot read the dictionary: {error}"),
            )
        })?;
        if dictionary.is_empty() {
            return Err(model_load_error(
                &dictionary_path,
                "the dictionary has no words",
            ));
        }
        check_no_grammar_word(&dictionary, &dictionary_path)?;
        let language_model_path = model_dir.join(LANGUAGE_MODEL_FILE_NAME);
        if !language_model_path.is_file() {
            return Err(model_load_error(
                model_dir,
                format!(
                    "no general language model {LANGUAGE_MODEL_FILE_NAME} (Debian's \
                     pocketsphinx-en-us ships it)"
                ),
            ));
        }
        let language_model = utf8_path(&language_model_path)?.to_owned();
        let unigrams = ffi::unigram_scores(&language_model)
            .map_err(|reason| model_load_error(&language_model_path, reason))?;
        let vocabulary =
            DictationVocabulary::most_frequent(&dictionary, unigrams, ENGLISH_DICTATION_WORDS);
        let dictation_file =
            TemporaryModelFile::write(&vocabulary.text, "dict").map_err(|error| {
                model_load_error(
                    &std::env::temp_dir(),
                    format!("cannot write the dictation dictionary: {error}"),
                )
            })?;
        let engine = PocketSphinxEngine {
            language: LANGUAGE,
            pronunciations: Pronunciations::Dictionary,
            acoustic_model_dir: utf8_path(&acoustic_model_dir)?.to_owned(),
            dictionary,
            dictation_dictionary_path: utf8_path(dictation_file.path())?.to_owned(),
            dictation_words: Some(vocabulary),
            language_model_path: language_model,
            _generated_files: vec![dictation_file],
        };
        engine.probe(model_dir)?;
        Ok(engine)
    }

    /// Spanish on the English acoustic model of `model_dir`
    /// ([`DEBIAN_EN_US_MODEL`]): pronunciations by rule, and a background of
    /// free Spanish made of the 5000 most frequent words (see `spanish`).
    /// Their dictionary and language model are written to the temporary
    /// folder and kept there while the engine lives.
    pub fn load_spanish(model_dir: &Path) -> Result<PocketSphinxEngine, SpeechError> {
        let acoustic_model_dir = checked_acoustic_model_dir(model_dir)?;
        let background: Vec<(&str, u64)> = spanish::background_words().collect();
        let dictionary_text =
            spanish::spanish_dictionary_text(background.iter().map(|(word, _)| *word));
        let write_error = |error: std::io::Error| {
            model_load_error(
                &std::env::temp_dir(),
                format!("cannot write the Spanish background model: {error}"),
            )
        };
        let dictionary_file =
            TemporaryModelFile::write(&dictionary_text, "dict").map_err(write_error)?;
        let language_model_file =
            TemporaryModelFile::write(&spanish::unigram_language_model(&background), "lm")
                .map_err(write_error)?;
        let dictionary = Dictionary::parse(&dictionary_text);
        check_no_grammar_word(&dictionary, dictionary_file.path())?;
        let engine = PocketSphinxEngine {
            language: SPANISH_LANGUAGE,
            pronunciations: Pronunciations::SpanishRules,
            acoustic_model_dir: utf8_path(&acoustic_model_dir)?.to_owned(),
            dictionary,
            dictation_dictionary_path: utf8_path(dictionary_file.path())?.to_owned(),
            dictation_words: None,
            language_model_path: utf8_path(language_model_file.path())?.to_owned(),
            _generated_files: vec![dictionary_file, language_model_file],
        };
        engine.probe(model_dir)?;
        Ok(engine)
    }

    /// Creates one recognizer, so that a model PocketSphinx refuses fails
    /// at start-up rather than at the first stream.
    fn probe(&self, model_dir: &Path) -> Result<(), SpeechError> {
        let probe_phrase = self.dictionary.probe_word().ok_or_else(|| {
            model_load_error(
                Path::new(&self.dictation_dictionary_path),
                "the dictionary has no plain word",
            )
        })?;
        PocketSphinxRecognizer::new(self, &self.dictionary, &[vec![probe_phrase]]).map_err(
            |error| {
                model_load_error(
                    model_dir,
                    format!("PocketSphinx refused the model: {error}"),
                )
            },
        )?;
        Ok(())
    }

    /// The dictionary the words of `phrases` are looked up in: English's
    /// whole dictionary, or Spanish pronunciations made for these words.
    fn phrase_dictionary(&self, phrases: &[String]) -> Cow<'_, Dictionary> {
        match self.pronunciations {
            Pronunciations::Dictionary => Cow::Borrowed(&self.dictionary),
            Pronunciations::SpanishRules => {
                let words: Vec<String> = phrases
                    .iter()
                    .flat_map(|phrase| phrase_words(phrase))
                    .collect();
                Cow::Owned(Dictionary::parse(&spanish::spanish_dictionary_text(
                    words.iter().map(String::as_str),
                )))
            }
        }
    }
}

impl Engine for PocketSphinxEngine {
    fn name(&self) -> &'static str {
        ENGINE_NAME
    }

    fn language(&self) -> &str {
        self.language
    }

    /// A recognizer whose grammar holds the phrases of `phrases` that the
    /// dictionary knows every word of; the others are left out (see
    /// [`Engine::unknown_words`]). An error if none is left.
    fn recognizer(&self, phrases: &[String]) -> Result<Box<dyn Recognizer>, SpeechError> {
        let dictionary = self.phrase_dictionary(phrases);
        let recognizable = recognizable_phrases(&dictionary, phrases);
        if recognizable.phrases.is_empty() {
            return Err(SpeechError::Grammar {
                engine: ENGINE_NAME,
                reason: format!(
                    "none of the {} phrases can be recognized; the dictionary lacks: {}",
                    phrases.len(),
                    if recognizable.unknown_words.is_empty() {
                        "(no words were given)".to_owned()
                    } else {
                        recognizable.unknown_words.join(", ")
                    }
                ),
            });
        }
        let recognizer = PocketSphinxRecognizer::new(self, &dictionary, &recognizable.phrases)?;
        Ok(Box::new(recognizer))
    }

    fn unknown_words(&self, phrases: &[String]) -> Vec<String> {
        recognizable_phrases(&self.phrase_dictionary(phrases), phrases).unknown_words
    }

    fn min_confidence(&self, mode: ListenMode) -> f64 {
        match mode {
            ListenMode::PushToTalk => PUSH_TO_TALK_MIN_CONFIDENCE,
            ListenMode::Continuous => match self.pronunciations {
                Pronunciations::Dictionary => ENGLISH_CONTINUOUS_MIN_CONFIDENCE,
                Pronunciations::SpanishRules => SPANISH_CONTINUOUS_MIN_CONFIDENCE,
            },
        }
    }
}

/// The words the English dictation decoder searches: the general model's
/// most frequent that the dictionary can pronounce, and their dictionary
/// lines.
#[derive(Debug)]
struct DictationVocabulary {
    words: HashSet<String>,
    /// The dictionary lines of `words`, every pronunciation.
    text: String,
}

impl DictationVocabulary {
    /// The `n_words` words of highest unigram score (ties by spelling, so
    /// the choice is the same every start) among `unigrams` that
    /// `dictionary` holds; the model's sentence marks and unknown word are
    /// no words to say.
    fn most_frequent(
        dictionary: &Dictionary,
        mut unigrams: Vec<(String, i32)>,
        n_words: usize,
    ) -> DictationVocabulary {
        unigrams.retain(|(word, _)| dictionary.contains(word) && is_spoken_word(word));
        unigrams.sort_by(|(word_a, score_a), (word_b, score_b)| {
            score_b.cmp(score_a).then_with(|| word_a.cmp(word_b))
        });
        unigrams.truncate(n_words);
        let mut words: Vec<String> = unigrams.into_iter().map(|(word, _)| word).collect();
        words.sort_unstable();
        let text = dictionary.entries_of(words.iter().map(String::as_str));
        DictationVocabulary {
            words: words.into_iter().collect(),
            text,
        }
    }

    /// The dictionary text of this vocabulary and the spoken words of
    /// `phrases` it lacks, or `None` when it lacks none.
    fn with_missing_words(
        &self,
        dictionary: &Dictionary,
        phrases: &[Vec<String>],
    ) -> Option<String> {
        let mut missing: Vec<&str> = phrases
            .iter()
            .flatten()
            .map(String::as_str)
            .filter(|word| is_spoken_word(word) && !self.words.contains(*word))
            .collect();
        if missing.is_empty() {
            return None;
        }
        missing.sort_unstable();
        missing.dedup();
        Some(format!("{}{}", self.text, dictionary.entries_of(missing)))
    }
}

/// One stream's two decoders and where they are in the stream.
struct PocketSphinxRecognizer {
    /// The command decoder: the session's phrases only.
    decoder: Decoder,
    /// The dictation decoder: any English, fed the same audio.
    dictation: Decoder,
    /// Whether `ps_start_utt` was called and the utterance not yet ended.
    utterance_running: bool,
    /// Whether the detector has reported speech in the running utterance.
    heard_speech: bool,
    /// Samples fed since speech was first heard in the running utterance.
    speech_samples: usize,
    /// Utterances that ended in one [`Recognizer::accept`] call beyond the
    /// one it returned; the next calls return them, in order.
    pending_finals: VecDeque<FinalResult>,
}

impl PocketSphinxRecognizer {
    /// A decoder for `phrases` (spellings of `dictionary`, at least one),
    /// with an utterance started.
    fn new(
        engine: &PocketSphinxEngine,
        dictionary: &Dictionary,
        phrases: &[Vec<String>],
    ) -> Result<PocketSphinxRecognizer, SpeechError> {
        let dictionary_file =
            TemporaryModelFile::write(&dictionary_text(dictionary, phrases), "dict").map_err(
                |error| {
                    model_load_error(
                        &std::env::temp_dir(),
                        format!("cannot write the stream's dictionary: {error}"),
                    )
                },
            )?;
        let settings = DecoderSettings {
            acoustic_model_dir: &engine.acoustic_model_dir,
            dictionary: utf8_path(dictionary_file.path())?,
            arguments: &COMMAND_DECODER_ARGUMENTS,
        };
        let mut decoder = Decoder::new(&settings).map_err(|reason| {
            model_load_error(&PathBuf::from(&engine.acoustic_model_dir), reason)
        })?;
        // The decoder has read the dictionary; the file is no longer needed.
        drop(dictionary_file);
        decoder
            .set_grammar(&jsgf(phrases))
            .map_err(|reason| SpeechError::Grammar {
                engine: ENGINE_NAME,
                reason,
            })?;
        // A stream whose phrases hold words the dictation vocabulary lacks
        // gets a dictionary of its own: the vocabulary and those words.
        let stream_dictation_file = match engine
            .dictation_words
            .as_ref()
            .and_then(|vocabulary| vocabulary.with_missing_words(dictionary, phrases))
        {
            Some(text) => Some(TemporaryModelFile::write(&text, "dict").map_err(|error| {
                model_load_error(
                    &std::env::temp_dir(),
                    format!("cannot write the stream's dictation dictionary: {error}"),
                )
            })?),
            None => None,
        };
        let dictation_dictionary = match &stream_dictation_file {
            Some(file) => utf8_path(file.path())?,
            None => engine.dictation_dictionary_path.as_str(),
        };
        let mut dictation = Decoder::new(&DecoderSettings {
            acoustic_model_dir: &engine.acoustic_model_dir,
            dictionary: dictation_dictionary,
            arguments: &DICTATION_DECODER_ARGUMENTS,
        })
        .map_err(|reason| model_load_error(&PathBuf::from(dictation_dictionary), reason))?;
        drop(stream_dictation_file);
        dictation
            .set_language_model(&engine.language_model_path)
            .map_err(|reason| {
                model_load_error(&PathBuf::from(&engine.language_model_path), reason)
            })?;
        let mut recognizer = PocketSphinxRecognizer {
            decoder,
            dictation,
            utterance_running: false,
            heard_speech: false,
            speech_samples: 0,
            pending_finals: VecDeque::new(),
        };
        recognizer.ensure_utterance()?;
        Ok(recognizer)
    }

    /// Starts an utterance unless one is running (after a failed restart, the
    /// next call tries again).
    fn ensure_utterance(&mut self) -> Result<(), SpeechError> {
        if !self.utterance_running {
            self.decoder.start_utterance().map_err(decode_error)?;
            self.dictation.start_utterance().map_err(decode_error)?;
            self.utterance_running = true;
            self.heard_speech = false;
            self.speech_samples = 0;
        }
        Ok(())
    }

    /// Ends the running utterance, returns its result and starts the next:
    /// the command decoder's or the dictation decoder's, as
    /// [`chosen_result`] decides.
    ///
    /// When no path reached the grammar's end (5prealpha then has no final
    /// hypothesis, as when the audio stops mid-word), the command result is
    /// the best partial hypothesis, taken just before the end.
    fn end_utterance(&mut self) -> Result<FinalResult, SpeechError> {
        self.ensure_utterance()?;
        let frames =
            self.speech_samples as f64 / (f64::from(super::SAMPLE_RATE_HZ) / FRAMES_PER_SECOND);
        let partial = self.decoder.scored_hypothesis();
        let partial_segments = self.decoder.segments();
        self.decoder.end_utterance().map_err(decode_error)?;
        self.dictation.end_utterance().map_err(decode_error)?;
        self.utterance_running = false;
        let command = match self.decoder.scored_hypothesis() {
            Some((hypothesis, score)) => {
                let segments = self.decoder.segments();
                ScoredResult {
                    result: result_of(Some(&hypothesis), &segments),
                    score: Some(score),
                    pauses_are_silent: pauses_are_silent(&segments),
                }
            }
            None => ScoredResult {
                result: result_of(
                    partial.as_ref().map(|(text, _)| text.as_str()),
                    &partial_segments,
                ),
                score: partial.map(|(_, score)| score),
                pauses_are_silent: pauses_are_silent(&partial_segments),
            },
        };
        self.dictation.compute_posteriors();
        let dictation = match self.dictation.scored_hypothesis() {
            Some((hypothesis, score)) => ScoredResult {
                result: result_of(Some(&hypothesis), &self.dictation.segments()),
                score: Some(score),
                pauses_are_silent: true,
            },
            None => ScoredResult {
                result: FinalResult::default(),
                score: None,
                pauses_are_silent: true,
            },
        };
        let result = chosen_result(command, dictation, frames);
        self.ensure_utterance()?;
        Ok(result)
    }
}

/// One decoder's result for an utterance and its path score, if it had a path.
#[derive(Clone, Debug, PartialEq)]
struct ScoredResult {
    result: FinalResult,
    score: Option<i32>,
    /// Whether every pause between two phrases of the path sounds like one
    /// ([`pauses_are_silent`]); always true for free speech, which has none.
    pauses_are_silent: bool,
}

/// Whether every `_pause_` of a grammar path sounds like silence: its
/// acoustic score per frame is no worse than [`WORST_PAUSE_SCORE_PER_FRAME`].
///
/// Why: a sentence that is no command, or that holds one among other words,
/// is forced by the grammar into a sequence of phrases ("I think the coffee
/// machine is broken again" came out as "that's it, awful, finish, not
/// there"; "go forward ten meters" as "go forward, reverse"), and the
/// pauses between them then cover speech. A real pause (a comma) scored
/// about -45 a frame, silence -12 to -40; these covered speech at -108 to
/// -168. Of the thresholds measured (docs/speech.md), -60 gave the fewest
/// false events (English push-to-talk 1.2 a minute, against 2.9 at -80 and
/// 7.8 with no such check) and the most embedded commands understood.
fn pauses_are_silent(segments: &[Segment]) -> bool {
    segments
        .iter()
        .filter(|segment| base_word(&segment.word) == PAUSE_WORD.word)
        .all(|pause| {
            let n_frames = f64::from((pause.end_frame - pause.start_frame + 1).max(1));
            f64::from(pause.acoustic_score) / n_frames >= WORST_PAUSE_SCORE_PER_FRAME
        })
}

/// How far the grammar can be believed, in [0, 1], from how much worse its
/// path scored than free speech's over the utterance's `frames`:
/// `exp(per-frame difference / scale)`, 1 when the grammar scored as well or
/// better. A likelihood ratio against a background model, the classic
/// confidence of a keyword decoder; the dictation decoder is the background.
pub fn grammar_confidence(grammar_score: i32, dictation_score: i32, frames: f64) -> f64 {
    if frames <= 0.0 {
        return 0.0;
    }
    let per_frame = (f64::from(grammar_score) - f64::from(dictation_score)) / frames;
    (per_frame / GRAMMAR_SCORE_SCALE_PER_FRAME).exp().min(1.0)
}

/// The result that speaks for an utterance: the command decoder's, with
/// every word at the grammar's confidence, when that confidence is at least
/// [`GRAMMAR_MIN_CONFIDENCE`]; otherwise the dictation decoder's transcript
/// with its posteriors (perhaps with words of interest among other words,
/// perhaps with none).
fn chosen_result(command: ScoredResult, dictation: ScoredResult, frames: f64) -> FinalResult {
    let confidence = match (command.score, dictation.score) {
        // Phrases joined by a "pause" that covers speech are not what was said.
        _ if !command.pauses_are_silent => 0.0,
        (Some(grammar), Some(free)) => grammar_confidence(grammar, free, frames),
        // No free-speech path at all: nothing to compare against.
        (Some(_), None) => 1.0,
        (None, _) => 0.0,
    };
    tracing::debug!(
        grammar = %command.result.text,
        dictation = %dictation.result.text,
        confidence,
        frames,
        "pocketsphinx: grammar against free speech"
    );
    if !command.result.text.is_empty() && confidence >= GRAMMAR_MIN_CONFIDENCE {
        let mut result = command.result;
        for word in &mut result.words {
            word.confidence = confidence;
        }
        result
    } else {
        dictation.result
    }
}

/// A result from a hypothesis and its segments: the text from the
/// hypothesis, the words with their times from the segments; fillers and the
/// grammar's own words left out of both.
fn result_of(hypothesis: Option<&str>, segments: &[Segment]) -> FinalResult {
    let text = spoken_text(hypothesis.unwrap_or_default());
    let words = segments
        .iter()
        .filter_map(|segment| {
            let word = base_word(&segment.word);
            is_spoken_word(word).then(|| RecognizedWord {
                word: word.to_owned(),
                start_s: f64::from(segment.start_frame) / FRAMES_PER_SECOND,
                // The end frame is inclusive.
                end_s: f64::from(segment.end_frame + 1) / FRAMES_PER_SECOND,
                confidence: segment.posterior,
            })
        })
        .collect();
    FinalResult { text, words }
}

/// The spoken words of a hypothesis, separated by single spaces.
fn spoken_text(hypothesis: &str) -> String {
    hypothesis
        .split_whitespace()
        .map(base_word)
        .filter(|word| is_spoken_word(word))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Appends `next` to `merged`: texts joined by a space, words concatenated.
fn merge_into(merged: &mut FinalResult, next: FinalResult) {
    if !next.text.is_empty() {
        if !merged.text.is_empty() {
            merged.text.push(' ');
        }
        merged.text.push_str(&next.text);
    }
    merged.words.extend(next.words);
}

impl Recognizer for PocketSphinxRecognizer {
    /// Feeds `samples` in steps of 50 ms, ending the utterance where the
    /// detector says speech stopped. An utterance that decodes to nothing
    /// (noise the detector took for speech) is not reported. When one call
    /// ends several utterances, it returns the first and the next calls the
    /// others.
    fn accept(&mut self, samples: &[i16]) -> Result<Recognition, SpeechError> {
        for chunk in samples.chunks(ENDPOINT_CHECK_SAMPLES) {
            self.ensure_utterance()?;
            self.decoder.process(chunk).map_err(decode_error)?;
            self.dictation.process(chunk).map_err(decode_error)?;
            let in_speech = self.decoder.in_speech();
            self.heard_speech |= in_speech;
            if self.heard_speech {
                self.speech_samples += chunk.len();
            }
            let speech_ended = self.heard_speech && !in_speech;
            if speech_ended || self.speech_samples >= MAX_UTTERANCE_SAMPLES {
                let result = self.end_utterance()?;
                if !result.text.is_empty() {
                    self.pending_finals.push_back(result);
                }
            }
        }
        match self.pending_finals.pop_front() {
            Some(result) => Ok(Recognition::Final(result)),
            None => Ok(Recognition::Partial(spoken_text(
                self.decoder.hypothesis().as_deref().unwrap_or_default(),
            ))),
        }
    }

    /// Ends the running utterance: its result, after those of any utterances
    /// that ended but were not yet returned, in one [`FinalResult`]. Empty
    /// when nothing was recognized.
    fn finish(&mut self) -> Result<FinalResult, SpeechError> {
        let mut merged = FinalResult::default();
        while let Some(result) = self.pending_finals.pop_front() {
            merge_into(&mut merged, result);
        }
        let current = self.end_utterance()?;
        merge_into(&mut merged, current);
        Ok(merged)
    }
}
