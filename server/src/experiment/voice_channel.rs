//! The teacher with a real voice (`teachbot experiment --teacher-voice en`):
//! every word the simulated teacher says is spoken by espeak-ng, passed
//! through a real recognizer, and interpreted; the robot gets what was
//! recognized. Recognition errors then come from the recognizer, not from a
//! dice roll.
//!
//! A person never says a word the same way twice: each utterance picks one of
//! the vocabulary's phrases for its meaning, a speaking rate and a pitch from
//! a small spread around the language's voice, and a fresh faint noise floor.
//! Nor only the bare words: part of the time ([`CARRIER_SHARE`]) they are
//! said inside a carrier sentence ("okay, now turn left", "ahora a la
//! izquierda"), as a person talks, so the experiment measures the whole
//! chain from speech to what is applied.
//! The synthesized audio of each (phrase, rate, pitch) is kept, so espeak-ng
//! runs once per variant for the whole experiment; recognition runs for every
//! utterance.
//!
//! IO edge: runs espeak-ng and sox. One recognizer per channel, reset after
//! each utterance, as one push-to-talk stream of the page would be.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use anyhow::Context;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::channel::{event_meanings, RecognitionTally, TeacherChannel};
use crate::interpret::{interpret, interpret_heard, Meaning, Phase, Vocabulary};
use crate::learn::TeachingEvent;
use crate::speech::synthesis::{synthesize, with_noise_floor, SpokenVoice};
use crate::speech::{Engine, FinalResult, ListenMode, Recognition, Recognizer, SAMPLE_RATE_HZ};

/// Silence before and after each utterance: 0.3 s, as a push-to-talk button
/// pressed a little before and released a little after speaking.
const PAD_SAMPLES: usize = (SAMPLE_RATE_HZ as usize * 3) / 10;

/// The microphone's noise floor, +- least significant bits (about -67 dBFS).
const NOISE_FLOOR_LSB: i16 = 15;

/// Samples per call to the recognizer: 0.1 s, as the page streams them.
const FEED_SAMPLES: usize = (SAMPLE_RATE_HZ / 10) as usize;

/// Offsets of the speaking rate from the voice's own, words per minute.
const RATE_SPREAD_WPM: [i32; 3] = [-15, 0, 15];

/// Pitches an utterance may take (espeak-ng's default is 50).
const PITCH_SPREAD: [u32; 3] = [40, 50, 60];

/// The share of utterances whose words are said inside a carrier sentence.
const CARRIER_SHARE: f64 = 0.3;

/// Sentences the teacher puts its words in (`{}`), per language. None holds
/// a word of interest (a test checks each against its vocabulary); a
/// phrase that would mean something else inside one (Spanish "para" counts
/// only alone) is said alone instead.
fn carrier_sentences(language: &str) -> &'static [&'static str] {
    match language {
        "en" => &[
            "okay, now {}",
            "{}, please",
            "now {}",
            "hmm, {}",
            "and now {}",
            "{} now",
        ],
        "es" => &[
            "ahora {}",
            "{}, por favor",
            "vale, {}",
            "a ver, {}",
            "venga, {}",
            "{} ahora",
        ],
        "ko" => &["자, {}", "이제 {}", "음, {}", "{} 이제"],
        _ => &[],
    }
}

/// Audio of one phrase in one variant of the voice.
type AudioCache = Mutex<HashMap<(String, u32, u32), Arc<Vec<i16>>>>;

/// Everything the voice channels of an experiment share: the engine (model
/// loaded once), the vocabulary, the voice and the synthesized audio.
pub struct TeacherVoice {
    engine: Arc<dyn Engine>,
    vocabulary: Arc<Vocabulary>,
    voice: SpokenVoice,
    grammar: Vec<String>,
    phrases_by_meaning: HashMap<Meaning, Vec<String>>,
    audio: AudioCache,
}

