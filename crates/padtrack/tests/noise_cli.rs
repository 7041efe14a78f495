//! `padtrack noise` on its live and MCAP inputs, as a user runs it: the
//! paper's experiment on the simulated paper camera (shortened), a padtrack
//! recording with known noise, and the errors of bad sources and robots.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::process::{Command, Output};

use padtrack_geometry::{Calibration, Camera};
use padtrack_mcap::{ImageOutput, RecordingOptions, RecordingWriter};
use padtrack_types::{BedPose, PixelPoint, RobotId, RobotPose};
use serde_json::Value;

/// The paper's measured noise (section 7) and the tolerances.
const PAPER_SIGMA_X_PX: f64 = 0.142;
const PAPER_SIGMA_Y_PX: f64 = 0.154;
const PAPER_SIGMA_THETA_RAD: f64 = 0.0122;
const POSITION_TOLERANCE: f64 = 0.15;
const HEADING_TOLERANCE: f64 = 0.25;
/// Length of the shortened live experiment, s of simulated time (3000
/// samples at 500 Hz: a few seconds of wall time).
const LIVE_DURATION_S: &str = "6";
/// α of the verdicts' tests in the shortened experiment: each test rejects
/// truly white Gaussian noise with probability α, so with several tests on
/// three axes α = 0.001 keeps a false alarm of one realisation near 1 %
/// (the full experiment in docs/noise.md passes at the default 0.01).
const VERDICT_SIGNIFICANCE: &str = "0.001";
/// Noise written into the synthetic recording, px and rad.
const RECORDED_SIGMA_PX: f64 = 0.2;
const RECORDED_SIGMA_RAD: f64 = 0.01;
/// Samples of the synthetic recording (8 s at 500 Hz).
const RECORDED_SAMPLES: u64 = 4000;
/// Relative accuracy of σ expected from 4000 samples (≈ 4.5 standard errors).
const RECORDED_SIGMA_TOLERANCE: f64 = 0.05;

fn padtrack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_padtrack"))
        .args(args)
        .output()
        .expect("padtrack runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn json_of(output: &Output) -> Value {
    assert!(
        output.status.success(),
        "padtrack failed: {}",
        text(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("stdout is JSON")
}

fn axis<'a>(json: &'a Value, name: &str) -> &'a Value {
    &json["axes"][name]
}

fn sigma(json: &Value, name: &str) -> f64 {
    axis(json, name)["std"].as_f64().expect("std is a number")
}

fn assert_within(what: &str, measured: f64, expected: f64, tolerance: f64) {
    let relative = (measured - expected).abs() / expected;
    assert!(
        relative <= tolerance,
        "{what}: {measured} vs {expected} (off by {:.1} %, tolerance {:.0} %)",
        100.0 * relative,
        100.0 * tolerance
    );
}

#[test]
fn live_paper_experiment_gives_the_papers_white_gaussian_noise() {
    let o = padtrack(&[
        "noise",
        "--source",
        "sim:paper",
        "--rate",
        "500",
        "--duration",
        LIVE_DURATION_S,
        "--significance",
        VERDICT_SIGNIFICANCE,
        "--json",
        "-",
    ]);
    let json = json_of(&o);
    assert_eq!(json["n"].as_u64(), Some(3000), "{}", text(&o.stderr));
    assert!((json["sample_rate_hz"].as_f64().unwrap() - 500.0).abs() < 1e-6);
    assert_eq!(json["held_run_length"].as_f64(), Some(1.0));
    assert_within(
        "σ_x",
        sigma(&json, "x"),
        PAPER_SIGMA_X_PX,
        POSITION_TOLERANCE,
    );
    assert_within(
        "σ_y",
        sigma(&json, "y"),
        PAPER_SIGMA_Y_PX,
        POSITION_TOLERANCE,
    );
    assert_within(
        "σ_θ",
        sigma(&json, "theta"),
        PAPER_SIGMA_THETA_RAD,
        HEADING_TOLERANCE,
    );
    // Interlace field jitter makes the vertical noise the larger.
    assert!(sigma(&json, "y") > sigma(&json, "x"));
    for name in ["x", "y", "theta"] {
        let a = axis(&json, name);
        assert_eq!(a["white"], Value::Bool(true), "{name} not white: {a:#}");
        assert_eq!(
            a["gaussian"],
            Value::Bool(true),
            "{name} not Gaussian: {a:#}"
        );
        // The 100 Hz flicker of the lamps must not reach the poses.
        assert_eq!(
            a["peaks"].as_array().map(Vec::len),
            Some(0),
            "{name}: {a:#}"
        );
    }
}

