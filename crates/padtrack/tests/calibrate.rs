//! `padtrack calibrate` end to end: synthetic chessboard views rendered
//! through a known camera (`padtrack render-chessboards`) are recovered, and
//! unusable image folders fail cleanly without writing a file.

// Test helpers outside #[test] functions panic on purpose: a panic is a
// test failure (clippy.toml allows unwrap only inside #[test] itself).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;

use common::run_padtrack;
use opencv::core::{CV_8UC1, Mat, Scalar, Vector};
use opencv::imgcodecs;
use padtrack_geometry::{CameraInfo, Distortion, LensModel};
use padtrack_types::PixelPoint;

/// Relative tolerance on fx, fy, cx, cy (the 0.5 %).
const INTRINSICS_RELATIVE_TOLERANCE: f64 = 0.005;
/// Tolerance on ideal-pixel positions over the whole image, px.
const IDEAL_PIXEL_TOLERANCE_PX: f64 = 0.05;
/// Grid step of the ideal-pixel comparison, px.
const GRID_STEP_PX: usize = 8;
/// Views rendered for the recovery test (the issue asks for at least 10).
const RECOVERY_VIEWS: usize = 16;

fn truth() -> CameraInfo {
    CameraInfo {
        image_width: 768,
        image_height: 576,
        camera_name: Some("truth".into()),
        lens: LensModel::new(
            655.0,
            650.0,
            379.25,
            294.5,
            Distortion::PlumbBob([-0.28, 0.085, -0.0005, 0.0008, -0.01]),
        )
        .unwrap(),
    }
}

fn render(dir: &Path, info: &CameraInfo, views: usize) -> std::path::PathBuf {
    let truth_path = dir.join("truth.yaml");
    std::fs::write(&truth_path, info.to_yaml()).unwrap();
    let images = dir.join("views");
    let out = run_padtrack([
        "render-chessboards".as_ref(),
        "--out".as_ref(),
        images.as_os_str(),
        "--camera-info".as_ref(),
        truth_path.as_os_str(),
        "--board".as_ref(),
        "9x6".as_ref(),
        "--square-mm".as_ref(),
        "25".as_ref(),
        "--views".as_ref(),
        views.to_string().as_ref(),
        "--truth-corners".as_ref(),
        dir.join("truth-corners.json").as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "render failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    images
}

fn calibrate(images: &Path, out_yaml: &Path) -> std::process::Output {
    run_padtrack([
        "calibrate".as_ref(),
        "--images".as_ref(),
        images.as_os_str(),
        "--board".as_ref(),
        "9x6".as_ref(),
        "--square-mm".as_ref(),
        "25".as_ref(),
        "--out".as_ref(),
        out_yaml.as_os_str(),
    ])
}

fn assert_failed_cleanly(out: &std::process::Output, expect: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for e in expect {
        assert!(stderr.contains(e), "stderr lacks `{e}`: {stderr}");
    }
}

#[test]
fn recovers_a_known_camera_from_synthetic_views() {
    let dir = tempfile::tempdir().unwrap();
    let truth = truth();
    let images = render(dir.path(), &truth, RECOVERY_VIEWS);
    let out_yaml = dir.path().join("recovered.yaml");
    let out = calibrate(&images, &out_yaml);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("RMS reprojection error"), "{stdout}");
    // One error line per image.
    for i in 0..RECOVERY_VIEWS {
        let name = format!("view_{i:02}.png");
        let line = stdout
            .lines()
            .find(|l| l.contains(&name))
            .unwrap_or_else(|| panic!("no line for {name}: {stdout}"));
        assert!(line.trim_end().ends_with(" px"), "{line}");
    }

    // The renderer's record of where each corner truly is: every view, every
    // corner, all inside the image.
    let truth_corners: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("truth-corners.json")).unwrap(),
    )
    .unwrap();
    let views = truth_corners.as_object().unwrap();
    assert_eq!(views.len(), RECOVERY_VIEWS);
    for (name, corners) in views {
        let corners = corners.as_array().unwrap();
        assert_eq!(corners.len(), 9 * 6, "{name}");
        for c in corners {
            let (u, v) = (c[0].as_f64().unwrap(), c[1].as_f64().unwrap());
            assert!(
                (0.0..767.0).contains(&u) && (0.0..575.0).contains(&v),
                "{name}: {c}"
            );
        }
    }

    let text = std::fs::read_to_string(&out_yaml).unwrap();
    let recovered = CameraInfo::from_yaml(&text, "recovered.yaml").unwrap();
    assert_eq!((recovered.image_width, recovered.image_height), (768, 576));
    let (t, r) = (truth.lens, recovered.lens);
    for (name, want, got) in [
        ("fx", t.fx, r.fx),
        ("fy", t.fy, r.fy),
        ("cx", t.cx, r.cx),
        ("cy", t.cy, r.cy),
    ] {
        let relative = (got - want).abs() / want;
        eprintln!(
            "{name}: truth {want}, recovered {got:.4} ({:.4} %)",
            100.0 * relative
        );
        assert!(
            relative < INTRINSICS_RELATIVE_TOLERANCE,
            "{name}: {got} vs {want}"
        );
    }

    // The whole raw → ideal pixel map, over the whole image.
    let mut worst = (0.0, PixelPoint::default());
    for v in (0..576).step_by(GRID_STEP_PX).chain([575]) {
        for u in (0..768).step_by(GRID_STEP_PX).chain([767]) {
            let raw = PixelPoint::new(u as f64, v as f64);
            let d = t
                .undistort(raw)
                .unwrap()
                .distance(&r.undistort(raw).unwrap());
            if d > worst.0 {
                worst = (d, raw);
            }
        }
    }
    eprintln!(
        "ideal-pixel positions: max error {:.4} px at {:?}",
        worst.0, worst.1
    );
    assert!(
        worst.0 < IDEAL_PIXEL_TOLERANCE_PX,
        "ideal pixels off by {} px at {:?}",
        worst.0,
        worst.1
    );
}

