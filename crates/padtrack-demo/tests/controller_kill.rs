//! The library run, checked against the simulator's own state: a killed
//! controller leaves every robot stopped by its watchdog.

// Test code: a failed precondition should abort the test loudly.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use padtrack_demo::DemoConfig;
use padtrack_sim::{Stopped, WorldEvent};
use padtrack_types::StepperCommand;

#[test]
fn killed_controller_robots_are_stopped_by_their_watchdog() {
    let config = DemoConfig {
        duration_s: Some(10.5),
        kill_controller_at_s: Some(9.0),
        ..DemoConfig::new("square", "default", 4)
    };
    let outcome = padtrack_demo::run(&config).expect("demo runs");
    let killed = outcome
        .controller
        .killed_at_ns
        .expect("the controller was killed");
    assert!((9_000_000_000..9_100_000_000).contains(&killed), "{killed}");
    let watchdog = outcome.world_config.watchdog_ns;
    let step = outcome.world_config.step_ns;

    // In the simulator's final state every wheel is at rest and every robot
    // still driving at the kill was stopped by its watchdog.
    let mut driving_at_kill = 0;
    for robot in &outcome.final_status.robots {
        assert_eq!(robot.left.command, StepperCommand::Stop, "{robot:?}");
        assert_eq!(robot.right.command, StepperCommand::Stop, "{robot:?}");
        let last = robot.last_command_ns.expect("commanded before the kill");
        assert!(last < killed);
        let stop = outcome.world.events.iter().find_map(|e| match e {
            WorldEvent::WatchdogStop { time_ns, robot: id } if *id == robot.id => Some(*time_ns),
            _ => None,
        });
        if let Some(stop) = stop {
            driving_at_kill += 1;
            assert_eq!(robot.stopped, Some(Stopped::Watchdog));
            assert!(
                stop - last <= watchdog + step,
                "robot {} stopped {} ns after its last command",
                robot.id,
                stop - last
            );
        }
    }
    assert!(driving_at_kill > 0, "nobody was driving at the kill");
    // And the truth shows it: no wheel turns a watchdog time after the kill.
    for sample in &outcome.world.samples {
        if sample.capture_ns > killed + watchdog + step {
            for r in &sample.robots {
                assert_eq!((r.left_m_s, r.right_m_s), (0.0, 0.0), "{sample:?}");
            }
        }
    }
    let summary = padtrack_demo::summary::Summary::from_outcome(&outcome);
    let kill = summary.controller_kill.expect("the kill is reported");
    assert!(kill.all_stopped_within_watchdog);
    assert_eq!(kill.robots_stopped_by_watchdog.len(), driving_at_kill);
}
