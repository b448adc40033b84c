//! Entry points for fuzzing the input that reaches teachbot from outside.
//! Each takes arbitrary bytes, hands them to the code that handles that
//! kind of input in the server, and asserts what must hold of the result;
//! a panic, in the code under test or in an assert here, is a finding.
//!
//! The `cargo fuzz` targets in `fuzz/fuzz_targets/` are one call each into
//! this module, and `server/tests/fuzz_regressions.rs` replays every
//! committed input (`fuzz/corpus/<target>/` and `fuzz/regressions/<target>/`)
//! through the same functions on stable, so an input that once broke
//! something is checked by every `cargo test`.
//!
//! - [`audio_frames`]: `/listen`'s binary frames (s16le bytes to samples,
//!   resampled to 16 kHz frame by frame, paced).
//! - [`wav_reader`]: `POST /audio`'s WAV files, read and resampled.
//! - [`interpreter`]: transcripts in any built-in language, or with a
//!   vocabulary file that is itself fuzzed.
//! - [`world_file`]: TOML world files, their bitmap served from memory.
//! - [`floorplan_png`]: PNG floorplans, decoded and traced into walls.
//! - [`json_messages`]: the REST and WebSocket JSON requests, session
//!   parameters, and `/listen`'s text messages.
//!
//! Every function is deterministic and does no IO, so a finding replays
//! exactly.

use std::io::Cursor;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use nalgebra::Point2;
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::{Map, Value};

use crate::interpret::{interpret, normalize, CommandWord, InterpretationKind, Meaning, Phase};
use crate::interpret::{Interpretation, Vocabulary};
use crate::learn::{Qualifier, TeachingEvent};
use crate::service::listen::{parse_text_message, AudioPace, ListenAction, HARMLESS_CONFIG_KEYS};
use crate::service::params::session_params_from_json;
use crate::service::wire::{
    ClientMessage, CreateSessionRequest, StartEpisodeRequest, UtteranceRequest,
};
use crate::sim::{
    sense, step_robot, trace_floorplan, Floorplan, Goal, Pose, RobotState, Segment, SimParams,
    Velocity, World,
};
use crate::speech::audio::{
    samples_from_le_bytes, samples_to_le_bytes, AudioError, StreamResampler, SAMPLE_RATE_RANGE_HZ,
};
use crate::speech::wav::{read_wav, WavAudio, WavError};
use crate::speech::SAMPLE_RATE_HZ;
use crate::worlds::bitmap::decode_png_floorplan;
use crate::worlds::world_file::{parse_world_toml_reading, WorldFileError};

/// Rates real microphones and files use; most fuzzed streams pick one, so
/// that the fuzzer need not guess a rate in range before it reaches the
/// resampler.
const COMMON_SAMPLE_RATES_HZ: [u32; 7] = [8_000, 11_025, 16_000, 22_050, 32_000, 44_100, 48_000];

