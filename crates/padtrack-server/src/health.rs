//! Pipeline health: counters and per-stage latency percentiles, logged
//! periodically and published on `/padtrack/health`.

use std::collections::VecDeque;
use std::time::Duration;

use serde::Serialize;

/// Latency samples kept per stage (a sliding window).
pub const LATENCY_WINDOW: usize = 4096;

/// A sliding window of latency samples with percentiles.
#[derive(Debug, Clone, Default)]
pub struct LatencyWindow {
    samples_us: VecDeque<f64>,
    total: u64,
}

/// Percentiles of a latency window, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct LatencySummary {
    /// Samples in the window.
    pub count: u64,
    /// Median, ms.
    pub p50_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// Largest, ms.
    pub max_ms: f64,
}

impl LatencyWindow {
    /// Adds one sample, dropping the oldest when the window is full.
    pub fn record(&mut self, latency: Duration) {
        if self.samples_us.len() == LATENCY_WINDOW {
            self.samples_us.pop_front();
        }
        self.samples_us.push_back(latency.as_secs_f64() * 1e6);
        self.total += 1;
    }

    /// Nearest-rank percentiles over the window.
    pub fn summary(&self) -> LatencySummary {
        if self.samples_us.is_empty() {
            return LatencySummary::default();
        }
        let mut sorted: Vec<f64> = self.samples_us.iter().copied().collect();
        sorted.sort_by(f64::total_cmp);
        let rank = |p: f64| {
            let i = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
            sorted[i] * 1e-3
        };
        LatencySummary {
            count: self.total,
            p50_ms: rank(0.50),
            p99_ms: rank(0.99),
            max_ms: sorted[sorted.len() - 1] * 1e-3,
        }
    }

    /// Every sample in the window, milliseconds (for histograms).
    pub fn samples_ms(&self) -> Vec<f64> {
        self.samples_us.iter().map(|us| us * 1e-3).collect()
    }
}

/// What one sink did with the frames handed to it. At the end of a run
/// (every queue drained) the counts add up:
///
/// `handed = consumed + queue_dropped + failed + after_stop`, and the
/// frames the sink kept (the recorder: frames in its files) are
/// `consumed - lost`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct SinkHealth {
    /// The sink (`foxglove`, `record`).
    pub name: String,
    /// Frames tracking handed to the sink (every processed frame).
    pub handed: u64,
    /// Frames the sink took and handled.
    pub consumed: u64,
    /// Frames evicted from the sink's queue because it fell behind.
    pub queue_dropped: u64,
    /// Frames the sink took but failed on (a write error).
    pub failed: u64,
    /// Frames that reached the sink after it had stopped.
    pub after_stop: u64,
    /// Frames handled, then lost to a later failure (the recorder: the
    /// frames of the chunk a full disk cut off).
    pub lost: u64,
    /// Why the sink stopped, when it did (tracking goes on without it).
    pub stopped: Option<String>,
}

impl SinkHealth {
    /// Frames the sink kept: handled and not lost since.
    pub fn kept(&self) -> u64 {
        self.consumed.saturating_sub(self.lost)
    }

    /// Frames handed to the sink that it did not keep, for any reason.
    pub fn not_kept(&self) -> u64 {
        self.queue_dropped
            .saturating_add(self.failed)
            .saturating_add(self.after_stop)
            .saturating_add(self.lost)
    }
}

impl std::fmt::Display for SinkHealth {
    /// `record: 213 handed, 144 kept, 69 dropped (queue full)`, with the
    /// other reasons only when they are not zero.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} handed, {} kept, {} dropped (queue full)",
            self.name,
            self.handed,
            self.kept(),
            self.queue_dropped
        )?;
        for (count, reason) in [
            (self.failed, "failed"),
            (self.after_stop, "after it stopped"),
            (self.lost, "lost with an unfinished chunk"),
        ] {
            if count > 0 {
                write!(f, ", {count} {reason}")?;
            }
        }
        // Why is in `stopped` (health JSON) and in the error logged when
        // it stopped.
        if self.stopped.is_some() {
            write!(f, "; STOPPED")?;
        }
        Ok(())
    }
}

