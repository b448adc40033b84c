//! Latency of the voice channel on the real server: from the end of a
//! spoken command to the robot carrying it out, per engine, medians over
//! repetitions.
//!
//! - Push-to-talk: the speech (with 0.2 s of near-silence after it, the
//!   button released a moment after speaking) goes out as fast as the server
//!   answers, then `{"reset": 1}`; timed from the last audio frame.
//! - Continuous listening: the speech, then near-silence paced in real time
//!   (one 0.1 s frame every 0.1 s) until the engine's own endpointing ends
//!   the utterance; timed from the end of speech.
//!
//! In both the robot is in a trace at real-time speed, so "the robot's
//! action" is its next control step (0.25 s period): the figure includes
//! waiting for that step.
//!
//! `cargo bench -p teachbot-e2e --bench voice_latency`

use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use teachbot::speech::audio::samples_to_le_bytes;
use teachbot::speech::synthesis::with_noise_floor;
use teachbot_e2e::server::{TestServer, WsClient};
use teachbot_e2e::speech::synthesize;

const RATE_HZ: u32 = 16_000;
const FRAME_BYTES: usize = (RATE_HZ / 10 * 2) as usize;
const WAIT: Duration = Duration::from_secs(30);
const REPETITIONS: usize = 12;
/// Longest silence sent while waiting for the engine to end an utterance.
const MAX_TRAILING_SILENCE_FRAMES: usize = 30;

fn median(values: &mut [f64]) -> Option<f64> {
    values.sort_by(|a, b| a.total_cmp(b));
    values.get(values.len() / 2).copied()
}

fn shown(value: Option<f64>) -> String {
    value.map_or("n/a".to_string(), |ms| format!("{ms:.0} ms"))
}

fn is_final_with(answer: &Value, action: &str) -> bool {
    answer["interpretation"]["action"] == action
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    // Push-to-talk frames go as fast as the client can send them: no pace limit.
    let server = TestServer::start_with_args(
        &dir.path().join("bench.db"),
        "127.0.0.1:0",
        &["--max-audio-speed", "0"],
    )
    .await?;
    let client = server.client();
    println!("voice latency, medians of {REPETITIONS} spoken commands (0.1 s frames):");
    for (language, phrase, action) in [("en", "turn left", "left"), ("ko", "왼쪽", "left")] {
        let session = client
            .create_session(json!({"world": "t1", "language": language}))
            .await?;
        let engine = client.status(&session).await?["voice"].clone();
        let push_to_talk_audio = synthesize(language, phrase, RATE_HZ, 0.2)?;
        let continuous_audio = synthesize(language, phrase, RATE_HZ, 0.0)?;
        // 0.1 s of the same faint noise floor the speech has under it.
        let silence_frame = samples_to_le_bytes(&with_noise_floor(
            &[],
            FRAME_BYTES / 4,
            15,
            &mut ChaCha8Rng::seed_from_u64(1),
        ));
        let mut live =
            WsClient::connect(&server, &session.id, &format!("token={}", session.token)).await?;
        let mut listen = WsClient::connect_path(
            &server,
            &session.id,
            "listen",
            &format!("token={}", session.token),
        )
        .await?;
        listen
            .send_json(json!({"config": {"sample_rate": RATE_HZ}}))
            .await?;
        let mut ptt_final_ms = Vec::new();
        let mut ptt_action_ms = Vec::new();
        let mut continuous_final_ms = Vec::new();
        let mut continuous_action_ms = Vec::new();
        for _ in 0..REPETITIONS {
            // Push-to-talk.
            let episode = client
                .start_episode(&session, "trace", 1.0, 100_000)
                .await?["number"]
                .clone();
            let mut heard_at = None;
            let mut last_frame_sent = Instant::now();
            for frame in push_to_talk_audio.chunks(FRAME_BYTES) {
                listen.send_binary(frame.to_vec()).await?;
                last_frame_sent = Instant::now();
                if is_final_with(&listen.next_json(WAIT).await?, action) {
                    heard_at.get_or_insert_with(Instant::now);
                }
            }
            listen.send_json(json!({"reset": 1})).await?;
            if is_final_with(&listen.next_json(WAIT).await?, action) {
                heard_at.get_or_insert_with(Instant::now);
            }
            if let Some(heard_at) = heard_at {
                ptt_final_ms.push(ms_between(last_frame_sent, heard_at));
                live.wait_for("step", WAIT, |step| {
                    step["episode"] == episode && step["components"][0]["action"] == action
                })
                .await?;
                ptt_action_ms.push(ms_between(last_frame_sent, Instant::now()));
            }
            client.stop_episode(&session).await?;

            // Continuous listening.
            let episode = client
                .start_episode(&session, "trace", 1.0, 100_000)
                .await?["number"]
                .clone();
            let mut heard_at = None;
            for frame in continuous_audio.chunks(FRAME_BYTES) {
                listen.send_binary(frame.to_vec()).await?;
                if is_final_with(&listen.next_json(WAIT).await?, action) {
                    heard_at.get_or_insert_with(Instant::now);
                }
            }
            let speech_ended = Instant::now();
            for _ in 0..MAX_TRAILING_SILENCE_FRAMES {
                if heard_at.is_some() {
                    break;
                }
                tokio::time::sleep(Duration::from_millis(100)).await;
                listen.send_binary(silence_frame.clone()).await?;
                if is_final_with(&listen.next_json(WAIT).await?, action) {
                    heard_at = Some(Instant::now());
                }
            }
            if let Some(heard_at) = heard_at {
                continuous_final_ms.push(ms_between(speech_ended, heard_at));
                live.wait_for("step", WAIT, |step| {
                    step["episode"] == episode && step["components"][0]["action"] == action
                })
                .await?;
                continuous_action_ms.push(ms_between(speech_ended, Instant::now()));
            }
            listen.send_json(json!({"reset": 1})).await?;
            listen.next_json(WAIT).await?;
            client.stop_episode(&session).await?;
        }
        println!(
            "  {language} ({engine}): push-to-talk, last frame -> final result {}, -> robot action {} ({}/{REPETITIONS} heard); \
             continuous, end of speech -> final result {}, -> robot action {} ({}/{REPETITIONS} ended by the engine)",
            shown(median(&mut ptt_final_ms)),
            shown(median(&mut ptt_action_ms)),
            ptt_action_ms.len(),
            shown(median(&mut continuous_final_ms)),
            shown(median(&mut continuous_action_ms)),
            continuous_action_ms.len(),
        );
    }
    Ok(())
}

fn ms_between(from: Instant, to: Instant) -> f64 {
    to.saturating_duration_since(from).as_secs_f64() * 1000.0
}
