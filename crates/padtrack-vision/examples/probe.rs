//! Accuracy probe: the accuracy harness with sim effects switched by
//! environment variables (PROBE_VIGNETTING, PROBE_NOISE, PROBE_BLUR,
//! PROBE_FRAMES, PROBE_CLUTTER, PROBE_BRIGHTNESS), to see which effect
//! costs what. `cargo run -p padtrack-vision --example probe`.

// A measuring harness: a failed setup step should stop it loudly.
#![allow(clippy::expect_used)]

#[path = "../tests/common/mod.rs"]
mod common;

use common::{Accuracy, OpenCvBaseline, found, realistic_camera, sim_frames};
use padtrack_geometry::PadGeometry;
use padtrack_vision::{Detector, DetectorConfig};

fn env(name: &str) -> Option<f64> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

fn main() {
    let (mut config, camera) = realistic_camera();
    if let Some(v) = env("PROBE_VIGNETTING") {
        config.vignetting = v;
    }
    if let Some(v) = env("PROBE_NOISE") {
        config.noise_sigma = v;
    }
    if let Some(v) = env("PROBE_BLUR") {
        config.blur_sigma_px = v;
    }
    if let Some(v) = env("PROBE_BRIGHTNESS") {
        config.brightness = v;
    }
    let frames = env("PROBE_FRAMES").unwrap_or(100.0) as usize;
    let clutter = env("PROBE_CLUTTER").unwrap_or(0.0) as usize;
    let pad = PadGeometry::default();
    let detector = Detector::new(camera, pad, DetectorConfig::default()).expect("detector");
    let mut baseline = OpenCvBaseline::new(camera, pad);
    let mut ours = Accuracy::default();
    let mut reference = Accuracy::default();
    for frame in sim_frames(&config, frames, 4, clutter, 11) {
        let d = detector.detect(&frame.image).expect("detect");
        ours.add(&frame.robots, &found(&d.robots), &pad);
        reference.add(
            &frame.robots,
            &baseline.detect(&frame.image).expect("opencv"),
            &pad,
        );
    }
    println!("padtrack {}", ours.summary());
    println!("opencv   {}", reference.summary());
}
