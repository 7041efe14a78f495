//! What authentication costs on the robot link: one command frame made and
//! checked with and without its HMAC-SHA-256 tag, against one step of the
//! formation controller for four robots (the work the tag rides on).
//!
//! `cargo bench -p padtrack-server --bench link`

#![allow(clippy::expect_used)] // a bench set-up failure should abort the bench

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use padtrack_control::{Controller, ControllerConfig, Formation};
use padtrack_protocol::key::LinkKey;
use padtrack_protocol::link::{
    CommandFilter, CommandSigner, LinkSecurity, encode_authenticated, encode_command,
    session_number,
};
use padtrack_types::{
    BedPose, PixelPoint, RobotId, RobotPose, StepperCommand, WheelCommand, WheelDirection,
};

/// One control period at 25 frames/s, ns.
const PERIOD_NS: u64 = 40_000_000;

fn command(seq: u32) -> WheelCommand {
    WheelCommand {
        robot: RobotId(3),
        seq,
        left: StepperCommand::Run {
            direction: WheelDirection::Forward,
            interval_t: 9000,
        },
        right: StepperCommand::Run {
            direction: WheelDirection::Backward,
            interval_t: 12_000,
        },
    }
}

fn key() -> LinkKey {
    LinkKey::from_bytes([0x5C; 32])
}

fn frames(c: &mut Criterion) {
    let mut group = c.benchmark_group("link");
    let session = session_number(1_765_532_400_123, 7);
    let key = key();
    group.bench_function("encode_unauthenticated", |b| {
        let mut seq = 0u32;
        b.iter(|| {
            seq = seq.wrapping_add(1);
            black_box(encode_command(&command(seq)).expect("encodes"))
        });
    });
    group.bench_function("encode_authenticated", |b| {
        let mut seq = 0u32;
        b.iter(|| {
            seq = seq.wrapping_add(1);
            black_box(encode_authenticated(&key, session, &command(seq)).expect("encodes"))
        });
    });
    group.bench_function("send_and_receive_unauthenticated", |b| {
        let mut signer = CommandSigner::new(LinkSecurity::Insecure).expect("signer");
        let mut robot = CommandFilter::new(LinkSecurity::Insecure);
        let mut seq = 0u32;
        b.iter(|| {
            seq = seq.wrapping_add(1);
            let frame = signer.frame(&command(seq)).expect("frame");
            black_box(robot.receive(frame.as_slice()).is_ok())
        });
    });
    group.bench_function("send_and_receive_authenticated", |b| {
        let mut signer = CommandSigner::with_session(key.clone(), session);
        let mut robot = CommandFilter::new(LinkSecurity::Authenticated(key.clone()));
        b.iter(|| {
            let frame = signer.frame(&command(0)).expect("frame");
            black_box(robot.receive(frame.as_slice()).is_ok())
        });
    });
    group.finish();
}

/// The formation controller's step for the square's four robots, with
/// their unauthenticated frames: the rest of a control step.
fn control_step(c: &mut Criterion) {
    let formation = Formation::preset("square").expect("preset");
    let ids = formation.robots();
    let starts = [
        BedPose::new(500.0, 250.0, 0.5),
        BedPose::new(1900.0, 300.0, 2.5),
        BedPose::new(600.0, 1600.0, -1.0),
        BedPose::new(1800.0, 1550.0, -2.8),
    ];
    let config = ControllerConfig {
        command_interval_ns: PERIOD_NS / 2,
        ..ControllerConfig::default()
    };
    let mut controller = Controller::new(formation, config, 0).expect("controller");
    let mut t = 0u64;
    c.bench_function("control_step_square_4_robots", |b| {
        b.iter(|| {
            t += PERIOD_NS;
            let poses: Vec<RobotPose> = ids
                .iter()
                .zip(&starts)
                .map(|(id, pose)| RobotPose {
                    id: Some(*id),
                    name: None,
                    pose: *pose,
                    pixel: PixelPoint::new(0.0, 0.0),
                    quality: 1.0,
                    capture_ns: t,
                    covariance: None,
                    predicted: false,
                })
                .collect();
            let out = controller.step(t, &poses).expect("a command batch");
            for command in &out.commands {
                black_box(encode_command(command).expect("encodes"));
            }
            black_box(out.commands.len())
        });
    });
}

criterion_group!(benches, frames, control_step);
criterion_main!(benches);
