//! Robot and stepper behaviour of the simulated bed.

#![allow(clippy::unwrap_used)] // test helpers: a failure is the test failing

use padtrack_sim::stepper::{MIN_INTERVAL_T, SPEED_TIMES_INTERVAL_M_S};
use padtrack_sim::{
    ApplyOutcome, Error, Side, Stopped, World, WorldConfig, WorldEvent, advance_pose,
    quantise_speed,
};
use padtrack_types::{BedPose, RobotId, StepperCommand, WheelCommand, WheelDirection};

const MS: u64 = 1_000_000;
const C_D_MM: f64 = 45.0;

/// A world whose motors have no gain error.
fn exact_world() -> World {
    World::new(
        WorldConfig {
            gain_error_bound: 0.0,
            ..WorldConfig::default()
        },
        1,
    )
    .unwrap()
}

fn run(direction: WheelDirection, interval_t: u16) -> StepperCommand {
    StepperCommand::Run {
        direction,
        interval_t,
    }
}

fn command(robot: u32, seq: u32, left: StepperCommand, right: StepperCommand) -> WheelCommand {
    WheelCommand {
        robot: RobotId(robot),
        seq,
        left,
        right,
    }
}

/// Re-sends the same command every 100 ms (inside the watchdog) until `end_ns`.
fn drive(world: &mut World, cmd: WheelCommand, end_ns: u64) -> u32 {
    let mut seq = cmd.seq;
    while world.time_ns() < end_ns {
        world.apply(&WheelCommand { seq, ..cmd }).unwrap();
        seq += 1;
        world.advance_to((world.time_ns() + 100 * MS).min(end_ns));
    }
    seq
}

#[test]
fn straight_run_covers_v_t() {
    let mut world = exact_world();
    let start = BedPose::new(500.0, 900.0, 0.3);
    world.add_robot(RobotId(1), start).unwrap();
    let t_ = 10_000u16;
    let v_mm_s = SPEED_TIMES_INTERVAL_M_S / f64::from(t_) * 1000.0;
    let fwd = run(WheelDirection::Forward, t_);
    drive(&mut world, command(1, 0, fwd, fwd), 3000 * MS);
    let pose = world.robot(RobotId(1)).unwrap().pose;
    let travelled = v_mm_s * 3.0;
    assert!(
        (pose.x_mm - (500.0 + travelled * 0.3f64.cos())).abs() < 1e-6,
        "{pose:?}"
    );
    assert!((pose.y_mm - (900.0 + travelled * 0.3f64.sin())).abs() < 1e-6);
    assert!((pose.theta_rad - 0.3).abs() < 1e-12);
}

#[test]
fn turn_on_the_spot_keeps_position() {
    let mut world = exact_world();
    world
        .add_robot(RobotId(1), BedPose::new(1200.0, 900.0, 0.0))
        .unwrap();
    let t_ = 20_000u16;
    let v_mm_s = SPEED_TIMES_INTERVAL_M_S / f64::from(t_) * 1000.0;
    let cmd = command(
        1,
        0,
        run(WheelDirection::Backward, t_),
        run(WheelDirection::Forward, t_),
    );
    drive(&mut world, cmd, 1000 * MS);
    let pose = world.robot(RobotId(1)).unwrap().pose;
    let omega = v_mm_s / C_D_MM; // (v_R − v_L) / (2 C_d)
    assert!((pose.x_mm - 1200.0).abs() < 1e-9 && (pose.y_mm - 900.0).abs() < 1e-9);
    let expected = padtrack_geometry::wrap_angle(omega * 1.0);
    assert!(
        (pose.theta_rad - expected).abs() < 1e-9,
        "{} vs {expected}",
        pose.theta_rad
    );
}