#[test]
fn live_experiment_is_deterministic_and_picks_the_robot() {
    let args = [
        "noise",
        "--source",
        "sim:paper",
        "--duration",
        "0.5",
        "--seed",
        "5",
        "--robot",
        "1",
        "--json",
        "-",
    ];
    let a = json_of(&padtrack(&args));
    let b = json_of(&padtrack(&args));
    assert_eq!(a["axes"], b["axes"]);
    assert_eq!(a["n"].as_u64(), Some(250));

    let o = padtrack(&[
        "noise",
        "--source",
        "sim:paper",
        "--duration",
        "0.5",
        "--robot",
        "7",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("robot 7"), "{}", text(&o.stderr));
}

#[test]
fn live_source_errors_name_the_problem() {
    for (args, expected) in [
        (vec!["--source", "sim:nosuch"], "nosuch"),
        (vec!["--source", "v4l2:0"], "padtrack record"),
        (vec!["--source", "nonsense"], "nonsense"),
        (vec!["--source", "sim:paper", "--rate", "0"], "--rate"),
        (vec!["--source", "sim:paper", "--duration=-3"], "--duration"),
        (
            vec!["--source", "sim:paper", "--duration", "0.01"],
            "samples",
        ),
        (
            vec!["--source", "sim:paper", "--duration", "86400"],
            "at most",
        ),
    ] {
        let mut all = vec!["noise"];
        all.extend(args.iter().copied());
        let o = padtrack(&all);
        let stderr = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

/// A deterministic standard normal stream (xorshift64* and Box–Muller), so
/// the recording's noise is known without a random-number dependency.
struct Gaussian(u64);

impl Gaussian {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let bits = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        (bits as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn next(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A recording of two static robots whose pixel positions carry white
/// Gaussian noise σ = RECORDED_SIGMA_PX (robot 2 twice that).
fn write_recording(path: &Path) {
    let camera = Camera::default();
    let calibration = Calibration::default();
    let file = BufWriter::new(File::create(path).unwrap());
    let options = RecordingOptions {
        images: ImageOutput::None,
        ..RecordingOptions::default()
    };
    let mut writer = RecordingWriter::new(file, options).unwrap();
    writer.write_calibration(&camera, &calibration, 0).unwrap();
    let mut noise = Gaussian(0x9E37_79B9_7F4A_7C15);
    let centres = [PixelPoint::new(300.0, 200.0), PixelPoint::new(500.0, 400.0)];
    for k in 0..RECORDED_SAMPLES {
        let t_ns = 1_000_000_000 + k * 2_000_000;
        let robots: Vec<RobotPose> = centres
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let scale = (i + 1) as f64;
                let pixel = PixelPoint::new(
                    c.u + scale * RECORDED_SIGMA_PX * noise.next(),
                    c.v + scale * RECORDED_SIGMA_PX * noise.next(),
                );
                let bed = camera.raw_to_bed(pixel).unwrap();
                RobotPose {
                    id: Some(RobotId(i as u32 + 1)),
                    name: None,
                    pose: BedPose::new(bed.x_mm, bed.y_mm, 1.0 + RECORDED_SIGMA_RAD * noise.next()),
                    pixel,
                    quality: 1.0,
                    capture_ns: t_ns,
                    covariance: None,
                    predicted: false,
                }
            })
            .collect();
        writer.write_tracking(t_ns, t_ns, &robots, &[]).unwrap();
    }
    writer.finish().unwrap();
}

#[test]
fn mcap_recording_poses_are_analysed_in_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("still.mcap");
    write_recording(&path);
    let file = path.to_str().unwrap();

    let one = json_of(&padtrack(&["noise", file, "--robot", "1", "--json", "-"]));
    assert_eq!(one["n"].as_u64(), Some(RECORDED_SAMPLES));
    assert!((one["sample_rate_hz"].as_f64().unwrap() - 500.0).abs() < 1e-6);
    for name in ["x", "y"] {
        assert_within(
            name,
            sigma(&one, name),
            RECORDED_SIGMA_PX,
            RECORDED_SIGMA_TOLERANCE,
        );
    }
    assert_within(
        "θ",
        sigma(&one, "theta"),
        RECORDED_SIGMA_RAD,
        RECORDED_SIGMA_TOLERANCE,
    );
    let two = json_of(&padtrack(&["noise", file, "--robot", "2", "--json", "-"]));
    assert_within(
        "robot 2 x",
        sigma(&two, "x"),
        2.0 * RECORDED_SIGMA_PX,
        RECORDED_SIGMA_TOLERANCE,
    );

    // Two robots and no --robot: the tool asks which.
    let o = padtrack(&["noise", file]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("--robot"), "{}", text(&o.stderr));
    let o = padtrack(&["noise", file, "--robot", "9"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("robot 9"), "{}", text(&o.stderr));
}

#[test]
fn mcap_without_poses_or_damaged_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let o = padtrack(&["noise", empty.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("empty.mcap"),
        "{}",
        text(&o.stderr)
    );

    let not = dir.path().join("not.mcap");
    std::fs::write(&not, b"t,x,y,theta\n").unwrap();
    let o = padtrack(&["noise", not.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("not.mcap"), "{}", text(&o.stderr));
}
