//! Counters for `/metrics`, in Prometheus's text format: sessions, steps,
//! episodes, utterances by source, open sockets, recognition latency, and
//! whether the database takes writes.
//! Counting is lock-free (atomics, relaxed: each figure stands alone), so the
//! hot step loop pays one atomic add.

use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use crate::service::session::UtteranceSource;

/// Upper bounds, seconds, of the recognition latency histogram: one
/// decoding call (0.1 s of audio, or the end of an utterance).
pub const RECOGNITION_BUCKETS_S: [f64; 9] =
    [0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0];

/// Every counter of the server.
#[derive(Debug, Default)]
pub struct Metrics {
    steps: AtomicU64,
    states_created: AtomicU64,
    episodes_running: AtomicI64,
    episodes_ended: AtomicU64,
    utterances: [AtomicU64; 3],
    live_sockets: AtomicI64,
    listen_streams: AtomicI64,
    recognition_buckets: [AtomicU64; RECOGNITION_BUCKETS_S.len()],
    recognition_count: AtomicU64,
    recognition_micros: AtomicU64,
    lease_renewals: AtomicU64,
    lease_takeovers: AtomicU64,
    lease_losses: AtomicU64,
}

/// Figures read at scrape time rather than counted.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Gauges {
    /// Sessions in the database.
    pub sessions: usize,
    /// Sessions whose task runs (loaded in memory).
    pub sessions_loaded: usize,
    /// Whether the store's writer is waiting out a storage fault (a full
    /// disk, a read-only file), its writes kept in memory.
    pub storage_unavailable: bool,
    /// Writes that failed for the storage, every try counted.
    pub storage_errors: u64,
    /// Sessions whose lease this instance holds.
    pub sessions_owned: usize,
}

impl Metrics {
    /// Leases renewed, each one counted.
    pub fn count_lease_renewals(&self, renewed: usize) {
        self.lease_renewals
            .fetch_add(renewed as u64, Ordering::Relaxed);
    }

    /// A session taken over from another instance whose lease expired.
    pub fn count_lease_takeover(&self) {
        self.lease_takeovers.fetch_add(1, Ordering::Relaxed);
    }

    /// A lease found taken over by another instance at renewal.
    pub fn count_lease_loss(&self) {
        self.lease_losses.fetch_add(1, Ordering::Relaxed);
    }

    /// One simulated step taken by some session.
    pub fn count_step(&self) {
        self.steps.fetch_add(1, Ordering::Relaxed);
    }

    /// One state created by some session's learner (memory grows with them:
    /// each holds its prototype scan).
    pub fn count_state_created(&self) {
        self.states_created.fetch_add(1, Ordering::Relaxed);
    }

    /// One episode started.
    pub fn count_episode_start(&self) {
        self.episodes_running.fetch_add(1, Ordering::Relaxed);
    }

    /// One episode ended (any way).
    pub fn count_episode_end(&self) {
        self.episodes_running.fetch_sub(1, Ordering::Relaxed);
        self.episodes_ended.fetch_add(1, Ordering::Relaxed);
    }

    /// One utterance applied to a session.
    pub fn count_utterance(&self, source: UtteranceSource) {
        let index = UtteranceSource::ALL
            .iter()
            .position(|s| *s == source)
            .unwrap_or(0);
        self.utterances[index].fetch_add(1, Ordering::Relaxed);
    }

    /// One decoding call took `elapsed`.
    pub fn observe_recognition(&self, elapsed: Duration) {
        let seconds = elapsed.as_secs_f64();
        for (bound, bucket) in RECOGNITION_BUCKETS_S.iter().zip(&self.recognition_buckets) {
            if seconds <= *bound {
                bucket.fetch_add(1, Ordering::Relaxed);
            }
        }
        self.recognition_count.fetch_add(1, Ordering::Relaxed);
        self.recognition_micros
            .fetch_add(elapsed.as_micros() as u64, Ordering::Relaxed);
    }

    /// A live socket opened; the guard counts it closed when dropped.
    pub fn live_socket_opened(self: &Arc<Self>) -> OpenGauge {
        OpenGauge::open(self.clone(), OpenKind::LiveSocket)
    }