/// `/listen`'s binary frames. The first byte chooses the stream's rate
/// (a common one, any in 8-48 kHz, or any `u32`, which is usually refused)
/// and the pace limit; then each frame is a 2-byte little-endian length, a
/// byte of tens of milliseconds since the previous frame, and that many
/// bytes (odd lengths included, as a client may send them).
///
/// Asserts: a frame becomes `len / 2` samples that turn back into the same
/// bytes, and an odd one is refused; a rate is refused exactly when it is
/// outside 8-48 kHz; the frames resampled one by one equal the accepted
/// samples resampled at once (the resampler's promise that framing changes
/// nothing), with exactly as many 16 kHz samples as the stream's length
/// gives and none outside the input's range; the pace never admits more
/// than its burst plus the elapsed time at its speed.
pub fn audio_frames(data: &[u8]) {
    let Some((&selector, rest)) = data.split_first() else {
        return;
    };
    let (rate_hz, mut rest) = fuzzed_sample_rate(selector, rest);
    let in_range = SAMPLE_RATE_RANGE_HZ.contains(&rate_hz);
    let mut framed = match StreamResampler::new(rate_hz) {
        Ok(resampler) => {
            assert!(in_range, "rate {rate_hz} Hz accepted");
            resampler
        }
        Err(error) => {
            assert!(!in_range, "rate {rate_hz} Hz refused");
            assert_eq!(error, AudioError::RateOutOfRange(rate_hz));
            return;
        }
    };

    // Speed 0 (no limit) to 7 times real time, with vosk-server's 2 s burst.
    let speed = f64::from((selector >> 5) & 0b111);
    let burst_s = 2.0;
    let start = Instant::now();
    let mut now = start;
    let mut pace = AudioPace::new(speed, burst_s, start);
    let mut admitted_s = 0.0;
    let mut admitted_frames = 0u32;

    let mut accepted: Vec<i16> = Vec::new();
    let mut framed_output: Vec<i16> = Vec::new();
    while rest.len() >= 3 {
        let declared = usize::from(u16::from_le_bytes([rest[0], rest[1]]));
        now += Duration::from_millis(10 * u64::from(rest[2]));
        rest = &rest[3..];
        let frame = &rest[..declared.min(rest.len())];
        rest = &rest[frame.len()..];

        let frame_s = frame.len() as f64 / 2.0 / f64::from(rate_hz);
        if pace.admit(frame_s, now) {
            admitted_s += frame_s;
            admitted_frames += 1;
        }
        if speed > 0.0 {
            let elapsed_s = now.duration_since(start).as_secs_f64();
            let tolerance_s = 1e-9 * f64::from(admitted_frames + 1);
            assert!(
                admitted_s <= burst_s + speed * elapsed_s + tolerance_s,
                "the pace admitted {admitted_s} s of audio in {elapsed_s} s at {speed}x"
            );
        }

        match samples_from_le_bytes(frame) {
            Err(error) => {
                assert_eq!(error, AudioError::OddLength(frame.len()));
                assert!(
                    frame.len() % 2 == 1,
                    "an even frame of {} bytes refused",
                    frame.len()
                );
            }
            Ok(samples) => {
                assert_eq!(samples.len() * 2, frame.len());
                assert_eq!(samples_to_le_bytes(&samples), frame);
                framed_output.extend(framed.process(&samples));
                accepted.extend_from_slice(&samples);
            }
        }
    }
    check_resampled(rate_hz, &accepted, &framed_output);
}

/// The rate and the rest of the input, as [`audio_frames`] describes.
fn fuzzed_sample_rate(selector: u8, rest: &[u8]) -> (u32, &[u8]) {
    match selector & 0b11 {
        1 if rest.len() >= 2 => {
            let offset = u32::from(u16::from_le_bytes([rest[0], rest[1]]));
            let span = SAMPLE_RATE_RANGE_HZ.end() - SAMPLE_RATE_RANGE_HZ.start() + 1;
            (SAMPLE_RATE_RANGE_HZ.start() + offset % span, &rest[2..])
        }
        2 if rest.len() >= 4 => (
            u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]),
            &rest[4..],
        ),
        _ => (
            COMMON_SAMPLE_RATES_HZ[usize::from(selector >> 2) % COMMON_SAMPLE_RATES_HZ.len()],
            rest,
        ),
    }
}

/// Checks `framed_output`, what a resampler from `rate_hz` made of `input`
/// in some framing, against `input` resampled at once, and its length and
/// range.
fn check_resampled(rate_hz: u32, input: &[i16], framed_output: &[i16]) {
    let mut whole = StreamResampler::new(rate_hz).expect("a rate in range");
    let at_once = whole.process(input);
    assert!(
        framed_output == at_once.as_slice(),
        "framing changed the resampled stream at {rate_hz} Hz"
    );
    // Output sample n sits at input position n * rate / 16000 and needs the
    // input up to there, so n runs while that position is at most len - 1.
    let expected_len = match input.len() as u64 {
        0 => 0,
        len => (len - 1) * u64::from(SAMPLE_RATE_HZ) / u64::from(rate_hz) + 1,
    };
    assert_eq!(
        at_once.len() as u64,
        expected_len,
        "{} samples at {rate_hz} Hz",
        input.len()
    );
    if rate_hz == SAMPLE_RATE_HZ {
        assert_eq!(at_once, input, "16 kHz passes through");
    }
    if let (Some(&low), Some(&high)) = (input.iter().min(), input.iter().max()) {
        assert!(
            at_once.iter().all(|sample| (low..=high).contains(sample)),
            "interpolation left the input's range [{low}, {high}]"
        );
    }
}

