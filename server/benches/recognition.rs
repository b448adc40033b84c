//! Decoding speed of each engine with the session grammar: the real-time
//! factor (seconds of decoding per second of audio) over every phrase of the
//! language's vocabulary, spoken by espeak-ng with 0.5 s of near-silence on
//! each side and fed in 0.1 s frames, as `/listen` feeds it.
//!
//! `cargo bench -p teachbot --bench recognition`
//!
//! Prints, per engine, the median over repetitions of the whole vocabulary's
//! real-time factor, and the median and 90th percentile per phrase.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use teachbot::interpret::Vocabulary;
use teachbot::speech::pocketsphinx::{PocketSphinxEngine, DEBIAN_EN_US_MODEL};
use teachbot::speech::synthesis::{synthesize, with_noise_floor, SpokenVoice};
use teachbot::speech::vosk::VoskEngine;
use teachbot::speech::{Engine, SAMPLE_RATE_HZ};

const REPETITIONS: usize = 5;
const FRAME_SAMPLES: usize = (SAMPLE_RATE_HZ / 10) as usize;
const PAD_SAMPLES: usize = (SAMPLE_RATE_HZ / 2) as usize;

fn percentile(values: &mut [f64], share: f64) -> f64 {
    values.sort_by(|a, b| a.total_cmp(b));
    values[((values.len() - 1) as f64 * share).round() as usize]
}

fn korean_model_dir() -> PathBuf {
    let cache = std::env::var_os("TEACHBOT_CACHE")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(&std::env::var_os("HOME").unwrap_or_default()).join(".cache/teachbot")
        });
    cache.join("models/vosk-model-small-ko")
}

fn measure(engine: &dyn Engine) -> anyhow::Result<()> {
    let language = engine.language().to_string();
    let vocabulary = Vocabulary::builtin(&language).expect("a built-in vocabulary");
    let voice = SpokenVoice::for_language(&language).expect("a test voice");
    let grammar = vocabulary.grammar_phrases();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let spoken: Vec<Vec<i16>> = grammar
        .iter()
        .map(|phrase| {
            let speech = synthesize(&voice, phrase, SAMPLE_RATE_HZ)?;
            Ok(with_noise_floor(&speech, PAD_SAMPLES, 15, &mut rng))
        })
        .collect::<anyhow::Result<_>>()?;
    let audio_s: f64 =
        spoken.iter().map(|s| s.len() as f64).sum::<f64>() / f64::from(SAMPLE_RATE_HZ);
    let mut whole = Vec::new();
    let mut per_phrase = Vec::new();
    for _ in 0..REPETITIONS {
        let mut recognizer = engine.recognizer(&grammar)?;
        let started = Instant::now();
        for samples in &spoken {
            let phrase_started = Instant::now();
            for frame in samples.chunks(FRAME_SAMPLES) {
                recognizer.accept(frame)?;
            }
            recognizer.finish()?;
            let seconds = samples.len() as f64 / f64::from(SAMPLE_RATE_HZ);
            per_phrase.push(phrase_started.elapsed().as_secs_f64() / seconds);
        }
        whole.push(started.elapsed().as_secs_f64() / audio_s);
    }
    println!(
        "  {} ({language}, {} phrases, {audio_s:.0} s of audio): real-time factor {:.3} (median of {REPETITIONS}); per phrase median {:.3}, 90th percentile {:.3}",
        engine.name(),
        grammar.len(),
        percentile(&mut whole, 0.5),
        percentile(&mut per_phrase, 0.5),
        percentile(&mut per_phrase, 0.9),
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    println!("decoding real-time factor with the vocabulary grammar (one core):");
    let english = PocketSphinxEngine::load(Path::new(DEBIAN_EN_US_MODEL))?;
    measure(&english)?;
    let korean = VoskEngine::load("ko", &korean_model_dir())?;
    measure(&korean)?;
    Ok(())
}
