//! Detection on padtrack-sim frames under the conditions of issue 4 beyond
//! the accuracy regression: a robot at 0.3 m/s with a 4 ms exposure,
//! brightness −30 % and +30 %, a white-balance shift, two robots 10 mm
//! apart, and frames with no robot at all.

#![allow(clippy::unwrap_used)]

mod common;

use common::{Accuracy, found, realistic_camera, sim_frames};
use padtrack_geometry::PadGeometry;
use padtrack_sim::world::{World, WorldConfig};
use padtrack_sim::{RenderConfig, Renderer};
use padtrack_types::{BedPose, ImageBgr8, RobotId, StepperCommand, WheelCommand, WheelDirection};
use padtrack_vision::{Detector, DetectorConfig};

/// Largest pose error accepted in these conditions, mm and rad.
const MAX_POSITION_ERROR_MM: f64 = 0.25;
const MAX_HEADING_ERROR_RAD: f64 = 0.006;
/// Step interval T of the top speed (1060.288 / T m/s ≈ 0.3 m/s).
const TOP_SPEED_INTERVAL_T: u16 = padtrack_sim::stepper::MIN_INTERVAL_T;

fn detector() -> Detector {
    let (_, camera) = realistic_camera();
    Detector::new(camera, PadGeometry::default(), DetectorConfig::default()).unwrap()
}

fn check(config: &RenderConfig, frames: usize, robots: usize, seed: u64) -> Accuracy {
    let det = detector();
    let pad = PadGeometry::default();
    let mut acc = Accuracy::default();
    for f in sim_frames(config, frames, robots, 0, seed) {
        acc.add(
            &f.robots,
            &found(&det.detect(&f.image).unwrap().robots),
            &pad,
        );
    }
    assert_eq!(
        (acc.missed, acc.false_robots, acc.cross_paired),
        (0, 0, 0),
        "{}",
        acc.summary()
    );
    assert!(
        acc.position_max_mm <= MAX_POSITION_ERROR_MM,
        "{}",
        acc.summary()
    );
    assert!(
        acc.heading_max_rad <= MAX_HEADING_ERROR_RAD,
        "{}",
        acc.summary()
    );
    acc
}

#[test]
fn brightness_minus_and_plus_30_percent() {
    for brightness in [0.7, 1.3] {
        let (mut config, _) = realistic_camera();
        config.brightness = brightness;
        let acc = check(&config, 30, 4, 21);
        println!("brightness {brightness}: {}", acc.summary());
    }
}

#[test]
fn white_balance_shift_and_35_percent_vignetting() {
    let (mut config, _) = realistic_camera();
    config.white_balance_bgr = [0.9, 1.0, 1.1];
    config.vignetting = 0.35;
    let acc = check(&config, 30, 4, 22);
    println!("white balance: {}", acc.summary());
}

#[test]
fn robot_at_top_speed_with_4_ms_exposure() {
    let (config, _) = realistic_camera();
    assert_eq!(config.exposure_ns, 4_000_000);
    let det = detector();
    let pad = PadGeometry::default();
    // Steppers that start at top speed at once (no pull-in stall): this
    // test is about the image of a fast robot, not the motors.
    let world_config = WorldConfig {
        pull_in_m_s: 1.0,
        ..WorldConfig::default()
    };
    let mut world = World::new(world_config, 5).unwrap();
    world
        .add_robot(RobotId(1), BedPose::new(700.0, 900.0, 0.3))
        .unwrap();
    let run = StepperCommand::Run {
        direction: WheelDirection::Forward,
        interval_t: TOP_SPEED_INTERVAL_T,
    };
    let mut renderer = Renderer::new(config.clone(), 5).unwrap();
    let mut acc = Accuracy::default();
    for k in 0..10u32 {
        world
            .apply(&WheelCommand {
                robot: RobotId(1),
                seq: k + 1,
                left: run,
                right: run,
            })
            .unwrap();
        let capture = 40_000_000 * u64::from(k + 1);
        world.advance_to(capture + config.exposure_ns / 2 + 1_000_000);
        let mut data = vec![0u8; renderer.frame_len()];
        let truth = renderer
            .render(&world, capture, u64::from(k), &mut data)
            .unwrap();
        if k > 2 {
            assert!(truth.robots[0].motion_samples > 1, "the robot is blurred");
        }
        let image = ImageBgr8::from_bytes(768, 576, data).unwrap();
        acc.add(
            &truth.robots,
            &found(&det.detect(&image).unwrap().robots),
            &pad,
        );
    }
    println!("0.3 m/s: {}", acc.summary());
    assert_eq!(
        (acc.missed, acc.false_robots, acc.cross_paired),
        (0, 0, 0),
        "{}",
        acc.summary()
    );
    assert!(
        acc.position_max_mm <= MAX_POSITION_ERROR_MM,
        "{}",
        acc.summary()
    );
}

#[test]
fn two_robots_10_mm_apart() {
    let (config, _) = realistic_camera();
    let det = detector();
    let pad = PadGeometry::default();
    let body = WorldConfig::default().body_diameter_mm;
    let mut renderer = Renderer::new(config, 6).unwrap();
    let mut acc = Accuracy::default();
    // Side by side (pads parallel) and nose to tail, bodies 10 mm apart.
    let layouts = [
        [
            BedPose::new(1000.0, 800.0, 0.0),
            BedPose::new(1000.0, 800.0 + body + 10.0, 0.0),
        ],
        [
            BedPose::new(900.0, 900.0, 0.0),
            BedPose::new(900.0 + body + 10.0, 900.0, 0.0),
        ],
        [
            BedPose::new(1200.0, 700.0, 0.8),
            BedPose::new(1200.0, 700.0 + body + 10.0, -2.3),
        ],
    ];
    for (k, poses) in layouts.iter().enumerate() {
        let robots = [(RobotId(1), poses[0]), (RobotId(2), poses[1])];
        let mut data = vec![0u8; renderer.frame_len()];
        let truth = renderer
            .render_poses(&robots, 0, k as u64, &mut data)
            .unwrap();
        let image = ImageBgr8::from_bytes(768, 576, data).unwrap();
        acc.add(
            &truth.robots,
            &found(&det.detect(&image).unwrap().robots),
            &pad,
        );
    }
    assert_eq!(
        (acc.missed, acc.false_robots, acc.cross_paired),
        (0, 0, 0),
        "{}",
        acc.summary()
    );
    assert!(
        acc.position_max_mm <= MAX_POSITION_ERROR_MM,
        "{}",
        acc.summary()
    );
}

#[test]
fn empty_bed_with_clutter_has_no_robot() {
    let (config, _) = realistic_camera();
    let det = detector();
    // Zero robots, eight clutter items (pad-coloured discs of the pad's
    // size among them) per frame.
    for f in sim_frames(&config, 10, 0, 8, 23) {
        assert!(det.detect(&f.image).unwrap().robots.is_empty());
    }
}
