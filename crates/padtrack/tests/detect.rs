//! End-to-end tests of `padtrack detect` and `padtrack calibrate-colours`
//! on padtrack-sim frames written as PNG.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};

use common::run_padtrack;
use opencv::core::{Mat, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;
use padtrack_geometry::wrap_angle;
use padtrack_sim::world::WorldConfig;
use padtrack_sim::{Profile, RenderConfig, Renderer, RobotTruth, random_poses};
use padtrack_types::{BedPose, RobotId};
use serde_json::Value;

/// Allowed pose error through the whole command line, mm and rad.
const POSITION_TOLERANCE_MM: f64 = 0.5;
const HEADING_TOLERANCE_RAD: f64 = 0.01;

fn write_png(path: &Path, width: u32, height: u32, bgr: &[u8]) {
    let flat = Mat::from_slice(bgr).unwrap();
    let mat = flat.reshape(3, height as i32).unwrap();
    assert_eq!(mat.cols(), width as i32);
    assert!(imgcodecs::imwrite(path.to_str().unwrap(), &mat, &Vector::new()).unwrap());
}

struct Frames {
    _dir: tempfile::TempDir,
    dir: PathBuf,
    images: Vec<PathBuf>,
    truth: Vec<Vec<RobotTruth>>,
    camera_info: PathBuf,
}

/// `count` frames of `robots` robots of the realistic profile; each frame
/// moves every robot 4 mm along its heading (a sequence).
fn frames(count: usize, robots: usize, seed: u64) -> Frames {
    let config = RenderConfig::profile(Profile::Realistic);
    let world = WorldConfig::default();
    let mut renderer = Renderer::new(config.clone(), seed).unwrap();
    let start = random_poses(robots, seed, &world, &config, 60.0, 30.0).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().to_path_buf();
    let camera_info = path.join("camera_info.yaml");
    std::fs::write(&camera_info, config.camera_info().unwrap().to_yaml()).unwrap();
    let mut images = Vec::new();
    let mut truth = Vec::new();
    for k in 0..count {
        let poses: Vec<(RobotId, BedPose)> = start
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let step = 4.0 * k as f64;
                (
                    RobotId(i as u32 + 1),
                    BedPose::new(
                        p.x_mm + step * p.theta_rad.cos(),
                        p.y_mm + step * p.theta_rad.sin(),
                        p.theta_rad,
                    ),
                )
            })
            .collect();
        let mut data = vec![0u8; renderer.frame_len()];
        let t = renderer
            .render_poses(&poses, k as u64 * 20_000_000, k as u64, &mut data)
            .unwrap();
        let image = path.join(format!("frame{k:03}.png"));
        write_png(&image, 768, 576, &data);
        images.push(image);
        truth.push(t.robots);
    }
    Frames {
        _dir: dir,
        dir: path,
        images,
        truth,
        camera_info,
    }
}

