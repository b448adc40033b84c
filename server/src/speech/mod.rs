//! Speech recognition: streaming engines behind one [`Recognizer`] trait, fed
//! 16 kHz mono 16-bit PCM, restricted to a session vocabulary's phrases.
//!
//! Read in this order: this file (the traits), [`vosk`] (Vosk through the
//! `vosk` crate, any language with a model folder), [`pocketsphinx`] (CMU
//! PocketSphinx through Debian's library, English offline).
//!
//! Each engine is a cargo feature of its name, on by default; a build
//! without it has no such module, and [`SpeechError::NotBuiltIn`] is what
//! asking for it answers (`service::voice` is the one place that asks).
//!
//! Invariant: a [`Recognizer`] is used by one stream at a time, from a
//! blocking thread, never on the async runtime; an [`Engine`] (the loaded
//! model) is shared by every stream of its language.

pub mod audio;
#[cfg(feature = "pocketsphinx")]
pub mod pocketsphinx;
pub mod synthesis;
#[cfg(feature = "vosk")]
pub mod vosk;
#[cfg(feature = "vosk")]
pub mod vosk_endpointing;
pub mod wav;

/// The sample rate every recognizer is fed, Hz.
pub const SAMPLE_RATE_HZ: u32 = 16_000;

/// One recognized word with its timing and confidence.
#[derive(Clone, Debug, PartialEq)]
pub struct RecognizedWord {
    /// The word as the engine spells it.
    pub word: String,
    /// Start, seconds from the start of the utterance's stream.
    pub start_s: f64,
    /// End, seconds.
    pub end_s: f64,
    /// Confidence in [0, 1].
    pub confidence: f64,
}

/// The final result of one utterance.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FinalResult {
    /// The recognized text (empty when nothing was recognized).
    pub text: String,
    /// Its words.
    pub words: Vec<RecognizedWord>,
}

impl FinalResult {
    /// Its words as the interpreter's confidence gate takes them.
    pub fn heard_words(&self) -> Vec<crate::interpret::HeardWord> {
        self.words
            .iter()
            .map(|word| crate::interpret::HeardWord {
                text: word.word.clone(),
                confidence: word.confidence,
            })
            .collect()
    }
}

/// What feeding audio produced.
#[derive(Clone, Debug, PartialEq)]
pub enum Recognition {
    /// Still listening; the best guess so far (may be empty).
    Partial(String),
    /// The engine detected the end of an utterance.
    Final(FinalResult),
}

/// Why recognition failed.
#[derive(Debug, thiserror::Error)]
pub enum SpeechError {
    /// This build has no such engine: its cargo feature was off.
    #[error(
        "{engine} is not built in: this teachbot was compiled without the cargo feature `{engine}`"
    )]
    NotBuiltIn {
        /// Engine name, which is also its feature's.
        engine: &'static str,
    },
    /// The model could not be loaded.
    #[error("cannot load the {engine} model at {path}: {reason}")]
    ModelLoad {
        /// Engine name.
        engine: &'static str,
        /// Model path.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// The grammar could not be built or set.
    #[error("{engine} grammar: {reason}")]
    Grammar {
        /// Engine name.
        engine: &'static str,
        /// What went wrong.
        reason: String,
    },
    /// The engine failed while decoding.
    #[error("{engine} decoding failed: {reason}")]
    Decode {
        /// Engine name.
        engine: &'static str,
        /// What went wrong.
        reason: String,
    },
}

/// How the teacher talks to a stream, which decides how sure a recognizer
/// must be before words of interest are applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ListenMode {
    /// The microphone is open only while the button is held: the person is
    /// talking to the robot.
    PushToTalk,
    /// The microphone stays open ("keep listening", and every vosk-server
    /// client): the person may be talking to someone else, so it is stricter.
    Continuous,
}

impl ListenMode {
    /// Parses `push_to_talk` or `continuous`, the `/listen` config's `listen_mode`.
    pub fn from_name(name: &str) -> Option<ListenMode> {
        match name {
            "push_to_talk" => Some(ListenMode::PushToTalk),
            "continuous" => Some(ListenMode::Continuous),
            _ => None,
        }
    }

    /// The wire name.
    pub fn name(self) -> &'static str {
        match self {
            ListenMode::PushToTalk => "push_to_talk",
            ListenMode::Continuous => "continuous",
        }
    }
}

/// One stream's decoder.
pub trait Recognizer: Send {
    /// Feeds 16 kHz mono samples. Returns [`Recognition::Final`] when the
    /// engine detects the end of an utterance (silence after speech), and a
    /// partial result otherwise.
    fn accept(&mut self, samples: &[i16]) -> Result<Recognition, SpeechError>;

    /// Ends the current utterance now (end of stream, push-to-talk release):
    /// the final result of everything fed since the last final result. The
    /// recognizer is then ready for the next utterance.
    fn finish(&mut self) -> Result<FinalResult, SpeechError>;
}

/// A loaded engine for one language, shared by every stream of it.
pub trait Engine: Send + Sync {
    /// `vosk` or `pocketsphinx`.
    fn name(&self) -> &'static str;

    /// The language it serves, e.g. `en`.
    fn language(&self) -> &str;

    /// A recognizer restricted to `phrases` (each a word or a short phrase).
    fn recognizer(&self, phrases: &[String]) -> Result<Box<dyn Recognizer>, SpeechError>;

    /// The words of `phrases` the model does not know (they cannot be recognized).
    fn unknown_words(&self, phrases: &[String]) -> Vec<String>;

    /// The confidence a result's words of interest need, in `mode`, to be
    /// applied; below it they are reported as uncertain. Each engine's
    /// confidences mean something different, so each has its own, measured
    /// with `teachbot speech-report`.
    fn min_confidence(&self, mode: ListenMode) -> f64;
}
