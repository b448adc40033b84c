//! `teachbot speech-report`: how well each language's speech engine hears a
//! teacher, measured on spoken corpora, so that every threshold and decoding
//! choice of `speech/` is chosen by figures (docs/speech.md).
//!
//! Three corpora per language, spoken by espeak-ng in several voices and
//! rates and fed to the engine the way `/listen` feeds it (0.1 s frames,
//! half a second of near-silence on each side):
//! - every phrase of the vocabulary, said alone, by every voice;
//! - `speech-corpus/LANG-embedded.txt`: sentences with one command or
//!   qualifier in carrier words ("okay now go forward a bit");
//! - `speech-corpus/LANG-non-command.txt`: everyday sentences without any
//!   word of interest, each said by two voices.
//!
//! An utterance is understood when what the session would apply (after the
//! confidence gate of the listen mode) is exactly what the interpreter finds
//! in its written text: the same command, the same qualifier and "forget
//! that" or not, nothing more. A false teaching event is a command, a
//! qualifier or a "forget that" applied from a non-command sentence. Both listen modes are scored on the same decoding:
//! they differ only in the confidence the words of interest need.
//!
//! IO edge: runs espeak-ng and sox, and times the decoders.

use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::interpret::{
    interpret, interpret_heard, CommandWord, InterpretationKind, Phase, Vocabulary,
};
use crate::learn::Qualifier;
use crate::speech::synthesis::{synthesize, with_noise_floor, SpokenVoice};
use crate::speech::{Engine, FinalResult, ListenMode, Recognition, SAMPLE_RATE_HZ};

/// Samples fed at a time: 0.1 s, as the page and vosk-server's clients send.
const FRAME_SAMPLES: usize = (SAMPLE_RATE_HZ / 10) as usize;

/// Near-silence on each side of an utterance: 0.5 s.
const PAD_SAMPLES: usize = (SAMPLE_RATE_HZ / 2) as usize;

/// The amplitude of the near-silence (a quiet room, not digital zero).
const NOISE_FLOOR_AMPLITUDE: i16 = 15;

/// The voices each non-command sentence is said by.
const NON_COMMAND_VOICES_PER_SENTENCE: usize = 2;

/// The built-in corpora of one language: (embedded, non-command) text.
fn builtin_corpora(language: &str) -> Option<(&'static str, &'static str)> {
    match language {
        "en" => Some((
            include_str!("../../speech-corpus/en-embedded.txt"),
            include_str!("../../speech-corpus/en-non-command.txt"),
        )),
        "es" => Some((
            include_str!("../../speech-corpus/es-embedded.txt"),
            include_str!("../../speech-corpus/es-non-command.txt"),
        )),
        "ko" => Some((
            include_str!("../../speech-corpus/ko-embedded.txt"),
            include_str!("../../speech-corpus/ko-non-command.txt"),
        )),
        _ => None,
    }
}

/// The voices a language's corpora are spoken by: espeak-ng's voice and its
/// rate in words per minute. Several synthesizers (espeak's own and Klatt's)
/// and rates from slow to quick, as different people speak.
pub fn report_voices(language: &str) -> Vec<SpokenVoice> {
    let voices: &[(&str, u32)] = match language {
        "en" => &[
            ("en-us", 150),
            ("en-us+klatt", 150),
            ("en-us+klatt3", 175),
            ("en-gb", 130),
        ],
        "es" => &[
            ("es", 150),
            ("es-419", 175),
            ("es+klatt", 130),
            ("es-419", 200),
        ],
        "ko" => &[("ko+klatt", 175), ("ko+klatt2", 150), ("ko+klatt3", 200)],
        _ => &[],
    };
    voices
        .iter()
        .map(|(voice, words_per_minute)| SpokenVoice {
            espeak_voice: (*voice).to_owned(),
            words_per_minute: *words_per_minute,
            pitch: 50,
        })
        .collect()
}

