//! The real engine on real audio: Debian's English model, and phrases spoken
//! by espeak-ng (`-v en-us -s 150`), converted by sox to 16 kHz mono 16-bit
//! (repeatably: `-R`).
//! Nothing is mocked; the tests need espeak-ng, sox and the
//! `pocketsphinx-en-us` package (all installed by `scripts/setup.sh`).

use std::path::Path;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::interpret::{interpret, CommandWord, InterpretationKind, Phase, Vocabulary};
use crate::learn::{Action, Qualifier};
use crate::speech::synthesis::{self, SpokenVoice};
use crate::speech::SAMPLE_RATE_HZ;

/// Samples in one frame fed to a recognizer: 0.1 s.
const FRAME_SAMPLES: usize = 1600;

/// Silence before and after each phrase, seconds.
const PAD_S: f64 = 0.5;

/// The engine, loaded once for every test of this binary.
fn engine() -> &'static PocketSphinxEngine {
    static ENGINE: OnceLock<PocketSphinxEngine> = OnceLock::new();
    ENGINE.get_or_init(|| {
        PocketSphinxEngine::load(Path::new(DEBIAN_EN_US_MODEL))
            .expect("Debian's English PocketSphinx model (package pocketsphinx-en-us)")
    })
}

fn english() -> Vocabulary {
    Vocabulary::builtin("en").expect("built-in English vocabulary")
}

/// Every phrase of the English vocabulary, as the vocabulary stores it.
fn english_phrases() -> Vec<String> {
    english()
        .phrases()
        .iter()
        .map(|phrase| phrase.text.clone())
        .collect()
}

fn silence(seconds: f64) -> Vec<i16> {
    vec![0; (seconds * f64::from(SAMPLE_RATE_HZ)) as usize]
}

fn seconds_of(samples: usize) -> f64 {
    samples as f64 / f64::from(SAMPLE_RATE_HZ)
}

/// `text` spoken by the English test voice (`en-us`, 150 words a minute), as
/// 16 kHz mono samples.
fn synthesize(text: &str) -> Vec<i16> {
    let voice = SpokenVoice::for_language("en").expect("an English voice");
    synthesis::synthesize(&voice, text, SAMPLE_RATE_HZ)
        .unwrap_or_else(|error| panic!("cannot synthesize {text:?}: {error}"))
}

/// `speech` with [`PAD_S`] of silence before and after.
fn padded(speech: &[i16]) -> Vec<i16> {
    let mut samples = silence(PAD_S);
    samples.extend_from_slice(speech);
    samples.extend(silence(PAD_S));
    samples
}

/// Every English phrase spoken, synthesized once for all tests.
fn spoken_english_phrases() -> &'static [(String, Vec<i16>)] {
    static SPOKEN: OnceLock<Vec<(String, Vec<i16>)>> = OnceLock::new();
    SPOKEN.get_or_init(|| {
        english_phrases()
            .into_iter()
            .map(|phrase| {
                let samples = synthesize(&phrase);
                (phrase, samples)
            })
            .collect()
    })
}

/// What a stream of audio gave: every final result in order (those
/// `accept` returned, then `finish`'s if not empty), the partial texts seen,
/// and the time spent decoding.
struct Decoded {
    finals: Vec<FinalResult>,
    partials: Vec<String>,
    decode_time: Duration,
}

impl Decoded {
    /// The texts of every final result, joined by spaces.
    fn text(&self) -> String {
        let texts: Vec<&str> = self
            .finals
            .iter()
            .map(|result| result.text.as_str())
            .collect();
        texts.join(" ")
    }
}

/// Feeds `samples` to `recognizer` in frames of 0.1 s, then finishes.
fn decode(recognizer: &mut dyn Recognizer, samples: &[i16]) -> Decoded {
    let mut finals = Vec::new();
    let mut partials = Vec::new();
    let started = Instant::now();
    for frame in samples.chunks(FRAME_SAMPLES) {
        match recognizer.accept(frame).expect("accept") {
            Recognition::Final(result) => finals.push(result),
            Recognition::Partial(text) => partials.push(text),
        }
    }
    let last = recognizer.finish().expect("finish");
    let decode_time = started.elapsed();
    if !last.text.is_empty() {
        finals.push(last);
    }
    Decoded {
        finals,
        partials,
        decode_time,
    }
}

/// Whether `text` says "forget that", and the command and qualifier it
/// means, in a learning episode.
fn meaning_of(
    vocabulary: &Vocabulary,
    text: &str,
) -> (bool, Option<CommandWord>, Option<Qualifier>) {
    let interpretation = interpret(vocabulary, text, Phase::Learn);
    (
        interpretation.kind == InterpretationKind::Forget,
        interpretation.action,
        interpretation.qualifier,
    )
}

