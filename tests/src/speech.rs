//! Spoken test utterances for the wire: the product's own synthesis
//! (espeak-ng and sox, [`teachbot::speech::synthesis`]) in the voice each
//! language is measured with, padded and over a faint noise floor like a real
//! microphone, as s16le mono bytes at the rate asked for.

use anyhow::Context;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use teachbot::speech::audio::samples_to_le_bytes;
use teachbot::speech::synthesis::{synthesize as speak, with_noise_floor, SpokenVoice};

/// Half the width of the noise floor under synthesized speech, in least
/// significant bits (about -67 dBFS): what the engines' own tests use.
const NOISE_FLOOR_LSB: i16 = 15;

/// `text` spoken in `language`'s test voice, as s16le mono PCM at `rate_hz`,
/// with `pad_s` seconds of near-silence before and after.
pub fn synthesize(language: &str, text: &str, rate_hz: u32, pad_s: f32) -> anyhow::Result<Vec<u8>> {
    let voice = SpokenVoice::for_language(language)
        .with_context(|| format!("no test voice for language {language:?}"))?;
    let speech = speak(&voice, text, rate_hz)?;
    let pad_samples = (rate_hz as f32 * pad_s) as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(u64::from(rate_hz));
    Ok(samples_to_le_bytes(&with_noise_floor(
        &speech,
        pad_samples,
        NOISE_FLOOR_LSB,
        &mut rng,
    )))
}

/// `text` spoken in `language`'s test voice as a WAV file written by sox:
/// 16-bit PCM at `rate_hz` with `channels` channels (the speech in each).
pub fn spoken_wav(
    language: &str,
    text: &str,
    rate_hz: u32,
    channels: u32,
) -> anyhow::Result<Vec<u8>> {
    let raw = synthesize(language, text, rate_hz, 0.3)?;
    let dir = tempfile::tempdir().context("temp dir")?;
    let raw_path = dir.path().join("spoken.raw");
    let wav_path = dir.path().join("spoken.wav");
    std::fs::write(&raw_path, raw).context("write raw audio")?;
    let status = std::process::Command::new("sox")
        .args([
            "-t",
            "raw",
            "-r",
            &rate_hz.to_string(),
            "-e",
            "signed-integer",
            "-b",
            "16",
            "-c",
            "1",
        ])
        .arg(&raw_path)
        .args(["-c", &channels.to_string()])
        .arg(&wav_path)
        .status()
        .context("run sox")?;
    anyhow::ensure!(status.success(), "sox failed: {status}");
    std::fs::read(&wav_path).context("read the WAV")
}

/// `seconds` of digital silence at `rate_hz`, s16le.
pub fn silence(rate_hz: u32, seconds: f32) -> Vec<u8> {
    vec![0; (rate_hz as f32 * seconds) as usize * 2]
}

/// `seconds` of uniform white noise of +-`amplitude` at `rate_hz`, s16le,
/// from a fixed seed.
pub fn white_noise(rate_hz: u32, seconds: f32, amplitude: i16) -> Vec<u8> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x2545_f491_4f6c_dd1d);
    let n_samples = (rate_hz as f32 * seconds) as usize;
    samples_to_le_bytes(&with_noise_floor(
        &vec![0; n_samples],
        0,
        amplitude,
        &mut rng,
    ))
}
