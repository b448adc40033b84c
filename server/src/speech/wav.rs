//! A reader for the WAV files people and programs upload: RIFF/WAVE with
//! 16-bit integer PCM (plain or WAVE_FORMAT_EXTENSIBLE), any number of
//! channels (mixed down to mono), any rate (the caller checks the range).
//!
//! Pure: bytes in, samples or a reason out; never panics on any input (the
//! fuzz target of the hardening issue feeds it garbage).

/// The audio of a WAV file, mixed down to one channel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WavAudio {
    /// Samples per second.
    pub sample_rate_hz: u32,
    /// Channels in the file before the mix-down.
    pub channels: u16,
    /// Mono samples.
    pub samples: Vec<i16>,
}

/// Why bytes are not a WAV file this reader takes.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WavError {
    /// Not a RIFF/WAVE file at all.
    #[error("not a WAV file: it must start with \"RIFF\" and have the form \"WAVE\"")]
    NotWave,
    /// A chunk header or the sample data stops before its declared end.
    #[error("truncated WAV file: the {chunk:?} chunk declares {declared} bytes but only {present} are there")]
    Truncated {
        /// The chunk's four-letter id.
        chunk: String,
        /// Bytes the header declares.
        declared: u64,
        /// Bytes present.
        present: u64,
    },
    /// No `fmt ` chunk before the `data` chunk.
    #[error("malformed WAV file: no \"fmt \" chunk before the sample data")]
    MissingFormat,
    /// No `data` chunk.
    #[error("malformed WAV file: no \"data\" chunk")]
    MissingData,
    /// A `fmt ` chunk too short to describe the format.
    #[error("malformed WAV file: the \"fmt \" chunk has {0} bytes, at least 16 are needed")]
    ShortFormat(u32),
    /// Compressed or floating-point audio.
    #[error("unsupported WAV encoding (format tag {0:#06x}): send 16-bit integer PCM")]
    UnsupportedEncoding(u16),
    /// Another sample size.
    #[error("unsupported WAV sample size of {0} bits: send 16-bit integer PCM")]
    UnsupportedBits(u16),
    /// Zero channels or a zero rate.
    #[error("malformed WAV file: {channels} channels at {sample_rate_hz} Hz")]
    BadLayout {
        /// Channels declared.
        channels: u16,
        /// Rate declared.
        sample_rate_hz: u32,
    },
}

/// Format tag of integer PCM.
const WAVE_FORMAT_PCM: u16 = 0x0001;
/// Format tag whose real format is the sub-format GUID's first two bytes.
const WAVE_FORMAT_EXTENSIBLE: u16 = 0xFFFE;

/// A data chunk size at or above this is a streaming writer's placeholder
/// ("until the end of the file"): espeak-ng and sox writing to a pipe cannot
/// seek back to fill in the size, and write 0x7ffff000 or 0xffffffff.
const STREAMED_SIZE_PLACEHOLDER: u32 = 0x7fff_0000;

/// The mono samples of a 16-bit PCM WAV file.
pub fn read_wav(bytes: &[u8]) -> Result<WavAudio, WavError> {
    if bytes.len() < 12 || &bytes[0..4] != b"RIFF" || &bytes[8..12] != b"WAVE" {
        return Err(WavError::NotWave);
    }
    let mut format: Option<(u16, u32)> = None;
    let mut offset = 12usize;
    loop {
        let Some(header) = bytes.get(offset..offset + 8) else {
            return Err(if offset < bytes.len() {
                WavError::Truncated {
                    chunk: "chunk header".to_string(),
                    declared: 8,
                    present: (bytes.len() - offset) as u64,
                }
            } else {
                WavError::MissingData
            });
        };
        let id = &header[0..4];
        let declared = u32::from_le_bytes([header[4], header[5], header[6], header[7]]);
        let body_start = offset + 8;
        let present = bytes.len() - body_start;
        if id == b"data" {
            let (channels, sample_rate_hz) = format.ok_or(WavError::MissingFormat)?;
            let data_len = if declared as usize <= present {
                declared as usize
            } else if declared >= STREAMED_SIZE_PLACEHOLDER {
                present
            } else {
                return Err(WavError::Truncated {
                    chunk: "data".to_string(),
                    declared: u64::from(declared),
                    present: present as u64,
                });
            };
            let data = &bytes[body_start..body_start + data_len];
            return Ok(WavAudio {
                sample_rate_hz,
                channels,
                samples: mix_down(data, channels),
            });
        }
        if declared as usize > present {
            return Err(WavError::Truncated {
                chunk: String::from_utf8_lossy(id).into_owned(),
                declared: u64::from(declared),
                present: present as u64,
            });
        }
        let body = &bytes[body_start..body_start + declared as usize];
        if id == b"fmt " {
            format = Some(parse_format(body)?);
        }
        // Chunks are padded to an even length.
        offset = body_start + declared as usize + (declared as usize & 1);
    }
}

