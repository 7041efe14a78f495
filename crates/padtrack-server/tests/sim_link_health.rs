//! A `sim:` source in the daemon's pipeline: what its robots made of the
//! command frames (obeyed, forged, stale) reaches the health snapshot.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::net::UdpSocket;
use std::time::Duration;

use padtrack_geometry::PadGeometry;
use padtrack_protocol::key::LinkKey;
use padtrack_protocol::link::{CommandSigner, LinkSecurity, encode_command, new_session_number};
use padtrack_server::pipeline::{Pipeline, PipelineConfig, Tracking};
use padtrack_server::sim_source::{SimPacing, SimSource};
use padtrack_sim::{Profile, RenderConfig, SimConfig};
use padtrack_types::{BedPose, RobotId, WheelCommand};
use padtrack_vision::{Detector, DetectorConfig, Tracker, TrackerConfig};

#[test]
fn forged_and_stale_frames_are_counted_in_health() {
    let key = LinkKey::generate().unwrap();
    let render = RenderConfig::profile(Profile::Ideal);
    let camera = render.camera;
    let source = SimSource::from_config(
        SimConfig {
            render,
            frame_rate_hz: 50.0,
            ..SimConfig::default()
        },
        &[(RobotId(1), BedPose::new(1200.0, 900.0, 0.0))],
        "ideal",
        "127.0.0.1:0".parse().unwrap(),
        SimPacing::RealTime,
    )
    .unwrap()
    .with_link_security(LinkSecurity::Authenticated(key.clone()));
    let to = source.command_addr().unwrap();
    let tracking = Tracking::from_parts(
        Detector::new(camera, PadGeometry::default(), DetectorConfig::default()).unwrap(),
        Tracker::new(TrackerConfig::default(), &[]).unwrap(),
    );
    let pipeline = Pipeline::start(
        Box::new(source),
        tracking,
        Vec::new(),
        PipelineConfig::default(),
    )
    .unwrap();
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut genuine = CommandSigner::with_session(key, new_session_number().unwrap());
    let stop = WheelCommand::stop(RobotId(1), 0);
    let first = genuine.frame(&stop).unwrap();
    for _ in 0..10 {
        sender
            .send_to(genuine.frame(&stop).unwrap().as_slice(), to)
            .unwrap();
        sender.send_to(&encode_command(&stop).unwrap(), to).unwrap(); // unauthenticated
        sender.send_to(first.as_slice(), to).unwrap(); // a replay
        std::thread::sleep(Duration::from_millis(20));
    }
    // Frames keep coming at 50 Hz: wait until the last commands were read.
    let mut link = None;
    for _ in 0..100 {
        std::thread::sleep(Duration::from_millis(20));
        link = pipeline.health().robot_link;
        if link.is_some_and(|l| l.accepted + l.forged + l.stale >= 30) {
            break;
        }
    }
    let report = pipeline.join();
    let link = link.expect("a sim: source reports its link");
    assert_eq!(
        (link.accepted, link.forged, link.stale),
        (10, 10, 10),
        "{link:?}"
    );
    assert_eq!(link.sessions, 1);
    let json = serde_json::to_value(&report.health).unwrap();
    assert_eq!(json["robot_link"]["forged"], 10);
}
