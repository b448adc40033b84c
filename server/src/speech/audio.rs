//! Audio as the recognizers want it: 16 kHz mono 16-bit samples, from
//! little-endian bytes at any rate between 8 and 48 kHz.

/// Lowest and highest sample rates accepted, Hz.
pub const SAMPLE_RATE_RANGE_HZ: std::ops::RangeInclusive<u32> = 8_000..=48_000;

/// Why a block of audio was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AudioError {
    /// 16-bit samples come in pairs of bytes.
    #[error("audio frames are 16-bit little-endian samples; {0} bytes is an odd length")]
    OddLength(usize),
    /// A rate outside 8 to 48 kHz.
    #[error("sample rate {0} Hz is outside 8000 to 48000 Hz")]
    RateOutOfRange(u32),
}

/// The samples of little-endian 16-bit PCM bytes.
pub fn samples_from_le_bytes(bytes: &[u8]) -> Result<Vec<i16>, AudioError> {
    if bytes.len() % 2 != 0 {
        return Err(AudioError::OddLength(bytes.len()));
    }
    Ok(bytes
        .chunks_exact(2)
        .map(|pair| i16::from_le_bytes([pair[0], pair[1]]))
        .collect())
}

/// Samples as little-endian 16-bit PCM bytes.
pub fn samples_to_le_bytes(samples: &[i16]) -> Vec<u8> {
    samples
        .iter()
        .flat_map(|sample| sample.to_le_bytes())
        .collect()
}

/// Converts a stream from one rate to [`super::SAMPLE_RATE_HZ`] by linear
/// interpolation, frame by frame. Positions are exact fractions (output
/// sample n sits at input position n * in_rate / out_rate), so cutting a
/// stream into frames does not change the result.
#[derive(Clone, Debug)]
pub struct StreamResampler {
    input_rate_hz: u64,
    output_rate_hz: u64,
    /// Output samples produced so far.
    produced: u64,
    /// Input samples consumed by earlier frames.
    consumed: u64,
    /// The last input sample of the previous frame.
    previous: i16,
}

impl StreamResampler {
    /// A resampler from `input_rate_hz` to 16 kHz.
    pub fn new(input_rate_hz: u32) -> Result<StreamResampler, AudioError> {
        if !SAMPLE_RATE_RANGE_HZ.contains(&input_rate_hz) {
            return Err(AudioError::RateOutOfRange(input_rate_hz));
        }
        Ok(StreamResampler {
            input_rate_hz: u64::from(input_rate_hz),
            output_rate_hz: u64::from(super::SAMPLE_RATE_HZ),
            produced: 0,
            consumed: 0,
            previous: 0,
        })
    }

    /// Whether the input is already at 16 kHz (samples pass through).
    pub fn is_identity(&self) -> bool {
        self.input_rate_hz == self.output_rate_hz
    }

    /// The 16 kHz samples of the next frame of input.
    pub fn process(&mut self, input: &[i16]) -> Vec<i16> {
        if self.is_identity() {
            return input.to_vec();
        }
        let end = self.consumed + input.len() as u64;
        let sample = |absolute: u64, previous: i16| -> f64 {
            if absolute < self.consumed {
                f64::from(previous)
            } else {
                f64::from(input[(absolute - self.consumed) as usize])
            }
        };
        let mut output = Vec::new();
        loop {
            let numerator = self.produced * self.input_rate_hz;
            let left = numerator / self.output_rate_hz;
            let remainder = numerator % self.output_rate_hz;
            // Interpolating needs the sample after `left` too, unless the
            // position falls exactly on `left`.
            let needed = if remainder == 0 { left + 1 } else { left + 2 };
            if needed > end {
                break;
            }
            let a = sample(left, self.previous);
            let value = if remainder == 0 {
                a
            } else {
                let b = sample(left + 1, self.previous);
                a + (b - a) * (remainder as f64 / self.output_rate_hz as f64)
            };
            output.push(
                value
                    .round()
                    .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16,
            );
            self.produced += 1;
        }
        if let Some(&last) = input.last() {
            self.previous = last;
        }
        self.consumed = end;
        output
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_become_samples_and_odd_lengths_are_refused() {
        assert_eq!(
            samples_from_le_bytes(&[0x01, 0x00, 0xff, 0xff, 0x00, 0x80]),
            Ok(vec![1, -1, i16::MIN])
        );
        assert_eq!(
            samples_from_le_bytes(&[1, 2, 3]),
            Err(AudioError::OddLength(3))
        );
        let samples = [1, -1, i16::MIN, i16::MAX];
        assert_eq!(
            samples_from_le_bytes(&samples_to_le_bytes(&samples)),
            Ok(samples.to_vec())
        );
    }

    #[test]
    fn rates_outside_8_to_48_khz_are_refused() {
        assert!(StreamResampler::new(7_999).is_err());
        assert!(StreamResampler::new(48_001).is_err());
        assert!(StreamResampler::new(8_000).is_ok());
        assert!(StreamResampler::new(48_000).is_ok());
    }

    #[test]
    fn halving_the_rate_keeps_every_other_sample() {
        let mut resampler = StreamResampler::new(32_000).expect("valid rate");
        let input: Vec<i16> = (0..10).map(|i| i * 100).collect();
        assert_eq!(resampler.process(&input), vec![0, 200, 400, 600, 800]);
    }

    #[test]
    fn doubling_the_rate_interpolates_between_samples_across_frames() {
        let mut resampler = StreamResampler::new(8_000).expect("valid rate");
        // Two frames: the sample between them is interpolated from both.
        let first = resampler.process(&[0, 100]);
        let second = resampler.process(&[200, 300]);
        assert_eq!(first, vec![0, 50, 100]);
        assert_eq!(second, vec![150, 200, 250, 300]);
    }

    #[test]
    fn framing_does_not_change_the_resampled_stream() {
        let input: Vec<i16> = (0..4410)
            .map(|i| ((i as f64 * 0.05).sin() * 8000.0) as i16)
            .collect();
        let mut whole = StreamResampler::new(44_100).expect("valid rate");
        let expected = whole.process(&input);
        let mut framed = StreamResampler::new(44_100).expect("valid rate");
        let mut got = Vec::new();
        for frame in input.chunks(441) {
            got.extend(framed.process(frame));
        }
        assert_eq!(got, expected);
        assert_eq!(got.len(), 1600);
        assert_eq!(got[..5], expected[..5]);
    }
}