#[test]
fn arc_has_the_predicted_radius() {
    let mut world = exact_world();
    world
        .add_robot(RobotId(1), BedPose::new(1240.0, 600.0, 0.0))
        .unwrap();
    let (left_t, right_t) = (12_000u16, 9_000u16);
    let vl = SPEED_TIMES_INTERVAL_M_S / f64::from(left_t) * 1000.0;
    let vr = SPEED_TIMES_INTERVAL_M_S / f64::from(right_t) * 1000.0;
    // R = C_d (v_R + v_L) / (v_R − v_L), centre to the left of the heading.
    let radius = C_D_MM * (vr + vl) / (vr - vl);
    let centre = (1240.0, 600.0 + radius);
    let cmd = command(
        1,
        0,
        run(WheelDirection::Forward, left_t),
        run(WheelDirection::Forward, right_t),
    );
    let mut seq = 0;
    for _ in 0..30 {
        let end = world.time_ns() + 100 * MS;
        seq = drive(&mut world, WheelCommand { seq, ..cmd }, end);
        let p = world.robot(RobotId(1)).unwrap().pose;
        let r = (p.x_mm - centre.0).hypot(p.y_mm - centre.1);
        assert!((r - radius).abs() < 1e-6, "radius {r} vs {radius}");
    }
}

#[test]
fn integration_does_not_depend_on_the_step() {
    let mut results = Vec::new();
    for step_ns in [MS, MS / 4, 333_333] {
        let mut world = World::new(
            WorldConfig {
                step_ns,
                gain_error_bound: 0.0,
                ..WorldConfig::default()
            },
            1,
        )
        .unwrap();
        world
            .add_robot(RobotId(1), BedPose::new(1000.0, 900.0, 1.0))
            .unwrap();
        let cmd = command(
            1,
            0,
            run(WheelDirection::Forward, 15_000),
            run(WheelDirection::Forward, 8_000),
        );
        world.apply(&cmd).unwrap();
        world.advance_to(200 * MS);
        results.push(world.pose_at(RobotId(1), 199_999_800).unwrap());
    }
    for p in &results[1..] {
        assert!(
            (p.x_mm - results[0].x_mm).abs() < 1e-9,
            "{p:?} vs {:?}",
            results[0]
        );
        assert!((p.y_mm - results[0].y_mm).abs() < 1e-9);
    }
}

#[test]
fn step_interval_limits_are_enforced() {
    let mut world = exact_world();
    world
        .add_robot(RobotId(4), BedPose::new(1000.0, 900.0, 0.0))
        .unwrap();
    let too_fast = command(
        4,
        0,
        run(WheelDirection::Forward, MIN_INTERVAL_T - 1),
        StepperCommand::Stop,
    );
    let err = world.apply(&too_fast).unwrap_err();
    assert!(matches!(
        err,
        Error::IntervalTooShort {
            interval_t: 3534,
            ..
        }
    ));
    let msg = err.to_string();
    assert!(
        msg.contains("robot 4") && msg.contains("left") && msg.contains("3534"),
        "{msg}"
    );
    // Nothing applied: the robot is still stopped and the seq is free.
    assert_eq!(world.robot(RobotId(4)).unwrap().last_seq, None);
    // The helper's saturated command is accepted and gives at most V_max.
    let q = quantise_speed(0.5);
    assert!(world.apply(&command(4, 0, q.command, q.command)).is_ok());
    assert!(world.robot(RobotId(4)).unwrap().left.speed_m_s() <= 0.3);
    let unknown = world
        .apply(&command(9, 0, q.command, q.command))
        .unwrap_err();
    assert!(unknown.to_string().contains("robot 9"));
}

#[test]
fn stale_commands_are_ignored() {
    let mut world = exact_world();
    world
        .add_robot(RobotId(1), BedPose::new(1000.0, 900.0, 0.0))
        .unwrap();
    let slow = quantise_speed(0.05).command;
    world.apply(&command(1, 10, slow, slow)).unwrap();
    let outcome = world
        .apply(&command(1, 9, StepperCommand::Stop, StepperCommand::Stop))
        .unwrap();
    assert_eq!(outcome, ApplyOutcome::Stale { last_seq: 10 });
    assert!(world.robot(RobotId(1)).unwrap().is_commanded_to_run());
    // Sequence numbers wrap: 0 is newer than u32::MAX.
    world
        .add_robot(RobotId(2), BedPose::new(1500.0, 900.0, 0.0))
        .unwrap();
    world.apply(&command(2, u32::MAX, slow, slow)).unwrap();
    assert!(matches!(
        world
            .apply(&command(2, 0, StepperCommand::Stop, StepperCommand::Stop))
            .unwrap(),
        ApplyOutcome::Applied { .. }
    ));
    assert!(!world.robot(RobotId(2)).unwrap().is_commanded_to_run());
}

