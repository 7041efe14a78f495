//! Bad calibration and camera_info files given to the built binary: each is
//! an error that names the file and the key, exit code 1, never a panic.

// Test helpers outside #[test] functions panic on purpose: a panic is a
// test failure (clippy.toml allows unwrap only inside #[test] itself).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;

use common::{assert_clean_failure, run_padtrack};

const GOOD_CAMERA_INFO: &str = "image_width: 768\nimage_height: 576\ncamera_name: ceiling\n\
camera_matrix:\n  rows: 3\n  cols: 3\n  data: [640.0, 0.0, 386.5, 0.0, 636.0, 290.25, 0.0, 0.0, 1.0]\n\
distortion_model: plumb_bob\n\
distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.3, 0.095, 0.0006, -0.0004, -0.012]\n";

fn pose_with(flags: &[&str]) -> std::process::Output {
    let mut args = vec!["pose", "--yellow", "110,300", "--blue", "100,300"];
    args.extend_from_slice(flags);
    run_padtrack(&args)
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> String {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path.to_str().unwrap().to_owned()
}

/// A camera_info file with `from` replaced by `to` must fail naming the
/// file and every one of `expected`.
fn camera_info_case(from: &str, to: &str, expected: &[&str]) {
    assert!(
        GOOD_CAMERA_INFO.contains(from),
        "case does not apply: {from}"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "cam.yaml",
        GOOD_CAMERA_INFO.replacen(from, to, 1),
    );
    let out = pose_with(&["--camera-info", &path]);
    let mut all = vec![path.as_str()];
    all.extend_from_slice(expected);
    assert_clean_failure(&out, &all);
}

fn calibration_case(text: &str, expected: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "cal.toml", text);
    let out = pose_with(&["--calibration", &path]);
    let mut all = vec![path.as_str()];
    all.extend_from_slice(expected);
    assert_clean_failure(&out, &all);
}

