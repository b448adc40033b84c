//! Turns the teacher's words into teaching events: the paper's interpreter,
//! which looks for words of interest in a transcript "considering the stage of
//! the learning process" (Section 3).
//!
//! Read in this order:
//! - [`mod@normalize`]: how text is compared (case, accents, punctuation, clauses).
//! - [`meaning`]: what a phrase can mean, a [`CommandWord`], a qualifier, or
//!   "forget that".
//! - [`vocabulary`]: per-language data files (`server/vocab/*.toml`); Spanish,
//!   with the paper's Table 1, English and Korean are built in, others load
//!   from a path.
//! - [`matching`]: finding phrases in an utterance (whole words, longest first,
//!   negation).
//! - [`interpretation`]: one utterance in a [`Phase`], and the events it yields
//!   (where "forget that" becomes `TeachingEvent::Forget`).
//!
//! Invariant: pure and synchronous; no IO except [`Vocabulary::load_file`], no
//! clocks, no async, no JSON. Wire types live at the server's edge.

pub mod interpretation;
pub mod matching;
pub mod meaning;
pub mod normalize;
pub mod vocabulary;

#[cfg(test)]
mod builtin_tests;

pub use interpretation::{
    interpret, interpret_heard, Guess, HeardWord, Interpretation, InterpretationKind, Phase,
};
pub use matching::NEGATION_MAX_GAP_WORDS;
pub use meaning::{CommandWord, Meaning};
pub use normalize::normalize;
pub use vocabulary::{Vocabulary, VocabularyError, VocabularyPhrase};