    /// A `/listen` stream opened; the guard counts it closed when dropped.
    pub fn listen_stream_opened(self: &Arc<Self>) -> OpenGauge {
        OpenGauge::open(self.clone(), OpenKind::ListenStream)
    }

    fn open_gauge(&self, kind: OpenKind) -> &AtomicI64 {
        match kind {
            OpenKind::LiveSocket => &self.live_sockets,
            OpenKind::ListenStream => &self.listen_streams,
        }
    }

    /// The Prometheus text exposition (format 0.0.4) of every figure.
    pub fn render(&self, gauges: Gauges) -> String {
        let mut out = String::new();
        let mut metric = |name: &str, kind: &str, help: &str, lines: &[(String, String)]| {
            out.push_str(&format!("# HELP {name} {help}\n# TYPE {name} {kind}\n"));
            for (labels, value) in lines {
                out.push_str(&format!("{name}{labels} {value}\n"));
            }
        };
        let plain = |value: String| vec![(String::new(), value)];
        metric(
            "teachbot_sessions",
            "gauge",
            "Sessions in the database.",
            &plain(gauges.sessions.to_string()),
        );
        metric(
            "teachbot_sessions_loaded",
            "gauge",
            "Sessions whose task runs in memory.",
            &plain(gauges.sessions_loaded.to_string()),
        );
        metric(
            "teachbot_sessions_owned",
            "gauge",
            "Sessions whose lease this instance holds (it runs them; others send their requests here).",
            &plain(gauges.sessions_owned.to_string()),
        );
        metric(
            "teachbot_lease_renewals_total",
            "counter",
            "Session leases renewed, each counted.",
            &plain(self.lease_renewals.load(Ordering::Relaxed).to_string()),
        );
        metric(
            "teachbot_lease_takeovers_total",
            "counter",
            "Sessions taken over from an instance whose lease had expired.",
            &plain(self.lease_takeovers.load(Ordering::Relaxed).to_string()),
        );
        metric(
            "teachbot_lease_losses_total",
            "counter",
            "Leases this instance found taken over by another at renewal.",
            &plain(self.lease_losses.load(Ordering::Relaxed).to_string()),
        );
        metric(
            "teachbot_episodes_running",
            "gauge",
            "Sessions with an episode running.",
            &plain(self.episodes_running.load(Ordering::Relaxed).to_string()),
        );
        metric(
            "teachbot_steps_total",
            "counter",
            "Simulated control steps taken, all sessions (rate() gives steps per second).",
            &plain(self.steps.load(Ordering::Relaxed).to_string()),
        );
        metric(
            "teachbot_states_created_total",
            "counter",
            "States created by the learners, all sessions (each keeps a prototype scan in memory).",
            &plain(self.states_created.load(Ordering::Relaxed).to_string()),
        );
        metric(
            "teachbot_episodes_ended_total",
            "counter",
            "Episodes ended, any way.",
            &plain(self.episodes_ended.load(Ordering::Relaxed).to_string()),
        );
        let utterances: Vec<(String, String)> = UtteranceSource::ALL
            .iter()
            .zip(&self.utterances)
            .map(|(source, count)| {
                (
                    format!("{{source=\"{}\"}}", source.name()),
                    count.load(Ordering::Relaxed).to_string(),
                )
            })
            .collect();
        metric(
            "teachbot_utterances_total",
            "counter",
            "Utterances applied to sessions, by where they came from.",
            &utterances,
        );
        metric(
            "teachbot_live_sockets",
            "gauge",
            "Open live WebSockets (/ws).",
            &plain(self.live_sockets.load(Ordering::Relaxed).to_string()),
        );
        metric(
            "teachbot_listen_streams",
            "gauge",
            "Open audio streams (/listen).",
            &plain(self.listen_streams.load(Ordering::Relaxed).to_string()),
        );
        metric(
            "teachbot_storage_available",
            "gauge",
            "1 while the database takes writes; 0 while a full disk or a read-only file holds them in memory.",
            &plain(u8::from(!gauges.storage_unavailable).to_string()),
        );
        metric(
            "teachbot_storage_errors_total",
            "counter",
            "Writes that failed for the storage (disk full, read-only, input/output error), every retry counted.",
            &plain(gauges.storage_errors.to_string()),
        );
        let count = self.recognition_count.load(Ordering::Relaxed);
        let mut histogram: Vec<(String, String)> = RECOGNITION_BUCKETS_S
            .iter()
            .zip(&self.recognition_buckets)
            .map(|(bound, bucket)| {
                (
                    format!("_bucket{{le=\"{bound}\"}}"),
                    bucket.load(Ordering::Relaxed).to_string(),
                )
            })
            .collect();
        histogram.push(("_bucket{le=\"+Inf\"}".into(), count.to_string()));
        histogram.push((
            "_sum".into(),
            format!(
                "{}",
                self.recognition_micros.load(Ordering::Relaxed) as f64 / 1e6
            ),
        ));
        histogram.push(("_count".into(), count.to_string()));
        metric(
            "teachbot_recognition_seconds",
            "histogram",
            "Time of one decoding call of the speech recognizer (0.1 s of audio, or an utterance's end).",
            &histogram,
        );
        out
    }
}