/// Lines of a corpus file: blank lines and `#` comments left out.
fn corpus_lines(text: &str) -> impl Iterator<Item = &str> {
    text.lines()
        .map(str::trim)
        .filter(|line| !line.is_empty() && !line.starts_with('#'))
}

/// What an utterance teaches: its last command, its last qualifier, and
/// whether it says "forget that".
type Taught = (Option<CommandWord>, Option<Qualifier>, bool);

/// Counts of one corpus in one listen mode.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CorpusScore {
    /// Utterances spoken.
    pub utterances: usize,
    /// Utterances understood exactly.
    pub understood: usize,
    /// Utterances with words of interest held back as uncertain.
    pub uncertain: usize,
    /// Commands and qualifiers applied that the text does not hold.
    pub false_events: usize,
    /// A few misheard utterances, for the report: text, then what was heard.
    pub examples: Vec<(String, String)>,
}

impl CorpusScore {
    /// Share understood, in [0, 1].
    pub fn understood_share(&self) -> f64 {
        if self.utterances == 0 {
            0.0
        } else {
            self.understood as f64 / self.utterances as f64
        }
    }
}

/// One language's figures.
#[derive(Clone, Debug, Default)]
pub struct LanguageReport {
    /// The language code.
    pub language: String,
    /// The engine's name.
    pub engine: String,
    /// Phrases said alone: push-to-talk, then continuous.
    pub phrases: [CorpusScore; 2],
    /// Embedded commands and qualifiers: push-to-talk, then continuous.
    pub embedded: [CorpusScore; 2],
    /// Non-command sentences: push-to-talk, then continuous.
    pub non_command: [CorpusScore; 2],
    /// Seconds of non-command speech (padding excluded).
    pub non_command_speech_s: f64,
    /// Seconds of audio fed, padding included.
    pub audio_s: f64,
    /// Seconds spent decoding it.
    pub decode_s: f64,
    /// Time from the end of an utterance's audio to its final result with
    /// push-to-talk (the `finish` of the button's release), each phrase.
    pub push_to_talk_latencies: Vec<Duration>,
}

impl LanguageReport {
    /// False teaching events per minute of non-command speech, in `mode_idx`
    /// (0 push-to-talk, 1 continuous).
    pub fn false_events_per_minute(&self, mode_idx: usize) -> f64 {
        if self.non_command_speech_s <= 0.0 {
            return 0.0;
        }
        self.non_command[mode_idx].false_events as f64 / (self.non_command_speech_s / 60.0)
    }

    /// Seconds of decoding per second of audio.
    pub fn real_time_factor(&self) -> f64 {
        if self.audio_s <= 0.0 {
            0.0
        } else {
            self.decode_s / self.audio_s
        }
    }

    /// The `share` quantile of the push-to-talk latencies, milliseconds.
    pub fn push_to_talk_latency_ms(&self, share: f64) -> f64 {
        let mut ms: Vec<f64> = self
            .push_to_talk_latencies
            .iter()
            .map(|latency| latency.as_secs_f64() * 1000.0)
            .collect();
        if ms.is_empty() {
            return 0.0;
        }
        ms.sort_by(f64::total_cmp);
        ms[((ms.len() - 1) as f64 * share).round() as usize]
    }
}

/// The two listen modes, in the order of the report's arrays.
const MODES: [ListenMode; 2] = [ListenMode::PushToTalk, ListenMode::Continuous];

/// What one utterance yielded: its final results, and how long the release
/// took.
struct Decoded {
    finals: Vec<FinalResult>,
    finish_latency: Duration,
}