/// A restarted controller numbers its commands from 1 again: after the
/// link has seen its new session, the world obeys it at once.
#[test]
fn a_new_session_restarts_the_sequence_numbers() {
    let mut world = exact_world();
    world
        .add_robot(RobotId(1), BedPose::new(1000.0, 900.0, 0.0))
        .unwrap();
    let slow = quantise_speed(0.05).command;
    world.apply(&command(1, 5000, slow, slow)).unwrap();
    let stop = command(1, 1, StepperCommand::Stop, StepperCommand::Stop);
    assert!(matches!(
        world.apply(&stop).unwrap(),
        ApplyOutcome::Stale { .. }
    ));
    world.begin_session(RobotId(1)).unwrap();
    assert!(matches!(
        world.apply(&stop).unwrap(),
        ApplyOutcome::Applied { .. }
    ));
    assert!(!world.robot(RobotId(1)).unwrap().is_commanded_to_run());
    assert!(world.begin_session(RobotId(9)).is_err());
}

#[test]
fn stall_from_rest_and_recovery() {
    let mut world = exact_world();
    let start = BedPose::new(1000.0, 900.0, 0.0);
    world.add_robot(RobotId(1), start).unwrap();
    let fast = quantise_speed(0.25).command;
    world.apply(&command(1, 0, fast, fast)).unwrap();
    world.advance_to(200 * MS);
    let robot = world.robot(RobotId(1)).unwrap();
    assert!(robot.left.stalled && robot.right.stalled);
    assert_eq!(robot.pose, start, "a stalled robot does not move");
    let events: Vec<_> = world.drain_events().collect();
    assert!(events.iter().any(|e| matches!(
        e,
        WorldEvent::Stall {
            side: Side::Left,
            ..
        }
    )));
    // Falling under the pull-in speed recovers, then ramping up is fine.
    for (seq, wanted) in (1..).zip([0.1, 0.18, 0.25]) {
        let q = quantise_speed(wanted).command;
        world.apply(&command(1, seq, q, q)).unwrap();
        world.advance_to(world.time_ns() + 100 * MS);
    }
    let robot = world.robot(RobotId(1)).unwrap();
    assert!(!robot.left.stalled && !robot.right.stalled);
    let expected = (0.1 + 0.18 + 0.25) * 100.0; // mm over 3 × 100 ms
    assert!(
        (robot.pose.x_mm - start.x_mm - expected).abs() < 1.0,
        "{:?}",
        robot.pose
    );
    let events: Vec<_> = world.drain_events().collect();
    assert!(
        events
            .iter()
            .any(|e| matches!(e, WorldEvent::StallRecovered { .. }))
    );
}

