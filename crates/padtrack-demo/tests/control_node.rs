//! The controller node on its own: its commands are authenticated in a
//! session of their own, and when the pose datagrams come from a new daemon
//! session (the daemon, and with it a simulator's robots, restarted) it
//! starts a new, higher link session, which restarted robots take at once;
//! a node started before the daemon is taken by its fresh robots too.

// Test code: a failed precondition should abort the test loudly.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::net::UdpSocket;
use std::time::Duration;

use padtrack_control::{ControllerConfig, Formation};
use padtrack_demo::control_node::{ControlNode, ControlNodeConfig};
use padtrack_protocol::datagram::{DatagramEncoder, RobotEntry};
use padtrack_protocol::key::LinkKey;
use padtrack_protocol::link::{
    CommandFilter, LinkSecurity, WireFrame, parse_frame, session_floor_now,
};

const PERIOD_NS: u64 = 40_000_000;

fn robots(ids: &[padtrack_types::RobotId]) -> Vec<RobotEntry> {
    ids.iter()
        .enumerate()
        .map(|(i, id)| RobotEntry {
            id: id.0,
            name: None,
            x_mm: 500.0 + 400.0 * i as f64,
            y_mm: 600.0,
            theta_rad: 0.3,
            u_px: 100.0,
            v_px: 100.0,
            quality: 1.0,
            covariance: None,
            predicted: false,
        })
        .collect()
}

/// Sends one frame's datagram and collects the command frames it causes.
fn step(
    daemon: &mut DatagramEncoder,
    frame: u64,
    entries: &[RobotEntry],
    node: &ControlNode,
    robots_socket: &UdpSocket,
    expected: usize,
) -> Vec<Vec<u8>> {
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    for d in daemon
        .encode(frame, frame * PERIOD_NS, 1 + frame, entries)
        .unwrap()
    {
        sender.send_to(&d, node.pose_addr()).unwrap();
    }
    let mut frames = Vec::new();
    let mut buffer = [0u8; 64];
    while frames.len() < expected {
        let n = robots_socket
            .recv(&mut buffer)
            .expect("a command frame in time");
        frames.push(buffer[..n].to_vec());
    }
    frames
}

#[test]
fn a_restarted_daemon_starts_a_new_link_session() {
    let key = LinkKey::generate().unwrap();
    let formation = Formation::preset("square").unwrap();
    let ids = formation.robots();
    let robots_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    robots_socket
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let node = ControlNode::start(
        ControlNodeConfig {
            formation,
            controller: ControllerConfig {
                command_interval_ns: PERIOD_NS / 2,
                ..ControllerConfig::default()
            },
            start_ns: 0,
            kill_at_ns: None,
            link: LinkSecurity::Authenticated(key.clone()),
            publish_key: None,
        },
        robots_socket.local_addr().unwrap(),
        None,
        None,
    )
    .unwrap();
    let entries = robots(&ids);
    // The node was started before these robots (and their daemon).
    std::thread::sleep(Duration::from_millis(5));
    let mut robots = CommandFilter::new(LinkSecurity::Authenticated(key))
        .for_robots(ids.clone())
        .with_session_floor(session_floor_now());
    let session_of = |frame: &[u8]| match parse_frame(frame).unwrap() {
        WireFrame::Sealed(s) => s.session(),
        WireFrame::Plain(_) => panic!("an unauthenticated frame"),
    };

    let mut first_daemon = DatagramEncoder::new(111, None);
    let mut first_sessions = Vec::new();
    for frame in 0..5 {
        for f in step(
            &mut first_daemon,
            frame,
            &entries,
            &node,
            &robots_socket,
            ids.len(),
        ) {
            first_sessions.push(session_of(&f));
            assert!(robots.receive(&f).is_ok());
        }
    }
    first_sessions.dedup();
    assert_eq!(first_sessions.len(), 1, "one session while the daemon runs");

    // The daemon restarts: a new datagram session.
    let mut second_daemon = DatagramEncoder::new(222, None);
    let after = step(
        &mut second_daemon,
        5,
        &entries,
        &node,
        &robots_socket,
        ids.len(),
    );
    for f in &after {
        assert!(session_of(f) > first_sessions[0], "a higher link session");
        let accepted = robots.receive(f).unwrap();
        assert!(accepted.new_session);
        assert_eq!(accepted.command.seq, 1);
    }
    let log = node.finish().unwrap();
    assert_eq!((log.daemon_sessions, log.link_sessions), (2, 2));
    assert_eq!(robots.counters.sessions, 2 * ids.len() as u64);
}

/// A robot the tracker only predicts (its pad hidden) is stopped once its
/// last measurement is older than the pose timeout, unless the node's
/// controller uses predictions (`padtrack demo --use-predictions`): then
/// the predictions keep it driven.
#[test]
fn predictions_drive_a_robot_only_when_the_controller_uses_them() {
    use padtrack_control::controller::StopReason;
    let formation = Formation::preset("triangle").unwrap();
    let ids = formation.robots();
    // Measured for 3 frames, then only predicted for 12 (480 ms: past the
    // 200 ms pose timeout, inside the tracker's 0.5 s coast).
    const MEASURED_FRAMES: u64 = 3;
    const FRAMES: u64 = 15;
    let run = |use_predictions: bool| {
        let key = LinkKey::generate().unwrap();
        let robots_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        robots_socket
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let node = ControlNode::start(
            ControlNodeConfig {
                formation: formation.clone(),
                controller: ControllerConfig {
                    command_interval_ns: PERIOD_NS / 2,
                    use_predictions,
                    ..ControllerConfig::default()
                },
                start_ns: 0,
                kill_at_ns: None,
                link: LinkSecurity::Authenticated(key),
                publish_key: None,
            },
            robots_socket.local_addr().unwrap(),
            None,
            None,
        )
        .unwrap();
        let mut daemon = DatagramEncoder::new(7, None);
        let measured = robots(&ids);
        let mut predicted = measured.clone();
        for entry in &mut predicted {
            entry.predicted = true;
        }
        for frame in 0..FRAMES {
            let entries = if frame < MEASURED_FRAMES {
                &measured
            } else {
                &predicted
            };
            step(
                &mut daemon,
                frame,
                entries,
                &node,
                &robots_socket,
                ids.len(),
            );
        }
        node.finish().unwrap()
    };
    let ignoring = run(false);
    let last = ignoring.steps.last().unwrap();
    assert_eq!(last.robots.len(), ids.len());
    for robot in &last.robots {
        assert_eq!(robot.stopped, Some(StopReason::PoseTimeout), "{robot:?}");
        assert_eq!(
            (robot.wheels.left_mm_s, robot.wheels.right_mm_s),
            (0.0, 0.0)
        );
    }
    // Predictions are never listed as received measurements.
    assert!(
        ignoring.steps[MEASURED_FRAMES as usize..]
            .iter()
            .all(|s| s.received.is_empty())
    );

    let using = run(true);
    let last = using.steps.last().unwrap();
    for robot in &last.robots {
        assert_eq!(robot.stopped, None, "{robot:?}");
        assert!(
            robot.wheels.left_mm_s != 0.0 || robot.wheels.right_mm_s != 0.0,
            "{robot:?}"
        );
    }
}