#[test]
fn the_good_camera_info_is_accepted() {
    // The base of every camera_info case below really is valid.
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "cam.yaml", GOOD_CAMERA_INFO);
    let out = pose_with(&["--camera-info", &path]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn missing_files() {
    let out = pose_with(&["--calibration", "no/such/calibration.toml"]);
    assert_clean_failure(&out, &["no/such/calibration.toml", "cannot be read"]);
    let out = pose_with(&["--camera-info", "no/such/camera.yaml"]);
    assert_clean_failure(&out, &["no/such/camera.yaml", "cannot be read"]);
    // A calibration naming a camera_info that is not there: the resolved path.
    let dir = tempfile::tempdir().unwrap();
    let cal = write(
        dir.path(),
        "cal.toml",
        "[lens]\ncamera_info = \"gone.yaml\"\n",
    );
    let out = pose_with(&["--calibration", &cal]);
    assert_clean_failure(&out, &["gone.yaml", "cannot be read"]);
}

#[test]
fn unreadable_files() {
    let dir = tempfile::tempdir().unwrap();
    // A directory where a file should be.
    let folder = dir.path().to_str().unwrap();
    let out = pose_with(&["--calibration", folder]);
    assert_clean_failure(&out, &[folder, "cannot be read"]);
    // Bytes that are not text.
    let binary = write(dir.path(), "binary.yaml", [0xff, 0xfe, 0x00, 0x81, 0x9f]);
    let out = pose_with(&["--camera-info", &binary]);
    assert_clean_failure(&out, &[&binary, "cannot be read"]);
}

#[test]
fn not_toml_or_not_yaml() {
    calibration_case("[bed\nmm_per_px = 3", &["not valid TOML"]);
    calibration_case("just some words", &["not valid TOML"]);
    let dir = tempfile::tempdir().unwrap();
    let bad = write(dir.path(), "cam.yaml", "camera_matrix: [1, 2\n  data: }");
    assert_clean_failure(
        &pose_with(&["--camera-info", &bad]),
        &[&bad, "not valid YAML"],
    );
    // Valid YAML, but not a mapping of camera_info keys.
    let list = write(dir.path(), "list.yaml", "- 1\n- 2\n");
    assert_clean_failure(
        &pose_with(&["--camera-info", &list]),
        &[&list, "(top level)"],
    );
}

#[test]
fn wrong_matrix_sizes() {
    camera_info_case(
        "data: [640.0, 0.0, 386.5, 0.0, 636.0, 290.25, 0.0, 0.0, 1.0]",
        "data: [640.0, 0.0, 386.5, 0.0, 636.0, 290.25, 0.0, 0.0]",
        &["key `camera_matrix`", "expected 9 numbers"],
    );
    camera_info_case(
        "camera_matrix:\n  rows: 3",
        "camera_matrix:\n  rows: 2",
        &["key `camera_matrix`", "3x3"],
    );
    camera_info_case(
        "cols: 5\n  data: [-0.3, 0.095, 0.0006, -0.0004, -0.012]",
        "cols: 4\n  data: [-0.3, 0.095, 0.0006, -0.0004]",
        &["key `distortion_coefficients`", "plumb_bob needs 5"],
    );
    camera_info_case(
        "distortion_model: plumb_bob",
        "distortion_model: rational_polynomial",
        &[
            "key `distortion_coefficients`",
            "rational_polynomial needs 8",
        ],
    );
    camera_info_case(
        "cols: 5\n  data",
        "cols: 6\n  data",
        &["key `distortion_coefficients`", "rows x cols"],
    );
    camera_info_case(
        "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [640.0, 0.0, 386.5, 0.0, 636.0, 290.25, 0.0, 0.0, 1.0]\n",
        "",
        &["key `camera_matrix`", "missing"],
    );
    calibration_case("[bed]\nmm_per_px = [3.0]\n", &["key `bed.mm_per_px`"]);
    calibration_case(
        "[[bed.survey]]\npx = [1.0, 2.0, 3.0]\nmm = [0.0, 0.0]\n",
        &["key `bed.survey[0].px`"],
    );
}

#[test]
fn unknown_distortion_model() {
    camera_info_case(
        "distortion_model: plumb_bob",
        "distortion_model: equidistant",
        &["key `distortion_model`", "unknown model `equidistant`"],
    );
}

#[test]
fn non_finite_numbers() {
    camera_info_case("636.0", ".nan", &["key `camera_matrix`", "not finite"]);
    camera_info_case(
        "-0.3,",
        "-.inf,",
        &["key `distortion_coefficients`", "not finite"],
    );
    calibration_case(
        "[bed]\nmm_per_px = [3.229, nan]\n",
        &["key `bed.mm_per_px`", "non-finite"],
    );
    calibration_case(
        "[bed]\norigin_px = [inf, 575.0]\n",
        &["key `bed.origin_px`", "non-finite"],
    );
    calibration_case(
        "[[bed.survey]]\npx = [0.0, 0.0]\nmm = [0.0, 0.0]\n\
         [[bed.survey]]\npx = [700.0, 0.0]\nmm = [2000.0, 0.0]\n\
         [[bed.survey]]\npx = [700.0, 500.0]\nmm = [2000.0, nan]\n\
         [[bed.survey]]\npx = [0.0, 500.0]\nmm = [0.0, 1500.0]\n",
        &["key `bed.survey[2]`", "non-finite"],
    );
}

#[test]
fn singular_homography() {
    // Four surveyed points on one line: no unique floor homography.
    calibration_case(
        "[[bed.survey]]\npx = [0.0, 0.0]\nmm = [0.0, 0.0]\n\
         [[bed.survey]]\npx = [100.0, 100.0]\nmm = [300.0, 300.0]\n\
         [[bed.survey]]\npx = [200.0, 200.0]\nmm = [600.0, 600.0]\n\
         [[bed.survey]]\npx = [300.0, 300.0]\nmm = [900.0, 900.0]\n",
        &["key `bed.survey`", "degenerate"],
    );
    // The same pixel surveyed four times.
    calibration_case(
        "[[bed.survey]]\npx = [5.0, 5.0]\nmm = [0.0, 0.0]\n\
         [[bed.survey]]\npx = [5.0, 5.0]\nmm = [300.0, 0.0]\n\
         [[bed.survey]]\npx = [5.0, 5.0]\nmm = [300.0, 300.0]\n\
         [[bed.survey]]\npx = [5.0, 5.0]\nmm = [0.0, 300.0]\n",
        &["key `bed.survey`", "degenerate"],
    );
    // Too few points for a homography.
    calibration_case(
        "[[bed.survey]]\npx = [0.0, 0.0]\nmm = [0.0, 0.0]\n\
         [[bed.survey]]\npx = [700.0, 0.0]\nmm = [2000.0, 0.0]\n\
         [[bed.survey]]\npx = [700.0, 500.0]\nmm = [2000.0, 1500.0]\n",
        &["key `bed.survey`", "at least 4"],
    );
    // Both a scale mapping and a survey.
    calibration_case(
        "[bed]\nmm_per_px = [3.0, 3.0]\n[[bed.survey]]\npx = [0.0, 0.0]\nmm = [0.0, 0.0]\n",
        &["key `bed`", "not both"],
    );
}

#[test]
fn image_size_other_than_the_frames() {
    // A VGA camera_info against the default 768×576 frames.
    camera_info_case(
        "image_width: 768\nimage_height: 576",
        "image_width: 640\nimage_height: 480",
        &["key `image_width/image_height`", "640x480", "768x576"],
    );
    // A calibration for other frames, with the 768×576 camera_info it names.
    let dir = tempfile::tempdir().unwrap();
    let cam = write(dir.path(), "cam.yaml", GOOD_CAMERA_INFO);
    let cal = write(
        dir.path(),
        "cal.toml",
        "[image]\nwidth = 1024\nheight = 768\n[lens]\ncamera_info = \"cam.yaml\"\n",
    );
    let out = pose_with(&["--calibration", &cal]);
    assert_clean_failure(&out, &[&cam, "image_width/image_height", "1024x768"]);
    // Zero-sized image dimensions.
    camera_info_case("image_width: 768", "image_width: 0", &["key `image_width`"]);
    calibration_case("[image]\nwidth = 0\nheight = 576\n", &["key `image`"]);
}

#[test]
fn other_bad_values_name_the_key() {
    calibration_case(
        "[bed]\nscale = 3.0\n",
        &["key `bed.scale`", "unknown field"],
    );
    calibration_case(
        "[bed]\nmm_per_px = [3.0, -1.0]\n",
        &["key `bed.mm_per_px`", "positive"],
    );
    calibration_case(
        "[pad]\ncircle_diameter_mm = 0.0\n",
        &["key `pad.circle_diameter_mm`"],
    );
    calibration_case(
        "[[robots]]\nname = \"\"\n",
        &["key `robots[0].name`", "empty"],
    );
    camera_info_case(
        "data: [640.0, 0.0, 386.5, 0.0, 636.0, 290.25, 0.0, 0.0, 1.0]",
        "data: [-640.0, 0.0, 386.5, 0.0, 636.0, 290.25, 0.0, 0.0, 1.0]",
        &["key `camera_matrix`", "positive"],
    );
    camera_info_case(
        "data: [640.0, 0.0, 386.5, 0.0, 636.0, 290.25, 0.0, 0.0, 1.0]",
        "data: [640.0, 0.0, 386.5, 0.0, 636.0, 290.25, 0.1, 0.0, 1.0]",
        &["key `camera_matrix`", "not an intrinsic matrix"],
    );
    camera_info_case(
        "distortion_model: plumb_bob",
        "distortion_model: [plumb_bob]",
        &["key `distortion_model`", "expected a string"],
    );
    camera_info_case(
        "-0.3,",
        "\"abc\",",
        &["key `distortion_coefficients`", "data[0] is not a number"],
    );
}

#[test]
fn bad_pose_flags_and_coincident_centres() {
    for bad in ["1", "1,x", "nan,3", "1,inf", ""] {
        let out = run_padtrack(["pose", "--yellow", bad, "--blue", "100,300"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{bad}: accepted");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(stderr.contains("--yellow"), "{bad}: {stderr}");
    }
    let out = run_padtrack(["pose", "--yellow", "100,300", "--blue", "100,300"]);
    assert_clean_failure(&out, &["coincide"]);
}