impl TeacherVoice {
    /// The voice of `vocabulary`'s language through `engine`. Checks that
    /// espeak-ng and sox run and that a recognizer can be made, so a missing
    /// tool fails here and not in the middle of a run.
    pub fn new(
        engine: Arc<dyn Engine>,
        vocabulary: Arc<Vocabulary>,
    ) -> anyhow::Result<TeacherVoice> {
        let language = vocabulary.language().to_string();
        let voice = SpokenVoice::for_language(&language)
            .with_context(|| format!("no espeak-ng voice is set for language {language:?}"))?;
        let mut phrases_by_meaning: HashMap<Meaning, Vec<String>> = HashMap::new();
        for phrase in vocabulary.phrases() {
            // A phrase whose interpretation alone is not its meaning (one
            // that only counts in company) is not one to say on its own.
            let alone = interpret(&vocabulary, &phrase.text, Phase::Learn);
            let meanings: Vec<Meaning> = alone.events.iter().flat_map(event_meanings).collect();
            if meanings == [phrase.meaning] {
                phrases_by_meaning
                    .entry(phrase.meaning)
                    .or_default()
                    .push(phrase.text.clone());
            }
        }
        let grammar = vocabulary.grammar_phrases();
        let teacher_voice = TeacherVoice {
            engine,
            vocabulary,
            voice,
            grammar,
            phrases_by_meaning,
            audio: Mutex::new(HashMap::new()),
        };
        let probe = teacher_voice
            .phrases_by_meaning
            .values()
            .flatten()
            .next()
            .cloned()
            .context("the vocabulary has no phrase to say")?;
        teacher_voice.audio_of(&probe, teacher_voice.voice.words_per_minute, 50)?;
        teacher_voice.engine.recognizer(&teacher_voice.grammar)?;
        Ok(teacher_voice)
    }

    /// The recognizer's name, for the summary.
    pub fn engine_name(&self) -> &'static str {
        self.engine.name()
    }

    /// The language spoken.
    pub fn language(&self) -> &str {
        self.vocabulary.language()
    }

    /// A channel for one run, with its own recognizer.
    pub fn channel(&self) -> anyhow::Result<VoiceChannel<'_>> {
        Ok(VoiceChannel {
            voice: self,
            recognizer: self.engine.recognizer(&self.grammar)?,
            tally: RecognitionTally::default(),
        })
    }

    /// The audio of `phrase` at a rate and pitch, synthesized on first use.
    fn audio_of(
        &self,
        phrase: &str,
        words_per_minute: u32,
        pitch: u32,
    ) -> anyhow::Result<Arc<Vec<i16>>> {
        let key = (phrase.to_string(), words_per_minute, pitch);
        if let Some(audio) = self
            .audio
            .lock()
            .ok()
            .and_then(|cache| cache.get(&key).cloned())
        {
            return Ok(audio);
        }
        let voice = self.voice.varied(words_per_minute, pitch);
        let audio = Arc::new(synthesize(&voice, phrase, SAMPLE_RATE_HZ)?);
        if let Ok(mut cache) = self.audio.lock() {
            cache.insert(key, Arc::clone(&audio));
        }
        Ok(audio)
    }

    /// The words for `meanings`, one phrase each, picked at random, and
    /// whether they were put in a carrier sentence ([`CARRIER_SHARE`] of
    /// the time, when the sentence still means exactly `meanings`).
    fn words_for(&self, meanings: &[Meaning], rng: &mut dyn RngCore) -> Option<(String, bool)> {
        let mut words = Vec::new();
        for meaning in meanings {
            let phrases = self.phrases_by_meaning.get(meaning)?;
            words.push(phrases[rng.random_range(0..phrases.len())].clone());
        }
        let words = words.join(", ");
        let carriers = carrier_sentences(self.vocabulary.language());
        if carriers.is_empty() || !rng.random_bool(CARRIER_SHARE) {
            return Some((words, false));
        }
        let sentence = carriers[rng.random_range(0..carriers.len())].replace("{}", &words);
        let in_sentence = interpret(&self.vocabulary, &sentence, Phase::Learn);
        let sentence_meanings: Vec<Meaning> =
            in_sentence.events.iter().flat_map(event_meanings).collect();
        if sentence_meanings == meanings {
            Some((sentence, true))
        } else {
            Some((words, false))
        }
    }
}