/// One phrase's outcome in an accuracy run.
struct PhraseOutcome {
    phrase: String,
    heard: String,
    correct: bool,
}

/// Decodes every spoken English phrase, padded, either in one stream (one
/// recognizer, `finish` after each phrase, as a teacher's session) or with a
/// fresh recognizer each; a phrase is right when what was heard means
/// exactly what the phrase means (the same command and the same qualifier).
fn accuracy_run(one_stream: bool) -> (Vec<PhraseOutcome>, f64) {
    let vocabulary = english();
    let phrases = english_phrases();
    let mut session = engine().recognizer(&phrases).expect("recognizer");
    let mut audio_s = 0.0;
    let mut decode_s = 0.0;
    let mut creation_s = 0.0;
    let outcomes = spoken_english_phrases()
        .iter()
        .map(|(phrase, speech)| {
            let samples = padded(speech);
            let decoded = if one_stream {
                decode(session.as_mut(), &samples)
            } else {
                let started = Instant::now();
                let mut fresh = engine().recognizer(&phrases).expect("recognizer");
                creation_s += started.elapsed().as_secs_f64();
                decode(fresh.as_mut(), &samples)
            };
            audio_s += seconds_of(samples.len());
            decode_s += decoded.decode_time.as_secs_f64();
            let heard = decoded.text();
            let correct = meaning_of(&vocabulary, &heard) == meaning_of(&vocabulary, phrase);
            PhraseOutcome {
                phrase: phrase.clone(),
                heard,
                correct,
            }
        })
        .collect::<Vec<_>>();
    if !one_stream {
        println!(
            "pocketsphinx: a recognizer for the {} English phrases takes {:.1} ms to create",
            phrases.len(),
            1000.0 * creation_s / outcomes.len() as f64
        );
    }
    (outcomes, decode_s / audio_s)
}

fn report(label: &str, outcomes: &[PhraseOutcome], real_time_factor: f64) -> f64 {
    let n_correct = outcomes.iter().filter(|outcome| outcome.correct).count();
    let accuracy = n_correct as f64 / outcomes.len() as f64;
    println!(
        "pocketsphinx, {label}: {n_correct}/{} English phrases understood ({:.1}%), real-time factor {real_time_factor:.3}",
        outcomes.len(),
        100.0 * accuracy
    );
    for outcome in outcomes.iter().filter(|outcome| !outcome.correct) {
        println!("  said {:?}, heard {:?}", outcome.phrase, outcome.heard);
    }
    accuracy
}

#[test]
fn understands_at_least_nine_in_ten_english_phrases_in_one_stream() {
    let (outcomes, real_time_factor) = accuracy_run(true);
    assert_eq!(outcomes.len(), english().phrases().len());
    let accuracy = report("one stream", &outcomes, real_time_factor);
    assert!(
        accuracy >= 0.9,
        "accuracy {:.1}% is below 90%",
        100.0 * accuracy
    );
}

#[test]
fn reports_accuracy_with_a_fresh_stream_per_phrase() {
    // Printed, not asserted: a fresh stream decodes its first utterance with
    // the model's initial cepstral mean, before it has adapted to the voice,
    // so this figure is lower; see the report.
    let (outcomes, real_time_factor) = accuracy_run(false);
    report("a fresh stream per phrase", &outcomes, real_time_factor);
}

#[test]
fn two_phrases_a_second_apart_give_two_final_results_in_order() {
    let vocabulary = english();
    let first = synthesize("turn left");
    let second = synthesize("good job");
    let mut samples = silence(PAD_S);
    samples.extend(&first);
    samples.extend(silence(1.0));
    let second_start_s = seconds_of(samples.len());
    samples.extend(&second);
    samples.extend(silence(PAD_S));

    // Decoded on another thread: a recognizer moves to the blocking thread
    // that owns its stream.
    let mut recognizer = engine().recognizer(&english_phrases()).expect("recognizer");
    let decoded = std::thread::spawn(move || decode(recognizer.as_mut(), &samples))
        .join()
        .expect("decoding thread");

    let texts: Vec<&str> = decoded
        .finals
        .iter()
        .map(|result| result.text.as_str())
        .collect();
    assert_eq!(decoded.finals.len(), 2, "finals {texts:?}");
    assert_eq!(
        meaning_of(&vocabulary, texts[0]).1,
        Some(CommandWord::Action(Action::Left)),
        "{texts:?}"
    );
    assert_eq!(
        meaning_of(&vocabulary, texts[1]).2,
        Some(Qualifier::Good),
        "{texts:?}"
    );
    assert!(
        decoded.partials.iter().any(|partial| !partial.is_empty()),
        "no partial result while speaking"
    );

    // Word times are seconds in the stream: the second phrase's words start
    // near where it was placed, after the first phrase's words end.
    let first_words = &decoded.finals[0].words;
    let second_words = &decoded.finals[1].words;
    assert!(!first_words.is_empty() && !second_words.is_empty());
    for word in first_words.iter().chain(second_words) {
        assert!(word.start_s < word.end_s, "{word:?}");
        assert!((0.0..=1.0).contains(&word.confidence), "{word:?}");
    }
    let first_end_s = first_words.last().map_or(0.0, |word| word.end_s);
    let second_begin_s = second_words[0].start_s;
    assert!(
        first_end_s <= second_begin_s,
        "{first_words:?} {second_words:?}"
    );
    assert!(
        (second_begin_s - second_start_s).abs() < 0.3,
        "second phrase placed at {second_start_s:.2} s, its first word starts at {second_begin_s:.2} s"
    );
}