/// Channels and rate from a `fmt ` chunk, if it is 16-bit integer PCM.
fn parse_format(body: &[u8]) -> Result<(u16, u32), WavError> {
    if body.len() < 16 {
        return Err(WavError::ShortFormat(body.len() as u32));
    }
    let u16_at = |at: usize| u16::from_le_bytes([body[at], body[at + 1]]);
    let mut format_tag = u16_at(0);
    let channels = u16_at(2);
    let sample_rate_hz = u32::from_le_bytes([body[4], body[5], body[6], body[7]]);
    let bits = u16_at(14);
    if format_tag == WAVE_FORMAT_EXTENSIBLE {
        // cbSize (2), valid bits (2), channel mask (4), then the GUID whose
        // first two bytes are the real format tag.
        if body.len() < 26 {
            return Err(WavError::ShortFormat(body.len() as u32));
        }
        format_tag = u16_at(24);
    }
    if format_tag != WAVE_FORMAT_PCM {
        return Err(WavError::UnsupportedEncoding(format_tag));
    }
    if bits != 16 {
        return Err(WavError::UnsupportedBits(bits));
    }
    if channels == 0 || sample_rate_hz == 0 {
        return Err(WavError::BadLayout {
            channels,
            sample_rate_hz,
        });
    }
    Ok((channels, sample_rate_hz))
}

