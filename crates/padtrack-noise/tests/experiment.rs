//! The simulated 500 Hz experiment as a library: its checks name the
//! option, its clock is even, and a seed gives the same series twice.
#![allow(clippy::expect_used, clippy::unwrap_used)] // test code

use padtrack_geometry::Camera;
use padtrack_noise::Error;
use padtrack_noise::experiment::{
    Experiment, MAX_SAMPLES, MIN_SAMPLES, PROGRESS_EVERY_S, SIM_ROBOT_POSE, run_sim,
};
use padtrack_sim::{Profile, RenderConfig};
use padtrack_types::RobotId;

/// Samples of the short runs (0.2 s at 500 Hz).
const SHORT_SAMPLES: usize = 100;

fn short(seed: u64) -> Experiment {
    Experiment {
        duration_s: 0.2,
        seed,
        ..Experiment::default()
    }
}

#[test]
fn invalid_experiments_name_the_option() {
    for (experiment, name, words) in [
        (
            Experiment {
                rate_hz: 0.0,
                ..Experiment::default()
            },
            "rate",
            "must be in",
        ),
        (
            Experiment {
                duration_s: -3.0,
                ..Experiment::default()
            },
            "duration",
            "must be in",
        ),
        (
            Experiment {
                duration_s: 0.01,
                ..Experiment::default()
            },
            "duration",
            "at least",
        ),
        (
            Experiment {
                duration_s: 86_400.0,
                ..Experiment::default()
            },
            "duration",
            "at most",
        ),
    ] {
        match experiment.samples() {
            Err(Error::InvalidOption { name: n, reason }) => {
                assert_eq!(n, name, "{reason}");
                assert!(reason.contains(words), "{reason}");
            }
            other => panic!("{experiment:?}: expected an invalid {name}, got {other:?}"),
        }
    }
    let paper = Experiment::default()
        .samples()
        .expect("the paper's experiment");
    assert_eq!(paper, 60_000);
    assert!((MIN_SAMPLES..=MAX_SAMPLES).contains(&paper));
}

#[test]
fn a_short_run_is_even_deterministic_and_on_the_robot() {
    let mut calls = 0;
    let run = run_sim(Profile::Paper, &short(3), &mut |_| calls += 1).expect("runs");
    assert_eq!(calls, 0, "no progress before {PROGRESS_EVERY_S} s");
    let s = &run.series;
    assert_eq!(s.t.len(), SHORT_SAMPLES);
    for pair in s.t.windows(2) {
        assert!((pair[1] - pair[0] - 1.0 / 500.0).abs() < 1e-9, "{pair:?}");
    }
    assert!(run.frames >= SHORT_SAMPLES as u64 - 1);
    // The samples sit on the robot's true raw pixel, within a pixel.
    let camera: Camera = RenderConfig::profile(Profile::Paper).camera;
    let truth = camera.bed_to_raw(SIM_ROBOT_POSE.position()).unwrap();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(
        (mean(&s.x) - truth.u).abs() < 1.0,
        "{} vs {}",
        mean(&s.x),
        truth.u
    );
    assert!(
        (mean(&s.y) - truth.v).abs() < 1.0,
        "{} vs {}",
        mean(&s.y),
        truth.v
    );
    assert!((mean(&s.theta) - SIM_ROBOT_POSE.theta_rad).abs() < 0.05);
    let again = run_sim(Profile::Paper, &short(3), &mut |_| {}).expect("runs");
    assert_eq!(again.series, run.series);
    assert!(run.label.contains("sim:paper") && run.label.contains("seed 3"));
}

#[test]
fn an_absent_robot_is_named() {
    let experiment = Experiment {
        robot: Some(RobotId(7)),
        ..short(0)
    };
    let e = run_sim(Profile::Paper, &experiment, &mut |_| {}).expect_err("no robot 7");
    assert!(matches!(e, Error::RobotNotFound { .. }), "{e:?}");
    assert!(e.to_string().contains("robot 7"), "{e}");
}