/// `POST /audio`'s WAV files: read as the endpoint reads them, then, for a
/// rate in range, resampled to 16 kHz as it does.
///
/// Asserts: a file that reads has at least one channel, a rate above 0, and
/// no more sample bytes than it holds; its mono samples written back as a
/// plain WAV read back the same; a truncation error declares more bytes
/// than are present; the resampled length is what the length and rate
/// give.
pub fn wav_reader(data: &[u8]) {
    let audio = match read_wav(data) {
        Ok(audio) => audio,
        Err(error) => {
            if let WavError::Truncated {
                declared, present, ..
            } = &error
            {
                assert!(declared > present, "{error}");
            }
            assert!(!error.to_string().is_empty());
            return;
        }
    };
    assert!(audio.channels >= 1 && audio.sample_rate_hz > 0, "{audio:?}");
    // RIFF header 12 bytes, a `fmt ` chunk of at least 8 + 16, a data header of 8.
    let sample_bytes = audio.samples.len() * 2 * usize::from(audio.channels);
    assert!(
        sample_bytes + 44 <= data.len(),
        "{sample_bytes} bytes of samples from a file of {}",
        data.len()
    );
    let again = read_wav(&mono_wav_bytes(audio.sample_rate_hz, &audio.samples));
    assert_eq!(
        again,
        Ok(WavAudio {
            sample_rate_hz: audio.sample_rate_hz,
            channels: 1,
            samples: audio.samples.clone(),
        })
    );
    if SAMPLE_RATE_RANGE_HZ.contains(&audio.sample_rate_hz) {
        let mut resampler = StreamResampler::new(audio.sample_rate_hz).expect("a rate in range");
        let output = resampler.process(&audio.samples);
        check_resampled(audio.sample_rate_hz, &audio.samples, &output);
    }
}

/// A plain 16-bit mono PCM WAV file of `samples`.
fn mono_wav_bytes(sample_rate_hz: u32, samples: &[i16]) -> Vec<u8> {
    let data = samples_to_le_bytes(samples);
    let data_len = u32::try_from(data.len()).unwrap_or(u32::MAX);
    let mut bytes = Vec::with_capacity(44 + data.len());
    bytes.extend_from_slice(b"RIFF");
    bytes.extend_from_slice(&data_len.saturating_add(36).to_le_bytes());
    bytes.extend_from_slice(b"WAVEfmt ");
    bytes.extend_from_slice(&16u32.to_le_bytes());
    bytes.extend_from_slice(&1u16.to_le_bytes()); // integer PCM
    bytes.extend_from_slice(&1u16.to_le_bytes()); // one channel
    bytes.extend_from_slice(&sample_rate_hz.to_le_bytes());
    bytes.extend_from_slice(&sample_rate_hz.wrapping_mul(2).to_le_bytes());
    bytes.extend_from_slice(&2u16.to_le_bytes()); // bytes per frame
    bytes.extend_from_slice(&16u16.to_le_bytes()); // bits per sample
    bytes.extend_from_slice(b"data");
    bytes.extend_from_slice(&data_len.to_le_bytes());
    bytes.extend_from_slice(&data);
    bytes
}

/// The built-in vocabularies, parsed once: the fuzzer calls
/// [`interpreter`] thousands of times a second.
fn builtin_vocabularies() -> &'static [Vocabulary] {
    static VOCABULARIES: OnceLock<Vec<Vocabulary>> = OnceLock::new();
    VOCABULARIES.get_or_init(|| {
        Vocabulary::BUILTIN_LANGUAGES
            .iter()
            .filter_map(|language| Vocabulary::builtin(language))
            .collect()
    })
}

