//! Spoken utterances from text: espeak-ng says it, sox converts it to mono
//! 16-bit PCM at the rate asked for. The simulated teacher's voice
//! (`teachbot experiment --teacher-voice`) and every speech test use this one
//! path, so what the tests measure is what the experiment hears.
//!
//! IO edge: runs two external programs per call (both installed by
//! `scripts/setup.sh`). The output is repeatable: sox dithers from a random
//! seed unless given `-R`, and the same text must give the same samples.

use std::io::Read;
use std::process::{Command, Stdio};

use rand::Rng;

use super::audio::samples_from_le_bytes;

/// An espeak-ng voice and how it speaks.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SpokenVoice {
    /// espeak-ng's voice name (`en-us`, `ko+klatt`, `es`).
    pub espeak_voice: String,
    /// Speaking rate, words per minute (espeak-ng `-s`; its default is 175).
    pub words_per_minute: u32,
    /// Pitch, 0 to 99 (espeak-ng `-p`; its default is 50).
    pub pitch: u32,
}

impl SpokenVoice {
    /// The voice a language's tests and simulated teacher speak with: the
    /// one its recognizer was measured with. Korean and English use the
    /// Klatt synthesizer, which the models hear far better than espeak's
    /// default voices: Vosk 92.6% against 52% of the Korean vocabulary;
    /// PocketSphinx's free-speech decoder, which judges every English
    /// command, hears "turn left" from `en-us` as "do you" and from
    /// `en-us+klatt` as "turn left". `teachbot speech-report` still measures
    /// the default voices too (docs/speech.md).
    pub fn for_language(language: &str) -> Option<SpokenVoice> {
        let (espeak_voice, words_per_minute) = match language {
            "en" => ("en-us+klatt", 150),
            "ko" => ("ko+klatt", 175),
            "es" => ("es", 150),
            _ => return None,
        };
        Some(SpokenVoice {
            espeak_voice: espeak_voice.to_string(),
            words_per_minute,
            pitch: 50,
        })
    }

    /// The same voice at another rate and pitch, as one person's utterances
    /// vary from one to the next.
    pub fn varied(&self, words_per_minute: u32, pitch: u32) -> SpokenVoice {
        SpokenVoice {
            words_per_minute,
            pitch: pitch.min(99),
            ..self.clone()
        }
    }
}

/// Why an utterance could not be synthesized.
#[derive(Debug, thiserror::Error)]
pub enum SynthesisError {
    /// A program is missing or could not be started.
    #[error("cannot run {program} (scripts/setup.sh installs it): {reason}")]
    Spawn {
        /// `espeak-ng` or `sox`.
        program: &'static str,
        /// The operating system's reason.
        reason: String,
    },
    /// A program ran and failed.
    #[error("{program} failed on {text:?}: {stderr}")]
    Failed {
        /// `espeak-ng` or `sox`.
        program: &'static str,
        /// The text being spoken.
        text: String,
        /// What it printed.
        stderr: String,
    },
}

/// `text` spoken by `voice`, as mono 16-bit samples at `rate_hz`.
pub fn synthesize(
    voice: &SpokenVoice,
    text: &str,
    rate_hz: u32,
) -> Result<Vec<i16>, SynthesisError> {
    let bytes = synthesize_le_bytes(voice, text, rate_hz)?;
    // sox writes whole 16-bit samples, so the length is even.
    Ok(samples_from_le_bytes(&bytes).unwrap_or_default())
}

