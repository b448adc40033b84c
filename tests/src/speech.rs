//! Spoken test utterances: espeak-ng says the text, sox turns it into mono
//! 16-bit little-endian PCM at the rate asked for, with silence around it.

use std::path::Path;
use std::process::Command;

use anyhow::{bail, Context};

/// `text` spoken by espeak-ng voice `voice` (`en-us`, `ko`, ...), as s16le
/// mono PCM at `rate_hz`, with `pad_s` seconds of silence before and after.
pub fn synthesize(voice: &str, text: &str, rate_hz: u32, pad_s: f32) -> anyhow::Result<Vec<u8>> {
    let dir = tempfile::tempdir().context("temp dir")?;
    let wav = dir.path().join("spoken.wav");
    let raw = dir.path().join("spoken.raw");
    let status = Command::new("espeak-ng")
        .args(["-v", voice, "-s", "140", "-w"])
        .arg(&wav)
        .arg(text)
        .status()
        .context("run espeak-ng (scripts/setup.sh installs it)")?;
    if !status.success() {
        bail!("espeak-ng failed on {text:?}: {status}");
    }
    convert(&wav, &raw, rate_hz, pad_s)?;
    std::fs::read(&raw).with_context(|| format!("read {}", raw.display()))
}

fn convert(wav: &Path, raw: &Path, rate_hz: u32, pad_s: f32) -> anyhow::Result<()> {
    let status = Command::new("sox")
        .arg(wav)
        .args([
            "-r",
            &rate_hz.to_string(),
            "-c",
            "1",
            "-b",
            "16",
            "-e",
            "signed-integer",
            "-t",
            "raw",
        ])
        .arg(raw)
        .args(["pad", &pad_s.to_string(), &pad_s.to_string()])
        .status()
        .context("run sox (scripts/setup.sh installs it)")?;
    if !status.success() {
        bail!("sox failed: {status}");
    }
    Ok(())
}

/// `seconds` of silence at `rate_hz`, s16le.
pub fn silence(rate_hz: u32, seconds: f32) -> Vec<u8> {
    vec![0; (rate_hz as f32 * seconds) as usize * 2]
}

/// `seconds` of white noise at `rate_hz`, s16le, from a fixed seed.
pub fn white_noise(rate_hz: u32, seconds: f32, amplitude: i16) -> Vec<u8> {
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let n = (rate_hz as f32 * seconds) as usize;
    let mut bytes = Vec::with_capacity(n * 2);
    for _ in 0..n {
        // xorshift64*: deterministic noise without a dependency.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        let value = (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 48) as i64 - 32768;
        let sample = (value * i64::from(amplitude) / 32768) as i16;
        bytes.extend_from_slice(&sample.to_le_bytes());
    }
    bytes
}