/// Decodes `speech` as one utterance of a stream: padded, fed in frames,
/// then finished as a push-to-talk release would. Adds the audio and the
/// decoding time to `report`.
fn decode_utterance(
    recognizer: &mut dyn crate::speech::Recognizer,
    speech: &[i16],
    rng: &mut ChaCha8Rng,
    report: &mut LanguageReport,
) -> anyhow::Result<Decoded> {
    let audio = with_noise_floor(speech, PAD_SAMPLES, NOISE_FLOOR_AMPLITUDE, rng);
    let mut finals = Vec::new();
    let started = Instant::now();
    for frame in audio.chunks(FRAME_SAMPLES) {
        if let Recognition::Final(result) = recognizer.accept(frame)? {
            finals.push(result);
        }
    }
    let released = Instant::now();
    let last = recognizer.finish()?;
    let finish_latency = released.elapsed();
    report.decode_s += started.elapsed().as_secs_f64();
    report.audio_s += audio.len() as f64 / f64::from(SAMPLE_RATE_HZ);
    finals.push(last);
    finals.retain(|result| !result.text.trim().is_empty());
    Ok(Decoded {
        finals,
        finish_latency,
    })
}

/// What the session would apply from `finals` with `min_confidence`, how
/// many events that is, and whether any words were held back as uncertain.
fn applied(
    vocabulary: &Vocabulary,
    finals: &[FinalResult],
    min_confidence: f64,
) -> (Taught, usize, bool) {
    let mut taught: Taught = (None, None, false);
    let mut n_events = 0;
    let mut uncertain = false;
    for result in finals {
        let heard = interpret_heard(
            vocabulary,
            &result.text,
            &result.heard_words(),
            Phase::Learn,
            min_confidence,
        );
        uncertain |= heard.kind == InterpretationKind::Uncertain;
        let forgets = heard.kind == InterpretationKind::Forget;
        n_events += usize::from(heard.action.is_some())
            + usize::from(heard.qualifier.is_some())
            + usize::from(forgets);
        taught = (
            heard.action.or(taught.0),
            heard.qualifier.or(taught.1),
            forgets || taught.2,
        );
    }
    (taught, n_events, uncertain)
}

/// Scores one decoded utterance whose text is `text` in both modes.
fn score(
    engine: &dyn Engine,
    vocabulary: &Vocabulary,
    text: &str,
    decoded: &Decoded,
    scores: &mut [CorpusScore; 2],
) {
    let written = interpret(vocabulary, text, Phase::Learn);
    let expected: Taught = (
        written.action,
        written.qualifier,
        written.kind == InterpretationKind::Forget,
    );
    let n_expected = usize::from(expected.0.is_some())
        + usize::from(expected.1.is_some())
        + usize::from(expected.2);
    for (mode_idx, mode) in MODES.into_iter().enumerate() {
        let (taught, n_events, uncertain) =
            applied(vocabulary, &decoded.finals, engine.min_confidence(mode));
        let score = &mut scores[mode_idx];
        score.utterances += 1;
        score.uncertain += usize::from(uncertain);
        if taught == expected && n_events <= n_expected.max(1) {
            score.understood += 1;
        } else if score.examples.len() < 8 {
            let heard: Vec<&str> = decoded.finals.iter().map(|r| r.text.as_str()).collect();
            score.examples.push((text.to_owned(), heard.join(" / ")));
        }
        if n_expected == 0 {
            score.false_events += n_events;
        }
    }
}