/// Interleaved 16-bit frames averaged to one channel; a trailing partial
/// frame (a cut-off file) is dropped.
fn mix_down(data: &[u8], channels: u16) -> Vec<i16> {
    let frame_bytes = 2 * usize::from(channels);
    data.chunks_exact(frame_bytes)
        .map(|frame| {
            let sum: i32 = frame
                .chunks_exact(2)
                .map(|pair| i32::from(i16::from_le_bytes([pair[0], pair[1]])))
                .sum();
            (sum / i32::from(channels)) as i16
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A WAV file of `samples` (interleaved) built by hand.
    fn wav_bytes(channels: u16, rate: u32, bits: u16, format_tag: u16, samples: &[i16]) -> Vec<u8> {
        let data: Vec<u8> = samples.iter().flat_map(|s| s.to_le_bytes()).collect();
        let mut bytes = Vec::new();
        bytes.extend_from_slice(b"RIFF");
        bytes.extend_from_slice(&(36 + data.len() as u32).to_le_bytes());
        bytes.extend_from_slice(b"WAVEfmt ");
        bytes.extend_from_slice(&16u32.to_le_bytes());
        bytes.extend_from_slice(&format_tag.to_le_bytes());
        bytes.extend_from_slice(&channels.to_le_bytes());
        bytes.extend_from_slice(&rate.to_le_bytes());
        bytes.extend_from_slice(&(rate * u32::from(channels) * 2).to_le_bytes());
        bytes.extend_from_slice(&(channels * 2).to_le_bytes());
        bytes.extend_from_slice(&bits.to_le_bytes());
        bytes.extend_from_slice(b"data");
        bytes.extend_from_slice(&(data.len() as u32).to_le_bytes());
        bytes.extend_from_slice(&data);
        bytes
    }

    #[test]
    fn mono_pcm_reads_back_its_samples_and_rate() {
        let audio = read_wav(&wav_bytes(1, 22_050, 16, 1, &[1, -2, 300])).expect("a WAV");
        assert_eq!(audio.sample_rate_hz, 22_050);
        assert_eq!(audio.channels, 1);
        assert_eq!(audio.samples, vec![1, -2, 300]);
    }

    #[test]
    fn stereo_is_averaged_to_mono() {
        let audio = read_wav(&wav_bytes(2, 44_100, 16, 1, &[100, 300, -10, -20])).expect("a WAV");
        assert_eq!(audio.channels, 2);
        assert_eq!(audio.samples, vec![200, -15]);
    }

    #[test]
    fn other_chunks_before_the_data_are_skipped_with_their_padding() {
        let plain = wav_bytes(1, 16_000, 16, 1, &[7, 8]);
        let mut bytes = plain[..36].to_vec();
        bytes.extend_from_slice(b"LIST");
        bytes.extend_from_slice(&3u32.to_le_bytes());
        bytes.extend_from_slice(b"abc\0"); // 3 bytes and a pad byte
        bytes.extend_from_slice(&plain[36..]);
        assert_eq!(read_wav(&bytes).expect("a WAV").samples, vec![7, 8]);
    }

    #[test]
    fn a_streamed_size_placeholder_means_until_the_end() {
        let mut bytes = wav_bytes(1, 16_000, 16, 1, &[5, 6, 7]);
        bytes[40..44].copy_from_slice(&0x7fff_f000u32.to_le_bytes());
        assert_eq!(read_wav(&bytes).expect("a WAV").samples, vec![5, 6, 7]);
    }

    #[test]
    fn espeak_ngs_own_output_reads() {
        let output = std::process::Command::new("espeak-ng")
            .args(["-v", "en-us", "--stdout", "stop"])
            .output()
            .expect("espeak-ng (scripts/setup.sh installs it)");
        let audio = read_wav(&output.stdout).expect("espeak-ng writes a WAV");
        assert_eq!(audio.sample_rate_hz, 22_050);
        assert!(audio.samples.len() > 5_000, "{}", audio.samples.len());
    }

    #[test]
    fn a_cut_off_file_is_truncated_with_the_chunk_named() {
        let bytes = wav_bytes(1, 16_000, 16, 1, &[1; 100]);
        let error = read_wav(&bytes[..120]).expect_err("cut off");
        assert_eq!(
            error,
            WavError::Truncated {
                chunk: "data".to_string(),
                declared: 200,
                present: 76
            }
        );
        assert!(error.to_string().contains("truncated"), "{error}");
        assert!(
            matches!(read_wav(&bytes[..30]), Err(WavError::Truncated { chunk, .. }) if chunk == "fmt ")
        );
        assert!(
            matches!(read_wav(&bytes[..40]), Err(WavError::Truncated { chunk, .. }) if chunk == "chunk header")
        );
    }

    #[test]
    fn malformed_files_get_their_own_reasons() {
        assert_eq!(
            read_wav(b"hello, this is not audio"),
            Err(WavError::NotWave)
        );
        assert_eq!(read_wav(b""), Err(WavError::NotWave));
        assert_eq!(
            read_wav(&wav_bytes(1, 16_000, 16, 3, &[0])),
            Err(WavError::UnsupportedEncoding(3))
        );
        assert_eq!(
            read_wav(&wav_bytes(1, 16_000, 8, 1, &[0])),
            Err(WavError::UnsupportedBits(8))
        );
        assert_eq!(
            read_wav(&wav_bytes(0, 16_000, 16, 1, &[0])),
            Err(WavError::BadLayout {
                channels: 0,
                sample_rate_hz: 16_000
            })
        );
        let header_only = wav_bytes(1, 16_000, 16, 1, &[])[..36].to_vec();
        assert_eq!(read_wav(&header_only), Err(WavError::MissingData));
        let mut data_first = b"RIFF\0\0\0\0WAVEdata".to_vec();
        data_first.extend_from_slice(&2u32.to_le_bytes());
        data_first.extend_from_slice(&[0, 0]);
        assert_eq!(read_wav(&data_first), Err(WavError::MissingFormat));
    }

    #[test]
    fn no_prefix_of_a_file_panics() {
        let bytes = wav_bytes(2, 16_000, 16, 1, &[3; 40]);
        for len in 0..bytes.len() {
            let _ = read_wav(&bytes[..len]);
        }
        let mut flipped = bytes.clone();
        for at in 0..flipped.len() {
            flipped[at] ^= 0xff;
            let _ = read_wav(&flipped);
            flipped[at] ^= 0xff;
        }
    }
}