#[test]
fn gain_error_bends_a_straight_command_into_an_arc() {
    let mut world = exact_world();
    world
        .add_robot(RobotId(1), BedPose::new(300.0, 900.0, 0.0))
        .unwrap();
    world.set_gain_error(RobotId(1), Side::Left, -0.03).unwrap();
    world.set_gain_error(RobotId(1), Side::Right, 0.0).unwrap();
    let q = quantise_speed(0.1).command;
    let v = padtrack_sim::command_speed_m_s(q) * 1000.0;
    let (vl, vr) = (0.97 * v, v);
    let radius = C_D_MM * (vr + vl) / (vr - vl);
    let omega = (vr - vl) / (2.0 * C_D_MM);
    drive(&mut world, command(1, 0, q, q), 5000 * MS);
    let p = world.robot(RobotId(1)).unwrap().pose;
    // Curves to the left (towards the faster right wheel).
    assert!(p.y_mm > 900.0 + 10.0, "{p:?}");
    assert!((p.theta_rad - omega * 5.0).abs() < 1e-9);
    let r = (p.x_mm - 300.0).hypot(p.y_mm - (900.0 + radius));
    assert!((r - radius).abs() < 1e-6, "{r} vs {radius}");
    // Seeded default gains: within ±3 %, different per motor, reproducible.
    let mut a = World::new(WorldConfig::default(), 42).unwrap();
    let mut b = World::new(WorldConfig::default(), 42).unwrap();
    a.add_robot(RobotId(1), BedPose::new(500.0, 500.0, 0.0))
        .unwrap();
    a.add_robot(RobotId(2), BedPose::new(900.0, 500.0, 0.0))
        .unwrap();
    b.add_robot(RobotId(2), BedPose::new(900.0, 500.0, 0.0))
        .unwrap();
    b.add_robot(RobotId(1), BedPose::new(500.0, 500.0, 0.0))
        .unwrap();
    let ga = a.robot(RobotId(1)).unwrap();
    assert_eq!(
        ga.left.gain_error,
        b.robot(RobotId(1)).unwrap().left.gain_error
    );
    assert_ne!(ga.left.gain_error, ga.right.gain_error);
    assert!(ga.left.gain_error.abs() <= 0.03 && ga.right.gain_error.abs() <= 0.03);
    assert!(
        world
            .set_gain_error(RobotId(1), Side::Left, f64::NAN)
            .is_err()
    );
}

#[test]
fn watchdog_stops_a_silent_robot() {
    let mut world = exact_world();
    world
        .add_robot(RobotId(1), BedPose::new(1000.0, 900.0, 0.0))
        .unwrap();
    let q = quantise_speed(0.1).command;
    world.apply(&command(1, 0, q, q)).unwrap();
    world.advance_to(240 * MS);
    assert!(world.robot(RobotId(1)).unwrap().is_commanded_to_run());
    let x_at_240 = world.robot(RobotId(1)).unwrap().pose.x_mm;
    world.advance_to(400 * MS);
    let robot = world.robot(RobotId(1)).unwrap();
    assert!(!robot.is_commanded_to_run());
    assert_eq!(robot.stopped, Some(Stopped::Watchdog));
    // It moved for 250 ms exactly, then stood still.
    let v = padtrack_sim::command_speed_m_s(q) * 1000.0;
    assert!((robot.pose.x_mm - (1000.0 + 0.25 * v)).abs() < 1e-9);
    assert!(robot.pose.x_mm > x_at_240);
    let events: Vec<_> = world.drain_events().collect();
    assert_eq!(
        events,
        vec![WorldEvent::WatchdogStop {
            time_ns: 250 * MS,
            robot: RobotId(1)
        }]
    );
}

#[test]
fn bed_edge_stops_and_inward_motion_resumes() {
    let mut world = exact_world();
    world
        .add_robot(RobotId(1), BedPose::new(2200.0, 900.0, 0.0))
        .unwrap();
    let q = quantise_speed(0.1).command;
    let seq = drive(&mut world, command(1, 0, q, q), 3000 * MS);
    let robot = world.robot(RobotId(1)).unwrap();
    assert_eq!(robot.stopped, Some(Stopped::Edge));
    assert!(!robot.is_commanded_to_run());
    let edge = 2480.0 - 85.0;
    assert!(
        robot.pose.x_mm <= edge && robot.pose.x_mm > edge - 0.2,
        "{:?}",
        robot.pose
    );
    assert!(
        world
            .drain_events()
            .any(|e| matches!(e, WorldEvent::EdgeStop { .. }))
    );
    let back = quantise_speed(-0.1).command;
    drive(&mut world, command(1, seq, back, back), 3500 * MS);
    assert!(world.robot(RobotId(1)).unwrap().pose.x_mm < edge - 40.0);
}