/// A transcript, interpreted in every phase. The first byte chooses a
/// built-in vocabulary (Spanish, English, Korean) or, one time in four, a
/// vocabulary file given in the input before a NUL byte, with the
/// transcript after it; the bytes are read as UTF-8 with bad sequences
/// replaced, as a transcript reaches the server as a JSON string.
///
/// Asserts, for a vocabulary file that parses: each of its phrases, said
/// alone, is found with its meaning and reward (a phrase the interpreter
/// could never hear would be a silent hole in the vocabulary). For every
/// transcript: normalizing is idempotent; the phases agree on what was said
/// and differ only in the events (none when idle, no rewards when
/// evaluating); the kind matches the command and qualifier found; a reward
/// is one the vocabulary gives that qualifier (or bad's own, for negated
/// praise); the events carry that command and that reward; every phrase
/// reported is normalized text that occurs, as whole words, in the
/// transcript.
pub fn interpreter(data: &[u8]) {
    let Some((&selector, rest)) = data.split_first() else {
        return;
    };
    let builtins = builtin_vocabularies();
    let slot = usize::from(selector) % (builtins.len() + 1);
    let (vocabulary, text) = match builtins.get(slot) {
        Some(vocabulary) => (
            vocabulary.clone(),
            String::from_utf8_lossy(rest).into_owned(),
        ),
        None => {
            let split = rest
                .iter()
                .position(|&byte| byte == 0)
                .unwrap_or(rest.len());
            let file_text = String::from_utf8_lossy(&rest[..split]);
            let text = String::from_utf8_lossy(rest.get(split + 1..).unwrap_or(&[])).into_owned();
            match Vocabulary::parse(&file_text) {
                Ok(vocabulary) => {
                    check_every_phrase_is_heard_alone(&vocabulary);
                    (vocabulary, text)
                }
                Err(error) => {
                    assert!(error.to_string().contains("(given as text)"), "{error}");
                    return;
                }
            }
        }
    };
    check_interpretations(&vocabulary, &text);
}

/// Each phrase of `vocabulary`, said on its own, is heard as itself.
fn check_every_phrase_is_heard_alone(vocabulary: &Vocabulary) {
    assert!(!vocabulary.language().is_empty());
    for phrase in vocabulary.phrases() {
        let heard = interpret(vocabulary, &phrase.text, Phase::Learn);
        assert_eq!(
            heard.words,
            std::slice::from_ref(&phrase.text),
            "phrase {phrase:?}"
        );
        match phrase.meaning {
            Meaning::Command(command) => {
                assert_eq!(heard.action, Some(command), "phrase {phrase:?}");
                assert_eq!(phrase.reward, None, "phrase {phrase:?}");
            }
            Meaning::Qualifier(qualifier) => {
                assert_eq!(heard.qualifier, Some(qualifier), "phrase {phrase:?}");
                assert_eq!(heard.reward, phrase.reward, "phrase {phrase:?}");
            }
            Meaning::Forget => {
                assert_eq!(heard.kind, InterpretationKind::Forget, "phrase {phrase:?}");
                assert_eq!(heard.events, [TeachingEvent::Forget], "phrase {phrase:?}");
            }
        }
    }
}

/// The assertions of [`interpreter`] for one transcript.
fn check_interpretations(vocabulary: &Vocabulary, text: &str) {
    let normalized = normalize(text);
    assert_eq!(
        normalize(&normalized),
        normalized,
        "normalize is idempotent"
    );
    let spaced = format!(" {normalized} ");

    let [idle, trace, learn, evaluate] = Phase::ALL.map(|phase| interpret(vocabulary, text, phase));
    for other in [&trace, &learn, &evaluate] {
        assert_eq!(
            (
                &other.kind,
                &other.words,
                &other.action,
                &other.qualifier,
                &other.reward
            ),
            (
                &idle.kind,
                &idle.words,
                &idle.action,
                &idle.qualifier,
                &idle.reward
            ),
            "the phases disagree on {text:?}"
        );
    }
    let heard = &learn;
    // "forget that" judges nothing: its utterance has no qualifier.
    let forget_said = heard.words.iter().any(|words| {
        vocabulary
            .phrases()
            .iter()
            .any(|phrase| phrase.meaning == Meaning::Forget && phrase.text == *words)
    });
    assert!(!forget_said || heard.qualifier.is_none(), "{text:?}");
    let expected_kind = match (heard.action, heard.qualifier) {
        _ if forget_said => InterpretationKind::Forget,
        (Some(_), _) => InterpretationKind::Command,
        (None, Some(_)) => InterpretationKind::Qualifier,
        (None, None) => InterpretationKind::Unknown,
    };
    assert_eq!(heard.kind, expected_kind, "{text:?}");
    assert_eq!(
        heard.qualifier.is_some(),
        heard.reward.is_some(),
        "{text:?}"
    );
    if let (Some(qualifier), Some(reward)) = (heard.qualifier, heard.reward) {
        let from_vocabulary = vocabulary
            .phrases()
            .iter()
            .filter(|phrase| phrase.meaning == Meaning::Qualifier(qualifier))
            .any(|phrase| phrase.reward == Some(reward));
        let negated_praise = qualifier == Qualifier::Bad && reward == Qualifier::Bad.reward();
        assert!(
            from_vocabulary || negated_praise,
            "reward {reward} for {qualifier:?} is not the vocabulary's in {text:?}"
        );
    }
    for words in &heard.words {
        assert!(!words.is_empty(), "{text:?}");
        assert_eq!(&normalize(words), words, "{text:?}");
        assert!(
            spaced.contains(&format!(" {words} ")),
            "{words:?} is not in {normalized:?}"
        );
    }

    assert!(idle.events.is_empty(), "idle applies nothing: {text:?}");
    assert_eq!(trace.events, learn.events, "{text:?}");
    check_teaching_events(heard, &learn.events, true);
    check_teaching_events(heard, &evaluate.events, false);
}