#[test]
fn too_few_views_fail_without_writing() {
    let dir = tempfile::tempdir().unwrap();
    let images = render(dir.path(), &truth(), 4);
    let out_yaml = dir.path().join("never.yaml");
    let out = calibrate(&images, &out_yaml);
    assert_failed_cleanly(&out, &["only 4 of 4", "at least 5"]);
    assert!(!out_yaml.exists());
}

#[test]
fn no_board_anywhere_fails_without_writing() {
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("blank");
    std::fs::create_dir(&images).unwrap();
    let grey = Mat::new_rows_cols_with_default(576, 768, CV_8UC1, Scalar::all(128.0)).unwrap();
    for i in 0..6 {
        let path = images.join(format!("blank_{i}.png"));
        assert!(imgcodecs::imwrite(path.to_str().unwrap(), &grey, &Vector::new()).unwrap());
    }
    // Not an image at all, though named like one: reported and skipped.
    std::fs::write(images.join("broken.png"), b"not a png").unwrap();
    // Ignored: not an image extension.
    std::fs::write(images.join("notes.txt"), b"hello").unwrap();
    let out_yaml = dir.path().join("never.yaml");
    let out = calibrate(&images, &out_yaml);
    assert_failed_cleanly(
        &out,
        &["no 9x6 chessboard", "any of the 7 images", "broken.png"],
    );
    assert!(!out_yaml.exists());
}

#[test]
fn missing_or_empty_folder_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope");
    let out = calibrate(&missing, &dir.path().join("x.yaml"));
    assert_failed_cleanly(&out, &["nope"]);

    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let out = calibrate(&empty, &dir.path().join("x.yaml"));
    assert_failed_cleanly(&out, &["empty", "no image files"]);
    assert!(!dir.path().join("x.yaml").exists());
}

#[test]
fn bad_board_flag_is_refused() {
    let out = run_padtrack([
        "calibrate",
        "--images",
        "calibration/samples",
        "--board",
        "2x6",
        "--square-mm",
        "25",
        "--out",
        "/nonexistent/x.yaml",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("2x6"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn bundled_samples_recover_the_example_camera() {
    let root = common::workspace_root();
    let dir = tempfile::tempdir().unwrap();
    let out_yaml = dir.path().join("samples.yaml");
    let out = calibrate(&root.join("calibration/samples"), &out_yaml);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let example =
        std::fs::read_to_string(root.join("calibration/example-camera_info.yaml")).unwrap();
    let t = CameraInfo::from_yaml(&example, "example").unwrap().lens;
    let r = CameraInfo::from_yaml(&std::fs::read_to_string(&out_yaml).unwrap(), "samples")
        .unwrap()
        .lens;
    for (want, got) in [(t.fx, r.fx), (t.fy, r.fy), (t.cx, r.cx), (t.cy, r.cy)] {
        assert!(
            (got - want).abs() / want < INTRINSICS_RELATIVE_TOLERANCE,
            "{got} vs {want}"
        );
    }
}
