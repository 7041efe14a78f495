//! Speed of padtrack's vision pipeline against the plain OpenCV pipeline,
//! in one run, one core (OpenCV single-threaded), 768×576 BGR8 frames of
//! padtrack-sim's realistic profile with 4 robots at random poses.
//!
//! `cargo bench -p padtrack-vision --bench detect` (pin it to a core with
//! `taskset -c 1` on a busy machine). After criterion's figures the bench
//! prints a paired same-run ratio: rounds alternate OpenCV and padtrack on
//! the same frames and the ratio of each round's times is summarised, so
//! load from other processes hits both sides alike.

// A measuring harness: a failed setup step should stop it loudly.
#![allow(clippy::expect_used)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use common::{OpenCvBaseline, realistic_camera, sim_frames};
use criterion::{Criterion, Throughput};
use padtrack_geometry::PadGeometry;
use padtrack_vision::{Detector, DetectorConfig, Tracker, TrackerConfig};

/// Distinct frames cycled through by every bench.
const FRAMES: usize = 16;
const ROBOTS: usize = 4;
/// Rounds of the paired ratio measurement.
const RATIO_ROUNDS: usize = 41;
/// Frame period handed to the tracker, ns (500 Hz).
const FRAME_NS: u64 = 2_000_000;

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let (config, camera) = realistic_camera();
    let pad = PadGeometry::default();
    let detector = Detector::new(camera, pad, DetectorConfig::default()).expect("detector");
    let frames = sim_frames(&config, FRAMES, ROBOTS, 0, 2024);
    for f in &frames {
        let found = detector.detect(&f.image).expect("detect").robots.len();
        assert_eq!(found, ROBOTS, "bench frames must show every robot");
    }
    let mut baseline = OpenCvBaseline::new(camera, pad);

    let mut c = Criterion::default()
        .configure_from_args()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    {
        let mut group = c.benchmark_group("detect_768x576_4_robots");
        group.throughput(Throughput::Elements(1));
        let mut i = 0;
        group.bench_function("padtrack_full_frame", |b| {
            b.iter(|| {
                i = (i + 1) % FRAMES;
                black_box(
                    detector
                        .detect(black_box(&frames[i].image))
                        .expect("detect"),
                )
            })
        });
        // Tracking mode: the robots stand still (as in the noise
        // experiment), every track is fresh, so only the regions of interest
        // around the predictions are searched.
        let roi_config = TrackerConfig {
            full_frame_every: u32::MAX,
            ..TrackerConfig::default()
        };
        let mut tracker = Tracker::new(roi_config, &[]).expect("tracker");
        let mut t = 0u64;
        tracker
            .process(&detector, &frames[0].image, t)
            .expect("warm up");
        group.bench_function("padtrack_roi_tracking", |b| {
            b.iter(|| {
                t += FRAME_NS;
                let step = tracker
                    .process(&detector, black_box(&frames[0].image), t)
                    .expect("track");
                debug_assert!(!step.full_frame);
                black_box(step)
            })
        });
        // The chroma evidence `track` reads every 250 frames (vision.md 3d).
        group.bench_function("chroma_evidence", |b| {
            b.iter(|| {
                black_box(padtrack_vision::chroma_evidence(black_box(
                    &frames[0].image,
                )))
            })
        });
        let mut j = 0;
        group.bench_function("opencv_hsv_inrange_ccl", |b| {
            b.iter(|| {
                j = (j + 1) % FRAMES;
                black_box(
                    baseline
                        .detect(black_box(&frames[j].image))
                        .expect("opencv"),
                )
            })
        });
        group.finish();
    }
    c.final_summary();

    // Paired same-run ratio.
    let mut ratios = Vec::with_capacity(RATIO_ROUNDS);
    let mut ours = Vec::with_capacity(RATIO_ROUNDS);
    let mut theirs = Vec::with_capacity(RATIO_ROUNDS);
    for _ in 0..RATIO_ROUNDS {
        let start = Instant::now();
        for f in &frames {
            black_box(baseline.detect(black_box(&f.image)).expect("opencv"));
        }
        let cv = start.elapsed().as_secs_f64() / FRAMES as f64;
        let start = Instant::now();
        for _ in 0..10 {
            for f in &frames {
                black_box(detector.detect(black_box(&f.image)).expect("detect"));
            }
        }
        let pt = start.elapsed().as_secs_f64() / (10 * FRAMES) as f64;
        ratios.push(cv / pt);
        ours.push(pt * 1e3);
        theirs.push(cv * 1e3);
    }
    for v in [&mut ratios, &mut ours, &mut theirs] {
        v.sort_by(f64::total_cmp);
    }
    println!(
        "paired ratio over {RATIO_ROUNDS} rounds: OpenCV / padtrack full frame = {:.1} (median; quartiles {:.1}–{:.1}); \
         padtrack {:.4} ms (quartiles {:.4}–{:.4}), OpenCV {:.3} ms (quartiles {:.3}–{:.3})",
        percentile(&ratios, 0.5),
        percentile(&ratios, 0.25),
        percentile(&ratios, 0.75),
        percentile(&ours, 0.5),
        percentile(&ours, 0.25),
        percentile(&ours, 0.75),
        percentile(&theirs, 0.5),
        percentile(&theirs, 0.25),
        percentile(&theirs, 0.75),
    );
}
