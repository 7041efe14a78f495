//! Profiling driver for the vision hot path: the bench's frames (realistic
//! profile, 4 robots), then `PROFILE_ITERS` full-frame detections
//! (`PROFILE_MODE=full`) or tracking steps (`PROFILE_MODE=roi`). Meant for
//! `valgrind --tool=callgrind --toggle-collect='*profile_target*'` (the
//! frame rendering is not counted) or `perf record`.
//! `cargo build --release -p padtrack-vision --example profile`.

// A measuring harness: a failed setup step should stop it loudly.
#![allow(clippy::expect_used)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use common::{realistic_camera, sim_frames};
use padtrack_geometry::PadGeometry;
use padtrack_vision::{Detector, DetectorConfig, Tracker, TrackerConfig};

/// Distinct frames, as in the bench.
const FRAMES: usize = 16;
/// Frame period handed to the tracker, ns (500 Hz).
const FRAME_NS: u64 = 2_000_000;

#[inline(never)]
fn profile_target_full(detector: &Detector, frames: &[common::SimFrame], iters: usize) -> usize {
    let mut found = 0;
    for k in 0..iters {
        let f = &frames[k % frames.len()];
        found += black_box(detector.detect(black_box(&f.image)).expect("detect"))
            .robots
            .len();
    }
    found
}

#[inline(never)]
fn profile_target_roi(
    detector: &Detector,
    tracker: &mut Tracker,
    frames: &[common::SimFrame],
    iters: usize,
) -> usize {
    let mut found = 0;
    for k in 0..iters {
        let t = (k as u64 + 1) * FRAME_NS;
        let step = tracker
            .process(detector, black_box(&frames[0].image), t)
            .expect("track");
        found += usize::from(!step.full_frame) * step.robots.len();
    }
    found
}

fn main() {
    let iters: usize = std::env::var("PROFILE_ITERS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100);
    let mode = std::env::var("PROFILE_MODE").unwrap_or_else(|_| "full".into());
    let (config, camera) = realistic_camera();
    let pad = PadGeometry::default();
    let detector = Detector::new(camera, pad, DetectorConfig::default()).expect("detector");
    let frames = sim_frames(&config, FRAMES, 4, 0, 2024);
    let found = if mode == "roi" {
        let roi = TrackerConfig {
            full_frame_every: u32::MAX,
            ..TrackerConfig::default()
        };
        let mut tracker = Tracker::new(roi, &[]).expect("tracker");
        tracker
            .process(&detector, &frames[0].image, 0)
            .expect("warm up");
        profile_target_roi(&detector, &mut tracker, &frames, iters)
    } else {
        profile_target_full(&detector, &frames, iters)
    };
    println!("{mode}: {iters} iterations, {found} robots found");
}