/// One run's way from the teacher's voice to the robot.
pub struct VoiceChannel<'a> {
    voice: &'a TeacherVoice,
    recognizer: Box<dyn Recognizer>,
    tally: RecognitionTally,
}

impl VoiceChannel<'_> {
    /// Recognizes one utterance: the whole audio, then the end of the
    /// utterance (push-to-talk released); every final result with words.
    fn recognize(&mut self, samples: &[i16]) -> Vec<FinalResult> {
        let mut finals = Vec::new();
        for chunk in samples.chunks(FEED_SAMPLES) {
            if let Ok(Recognition::Final(result)) = self.recognizer.accept(chunk) {
                finals.push(result);
            }
        }
        if let Ok(result) = self.recognizer.finish() {
            finals.push(result);
        }
        finals.retain(|result| !result.text.trim().is_empty());
        finals
    }
}

impl TeacherChannel for VoiceChannel<'_> {
    fn hear(
        &mut self,
        said: &TeachingEvent,
        phase: Phase,
        rng: &mut dyn RngCore,
    ) -> Vec<TeachingEvent> {
        let meanings = event_meanings(said);
        let rate_offset = RATE_SPREAD_WPM[rng.random_range(0..RATE_SPREAD_WPM.len())];
        let words_per_minute =
            (self.voice.voice.words_per_minute as i32 + rate_offset).max(80) as u32;
        let pitch = PITCH_SPREAD[rng.random_range(0..PITCH_SPREAD.len())];
        let said_as = self.voice.words_for(&meanings, rng);
        let in_sentence = said_as
            .as_ref()
            .is_some_and(|(_, in_sentence)| *in_sentence);
        let speech = said_as
            .and_then(|(words, _)| self.voice.audio_of(&words, words_per_minute, pitch).ok());
        let Some(speech) = speech else {
            // Nothing could be said for this meaning: the robot hears nothing.
            self.tally.record(&meanings, &[], in_sentence);
            return Vec::new();
        };
        let mut noise_rng = ChaCha8Rng::from_rng(&mut &mut *rng);
        let samples = with_noise_floor(&speech, PAD_SAMPLES, NOISE_FLOOR_LSB, &mut noise_rng);
        // The teacher talks to the robot, as with the button held: each
        // result is applied as the server would, uncertain words held back.
        let min_confidence = self.voice.engine.min_confidence(ListenMode::PushToTalk);
        let heard: Vec<TeachingEvent> = self
            .recognize(&samples)
            .iter()
            .flat_map(|result| {
                interpret_heard(
                    &self.voice.vocabulary,
                    &result.text,
                    &result.heard_words(),
                    phase,
                    min_confidence,
                )
                .events
            })
            .collect();
        let heard_meanings: Vec<Meaning> = heard.iter().flat_map(event_meanings).collect();
        self.tally.record(&meanings, &heard_meanings, in_sentence);
        heard
    }

    fn tally(&self) -> Option<RecognitionTally> {
        Some(self.tally)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn carrier_sentences_hold_no_word_of_interest() {
        for language in ["en", "es", "ko"] {
            let vocabulary = Vocabulary::builtin(language).expect("a built-in vocabulary");
            let carriers = carrier_sentences(language);
            assert!(!carriers.is_empty(), "{language}");
            for carrier in carriers {
                assert_eq!(carrier.matches("{}").count(), 1, "{carrier}");
                let bare = interpret(&vocabulary, &carrier.replace("{}", ""), Phase::Learn);
                assert!(
                    bare.words.is_empty(),
                    "{language}: {carrier:?} holds {:?}",
                    bare.words
                );
            }
        }
    }
}
