//! `padtrack sim render`: frames, truth.json and camera_info.yaml.

#![allow(clippy::unwrap_used)] // test helpers: a failure is the test failing

mod common;

use common::{assert_clean_failure, run_padtrack};
use opencv::core::{Mat, MatTraitConst, Vec3b};
use opencv::imgcodecs;
use padtrack_geometry::CameraInfo;

fn render(dir: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["sim", "render", "--out", dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    run_padtrack(args)
}

fn read_png(path: &std::path::Path) -> Mat {
    imgcodecs::imread(path.to_str().unwrap(), imgcodecs::IMREAD_COLOR).unwrap()
}

#[test]
fn render_writes_frames_truth_and_camera_info() {
    let dir = tempfile::tempdir().unwrap();
    let out = render(
        dir.path(),
        &[
            "--frames",
            "3",
            "--robots",
            "4",
            "--seed",
            "5",
            "--clutter",
            "4",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("truth.json")).unwrap())
            .unwrap();
    let frames = truth.as_array().unwrap();
    assert_eq!(frames.len(), 3);
    for (k, frame) in frames.iter().enumerate() {
        let name = frame["image"].as_str().unwrap();
        assert_eq!(name, format!("frame{k:04}.png"));
        let image = read_png(&dir.path().join(name));
        assert_eq!(
            (image.cols(), image.rows(), image.channels()),
            (768, 576, 3)
        );
        let robots = frame["robots"].as_array().unwrap();
        assert_eq!(robots.len(), 4);
        for r in robots {
            let (x, y, theta) = (
                r["x_mm"].as_f64().unwrap(),
                r["y_mm"].as_f64().unwrap(),
                r["theta_rad"].as_f64().unwrap(),
            );
            assert!((0.0..=2480.0).contains(&x) && (0.0..=1800.0).contains(&y));
            assert!(theta.abs() <= std::f64::consts::PI);
            // The frame shows yellow where the truth puts the yellow circle.
            let (u, v) = (
                r["yellow_px"][0].as_f64().unwrap(),
                r["yellow_px"][1].as_f64().unwrap(),
            );
            let pixel = image
                .at_2d::<Vec3b>(v.round() as i32, u.round() as i32)
                .unwrap();
            assert!(
                pixel[2] > 150 && pixel[0] < 90,
                "frame {k}: {pixel:?} at ({u}, {v})"
            );
        }
        // Robots stay apart.
        for i in 0..robots.len() {
            for j in (i + 1)..robots.len() {
                let d = (robots[i]["x_mm"].as_f64().unwrap() - robots[j]["x_mm"].as_f64().unwrap())
                    .hypot(
                        robots[i]["y_mm"].as_f64().unwrap() - robots[j]["y_mm"].as_f64().unwrap(),
                    );
                assert!(d >= 170.0, "robots {i} and {j} overlap: {d} mm");
            }
        }
    }
    // The realistic profile distorts: its camera_info is written.
    let yaml = std::fs::read_to_string(dir.path().join("camera_info.yaml")).unwrap();
    let info = CameraInfo::from_yaml(&yaml, "camera_info.yaml").unwrap();
    assert_eq!((info.image_width, info.image_height), (768, 576));
    assert!(!info.lens.is_ideal());

    // Same seed, same bytes.
    let again = tempfile::tempdir().unwrap();
    let out = render(
        again.path(),
        &[
            "--frames",
            "3",
            "--robots",
            "4",
            "--seed",
            "5",
            "--clutter",
            "4",
        ],
    );
    assert!(out.status.success());
    for name in ["frame0000.png", "frame0002.png", "truth.json"] {
        assert_eq!(
            std::fs::read(dir.path().join(name)).unwrap(),
            std::fs::read(again.path().join(name)).unwrap(),
            "{name} differs between runs"
        );
    }
}

#[test]
fn ideal_static_and_drive_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let out = render(
        dir.path(),
        &[
            "--frames",
            "2",
            "--robots",
            "2",
            "--profile",
            "ideal",
            "--scene",
            "static",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!dir.path().join("camera_info.yaml").exists());
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("truth.json")).unwrap())
            .unwrap();
    assert_eq!(
        truth[0]["robots"], truth[1]["robots"],
        "static robots moved"
    );
    assert_eq!(truth[1]["capture_ns"].as_u64(), Some(20_000_000));

    let drive = tempfile::tempdir().unwrap();
    let out = render(
        drive.path(),
        &[
            "--frames", "5", "--robots", "2", "--scene", "drive", "--fps", "500", "--seed", "2",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(drive.path().join("truth.json")).unwrap())
            .unwrap();
    assert_ne!(
        truth[0]["robots"], truth[4]["robots"],
        "driving robots stood still"
    );
    assert_eq!(truth[1]["capture_ns"].as_u64(), Some(3_000_000));
}

#[test]
fn bad_flags_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = render(
        dir.path(),
        &["--frames", "1", "--robots", "1", "--profile", "fisheye"],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("fisheye") && err.contains("--profile"),
        "{err}"
    );
    let out = render(dir.path(), &["--frames", "1", "--robots", "200"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--robots 200") && err.contains("200 robots"),
        "{err}"
    );
    let out = render(dir.path(), &["--frames", "0", "--robots", "1"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--frames"));
}

#[test]
fn conditions_file_adds_room_conditions_and_circle_truth() {
    let dir = tempfile::tempdir().unwrap();
    let conditions = dir.path().join("room.toml");
    std::fs::write(
        &conditions,
        "[cast]\ngain_bgr = [0.8, 1.0, 1.25]\n\n[occlusion]\nfraction = [0.4, 0.4]\nshapes = [\"disc\"]\n",
    )
    .unwrap();
    let out_dir = dir.path().join("frames");
    let args = ["--frames", "1", "--robots", "2", "--seed", "3"];
    let mut with = args.to_vec();
    with.extend(["--conditions", conditions.to_str().unwrap()]);
    let out = render(&out_dir, &with);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("truth.json")).unwrap())
            .unwrap();
    for robot in truth[0]["robots"].as_array().unwrap() {
        let circles = robot["circles"].as_array().unwrap();
        assert_eq!(circles.len(), 2);
        // One circle of each robot is 40 % occluded (to the grid's
        // resolution), unless the other robot's disc reaches it too.
        let occluded: Vec<f64> = circles
            .iter()
            .map(|c| c["occluded"].as_f64().unwrap())
            .collect();
        assert!(
            occluded.iter().any(|f| (f - 0.4).abs() < 0.01),
            "{occluded:?}"
        );
        for c in circles {
            let sum = c["visible"].as_f64().unwrap() + c["occluded"].as_f64().unwrap();
            assert!((sum - c["in_image"].as_f64().unwrap()).abs() < 1e-9);
        }
    }
    // Without the file, truth.json is as it always was.
    let plain_dir = dir.path().join("plain");
    assert!(render(&plain_dir, &args).status.success());
    let plain = std::fs::read_to_string(plain_dir.join("truth.json")).unwrap();
    assert!(!plain.contains("circles"));

    // A value out of range names the file and the key.
    std::fs::write(
        &conditions,
        "[gradient]\nratio = 3.0\ndirection_rad = 0.0\n",
    )
    .unwrap();
    let out = render(&plain_dir, &with);
    assert_clean_failure(&out, &["--conditions", "room.toml", "room.gradient.ratio"]);
    // An unknown key too.
    std::fs::write(&conditions, "[glare]\nfraction = [0.01, 0.1]\nshine = 2\n").unwrap();
    let out = render(&plain_dir, &with);
    assert_clean_failure(&out, &["--conditions", "room.toml", "shine"]);
}