/// `text` spoken by `voice`, as s16le mono PCM bytes at `rate_hz` (the wire
/// format of `/listen`).
pub fn synthesize_le_bytes(
    voice: &SpokenVoice,
    text: &str,
    rate_hz: u32,
) -> Result<Vec<u8>, SynthesisError> {
    let spawn_error = |program: &'static str| {
        move |error: std::io::Error| SynthesisError::Spawn {
            program,
            reason: error.to_string(),
        }
    };
    // espeak-ng writes a WAV to its stdout, piped straight into sox: no
    // temporary files.
    let mut espeak = Command::new("espeak-ng")
        .args(["-v", &voice.espeak_voice])
        .args(["-s", &voice.words_per_minute.to_string()])
        .args(["-p", &voice.pitch.to_string()])
        .arg("--stdout")
        .arg(text)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(spawn_error("espeak-ng"))?;
    let wav = espeak.stdout.take().expect("espeak-ng's stdout is piped");
    let sox = Command::new("sox")
        .args(["-R", "-t", "wav", "-"])
        .args(["-r", &rate_hz.to_string()])
        .args([
            "-c",
            "1",
            "-b",
            "16",
            "-e",
            "signed-integer",
            "-t",
            "raw",
            "-",
        ])
        .stdin(Stdio::from(wav))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(spawn_error("sox"))?;
    let sox_output = sox.wait_with_output().map_err(spawn_error("sox"))?;
    let espeak_status = espeak.wait().map_err(spawn_error("espeak-ng"))?;
    // sox first: when it fails, espeak-ng dies of the broken pipe, and sox's
    // message is the one that says what went wrong.
    if !sox_output.status.success() {
        return Err(SynthesisError::Failed {
            program: "sox",
            text: text.to_string(),
            stderr: String::from_utf8_lossy(&sox_output.stderr).into_owned(),
        });
    }
    if !espeak_status.success() {
        let mut stderr = String::new();
        if let Some(mut pipe) = espeak.stderr.take() {
            let _ = pipe.read_to_string(&mut stderr);
        }
        return Err(SynthesisError::Failed {
            program: "espeak-ng",
            text: text.to_string(),
            stderr,
        });
    }
    Ok(sox_output.stdout)
}

/// `speech` with `pad_samples` of silence on each side and a uniform noise
/// floor of +-`floor_lsb` over the whole. A microphone never gives digital
/// zeros, and recognizers hear exact silence worse than a faint floor.
pub fn with_noise_floor(
    speech: &[i16],
    pad_samples: usize,
    floor_lsb: i16,
    rng: &mut impl Rng,
) -> Vec<i16> {
    let mut samples = vec![0; pad_samples];
    samples.extend_from_slice(speech);
    samples.resize(samples.len() + pad_samples, 0);
    if floor_lsb > 0 {
        for sample in &mut samples {
            *sample = sample.saturating_add(rng.random_range(-floor_lsb..=floor_lsb));
        }
    }
    samples
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn the_same_text_gives_the_same_samples_at_the_rate_asked() {
        let voice = SpokenVoice::for_language("en").expect("English voice");
        let first = synthesize(&voice, "turn left", 16_000).expect("speech");
        let again = synthesize(&voice, "turn left", 16_000).expect("speech");
        assert_eq!(first, again);
        // "turn left" at 150 words per minute lasts about a second.
        let seconds = first.len() as f64 / 16_000.0;
        assert!((0.4..2.0).contains(&seconds), "{seconds} s");
        assert!(first.iter().any(|s| s.unsigned_abs() > 1000), "audible");
        let at_44k = synthesize(&voice, "turn left", 44_100).expect("speech");
        let ratio = at_44k.len() as f64 / first.len() as f64;
        assert!((ratio - 44_100.0 / 16_000.0).abs() < 0.01, "{ratio}");
    }

    #[test]
    fn a_faster_voice_says_it_in_less_time() {
        let voice = SpokenVoice::for_language("en").expect("English voice");
        let slow = synthesize(&voice.varied(120, 50), "go forward", 16_000).expect("speech");
        let fast = synthesize(&voice.varied(200, 50), "go forward", 16_000).expect("speech");
        assert!(fast.len() < slow.len(), "{} vs {}", fast.len(), slow.len());
    }

    #[test]
    fn a_failing_conversion_is_an_error_naming_sox_and_the_text() {
        let voice = SpokenVoice::for_language("en").expect("English voice");
        let error = synthesize(&voice, "hello", 0).expect_err("a rate of 0 Hz");
        assert!(
            matches!(error, SynthesisError::Failed { program: "sox", .. }),
            "{error}"
        );
        assert!(error.to_string().contains("\"hello\""), "{error}");
    }

    #[test]
    fn the_noise_floor_pads_and_stays_within_its_bound() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let padded = with_noise_floor(&[1000, -1000], 3, 15, &mut rng);
        assert_eq!(padded.len(), 8);
        assert!(padded[..3].iter().all(|s| s.abs() <= 15));
        assert!((985..=1015).contains(&padded[3]));
        assert!(padded.iter().any(|s| *s != 0));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert_eq!(with_noise_floor(&[5], 1, 0, &mut rng), vec![0, 5, 0]);
    }
}