/// Measures `engine` for its language with the built-in vocabulary and
/// corpora. `limit` caps each corpus (and the phrases) to its first lines,
/// for a quick look; `None` runs everything.
pub fn measure_language(
    engine: &dyn Engine,
    vocabulary: &Vocabulary,
    limit: Option<usize>,
) -> anyhow::Result<LanguageReport> {
    let language = engine.language().to_owned();
    let (embedded_text, non_command_text) = builtin_corpora(&language)
        .ok_or_else(|| anyhow::anyhow!("no speech corpus for language {language:?}"))?;
    let voices = report_voices(&language);
    anyhow::ensure!(!voices.is_empty(), "no report voices for {language:?}");
    let limit = limit.unwrap_or(usize::MAX);
    let grammar = vocabulary.grammar_phrases();
    let mut recognizer = engine.recognizer(&grammar)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut report = LanguageReport {
        language: language.clone(),
        engine: engine.name().to_owned(),
        ..LanguageReport::default()
    };

    for phrase in grammar.iter().take(limit) {
        for voice in &voices {
            let speech = synthesize(voice, phrase, SAMPLE_RATE_HZ)?;
            let decoded = decode_utterance(recognizer.as_mut(), &speech, &mut rng, &mut report)?;
            report.push_to_talk_latencies.push(decoded.finish_latency);
            score(engine, vocabulary, phrase, &decoded, &mut report.phrases);
        }
    }
    for (line_idx, line) in corpus_lines(embedded_text).take(limit).enumerate() {
        let Some((_, sentence)) = line.split_once('|') else {
            anyhow::bail!("embedded corpus line {line:?} is not \"MEANING | sentence\"");
        };
        let voice = &voices[line_idx % voices.len()];
        let speech = synthesize(voice, sentence.trim(), SAMPLE_RATE_HZ)?;
        let decoded = decode_utterance(recognizer.as_mut(), &speech, &mut rng, &mut report)?;
        score(
            engine,
            vocabulary,
            sentence.trim(),
            &decoded,
            &mut report.embedded,
        );
    }
    for (line_idx, sentence) in corpus_lines(non_command_text).take(limit).enumerate() {
        for voice_idx in 0..NON_COMMAND_VOICES_PER_SENTENCE.min(voices.len()) {
            let voice = &voices[(line_idx + voice_idx) % voices.len()];
            let speech = synthesize(voice, sentence, SAMPLE_RATE_HZ)?;
            report.non_command_speech_s += speech.len() as f64 / f64::from(SAMPLE_RATE_HZ);
            let decoded = decode_utterance(recognizer.as_mut(), &speech, &mut rng, &mut report)?;
            score(
                engine,
                vocabulary,
                sentence,
                &decoded,
                &mut report.non_command,
            );
        }
    }
    Ok(report)
}

/// The report as Markdown: one table of the figures the voice channel is
/// held to, then a few misheard examples per corpus.
pub fn markdown(reports: &[LanguageReport]) -> String {
    let mut text = String::from(
        "| language | engine | mode | phrases alone | embedded | false events / min | uncertain / min | real-time factor | push-to-talk latency (median, p90) |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for report in reports {
        for (mode_idx, mode) in MODES.into_iter().enumerate() {
            let uncertain_per_minute = if report.non_command_speech_s > 0.0 {
                report.non_command[mode_idx].uncertain as f64 / (report.non_command_speech_s / 60.0)
            } else {
                0.0
            };
            text.push_str(&format!(
                "| {} | {} | {} | {:.1}% of {} | {:.1}% of {} | {:.2} ({} in {:.1} min) | {:.2} | {:.3} | {:.0} ms, {:.0} ms |\n",
                report.language,
                report.engine,
                mode.name(),
                report.phrases[mode_idx].understood_share() * 100.0,
                report.phrases[mode_idx].utterances,
                report.embedded[mode_idx].understood_share() * 100.0,
                report.embedded[mode_idx].utterances,
                report.false_events_per_minute(mode_idx),
                report.non_command[mode_idx].false_events,
                report.non_command_speech_s / 60.0,
                uncertain_per_minute,
                report.real_time_factor(),
                report.push_to_talk_latency_ms(0.5),
                report.push_to_talk_latency_ms(0.9),
            ));
        }
    }
    for report in reports {
        for (label, scores) in [
            ("phrases alone", &report.phrases),
            ("embedded", &report.embedded),
            ("non-command", &report.non_command),
        ] {
            let examples = &scores[1].examples;
            if examples.is_empty() {
                continue;
            }
            text.push_str(&format!(
                "\n{} {} ({}), continuous, not understood:\n",
                report.language, label, report.engine
            ));
            for (said, heard) in examples {
                text.push_str(&format!("- {said:?} heard as {heard:?}\n"));
            }
        }
    }
    text
}
