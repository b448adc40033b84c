//! Latency of the voice channel on the real server: from the last audio
//! frame of a spoken command to the robot carrying it out. Prints medians
//! over repetitions, per engine, for push-to-talk (`{"reset": 1}` on
//! release) and for continuous listening (the engine's own endpointing).
//!
//! `cargo bench -p teachbot-e2e --bench voice_latency`

use std::time::{Duration, Instant};

use serde_json::json;
use teachbot_e2e::server::{TestServer, WsClient};
use teachbot_e2e::speech::{silence, synthesize};

const RATE_HZ: u32 = 16_000;
const FRAME_BYTES: usize = (RATE_HZ / 10 * 2) as usize;
const WAIT: Duration = Duration::from_secs(30);
const REPETITIONS: usize = 12;

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(|a, b| a.total_cmp(b));
    values[values.len() / 2]
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let server = TestServer::start(&dir.path().join("bench.db")).await?;
    let client = server.client();
    println!("voice latency, medians of {REPETITIONS} spoken commands (0.1 s frames):");
    for (language, phrase, action) in [("en", "turn left", "left"), ("ko", "왼쪽", "left")] {
        let session = client
            .create_session(json!({"world": "t1", "language": language}))
            .await?;
        let engine = client.status(&session).await?["voice"].clone();
        let audio = synthesize(language, phrase, RATE_HZ, 0.2)?;
        let mut push_to_talk_ms = Vec::new();
        let mut to_action_ms = Vec::new();
        let mut continuous_ms = Vec::new();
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
        for _ in 0..REPETITIONS {
            // Push-to-talk: the robot waits in a trace for the command.
            client
                .start_episode(&session, "trace", 1.0, 100_000)
                .await?;
            for frame in audio.chunks(FRAME_BYTES) {
                listen.send_binary(frame.to_vec()).await?;
                listen.next_json(WAIT).await?;
            }
            let released = Instant::now();
            listen.send_json(json!({"reset": 1})).await?;
            let result = listen.next_json(WAIT).await?;
            push_to_talk_ms.push(released.elapsed().as_secs_f64() * 1000.0);
            if result["interpretation"]["action"] == action {
                live.wait_for("step", WAIT, |step| {
                    step["components"][0]["action"] == action
                })
                .await?;
                to_action_ms.push(released.elapsed().as_secs_f64() * 1000.0);
            }
            client.stop_episode(&session).await?;

            // Continuous: speech, then silence until the engine ends the utterance.
            let mut speech_end = None;
            let trailing = silence(RATE_HZ, 2.0);
            let frames = audio
                .chunks(FRAME_BYTES)
                .map(|f| (f, false))
                .chain(trailing.chunks(FRAME_BYTES).map(|f| (f, true)));
            for (frame, is_silence) in frames {
                if is_silence && speech_end.is_none() {
                    speech_end = Some(Instant::now());
                }
                listen.send_binary(frame.to_vec()).await?;
                let answer = listen.next_json(WAIT).await?;
                if answer
                    .get("text")
                    .is_some_and(|t| t.as_str().is_some_and(|t| !t.is_empty()))
                {
                    if let Some(end) = speech_end {
                        continuous_ms.push(end.elapsed().as_secs_f64() * 1000.0);
                    }
                    break;
                }
            }
            listen.send_json(json!({"reset": 1})).await?;
            listen.next_json(WAIT).await?;
        }
        let heard = to_action_ms.len();
        println!(
            "  {language} ({engine}): push-to-talk release -> final result {:.0} ms, -> robot action {:.0} ms ({heard}/{REPETITIONS} heard); continuous, end of speech -> final result {} ({} of {REPETITIONS} ended by the engine)",
            median(&mut push_to_talk_ms),
            if to_action_ms.is_empty() { f64::NAN } else { median(&mut to_action_ms) },
            if continuous_ms.is_empty() { "n/a".to_string() } else { format!("{:.0} ms", median(&mut continuous_ms)) },
            continuous_ms.len(),
        );
    }
    Ok(())
}
