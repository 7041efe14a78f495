//! Every message of every recording padtrack writes is on one timeline
//! (issue 20: the demo recording's calibration message was stamped with
//! the wall clock beside 30 s of simulated frames, so the file, `info` and
//! Foxglove's timeline spanned 57 years). For each kind of recording
//! (`record` from the simulator, `track --record`, `replay`'s output, the
//! demo's; `noise` writes no recording) the span of its
//! messages, read with the mcap crate, is checked against the run's
//! duration, and the calibration message sits at the first message's time.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::{Command, Output};
use std::time::Instant;

/// Nanoseconds per second.
const NS_PER_S: f64 = 1e9;
/// Simulated frame rate of `record` and the demo, Hz.
const SIM_FPS: f64 = 25.0;

fn padtrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_padtrack"))
}

fn run(args: &[&str]) -> Output {
    let o = padtrack().args(args).output().expect("padtrack runs");
    assert!(
        o.status.success(),
        "padtrack {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn p(path: &Path) -> &str {
    path.to_str().expect("utf-8 path")
}

/// Log-time span of a recording's messages.
#[derive(Debug)]
struct Span {
    first_ns: u64,
    last_ns: u64,
    calibration_ns: Option<u64>,
}

impl Span {
    fn seconds(&self) -> f64 {
        (self.last_ns - self.first_ns) as f64 / NS_PER_S
    }
}

/// Reads every message; checks that the statistics agree with what is
/// there and that the calibration message is on the messages' timeline.
fn span(path: &Path) -> Span {
    let bytes = std::fs::read(path).unwrap();
    let mut first_ns = u64::MAX;
    let mut last_ns = 0;
    let mut calibration_ns = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        first_ns = first_ns.min(m.log_time);
        last_ns = last_ns.max(m.log_time);
        if m.channel.topic == padtrack_mcap::writer::CALIBRATION_TOPIC {
            calibration_ns = Some(m.log_time);
        }
    }
    let stats = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary")
        .stats
        .expect("statistics");
    assert_eq!(
        (stats.message_start_time, stats.message_end_time),
        (first_ns, last_ns),
        "{}",
        path.display()
    );
    let span = Span {
        first_ns,
        last_ns,
        calibration_ns,
    };
    assert_eq!(
        span.calibration_ns,
        Some(first_ns),
        "{}: the calibration message is not at the first message's time: {span:?}",
        path.display()
    );
    span
}

#[test]
fn record_replay_and_track_recordings_span_their_duration() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    // `record` from the simulator: simulated time from 0.
    let recorded = d.join("record.mcap");
    let duration_s = 1.0;
    run(&[
        "record",
        "--source",
        "sim:ideal",
        "--robots",
        "2",
        "--duration",
        &duration_s.to_string(),
        "--out",
        p(&recorded),
    ]);
    let s = span(&recorded);
    assert!(s.seconds() <= duration_s, "record: {s:?}");
    assert!(s.seconds() >= duration_s - 2.0 / SIM_FPS, "record: {s:?}");

    // replay's output keeps the input's log times.
    let replayed = d.join("replay.mcap");
    run(&["replay", p(&recorded), "--out", p(&replayed)]);
    let r = span(&replayed);
    assert_eq!((r.first_ns, r.last_ns), (s.first_ns, s.last_ns), "replay");

    // `track --record`: publish times, on the wall clock.
    let tracked = d.join("track.mcap");
    let track_s = 2.0;
    let started = Instant::now();
    run(&[
        "track",
        "--source",
        "sim:ideal",
        "--robots",
        "2",
        "--no-ws",
        "--sim-command-addr",
        "127.0.0.1:0",
        "--duration",
        &track_s.to_string(),
        "--record",
        p(&tracked),
    ]);
    let wall_s = started.elapsed().as_secs_f64();
    let t = span(&tracked);
    assert!(t.seconds() <= wall_s, "track: {t:?} in a {wall_s} s run");
    assert!(t.seconds() > 0.0, "track: {t:?}");
}

#[test]
fn the_demo_recording_spans_its_simulated_duration() {
    let dir = tempfile::tempdir().unwrap();
    let duration_s = 3.0;
    run(&[
        "demo",
        "--out",
        p(dir.path()),
        "--no-ws",
        "--duration",
        &duration_s.to_string(),
    ]);
    let s = span(&dir.path().join("demo.mcap"));
    // Simulated time from 0 (was 0 to the wall clock, 1.8e9 s).
    assert!(
        s.seconds() <= duration_s + 1.0 / SIM_FPS,
        "demo: {s:?} for a {duration_s} s run"
    );
    assert!(s.seconds() >= duration_s / 2.0, "demo: {s:?}");
    assert!(
        (s.last_ns as f64) / NS_PER_S <= duration_s + 1.0,
        "demo: {s:?}"
    );
}
