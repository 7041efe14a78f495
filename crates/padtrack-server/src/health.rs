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
    pub count: u64,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

impl LatencyWindow {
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

/// A snapshot of the pipeline's health.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct HealthSnapshot {
    pub source: String,
    pub source_ok: bool,
    pub frames_in: u64,
    pub frames_processed: u64,
    /// Frames dropped because tracking fell behind.
    pub frames_dropped: u64,
    /// Frames that could not be processed (wrong size, detector error).
    pub frames_failed: u64,
    pub source_errors: u64,
    pub reconnects: u64,
    pub robots_tracked: usize,
    pub datagrams_sent: u64,
    pub send_errors: u64,
    /// Items each sink (Foxglove, recording) dropped because it was slow.
    pub sink_dropped: Vec<(String, u64)>,
    /// Frame handed to the pipeline → tracking starts.
    pub queue_latency: LatencySummary,
    /// Detection and tracking.
    pub track_latency: LatencySummary,
    /// Frame handed to the pipeline → last datagram sent.
    pub total_latency: LatencySummary,
    /// `sim:` sources: command frames the robots obeyed and ignored
    /// (forged, stale, malformed; docs/protocol.md).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot_link: Option<crate::link::LinkCounters>,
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