/// The events of a phase that teaches (`with_rewards`) or evaluates: at most
/// one forget, which comes first and only in an utterance of kind forget,
/// then at most one reward, then at most one command, which comes last.
fn check_teaching_events(heard: &Interpretation, events: &[TeachingEvent], with_rewards: bool) {
    let mut qualifies = 0;
    let mut forgets = 0;
    for (event_idx, event) in events.iter().enumerate() {
        let is_last = event_idx + 1 == events.len();
        match *event {
            TeachingEvent::Qualify { qualifier, reward } => {
                assert!(with_rewards, "a reward while evaluating: {events:?}");
                assert_eq!(Some(qualifier), heard.qualifier, "{events:?}");
                assert_eq!(Some(reward), heard.reward, "{events:?}");
                qualifies += 1;
            }
            TeachingEvent::Forget => {
                assert_eq!(event_idx, 0, "{events:?}");
                assert_eq!(heard.kind, InterpretationKind::Forget, "{events:?}");
                forgets += 1;
            }
            TeachingEvent::Command { action, qualifier } => {
                assert!(is_last, "{events:?}");
                assert_eq!(
                    heard.action,
                    Some(CommandWord::Action(action)),
                    "{events:?}"
                );
                if let Some(qualifier) = qualifier {
                    assert!(with_rewards, "a qualifier while evaluating: {events:?}");
                    assert_eq!(Some(qualifier), heard.qualifier, "{events:?}");
                    // A command carries only the qualifier's own reward.
                    assert_eq!(heard.reward, Some(qualifier.reward()), "{events:?}");
                }
            }
            TeachingEvent::Stop => {
                assert!(is_last, "{events:?}");
                assert_eq!(heard.action, Some(CommandWord::Stop), "{events:?}");
            }
        }
    }
    assert!(qualifies <= 1, "{events:?}");
    let commands = events.len() - qualifies - forgets;
    assert_eq!(commands, usize::from(heard.action.is_some()), "{events:?}");
    if with_rewards && heard.qualifier.is_some() {
        let rewarded = qualifies == 1
            || events.iter().any(|event| {
                matches!(
                    event,
                    TeachingEvent::Command {
                        qualifier: Some(_),
                        ..
                    }
                )
            });
        assert!(rewarded, "the qualifier was dropped: {events:?}");
    }
}

/// A tiny floorplan, a 12 x 8 pixel room with a doorway, as PNG bytes: the
/// bitmap every fuzzed world file gets, whatever path it names.
fn fuzz_floorplan_png() -> &'static [u8] {
    static PNG: OnceLock<Vec<u8>> = OnceLock::new();
    PNG.get_or_init(|| {
        let mut image = image::GrayImage::from_pixel(12, 8, image::Luma([255]));
        for (col, row, pixel) in image.enumerate_pixels_mut() {
            let in_frame = col == 0 || col == 11 || row == 0 || row == 7;
            let in_doorway = col == 11 && (3..5).contains(&row);
            if in_frame && !in_doorway {
                *pixel = image::Luma([0]);
            }
        }
        let mut bytes = Cursor::new(Vec::new());
        image
            .write_to(&mut bytes, image::ImageFormat::Png)
            .expect("a small grey image encodes as PNG in memory");
        bytes.into_inner()
    })
}