#[derive(Clone, Copy, Debug)]
enum OpenKind {
    LiveSocket,
    ListenStream,
}

/// Counts something open for as long as it lives.
#[derive(Debug)]
pub struct OpenGauge {
    metrics: Arc<Metrics>,
    kind: OpenKind,
}

impl OpenGauge {
    fn open(metrics: Arc<Metrics>, kind: OpenKind) -> OpenGauge {
        metrics.open_gauge(kind).fetch_add(1, Ordering::Relaxed);
        OpenGauge { metrics, kind }
    }
}

impl Drop for OpenGauge {
    fn drop(&mut self) {
        self.metrics
            .open_gauge(self.kind)
            .fetch_sub(1, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exposition_carries_every_count() {
        let metrics = Arc::new(Metrics::default());
        for _ in 0..3 {
            metrics.count_step();
        }
        metrics.count_episode_start();
        metrics.count_episode_start();
        metrics.count_state_created();
        metrics.count_episode_end();
        metrics.count_utterance(UtteranceSource::Speech);
        metrics.count_utterance(UtteranceSource::Speech);
        metrics.count_utterance(UtteranceSource::Rest);
        metrics.observe_recognition(Duration::from_millis(3));
        metrics.observe_recognition(Duration::from_millis(300));
        let socket = metrics.live_socket_opened();
        metrics.count_lease_renewals(7);
        metrics.count_lease_takeover();
        metrics.count_lease_loss();
        let text = metrics.render(Gauges {
            sessions: 4,
            sessions_loaded: 2,
            storage_unavailable: true,
            storage_errors: 5,
            sessions_owned: 2,
        });
        for line in [
            "teachbot_sessions_owned 2",
            "teachbot_lease_renewals_total 7",
            "teachbot_lease_takeovers_total 1",
            "teachbot_lease_losses_total 1",
            "teachbot_sessions 4",
            "teachbot_sessions_loaded 2",
            "teachbot_episodes_running 1",
            "teachbot_steps_total 3",
            "teachbot_episodes_ended_total 1",
            "teachbot_states_created_total 1",
            "teachbot_utterances_total{source=\"speech\"} 2",
            "teachbot_utterances_total{source=\"rest\"} 1",
            "teachbot_utterances_total{source=\"ws\"} 0",
            "teachbot_live_sockets 1",
            "teachbot_storage_available 0",
            "teachbot_storage_errors_total 5",
            "teachbot_recognition_seconds_bucket{le=\"0.001\"} 0",
            "teachbot_recognition_seconds_bucket{le=\"0.005\"} 1",
            "teachbot_recognition_seconds_bucket{le=\"0.25\"} 1",
            "teachbot_recognition_seconds_bucket{le=\"1\"} 2",
            "teachbot_recognition_seconds_bucket{le=\"+Inf\"} 2",
            "teachbot_recognition_seconds_sum 0.303",
            "teachbot_recognition_seconds_count 2",
            "# TYPE teachbot_steps_total counter",
        ] {
            assert!(
                text.lines().any(|l| l == line),
                "no line {line:?} in\n{text}"
            );
        }
        drop(socket);
        let text = metrics.render(Gauges::default());
        assert!(
            text.lines().any(|l| l == "teachbot_live_sockets 0"),
            "{text}"
        );
        assert!(
            text.lines().any(|l| l == "teachbot_storage_available 1"),
            "{text}"
        );
    }
}