#[test]
fn touching_bodies_stop_both_and_report_contact() {
    let mut world = exact_world();
    world
        .add_robot(RobotId(1), BedPose::new(1000.0, 900.0, 0.0))
        .unwrap();
    world
        .add_robot(
            RobotId(2),
            BedPose::new(1400.0, 900.0, std::f64::consts::PI),
        )
        .unwrap();
    let q = quantise_speed(0.1).command;
    let (mut s1, mut s2) = (0, 0);
    while world.time_ns() < 3000 * MS {
        world.apply(&command(1, s1, q, q)).unwrap();
        world.apply(&command(2, s2, q, q)).unwrap();
        s1 += 1;
        s2 += 1;
        world.advance_to(world.time_ns() + 100 * MS);
    }
    let (a, b) = (
        world.robot(RobotId(1)).unwrap(),
        world.robot(RobotId(2)).unwrap(),
    );
    let gap = a.pose.position().distance(&b.pose.position());
    assert!((170.0..170.5).contains(&gap), "centre distance {gap}");
    assert_eq!(a.stopped, Some(Stopped::Contact { other: RobotId(2) }));
    assert_eq!(b.stopped, Some(Stopped::Contact { other: RobotId(1) }));
    assert!(world.drain_events().any(|e| matches!(
        e,
        WorldEvent::Contact {
            robots: (RobotId(1), RobotId(2)),
            ..
        }
    )));
    // Backing away is allowed.
    let back = quantise_speed(-0.1).command;
    world.apply(&command(1, s1, back, back)).unwrap();
    world.advance_to(world.time_ns() + 100 * MS);
    let gap2 = world
        .robot(RobotId(1))
        .unwrap()
        .pose
        .position()
        .distance(&world.robot(RobotId(2)).unwrap().pose.position());
    assert!(gap2 > gap + 5.0);
    // Placement rules.
    assert!(
        world
            .add_robot(RobotId(3), BedPose::new(1000.0, 1000.0, 0.0))
            .is_err()
    );
    assert!(
        world
            .add_robot(RobotId(3), BedPose::new(50.0, 900.0, 0.0))
            .is_err()
    );
    assert!(
        world
            .add_robot(RobotId(1), BedPose::new(600.0, 400.0, 0.0))
            .is_err()
    );
}

#[test]
fn pose_history_is_exact_inside_steps() {
    let mut world = exact_world();
    world
        .add_robot(RobotId(1), BedPose::new(1000.0, 900.0, 0.5))
        .unwrap();
    let cmd = command(
        1,
        0,
        run(WheelDirection::Forward, 9_000),
        run(WheelDirection::Forward, 6_000),
    );
    world.apply(&cmd).unwrap();
    world.advance_to(100 * MS);
    let at_40 = world.pose_at(RobotId(1), 40 * MS).unwrap();
    let at_40_6 = world.pose_at(RobotId(1), 40 * MS + 600_000).unwrap();
    let (v, omega) = world.robot(RobotId(1)).unwrap().velocity(C_D_MM);
    let predicted = advance_pose(at_40, v, omega, 0.0006);
    assert!((predicted.x_mm - at_40_6.x_mm).abs() < 1e-9);
    assert!((predicted.theta_rad - at_40_6.theta_rad).abs() < 1e-12);
    assert!(world.pose_at(RobotId(1), 101 * MS).is_err());
    world.advance_to(400 * MS);
    let err = world.pose_at(RobotId(1), 40 * MS).unwrap_err();
    assert!(err.to_string().contains("not available"), "{err}");
}

#[test]
fn same_seed_same_trajectories() {
    let simulate = |seed: u64| {
        let mut world = World::new(WorldConfig::default(), seed).unwrap();
        for (i, x) in [400.0, 900.0, 1400.0, 1900.0].into_iter().enumerate() {
            world
                .add_robot(RobotId(i as u32), BedPose::new(x, 900.0, 0.4 * i as f64))
                .unwrap();
        }
        for k in 0..40u32 {
            for i in 0..4u32 {
                let l = quantise_speed(0.02 * f64::from((k + i) % 5)).command;
                let r = quantise_speed(0.025 * f64::from((k * 3 + i) % 5)).command;
                world.apply(&command(i, k, l, r)).unwrap();
            }
            world.advance_to(world.time_ns() + 50 * MS);
        }
        world.robots().iter().map(|r| r.pose).collect::<Vec<_>>()
    };
    assert_eq!(simulate(5), simulate(5));
    assert_ne!(simulate(5), simulate(6));
}