/// A world file's text (UTF-8, bad sequences replaced). A bitmap it names is
/// never read: a path ending in `missing.png` is not found, and any other
/// gets a small in-memory floorplan.
///
/// Asserts: an error names the file; a world that loads has walls, every
/// one finite and of finite, positive length; bounds that hold every wall;
/// a finite start pose inside those bounds; a goal of finite centre and
/// positive radius; and the robot can sense and take a step from its start
/// with finite readings and a finite pose.
pub fn world_file(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let mut read_bitmap = |path: &std::path::Path| {
        if path.to_string_lossy().ends_with("missing.png") {
            Err(std::io::Error::from(std::io::ErrorKind::NotFound))
        } else {
            Ok(fuzz_floorplan_png().to_vec())
        }
    };
    match parse_world_toml_reading(&text, None, "<fuzzed>", "world", &mut read_bitmap) {
        Ok(world) => check_world(&world),
        Err(error) => {
            assert!(
                !matches!(error, WorldFileError::UnknownWorld { .. }),
                "{error}"
            );
            assert!(error.to_string().contains("<fuzzed>"), "{error}");
        }
    }
}

/// The assertions of [`world_file`] about a world that loaded.
fn check_world(world: &World) {
    let finite = |p: Point2<f32>| p.x.is_finite() && p.y.is_finite();
    assert!(!world.walls.is_empty(), "{world:?}");
    for wall in &world.walls {
        assert!(finite(wall.a) && finite(wall.b), "{wall:?}");
        let length_m = wall.length_m();
        assert!(length_m.is_finite() && length_m > 0.0, "{wall:?}");
    }
    assert!(
        finite(world.bounds_min) && finite(world.bounds_max),
        "{world:?}"
    );
    let within_bounds = |x: f32, y: f32| {
        world.bounds_min.x <= x
            && x <= world.bounds_max.x
            && world.bounds_min.y <= y
            && y <= world.bounds_max.y
    };
    for point in world.walls.iter().flat_map(|wall| [wall.a, wall.b]) {
        assert!(
            within_bounds(point.x, point.y),
            "{point:?} outside {:?}..{:?}",
            world.bounds_min,
            world.bounds_max
        );
    }
    let start = world.start;
    assert!(
        start.x_m.is_finite() && start.y_m.is_finite() && start.heading_rad.is_finite(),
        "{start:?}"
    );
    assert!(
        within_bounds(start.x_m, start.y_m),
        "start {start:?} outside {:?}..{:?}",
        world.bounds_min,
        world.bounds_max
    );
    assert!(finite(world.goal.center), "{:?}", world.goal);
    assert!(
        world.goal.radius_m.is_finite() && world.goal.radius_m > 0.0,
        "{:?}",
        world.goal
    );
    check_robot_can_sense_and_step(world);
}

/// The robot at the world's start senses finite ranges within its sensors'
/// reach and takes a step to a finite pose.
fn check_robot_can_sense_and_step(world: &World) {
    let params = SimParams::default();
    let mut readings = crate::sim::step::SensorReadings::for_params(&params);
    sense::<rand_chacha::ChaCha8Rng>(&params, world, &world.start, &mut readings, None);
    for (sensor, ranges_m, max_range_m) in [
        ("laser", &readings.laser_m, params.laser.max_range_m),
        ("sonar", &readings.sonar_m, params.sonar.max_range_m),
    ] {
        assert!(
            ranges_m
                .iter()
                .all(|range_m| range_m.is_finite() && (0.0..=max_range_m).contains(range_m)),
            "{sensor} {ranges_m:?}"
        );
    }
    let mut robot = RobotState::at(world.start);
    let command = Velocity {
        linear_m_s: params.robot.max_linear_m_s,
        angular_rad_s: params.robot.max_angular_rad_s,
    };
    let report = step_robot(&params, world, &mut robot, command);
    let pose: Pose = robot.pose;
    assert!(
        pose.x_m.is_finite() && pose.y_m.is_finite() && pose.heading_rad.is_finite(),
        "{pose:?}"
    );
    assert!(
        report.travelled_m.is_finite() && report.travelled_m >= 0.0,
        "{report:?}"
    );
}

/// The most pixels a fuzzed floorplan may have to be decoded and traced: a
/// few kilobytes of PNG can declare millions, and the fuzzer learns nothing
/// from waiting on them.
pub const FUZZ_FLOORPLAN_MAX_PIXELS: u64 = 256 * 256;

