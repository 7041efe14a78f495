//! The robot link against an implementation we did not write: the frames
//! in tests/data/link_vectors.json were computed by
//! tests/data/make_link_vectors.py with Python's standard library alone
//! (struct, binascii.crc_hqx, hmac, hashlib). They are the test vectors of
//! docs/protocol.md, so firmware checked against them interoperates.

// Test code: a failed expectation is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use padtrack_protocol::key::{KEY_BYTES, LinkKey};
use padtrack_protocol::link::{
    CommandFilter, LinkSecurity, WireFrame, decode_command, encode_authenticated, encode_command,
    parse_frame, session_number,
};
use padtrack_types::{RobotId, StepperCommand, WheelCommand, WheelDirection};
use serde_json::Value;

fn vectors() -> Vec<Value> {
    let v: Value = serde_json::from_str(include_str!("data/link_vectors.json")).unwrap();
    v["link_frames"].as_array().unwrap().clone()
}

fn unhex(text: &str) -> Vec<u8> {
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&text[i..i + 2], 16).unwrap())
        .collect()
}

fn wheel(v: &Value) -> StepperCommand {
    let t = u16::try_from(v["interval_t"].as_u64().unwrap()).unwrap();
    match v["mode"].as_str().unwrap() {
        "stop" => StepperCommand::Stop,
        "forward" => StepperCommand::Run {
            direction: WheelDirection::Forward,
            interval_t: t,
        },
        "backward" => StepperCommand::Run {
            direction: WheelDirection::Backward,
            interval_t: t,
        },
        other => panic!("mode {other}"),
    }
}

fn command(v: &Value) -> WheelCommand {
    WheelCommand {
        robot: RobotId(u32::try_from(v["robot"].as_u64().unwrap()).unwrap()),
        seq: u32::try_from(v["seq"].as_u64().unwrap()).unwrap(),
        left: wheel(&v["left"]),
        right: wheel(&v["right"]),
    }
}

#[test]
fn authenticated_frames_match_the_python_reference_byte_for_byte() {
    let mut checked = 0;
    for v in vectors().iter().filter(|v| v["version"] == 2) {
        let key: [u8; KEY_BYTES] = unhex(v["key"].as_str().unwrap()).try_into().unwrap();
        let key = LinkKey::from_bytes(key);
        let session: u64 = v["session"].as_str().unwrap().parse().unwrap();
        assert_eq!(
            format!("{session:016x}"),
            v["session_hex"].as_str().unwrap()
        );
        let expected = unhex(v["frame"].as_str().unwrap());
        let c = command(v);
        let ours = encode_authenticated(&key, session, &c).unwrap();
        assert_eq!(ours.to_vec(), expected, "{}", v["name"]);
        // And the receiving side takes the reference bytes.
        let WireFrame::Sealed(sealed) = parse_frame(&expected).unwrap() else {
            panic!("{}: not a version-2 frame", v["name"]);
        };
        assert!(sealed.verify(&key));
        assert_eq!(sealed.session(), session);
        assert_eq!(sealed.command().unwrap(), c);
        let mut robot = CommandFilter::new(LinkSecurity::Authenticated(key));
        assert_eq!(robot.receive(&expected).unwrap().command, c);
        checked += 1;
    }
    assert_eq!(checked, 3);
}

#[test]
fn the_session_number_of_the_first_vector_is_its_start_time_and_random_bits() {
    let first = &vectors()[0];
    let session: u64 = first["session"].as_str().unwrap().parse().unwrap();
    assert_eq!(session, session_number(1_765_532_400_123, 0xABCDE));
}

#[test]
fn the_unauthenticated_frame_matches_the_python_reference() {
    let v = vectors().into_iter().find(|v| v["version"] == 1).unwrap();
    let expected = unhex(v["frame"].as_str().unwrap());
    assert_eq!(encode_command(&command(&v)).unwrap().to_vec(), expected);
    assert_eq!(decode_command(&expected).unwrap(), command(&v));
}
