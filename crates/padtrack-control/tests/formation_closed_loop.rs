//! The formation controller closed around padtrack-sim without the camera:
//! ground-truth poses plus Gaussian noise of the paper's size (section 7),
//! per-motor gain errors of ±3 %, stepper quantisation, V_min/V_max and the
//! pull-in stall model of the simulator.

// Test helpers: a failed precondition should abort the test loudly.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use padtrack_control::controller::{DEFAULT_POSE_TIMEOUT_NS, StopReason};
use padtrack_control::{Controller, ControllerConfig, Formation, GainSet};
use padtrack_sim::{World, WorldConfig, WorldEvent};
use padtrack_types::{BedPose, Nanos, PixelPoint, RobotId, RobotPose, StepperCommand};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The paper's measured noise (section 7): σ_x = 0.142 px, σ_y = 0.154 px
/// at 3.229 × 3.177 mm/px, σ_θ = 0.0122 rad.
const NOISE_X_MM: f64 = 0.142 * 3.229;
const NOISE_Y_MM: f64 = 0.154 * 3.177;
const NOISE_THETA_RAD: f64 = 0.0122;
/// Camera period of the simulated camera (50 fps), ns.
const FRAME_NS: Nanos = 20_000_000;
/// Margin the issue allows beyond the dead zone, mm.
const FINAL_ERROR_MARGIN_MM: f64 = 10.0;

struct Outcome {
    /// Final distance of each robot to its vertex, mm.
    errors_mm: Vec<(RobotId, f64)>,
    stalls: usize,
    world_stops: Vec<WorldEvent>,
    dead_zone_mm: f64,
}

fn scattered_start(formation: &str) -> Vec<BedPose> {
    match formation {
        "triangle" => vec![
            BedPose::new(800.0, 1500.0, -2.0),
            BedPose::new(400.0, 900.0, 1.0),
            BedPose::new(2100.0, 1300.0, 3.1),
        ],
        _ => vec![
            BedPose::new(500.0, 250.0, 0.5),
            BedPose::new(1900.0, 300.0, 2.5),
            BedPose::new(600.0, 1600.0, -1.0),
            BedPose::new(1800.0, 1550.0, -2.8),
        ],
    }
}

fn run_formation(formation: &str, gains: GainSet, duration_s: f64, seed: u64) -> Outcome {
    let formation = Formation::preset(formation).expect("preset");
    let mut world = World::new(WorldConfig::default(), seed).expect("world");
    let starts = scattered_start(&formation.name);
    let robots = formation.robots();
    for (id, pose) in robots.iter().zip(&starts) {
        world.add_robot(*id, *pose).expect("robot fits");
    }
    let config = ControllerConfig {
        gains,
        command_interval_ns: FRAME_NS,
        ..ControllerConfig::default()
    };
    let dead_zone_mm = config.dead_zone_radius_mm();
    let mut controller = Controller::new(formation, config, 0).expect("controller");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise_x = Normal::new(0.0, NOISE_X_MM).expect("σ");
    let noise_y = Normal::new(0.0, NOISE_Y_MM).expect("σ");
    let noise_theta = Normal::new(0.0, NOISE_THETA_RAD).expect("σ");
    let mut stalls = 0;
    let mut world_stops = Vec::new();
    let frames = (duration_s * 1e9 / FRAME_NS as f64) as u64;
    for frame in 0..=frames {
        let t = frame * FRAME_NS;
        world.advance_to(t);
        let poses: Vec<RobotPose> = world
            .robots()
            .iter()
            .map(|r| RobotPose {
                id: Some(r.id),
                name: None,
                pose: BedPose::new(
                    r.pose.x_mm + noise_x.sample(&mut rng),
                    r.pose.y_mm + noise_y.sample(&mut rng),
                    padtrack_control::polar::wrap_angle(
                        r.pose.theta_rad + noise_theta.sample(&mut rng),
                    ),
                ),
                pixel: PixelPoint::new(0.0, 0.0),
                quality: 1.0,
                capture_ns: t,
                covariance: None,
                predicted: false,
            })
            .collect();
        if let Some(out) = controller.step(t, &poses) {
            for command in &out.commands {
                world.apply(command).expect("valid command");
            }
        }
        for event in world.drain_events() {
            match event {
                WorldEvent::Stall { .. } => stalls += 1,
                WorldEvent::StallRecovered { .. } => {}
                other => world_stops.push(other),
            }
        }
    }
    let errors_mm = robots
        .iter()
        .map(|id| {
            let vertex = controller.destination(*id).expect("travel started");
            let truth = world.robot(*id).expect("robot").pose.position();
            (*id, truth.distance(&vertex))
        })
        .collect();
    Outcome {
        errors_mm,
        stalls,
        world_stops,
        dead_zone_mm,
    }
}