/// PNG bytes as a world file's floorplan, decoded and traced (images over
/// [`FUZZ_FLOORPLAN_MAX_PIXELS`] are skipped after their header is read).
///
/// Asserts: a decoded floorplan has the header's size and one value per
/// pixel; traced at one metre a pixel, every segment is horizontal or
/// vertical, of whole-pixel positive length, inside the image; the
/// segments cover every edge between a wall pixel and a free one (or the
/// border) exactly once, and no two of them on one line touch (runs are
/// merged); traced at another scale it gives as many segments; and the
/// walls make a world the robot can sense in.
pub fn floorplan_png(data: &[u8]) {
    let header = image::ImageReader::with_format(Cursor::new(data), image::ImageFormat::Png)
        .into_dimensions();
    if let Ok((width_px, height_px)) = header {
        if u64::from(width_px) * u64::from(height_px) > FUZZ_FLOORPLAN_MAX_PIXELS {
            return;
        }
    }
    let floorplan = match decode_png_floorplan(data) {
        Ok(floorplan) => floorplan,
        Err(error) => {
            assert!(!error.to_string().is_empty());
            return;
        }
    };
    let header = header.expect("a PNG that decodes has a readable header");
    assert_eq!(
        (floorplan.width_px as u32, floorplan.height_px as u32),
        header
    );
    assert_eq!(
        floorplan.dark.len(),
        floorplan.width_px * floorplan.height_px
    );

    let width_m = floorplan.width_px as f32;
    let height_m = floorplan.height_px as f32;
    let segments = trace_floorplan(&floorplan, [width_m, height_m]);
    check_traced_outline(&floorplan, &segments);
    let scaled = trace_floorplan(&floorplan, [0.05 * width_m, 0.03 * height_m]);
    assert_eq!(scaled.len(), segments.len());

    if !segments.is_empty() {
        let goal = Goal {
            center: Point2::origin(),
            radius_m: 0.5,
        };
        let world = World::new("floorplan", segments, Pose::new(0.0, 0.0, 0.0), goal)
            .expect("traced walls make a world");
        check_robot_can_sense_and_step(&world);
    }
}

/// The outline assertions of [`floorplan_png`], with one metre a pixel: the
/// image spans x in [-w/2, w/2] and y in [-h/2, h/2], y up.
fn check_traced_outline(floorplan: &Floorplan, segments: &[Segment]) {
    let width_px = floorplan.width_px;
    let height_px = floorplan.height_px;
    let half_width_m = width_px as f32 / 2.0;
    let half_height_m = height_px as f32 / 2.0;
    // Pixel lines as whole numbers: column line = x + w/2, row line = h/2 - y.
    let col_line = |x_m: f32| x_m + half_width_m;
    let row_line = |y_m: f32| half_height_m - y_m;
    let whole = |value: f32| value.fract() == 0.0;

    // (line, from, to) in pixel lines; horizontal runs go along a row line.
    let mut horizontal: Vec<(usize, usize, usize)> = Vec::new();
    let mut vertical: Vec<(usize, usize, usize)> = Vec::new();
    for segment in segments {
        let (a_col, a_row) = (col_line(segment.a.x), row_line(segment.a.y));
        let (b_col, b_row) = (col_line(segment.b.x), row_line(segment.b.y));
        for value in [a_col, a_row, b_col, b_row] {
            assert!(whole(value), "{segment:?} is not on pixel lines");
        }
        assert!(
            (0.0..=width_px as f32).contains(&a_col)
                && (0.0..=width_px as f32).contains(&b_col)
                && (0.0..=height_px as f32).contains(&a_row)
                && (0.0..=height_px as f32).contains(&b_row),
            "{segment:?} leaves the image"
        );
        let (a_col, a_row, b_col, b_row) = (
            a_col as usize,
            a_row as usize,
            b_col as usize,
            b_row as usize,
        );
        if a_row == b_row {
            assert!(a_col < b_col, "{segment:?} runs left to right");
            horizontal.push((a_row, a_col, b_col));
        } else {
            assert_eq!(
                a_col, b_col,
                "{segment:?} is neither horizontal nor vertical"
            );
            assert!(a_row < b_row, "{segment:?} runs top to bottom");
            vertical.push((a_col, a_row, b_row));
        }
    }

    // Every boundary edge, counted straight from the pixels.
    let mut horizontal_edges = 0usize;
    for row_line in 0..=height_px {
        for col in 0..width_px {
            let above = row_line > 0 && floorplan.is_dark(col, row_line - 1);
            let below = floorplan.is_dark(col, row_line);
            horizontal_edges += usize::from(above != below);
        }
    }
    let mut vertical_edges = 0usize;
    for col_line in 0..=width_px {
        for row in 0..height_px {
            let left = col_line > 0 && floorplan.is_dark(col_line - 1, row);
            let right = floorplan.is_dark(col_line, row);
            vertical_edges += usize::from(left != right);
        }
    }
    let covered = |runs: &[(usize, usize, usize)]| -> usize {
        runs.iter().map(|&(_, from, to)| to - from).sum()
    };
    assert_eq!(covered(&horizontal), horizontal_edges, "horizontal edges");
    assert_eq!(covered(&vertical), vertical_edges, "vertical edges");

    for runs in [&mut horizontal, &mut vertical] {
        runs.sort_unstable();
        for pair in runs.windows(2) {
            let ((line_a, _, end_a), (line_b, start_b, _)) = (pair[0], pair[1]);
            assert!(
                line_a != line_b || end_a < start_b,
                "runs {:?} and {:?} overlap or touch",
                pair[0],
                pair[1]
            );
        }
    }
}

