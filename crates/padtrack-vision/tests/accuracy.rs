//! The accuracy regression of issue 4 on padtrack-sim's realistic profile:
//! 4 robots at random poses over the whole bed (distorted margins included),
//! 300 frames, then again with 3 clutter objects per frame. The OpenCV
//! reference pipeline runs on the same frames and its figures are printed
//! (`cargo test -p padtrack-vision --test accuracy -- --nocapture`).

// The helper `run` is test code too.
#![allow(clippy::unwrap_used)]

mod common;

use common::{Accuracy, OpenCvBaseline, found, realistic_camera, sim_frames};
use padtrack_geometry::PadGeometry;
use padtrack_vision::{Detector, DetectorConfig};

/// Frames per run.
const FRAMES: usize = 300;
/// Robots per frame.
const ROBOTS: usize = 4;
/// Thresholds of the issue.
const MAX_POSITION_RMS_MM: f64 = 0.05;
const MAX_POSITION_ERROR_MM: f64 = 0.25;
const MAX_HEADING_RMS_RAD: f64 = 0.0015;

fn run(clutter: usize, seed: u64) {
    let (config, camera) = realistic_camera();
    let pad = PadGeometry::default();
    let detector = Detector::new(camera, pad, DetectorConfig::default()).unwrap();
    let mut baseline = OpenCvBaseline::new(camera, pad);
    let frames = sim_frames(&config, FRAMES, ROBOTS, clutter, seed);
    let mut ours = Accuracy::default();
    let mut reference = Accuracy::default();
    for frame in &frames {
        let detections = detector.detect(&frame.image).unwrap();
        ours.add(&frame.robots, &found(&detections.robots), &pad);
        reference.add(&frame.robots, &baseline.detect(&frame.image).unwrap(), &pad);
    }
    println!("clutter {clutter}: padtrack  {}", ours.summary());
    println!("clutter {clutter}: OpenCV    {}", reference.summary());
    assert_eq!(ours.missed, 0, "{}", ours.summary());
    assert_eq!(ours.false_robots, 0, "{}", ours.summary());
    assert_eq!(ours.cross_paired, 0, "{}", ours.summary());
    assert!(
        ours.position_rms_mm() <= MAX_POSITION_RMS_MM,
        "{}",
        ours.summary()
    );
    assert!(
        ours.position_max_mm <= MAX_POSITION_ERROR_MM,
        "{}",
        ours.summary()
    );
    assert!(
        ours.heading_rms_rad() <= MAX_HEADING_RMS_RAD,
        "{}",
        ours.summary()
    );
    // The reference pipeline is the one to beat, not a strawman: it must
    // find the robots too.
    assert!(
        reference.matched > reference.robots / 2,
        "{}",
        reference.summary()
    );
}

#[test]
fn realistic_profile_four_robots() {
    run(0, 11);
}

#[test]
fn realistic_profile_four_robots_with_clutter() {
    run(3, 12);
}