#[test]
fn one_long_buffer_with_two_utterances_returns_them_over_two_calls() {
    let mut samples = padded(&synthesize("stop"));
    samples.extend(silence(0.5));
    samples.extend(padded(&synthesize("go back")));
    let mut recognizer = engine().recognizer(&english_phrases()).expect("recognizer");
    let mut texts = Vec::new();
    if let Recognition::Final(result) = recognizer.accept(&samples).expect("accept") {
        texts.push(result.text);
    }
    if let Recognition::Final(result) = recognizer.accept(&[]).expect("accept") {
        texts.push(result.text);
    }
    let rest = recognizer.finish().expect("finish");
    assert_eq!(
        texts,
        ["stop", "go back"],
        "then finish gave {:?}",
        rest.text
    );
    assert!(rest.text.is_empty());
}

#[test]
fn silence_alone_gives_an_empty_result() {
    let mut recognizer = engine().recognizer(&english_phrases()).expect("recognizer");
    let decoded = decode(recognizer.as_mut(), &silence(3.0));
    assert!(decoded.finals.is_empty(), "heard {:?}", decoded.text());
    let again = recognizer.finish().expect("finish");
    assert_eq!(again, FinalResult::default());
}

#[test]
fn finishing_before_any_audio_gives_an_empty_result_and_the_stream_goes_on() {
    let mut recognizer = engine().recognizer(&english_phrases()).expect("recognizer");
    assert_eq!(recognizer.finish().expect("finish"), FinalResult::default());
    assert_eq!(recognizer.finish().expect("finish"), FinalResult::default());
    let decoded = decode(recognizer.as_mut(), &padded(&synthesize("turn right")));
    assert_eq!(
        meaning_of(&english(), &decoded.text()).1,
        Some(CommandWord::Action(Action::Right)),
        "heard {:?}",
        decoded.text()
    );
}

#[test]
fn white_noise_gives_no_command() {
    let vocabulary = english();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for amplitude in [300_i16, 3000, 12_000] {
        let noise: Vec<i16> = (0..2 * SAMPLE_RATE_HZ as usize)
            .map(|_| rng.random_range(-amplitude..=amplitude))
            .collect();
        let mut recognizer = engine().recognizer(&english_phrases()).expect("recognizer");
        let decoded = decode(recognizer.as_mut(), &padded(&noise));
        assert_eq!(
            meaning_of(&vocabulary, &decoded.text()),
            (false, None, None),
            "noise of amplitude {amplitude} heard as {:?}",
            decoded.text()
        );
    }
}

#[test]
fn unknown_words_reports_a_made_up_word_once_and_the_english_vocabulary_has_none() {
    let phrases = [
        "turn left".to_owned(),
        "flibbertigibbet".to_owned(),
        "go flibbertigibbet".to_owned(),
    ];
    assert_eq!(engine().unknown_words(&phrases), ["flibbertigibbet"]);
    assert!(
        engine().unknown_words(&english_phrases()).is_empty(),
        "{:?}",
        engine().unknown_words(&english_phrases())
    );
    // The phrases with the made-up word are left out; the rest still works.
    let mut recognizer = engine().recognizer(&phrases).expect("recognizer");
    let decoded = decode(recognizer.as_mut(), &padded(&synthesize("turn left")));
    assert_eq!(decoded.text(), "turn left");
}

#[test]
fn a_recognizer_with_no_known_phrase_is_a_grammar_error() {
    for phrases in [vec!["flibbertigibbet".to_owned()], Vec::new()] {
        match engine().recognizer(&phrases) {
            Err(SpeechError::Grammar { reason, .. }) => {
                assert!(reason.contains("can be recognized"), "{reason}")
            }
            Err(other) => panic!("unexpected error {other}"),
            Ok(_) => panic!("a recognizer for {phrases:?}"),
        }
    }
}