/// A JSON text as each message a client sends: the REST requests (create a
/// session, start an episode, an utterance), a WebSocket message, and a
/// `/listen` text message; a session's parameters too, when it creates one.
///
/// Asserts: bytes that are not UTF-8 are not JSON; every message that
/// parses serializes to JSON that parses back to the same message; session
/// parameters stored as the server stores them (JSON text) rebuild the same
/// learner, or fail the same way, as a restarted server would; a `/listen`
/// config that is accepted has only the harmless keys and a whole rate in
/// Hz, and every refusal is an error object with a code and a message.
pub fn json_messages(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        assert!(serde_json::from_slice::<Value>(data).is_err());
        return;
    };
    check_round_trip::<ClientMessage>(text);
    check_round_trip::<StartEpisodeRequest>(text);
    check_round_trip::<UtteranceRequest>(text);
    if let Some(request) = check_round_trip::<CreateSessionRequest>(text) {
        check_stored_params_rebuild_the_same(request.params.as_ref());
    }
    if let Ok(Value::Object(params)) = serde_json::from_str::<Value>(text) {
        check_stored_params_rebuild_the_same(Some(&params));
    }
    check_listen_message(text);
}

/// Parses `text` as a `T`; if it parses, its JSON must parse back to it.
fn check_round_trip<T>(text: &str) -> Option<T>
where
    T: Serialize + DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let message: T = serde_json::from_str(text).ok()?;
    let json = serde_json::to_string(&message).expect("a wire message serializes");
    let again: T = serde_json::from_str(&json)
        .unwrap_or_else(|error| panic!("{json} does not parse back: {error}"));
    assert_eq!(again, message, "{json}");
    Some(message)
}

/// A session's parameters, and the same parameters after the store's round
/// trip through JSON text, give the same session or the same error.
fn check_stored_params_rebuild_the_same(params: Option<&Map<String, Value>>) {
    let first = session_params_from_json(params);
    let stored = Value::Object(params.cloned().unwrap_or_default()).to_string();
    let reloaded: Map<String, Value> =
        serde_json::from_str(&stored).expect("stored params parse back");
    assert_eq!(
        session_params_from_json(Some(&reloaded)),
        first,
        "params {stored} rebuild differently"
    );
}

/// The assertions of [`json_messages`] for a `/listen` text message.
fn check_listen_message(text: &str) {
    match parse_text_message(text) {
        Ok(ListenAction::Configure(rate_hz, _)) => {
            let message: Value = serde_json::from_str(text).expect("an accepted config is JSON");
            let config = &message["config"];
            if let Some(fields) = config.as_object() {
                assert!(
                    fields
                        .keys()
                        .all(|key| HARMLESS_CONFIG_KEYS.contains(&key.as_str())),
                    "{text}"
                );
            }
            assert!(rate_hz > 0, "{text}");
            assert_eq!(
                config["sample_rate"].as_f64(),
                Some(f64::from(rate_hz)),
                "{text}"
            );
        }
        Ok(ListenAction::EndUtterance { close }) => {
            let message: Value = serde_json::from_str(text).expect("an accepted message is JSON");
            let key = if close { "eof" } else { "reset" };
            assert!(message.get(key).is_some(), "{text}");
        }
        Ok(ListenAction::Audio(_) | ListenAction::Ignore) => {
            panic!("a text message is neither audio nor ignored: {text}")
        }
        Err(error) => {
            assert!(error["error"]["code"].is_string(), "{error}");
            assert!(error["error"]["message"].is_string(), "{error}");
        }
    }
}