fn assert_forms(formation: &str, gains: GainSet, duration_s: f64) {
    for seed in [1, 2] {
        let outcome = run_formation(formation, gains, duration_s, seed);
        assert_eq!(
            outcome.stalls, 0,
            "{formation} seed {seed}: a wheel stalled"
        );
        assert!(
            outcome.world_stops.is_empty(),
            "{formation} seed {seed}: {:?}",
            outcome.world_stops
        );
        let bound = outcome.dead_zone_mm + FINAL_ERROR_MARGIN_MM;
        for (id, error) in &outcome.errors_mm {
            assert!(
                *error <= bound,
                "{formation} seed {seed}: robot {id} ends {error:.1} mm from its vertex (bound {bound:.1} mm)"
            );
        }
        eprintln!(
            "{formation} {gains:?} seed {seed}: final errors {:?} mm",
            outcome.errors_mm
        );
    }
}

#[test]
fn triangle_forms_with_default_gains() {
    assert_forms("triangle", GainSet::design_default(), 30.0);
}

#[test]
fn square_forms_with_default_gains() {
    assert_forms("square", GainSet::design_default(), 25.0);
}

#[test]
fn triangle_forms_with_paper_gains_inside_their_dead_zone() {
    assert_forms("triangle", GainSet::paper(), 60.0);
}

#[test]
fn square_forms_with_paper_gains_inside_their_dead_zone() {
    assert_forms("square", GainSet::paper(), 60.0);
}

/// Whatever the gains, the soft start keeps the wheels from stalling: K1 = 5
/// asks for several m/s at the start.
#[test]
fn high_gains_never_stall() {
    let k1 = 5.0;
    let k2 = 3.0;
    let gains = GainSet {
        k1,
        k2,
        k3: padtrack_control::stable_zone::k3_fast(k1, k2),
    };
    let outcome = run_formation("square", gains, 20.0, 3);
    assert_eq!(outcome.stalls, 0);
    assert!(outcome.world_stops.is_empty(), "{:?}", outcome.world_stops);
    for (id, error) in &outcome.errors_mm {
        assert!(
            *error <= outcome.dead_zone_mm + FINAL_ERROR_MARGIN_MM,
            "robot {id}: {error} mm"
        );
    }
}

/// When the poses stop coming the controller stops the robots within the
/// pose timeout (plus one camera period), before the robots' own watchdog.
#[test]
fn silent_tracking_stops_the_robots() {
    let formation = Formation::preset("triangle").expect("preset");
    let mut world = World::new(WorldConfig::default(), 9).expect("world");
    for (id, pose) in formation.robots().iter().zip(scattered_start("triangle")) {
        world.add_robot(*id, pose).expect("robot fits");
    }
    let config = ControllerConfig {
        command_interval_ns: FRAME_NS,
        ..ControllerConfig::default()
    };
    let mut controller = Controller::new(formation, config, 0).expect("controller");
    let last_pose_ns = 2_000_000_000;
    for frame in 0..200u64 {
        let t = frame * FRAME_NS;
        world.advance_to(t);
        let poses: Vec<RobotPose> = if t <= last_pose_ns {
            world
                .robots()
                .iter()
                .map(|r| RobotPose {
                    id: Some(r.id),
                    name: None,
                    pose: r.pose,
                    pixel: PixelPoint::new(0.0, 0.0),
                    quality: 1.0,
                    capture_ns: t,
                    covariance: None,
                    predicted: false,
                })
                .collect()
        } else {
            Vec::new()
        };
        if let Some(out) = controller.step(t, &poses) {
            for command in &out.commands {
                world.apply(command).expect("valid command");
            }
            if t > last_pose_ns + DEFAULT_POSE_TIMEOUT_NS {
                assert!(
                    out.robots
                        .iter()
                        .all(|r| r.stopped == Some(StopReason::PoseTimeout))
                );
            }
        }
        if t == last_pose_ns {
            assert!(world.robots().iter().any(|r| r.is_commanded_to_run()));
        }
        if t >= last_pose_ns + DEFAULT_POSE_TIMEOUT_NS + FRAME_NS {
            for r in world.robots() {
                assert_eq!(r.left.command, StepperCommand::Stop, "t = {t}");
                assert_eq!(r.right.command, StepperCommand::Stop, "t = {t}");
            }
        }
        for event in world.drain_events() {
            assert!(
                !matches!(event, WorldEvent::WatchdogStop { .. }),
                "{event:?}"
            );
        }
    }
}
