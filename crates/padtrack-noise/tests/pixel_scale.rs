//! The analysis JSON's `pixel_scale` member after PixelScale moved to
//! padtrack-geometry: the same names and values as before, and a scale
//! given in the options is the one applied.
#![allow(clippy::expect_used)] // test code: a failed expectation is a failed test

mod common;

use common::paper_white;
use padtrack_geometry::PixelScale;
use padtrack_noise::{NoiseOptions, analyse};
use serde_json::Value;

#[test]
fn json_pixel_scale_keeps_its_names_and_the_paper_values() {
    let a = analyse(&paper_white(4_000, 7), &NoiseOptions::default()).expect("analysis");
    let v: Value = serde_json::from_str(&a.to_json().expect("json")).expect("valid JSON");
    let scale = v["pixel_scale"].as_object().expect("pixel_scale object");
    let mut keys: Vec<&str> = scale.keys().map(String::as_str).collect();
    keys.sort_unstable();
    assert_eq!(keys, ["x_mm_per_px", "y_mm_per_px"]);
    assert_eq!(scale["x_mm_per_px"].as_f64(), Some(3.229));
    assert_eq!(scale["y_mm_per_px"].as_f64(), Some(3.177));
}

#[test]
fn a_given_scale_is_applied_to_each_axis() {
    let options = NoiseOptions {
        pixel_scale: PixelScale {
            mm_per_px_x: 2.0,
            mm_per_px_y: 5.0,
        },
        ..NoiseOptions::default()
    };
    let a = analyse(&paper_white(4_000, 8), &options).expect("analysis");
    let x_mm = a.axes.x.mm.as_ref().expect("x in mm");
    let y_mm = a.axes.y.mm.as_ref().expect("y in mm");
    assert!((x_mm.std - 2.0 * a.axes.x.std).abs() <= 1e-12 * x_mm.std);
    assert!((y_mm.std - 5.0 * a.axes.y.std).abs() <= 1e-12 * y_mm.std);
    let v: Value = serde_json::from_str(&a.to_json().expect("json")).expect("valid JSON");
    assert_eq!(v["pixel_scale"]["y_mm_per_px"].as_f64(), Some(5.0));
}