fn lines(stdout: &[u8]) -> Vec<Value> {
    String::from_utf8_lossy(stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

fn check_robots(line: &Value, truth: &[RobotTruth]) {
    let robots = line["robots"]
        .as_array()
        .unwrap_or_else(|| panic!("no robots: {line}"));
    assert_eq!(robots.len(), truth.len(), "{line}");
    for t in truth {
        let r = robots
            .iter()
            .find(|r| {
                (r["x_mm"].as_f64().unwrap() - t.pose.x_mm)
                    .hypot(r["y_mm"].as_f64().unwrap() - t.pose.y_mm)
                    < 5.0
            })
            .unwrap_or_else(|| panic!("robot at {:?} not found in {line}", t.pose));
        let d = (r["x_mm"].as_f64().unwrap() - t.pose.x_mm)
            .hypot(r["y_mm"].as_f64().unwrap() - t.pose.y_mm);
        assert!(d < POSITION_TOLERANCE_MM, "{d} mm: {r}");
        let dh = wrap_angle(r["theta_rad"].as_f64().unwrap() - t.pose.theta_rad).abs();
        assert!(dh < HEADING_TOLERANCE_RAD, "{dh} rad: {r}");
        let mid_u = 0.5 * (t.yellow_px.u + t.blue_px.u);
        let mid_v = 0.5 * (t.yellow_px.v + t.blue_px.v);
        assert!((r["u_px"].as_f64().unwrap() - mid_u).abs() < 0.5, "{r}");
        assert!((r["v_px"].as_f64().unwrap() - mid_v).abs() < 0.5, "{r}");
    }
}

#[test]
fn detect_prints_one_line_per_image_in_order() {
    let f = frames(2, 3, 41);
    let mut args: Vec<String> = vec![
        "detect".into(),
        "--camera-info".into(),
        f.camera_info.display().to_string(),
    ];
    args.extend(f.images.iter().map(|p| p.display().to_string()));
    let out = run_padtrack(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = lines(&out.stdout);
    assert_eq!(lines.len(), 2);
    for (k, line) in lines.iter().enumerate() {
        assert_eq!(
            line["image"].as_str().unwrap(),
            f.images[k].display().to_string()
        );
        assert!(
            line["robots"][0].get("id").is_none(),
            "no ids without --sequence"
        );
        check_robots(line, &f.truth[k]);
    }
}

#[test]
fn sequence_keeps_ids_and_bad_images_do_not_stop_the_run() {
    let f = frames(4, 2, 42);
    let missing = f.dir.join("missing.png");
    let small = f.dir.join("small.png");
    write_png(&small, 64, 48, &vec![128u8; 64 * 48 * 3]);
    let garbage = f.dir.join("garbage.png");
    std::fs::write(&garbage, b"not a png at all").unwrap();
    let mut args: Vec<String> = vec![
        "detect".into(),
        "--sequence".into(),
        "--camera-info".into(),
        f.camera_info.display().to_string(),
    ];
    let order = [
        f.images[0].clone(),
        missing.clone(),
        f.images[1].clone(),
        small.clone(),
        f.images[2].clone(),
        garbage.clone(),
        f.images[3].clone(),
    ];
    args.extend(order.iter().map(|p| p.display().to_string()));
    let out = run_padtrack(&args);
    assert!(
        !out.status.success(),
        "a failed image makes the exit code non-zero"
    );
    let lines = lines(&out.stdout);
    assert_eq!(lines.len(), order.len());
    for (line, path) in lines.iter().zip(&order) {
        assert_eq!(line["image"].as_str().unwrap(), path.display().to_string());
    }
    for bad in [1, 3, 5] {
        let error = lines[bad]["error"]
            .as_str()
            .unwrap_or_else(|| panic!("{}", lines[bad]));
        assert!(!error.is_empty());
        assert!(lines[bad].get("robots").is_none());
    }
    assert!(
        lines[3]["error"].as_str().unwrap().contains("64x48"),
        "{}",
        lines[3]
    );
    let mut ids: Vec<Vec<(u64, f64)>> = Vec::new();
    for (k, idx) in [0usize, 2, 4, 6].into_iter().enumerate() {
        check_robots(&lines[idx], &f.truth[k]);
        let mut frame: Vec<(u64, f64)> = lines[idx]["robots"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| (r["id"].as_u64().unwrap(), r["x_mm"].as_f64().unwrap()))
            .collect();
        frame.sort_by_key(|(id, _)| *id);
        ids.push(frame);
    }
    for frame in &ids[1..] {
        let same: Vec<u64> = frame.iter().map(|(id, _)| *id).collect();
        assert_eq!(same, ids[0].iter().map(|(id, _)| *id).collect::<Vec<_>>());
        for ((_, x0), (_, x)) in ids[0].iter().zip(frame) {
            assert!((x - x0).abs() < 20.0, "an id stays with its robot");
        }
    }
}

#[test]
fn calibrate_colours_writes_a_file_detect_accepts() {
    let f = frames(3, 2, 43);
    let out_file = f.dir.join("colours.toml");
    let mut args: Vec<String> = vec![
        "calibrate-colours".into(),
        "--robots".into(),
        "2".into(),
        "--out".into(),
        out_file.display().to_string(),
        "--camera-info".into(),
        f.camera_info.display().to_string(),
    ];
    args.extend(f.images.iter().map(|p| p.display().to_string()));
    let out = run_padtrack(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(report["margin"].as_f64().unwrap() > 0.0, "{report}");
    assert!(report["yellow"]["chroma_margin"].as_f64().unwrap() > 0.0);
    let text = std::fs::read_to_string(&out_file).unwrap();
    assert!(text.contains("[yellow]") && text.contains("hue_tolerance_deg"));
    let out = run_padtrack([
        "detect",
        "--colours",
        out_file.to_str().unwrap(),
        "--camera-info",
        f.camera_info.to_str().unwrap(),
        f.images[0].to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    check_robots(&lines(&out.stdout)[0], &f.truth[0]);
    // Asking for more pads than there are fails with a clear message.
    let out = run_padtrack([
        "calibrate-colours",
        "--robots",
        "3",
        "--out",
        f.dir.join("no.toml").to_str().unwrap(),
        f.images[0].to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("3"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn bad_colours_file_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "min_brightness = 20.0\n[yellow]\nhue_deg = 0.0\n").unwrap();
    let out = run_padtrack(["detect", "--colours", bad.to_str().unwrap(), "whatever.png"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("hue_tolerance_deg"),
        "{err}"
    );
}

/// JPEG quality 90 of the same frames: `detect` (edges `auto`) sees the
/// subsampled chroma and measures in luma (vision.md 3d); the colour
/// measurement it would otherwise make is worse, and a fixed
/// `--edges colour` gives it.
#[test]
fn jpeg_images_are_measured_in_luma_unless_told_otherwise() {
    let f = frames(3, 3, 43);
    let jpegs: Vec<PathBuf> = f
        .images
        .iter()
        .map(|png| {
            let image = imgcodecs::imread(png.to_str().unwrap(), imgcodecs::IMREAD_COLOR).unwrap();
            let jpg = png.with_extension("jpg");
            let params = Vector::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, 90]);
            assert!(imgcodecs::imwrite(jpg.to_str().unwrap(), &image, &params).unwrap());
            jpg
        })
        .collect();
    let run = |edges: &str| {
        let mut args: Vec<String> = vec![
            "detect".into(),
            "--camera-info".into(),
            f.camera_info.display().to_string(),
            "--edges".into(),
            edges.into(),
        ];
        args.extend(jpegs.iter().map(|p| p.display().to_string()));
        let out = run_padtrack(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        lines(&out.stdout)
    };
    let error_sq = |lines: &[Value]| -> f64 {
        let mut sum = 0.0;
        for (line, truth) in lines.iter().zip(&f.truth) {
            check_robots(line, truth);
            for t in truth {
                sum += line["robots"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|r| {
                        (r["x_mm"].as_f64().unwrap() - t.pose.x_mm)
                            .hypot(r["y_mm"].as_f64().unwrap() - t.pose.y_mm)
                    })
                    .fold(f64::INFINITY, f64::min)
                    .powi(2);
            }
        }
        sum
    };
    let (auto, luma, colour) = (run("auto"), run("luma"), run("colour"));
    assert_eq!(auto, luma, "auto picks luma for JPEG frames");
    assert!(error_sq(&luma) < error_sq(&colour));

    let out = run_padtrack(["detect", "--edges", "chroma", "x.png"]);
    assert!(!out.status.success());
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(msg.contains("--edges") && msg.contains("chroma"), "{msg}");
}
