//! `padtrack pose`: the conventions of docs/frames.md, checked on the built
//! binary with numbers worked out by hand.

// Test helpers outside #[test] functions panic on purpose: a panic is a
// test failure (clippy.toml allows unwrap only inside #[test] itself).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;

use common::{run_padtrack, stdout_json, workspace_root};
use padtrack_geometry::CameraInfo;
use padtrack_types::PixelPoint;

/// Agreement with hand-computed values (mm, rad, px): the binary prints f64
/// with round-trip precision, so only floating-point rounding remains.
const TOLERANCE: f64 = 1e-9;

fn pose(yellow: &str, blue: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["pose", "--yellow", yellow, "--blue", blue];
    args.extend_from_slice(extra);
    let out = run_padtrack(&args);
    assert!(
        out.status.success(),
        "pose {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout_json(&out)
}

fn field(json: &serde_json::Value, key: &str) -> f64 {
    json[key]
        .as_f64()
        .unwrap_or_else(|| panic!("no number `{key}` in {json}"))
}

fn assert_near(json: &serde_json::Value, key: &str, want: f64) {
    let got = field(json, key);
    assert!(
        (got - want).abs() < TOLERANCE,
        "{key}: got {got}, want {want} ({json})"
    );
}

#[test]
fn prints_exactly_the_contract_fields() {
    let json = pose("110,575", "100,575", &[]);
    let mut keys: Vec<&str> = json
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    keys.sort_unstable();
    assert_eq!(keys, ["theta_rad", "u_px", "v_px", "x_mm", "y_mm"]);
}

#[test]
fn default_mapping_is_the_papers() {
    // Midpoint (105, 575): the bottom row, so y = 0; x = 3.229 · 105.
    let json = pose("110,575", "100,575", &[]);
    assert_near(&json, "x_mm", 3.229 * 105.0);
    assert_near(&json, "y_mm", 0.0);
    assert_near(&json, "u_px", 105.0);
    assert_near(&json, "v_px", 575.0);
    // The top-left pixel centre is 575 rows up the bed.
    let json = pose("1,0", "-1,0", &[]);
    assert_near(&json, "x_mm", 0.0);
    assert_near(&json, "y_mm", 3.177 * 575.0);
    // An interior point: x = 3.229 · 400.25, y = 3.177 · (575 − 100.5).
    let json = pose("400.25,95.5", "400.25,105.5", &[]);
    assert_near(&json, "x_mm", 3.229 * 400.25);
    assert_near(&json, "y_mm", 3.177 * (575.0 - 100.5));
}

#[test]
fn default_calibration_file_equals_no_flag() {
    let default = workspace_root().join("calibration/default.toml");
    let with = pose(
        "600.5,30.25",
        "590,44",
        &["--calibration", default.to_str().unwrap()],
    );
    let without = pose("600.5,30.25", "590,44", &[]);
    assert_eq!(with, without);
}

#[test]
fn heading_points_from_blue_to_yellow_counter_clockwise() {
    // Yellow right of blue: +x, θ = 0.
    assert_near(&pose("110,300", "100,300", &[]), "theta_rad", 0.0);
    // Yellow above blue in the image (smaller v) is +y on the bed: θ = π/2.
    assert_near(&pose("100,290", "100,300", &[]), "theta_rad", FRAC_PI_2);
    // Yellow below blue: θ = −π/2.
    assert_near(&pose("100,310", "100,300", &[]), "theta_rad", -FRAC_PI_2);
    // Yellow left of blue: θ = +π exactly (the interval is (−π, π]).
    assert_eq!(field(&pose("90,300", "100,300", &[]), "theta_rad"), PI);
    // Swapping the colours turns the heading by π.
    assert_near(&pose("100,300", "110,300", &[]), "theta_rad", PI);
}

#[test]
fn heading_uses_bed_millimetres_so_unequal_scales_count() {
    // 10 px right and 10 px up: 32.29 mm along x, 31.77 mm along y, so θ is
    // a little below π/4.
    let json = pose("110,290", "100,300", &[]);
    assert_near(&json, "theta_rad", (3.177f64 * 10.0).atan2(3.229 * 10.0));
    assert!(field(&json, "theta_rad") < PI / 4.0);
    // Up-left, third quadrant, fourth quadrant.
    assert_near(
        &pose("97,296", "100,300", &[]),
        "theta_rad",
        (3.177f64 * 4.0).atan2(-3.229 * 3.0),
    );
    assert_near(
        &pose("97,304", "100,300", &[]),
        "theta_rad",
        (-3.177f64 * 4.0).atan2(-3.229 * 3.0),
    );
    assert_near(
        &pose("103,304", "100,300", &[]),
        "theta_rad",
        (-3.177f64 * 4.0).atan2(3.229 * 3.0),
    );
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_owned()
}

#[test]
fn calibration_moves_the_origin_and_changes_the_scales() {
    let dir = tempfile::tempdir().unwrap();
    let cal = write(
        dir.path(),
        "moved.toml",
        "[bed]\nmm_per_px = [2.0, 4.0]\norigin_px = [100.0, 400.0]\n",
    );
    // Midpoint (110, 390): x = 2 · 10, y = 4 · (400 − 390).
    let json = pose("112,390", "108,390", &["--calibration", &cal]);
    assert_near(&json, "x_mm", 20.0);
    assert_near(&json, "y_mm", 40.0);
    assert_near(&json, "theta_rad", 0.0);
    // A diagonal offset: (+3 px, −3 px) is (6 mm, 12 mm).
    let json = pose("113,387", "110,390", &["--calibration", &cal]);
    assert_near(&json, "theta_rad", 12f64.atan2(6.0));
    // Only the scales given: origin stays at the bottom-left pixel centre.
    let cal = write(dir.path(), "scales.toml", "[bed]\nmm_per_px = [3.0, 3.0]\n");
    let json = pose("11,575", "9,575", &["--calibration", &cal]);
    assert_near(&json, "x_mm", 30.0);
    assert_near(&json, "y_mm", 0.0);
}

#[test]
fn surveyed_floor_points_give_a_homography() {
    // A known projective map: x = (2u + 10) / w, y = (3(575 − v)) / w with
    // w = 1 + 1e-4 u; surveyed at five points, checked at a sixth.
    let map = |u: f64, v: f64| {
        let w = 1.0 + 1e-4 * u;
        ((2.0 * u + 10.0) / w, 3.0 * (575.0 - v) / w)
    };
    let mut text = String::new();
    for (u, v) in [
        (10.0, 10.0),
        (750.0, 20.0),
        (740.0, 560.0),
        (20.0, 570.0),
        (400.0, 300.0),
    ] {
        let (x, y) = map(u, v);
        text.push_str(&format!(
            "[[bed.survey]]\npx = [{u:?}, {v:?}]\nmm = [{x:?}, {y:?}]\n"
        ));
    }
    let dir = tempfile::tempdir().unwrap();
    let cal = write(dir.path(), "survey.toml", &text);
    let json = pose("252,151", "248,149", &["--calibration", &cal]);
    let (x, y) = map(250.0, 150.0);
    let (xy, yy) = map(252.0, 151.0);
    let (xb, yb) = map(248.0, 149.0);
    // The pose is the midpoint of the two mapped centres (a projective map
    // does not keep midpoints, so it is not map(250, 150)).
    let tolerance = 1e-6;
    assert!(
        (field(&json, "x_mm") - 0.5 * (xy + xb)).abs() < tolerance,
        "{json}"
    );
    assert!(
        (field(&json, "y_mm") - 0.5 * (yy + yb)).abs() < tolerance,
        "{json}"
    );
    assert!((field(&json, "x_mm") - x).abs() < 0.01);
    assert!((field(&json, "y_mm") - y).abs() < 0.01);
    assert!((field(&json, "theta_rad") - (yy - yb).atan2(xy - xb)).abs() < tolerance);
}

#[test]
fn camera_info_undistorts_before_the_bed_mapping() {
    let info_path = workspace_root().join("calibration/example-camera_info.yaml");
    let info_text = std::fs::read_to_string(&info_path).unwrap();
    let lens = CameraInfo::from_yaml(&info_text, "example").unwrap().lens;
    let info = info_path.to_str().unwrap();
    // Near the top-right margin, where the barrel lens moves points most.
    let (yellow, blue) = (PixelPoint::new(712.0, 40.0), PixelPoint::new(700.0, 52.0));
    let plain = pose("712,40", "700,52", &[]);
    let lensed = pose("712,40", "700,52", &["--camera-info", info]);
    // Expected: undistort each centre, then the paper's scale mapping.
    let to_bed = |p: PixelPoint| {
        let ideal = lens.undistort(p).unwrap();
        (3.229 * ideal.u, 3.177 * (575.0 - ideal.v))
    };
    let (yx, yy) = to_bed(yellow);
    let (bx, by) = to_bed(blue);
    let tolerance = 1e-6;
    assert!(
        (field(&lensed, "x_mm") - 0.5 * (yx + bx)).abs() < tolerance,
        "{lensed}"
    );
    assert!(
        (field(&lensed, "y_mm") - 0.5 * (yy + by)).abs() < tolerance,
        "{lensed}"
    );
    assert!((field(&lensed, "theta_rad") - (yy - by).atan2(yx - bx)).abs() < tolerance);
    // Barrel distortion pulled the raw point inward: the ideal one is farther
    // out, by many millimetres.
    assert!(
        field(&lensed, "x_mm") - field(&plain, "x_mm") > 50.0,
        "{plain} vs {lensed}"
    );
    assert!(
        field(&lensed, "y_mm") - field(&plain, "y_mm") > 50.0,
        "{plain} vs {lensed}"
    );
    // u_px, v_px stay the raw midpoint.
    assert_near(&lensed, "u_px", 706.0);
    assert_near(&lensed, "v_px", 46.0);
}

#[test]
fn calibration_names_its_camera_info_and_the_flag_overrides_it() {
    let example = workspace_root().join("calibration/example.toml");
    let example = example.to_str().unwrap();
    let info = workspace_root().join("calibration/example-camera_info.yaml");
    let from_file = pose("712,40", "700,52", &["--calibration", example]);
    let with_flag = pose(
        "712,40",
        "700,52",
        &["--camera-info", info.to_str().unwrap()],
    );
    assert_eq!(
        from_file, with_flag,
        "example.toml = default bed + example lens"
    );

    // An ideal camera_info given on the command line replaces the file's lens.
    let dir = tempfile::tempdir().unwrap();
    let ideal = write(
        dir.path(),
        "ideal.yaml",
        "image_width: 768\nimage_height: 576\n\
         camera_matrix: {rows: 3, cols: 3, data: [640, 0, 386.5, 0, 636, 290.25, 0, 0, 1]}\n\
         distortion_model: plumb_bob\n\
         distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n",
    );
    let overridden = pose(
        "712,40",
        "700,52",
        &["--calibration", example, "--camera-info", &ideal],
    );
    assert_eq!(overridden, pose("712,40", "700,52", &[]));
}