#[test]
fn the_engine_names_itself_and_its_language() {
    assert_eq!(engine().name(), "pocketsphinx");
    assert_eq!(engine().language(), "en");
}

#[test]
fn loading_a_folder_without_a_model_is_a_model_load_error_that_says_what_is_missing() {
    let dir = tempfile::tempdir().expect("temporary folder");
    let error = PocketSphinxEngine::load(dir.path()).expect_err("no model");
    assert!(matches!(error, SpeechError::ModelLoad { .. }), "{error}");
    assert!(error.to_string().contains("en-us/"), "{error}");

    // An acoustic model folder without its files.
    std::fs::create_dir(dir.path().join("en-us")).expect("create folder");
    let error = PocketSphinxEngine::load(dir.path()).expect_err("no model files");
    assert!(error.to_string().contains("mdef"), "{error}");

    // The real acoustic model, but no dictionary.
    let model = tempfile::tempdir().expect("temporary folder");
    std::os::unix::fs::symlink(
        Path::new(DEBIAN_EN_US_MODEL).join("en-us"),
        model.path().join("en-us"),
    )
    .expect("link the acoustic model");
    let error = PocketSphinxEngine::load(model.path()).expect_err("no dictionary");
    assert!(error.to_string().contains("cmudict-en-us.dict"), "{error}");
}

#[test]
fn two_phrases_with_a_real_pause_between_them_are_heard_as_one_utterance_of_both() {
    // The grammar believes a sequence of phrases only where the pause
    // between them sounds like silence; a real pause (espeak-ng's comma)
    // must pass.
    let samples = synthesize("well done, turn left");
    let mut recognizer = engine()
        .recognizer(&english_phrases())
        .expect("a recognizer");
    let decoded = decode(recognizer.as_mut(), &padded(&samples));
    assert_eq!(
        decoded.finals.len(),
        1,
        "one utterance: {:?}",
        decoded.finals
    );
    assert_eq!(
        meaning_of(&english(), &decoded.text()),
        (
            false,
            Some(CommandWord::Action(Action::Left)),
            Some(Qualifier::Good)
        ),
        "heard {:?}",
        decoded.text()
    );
}

#[test]
fn the_dictation_vocabulary_keeps_the_most_frequent_pronounceable_words_and_adds_a_streams_missing_ones(
) {
    let dictionary = Dictionary::parse(
        "the DH AH\nthe(2) DH IY\nof AH V\nrobot R OW B AA T\nleft L EH F T\nzebra Z IY B R AH\n",
    );
    let unigrams = vec![
        ("<s>".to_owned(), 0),
        ("of".to_owned(), -20),
        ("the".to_owned(), -10),
        ("unpronounceable".to_owned(), -5),
        ("zebra".to_owned(), -90),
        ("robot".to_owned(), -50),
        ("left".to_owned(), -50),
    ];
    let vocabulary = DictationVocabulary::most_frequent(&dictionary, unigrams, 3);
    // "the" and "of" by score; "left" beats "robot" at the same score by
    // spelling; "<s>" is no word and "unpronounceable" has no entry.
    let mut kept: Vec<&str> = vocabulary.words.iter().map(String::as_str).collect();
    kept.sort_unstable();
    assert_eq!(kept, ["left", "of", "the"]);
    assert_eq!(
        vocabulary.text,
        "left L EH F T\nof AH V\nthe DH AH\nthe(2) DH IY\n"
    );

    let known = [vec!["the".to_owned(), "left".to_owned()]];
    assert_eq!(vocabulary.with_missing_words(&dictionary, &known), None);
    let with_robot = [
        vec!["turn".to_owned(), "left".to_owned()],
        vec![
            "robot".to_owned(),
            PAUSE_WORD.word.to_owned(),
            "robot".to_owned(),
        ],
    ];
    // "robot" is added once; "turn", which the dictionary lacks, and the
    // grammar's pause are not.
    assert_eq!(
        vocabulary
            .with_missing_words(&dictionary, &with_robot)
            .as_deref(),
        Some("left L EH F T\nof AH V\nthe DH AH\nthe(2) DH IY\nrobot R OW B AA T\n")
    );
}

#[test]
fn the_english_dictation_vocabulary_holds_the_chosen_number_of_the_models_words() {
    let vocabulary = engine()
        .dictation_words
        .as_ref()
        .expect("English has a dictation vocabulary");
    assert_eq!(vocabulary.words.len(), ENGLISH_DICTATION_WORDS);
    for common in ["the", "and", "robot", "coffee", "left", "stop"] {
        assert!(vocabulary.words.contains(common), "{common} is kept");
    }
}