/// A snapshot of the pipeline's health.
///
/// Frames are accounted for at every stage: once the pipeline has stopped,
/// `frames_in = frames_processed + frames_dropped + frames_failed`, and
/// every sink accounts for each processed frame ([`SinkHealth`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct HealthSnapshot {
    /// The source's URI or description.
    pub source: String,
    /// Whether the last read from the source succeeded.
    pub source_ok: bool,
    /// Frames the source delivered.
    pub frames_in: u64,
    /// Frames tracked and published.
    pub frames_processed: u64,
    /// Frames dropped because tracking fell behind.
    pub frames_dropped: u64,
    /// Frames that could not be processed (wrong size, detector error).
    pub frames_failed: u64,
    /// Reads from the source that failed.
    pub source_errors: u64,
    /// Times the source was reopened after failing.
    pub reconnects: u64,
    /// Robots in the last tracked frame.
    pub robots_tracked: usize,
    /// Pose datagrams sent.
    pub datagrams_sent: u64,
    /// Pose datagrams that could not be sent (or encoded).
    pub send_errors: u64,
    /// Items each sink (Foxglove, recording) dropped because it was slow
    /// (the `queue_dropped` of [`HealthSnapshot::sinks`]).
    pub sink_dropped: Vec<(String, u64)>,
    /// Every sink's accounting of the frames handed to it.
    pub sinks: Vec<SinkHealth>,
    /// Frame handed to the pipeline → tracking starts.
    pub queue_latency: LatencySummary,
    /// Detection and tracking.
    pub track_latency: LatencySummary,
    /// Frame handed to the pipeline → last datagram sent.
    pub total_latency: LatencySummary,
    /// `sim:` sources: command frames the robots obeyed and ignored
    /// (forged, stale, malformed; docs/protocol.md).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot_link: Option<padtrack_protocol::link::LinkCounters>,
    /// The latest problem (a source error, a frame that failed, a datagram
    /// not sent), so a count in this snapshot comes with its reason.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_problem: Option<String>,
    /// The colour model the tracker learnt from the pads (white-balance
    /// gains, searches, what it last saw of each colour; docs/vision.md).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub colour_model: Option<padtrack_vision::ColourState>,
}

impl HealthSnapshot {
    /// Frames taken from the source that are neither processed, dropped
    /// nor failed: the ones still in flight (0 once the pipeline stopped).
    pub fn frames_in_flight(&self) -> u64 {
        self.frames_in.saturating_sub(
            self.frames_processed
                .saturating_add(self.frames_dropped)
                .saturating_add(self.frames_failed),
        )
    }

    /// Sinks that stopped, with why.
    pub fn stopped_sinks(&self) -> impl Iterator<Item = (&str, &str)> {
        self.sinks
            .iter()
            .filter_map(|s| s.stopped.as_deref().map(|why| (s.name.as_str(), why)))
    }

    /// One line of every count, for logs and exit lines:
    /// `214 frames in, 213 processed, 1 dropped (tracking behind), 0 failed;
    /// 213 datagrams sent, 0 send errors; record: …`.
    pub fn counts_line(&self) -> String {
        let mut line = format!(
            "{} frames in, {} processed, {} dropped (tracking behind), {} failed; \
             {} datagrams sent, {} send errors",
            self.frames_in,
            self.frames_processed,
            self.frames_dropped,
            self.frames_failed,
            self.datagrams_sent,
            self.send_errors
        );
        for sink in &self.sinks {
            line.push_str("; ");
            line.push_str(&sink.to_string());
        }
        let troubled = self.frames_failed > 0 || self.source_errors > 0 || self.send_errors > 0;
        if let Some(problem) = self.last_problem.as_deref().filter(|_| troubled) {
            line.push_str("; last problem: ");
            line.push_str(problem);
        }
        line
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let mut w = LatencyWindow::default();
        for us in 1..=100 {
            w.record(Duration::from_micros(us));
        }
        let s = w.summary();
        assert_eq!(s.count, 100);
        assert!((s.p50_ms - 0.050).abs() < 1e-9);
        assert!((s.p99_ms - 0.099).abs() < 1e-9);
        assert!((s.max_ms - 0.100).abs() < 1e-9);
        assert_eq!(
            LatencyWindow::default().summary(),
            LatencySummary::default()
        );
    }
}
