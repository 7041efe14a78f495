//! The CDR layout byte by byte, and the decoder against hostile input.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use padtrack_ros2::Error;
use padtrack_ros2::msg::{
    CameraInfo, Header, Message, Point, Pose, PoseArray, PoseStamped, Quaternion, TfMessage, Time,
};

fn pose_stamped(frame_id: &str) -> PoseStamped {
    PoseStamped {
        header: Header {
            stamp: Time {
                sec: 0x0102_0304,
                nanosec: 0x0506_0708,
            },
            frame_id: frame_id.into(),
        },
        pose: Pose {
            position: Point {
                x: 1.5,
                y: -2.25,
                z: 0.0,
            },
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.5,
                w: 0.75,
            },
        },
    }
}

#[test]
fn doubles_align_to_8_counted_from_after_the_encapsulation_header() {
    // header 4 | sec 4 | nanosec 4 | len 4 | "bedx\0" 5 | pad 3 | 7 × f64
    let bytes = pose_stamped("bedx").encode();
    assert_eq!(bytes[..4], [0x00, 0x01, 0x00, 0x00], "CDR_LE header");
    let payload = &bytes[4..];
    assert_eq!(payload[..4], 0x0102_0304i32.to_le_bytes());
    assert_eq!(payload[4..8], 0x0506_0708u32.to_le_bytes());
    assert_eq!(payload[8..12], 5u32.to_le_bytes(), "length counts the NUL");
    assert_eq!(&payload[12..17], b"bedx\0");
    assert_eq!(payload[17..24], [0; 7][..7], "padding to payload offset 24");
    assert_eq!(
        payload[24..32],
        1.5f64.to_le_bytes(),
        "x at payload offset 24"
    );
    assert_eq!(payload[32..40], (-2.25f64).to_le_bytes());
    assert_eq!(payload.len(), 24 + 7 * 8);
    // With "bed" the string ends at 16, already aligned: no padding.
    let aligned = pose_stamped("bed").encode();
    assert_eq!(aligned.len(), 4 + 16 + 7 * 8);
    assert_eq!(aligned[4 + 16..4 + 24], 1.5f64.to_le_bytes());
}

#[test]
fn every_message_decodes_to_itself() {
    let original = pose_stamped("bed");
    assert_eq!(PoseStamped::decode(&original.encode()).unwrap(), original);
    let array = PoseArray {
        header: original.header.clone(),
        poses: vec![original.pose; 5],
    };
    assert_eq!(PoseArray::decode(&array.encode()).unwrap(), array);
    let info = CameraInfo {
        distortion_model: "plumb_bob".into(),
        d: vec![0.1, -0.2, 0.0, 0.0, 0.01],
        k: std::array::from_fn(|i| i as f64),
        ..CameraInfo::default()
    };
    assert_eq!(CameraInfo::decode(&info.encode()).unwrap(), info);
}

fn problem(result: Result<impl std::fmt::Debug, Error>) -> String {
    result.unwrap_err().to_string()
}

#[test]
fn every_truncation_is_an_error_naming_the_type() {
    let bytes = pose_stamped("bed").encode();
    for len in 0..bytes.len() {
        let err = problem(PoseStamped::decode(&bytes[..len]));
        assert!(
            err.contains("geometry_msgs/msg/PoseStamped"),
            "cut at {len}: {err}"
        );
    }
}

#[test]
fn a_sequence_count_the_payload_cannot_hold_is_refused_before_allocating() {
    // An empty TFMessage, then its count overwritten with 2³² − 1.
    let mut bytes = TfMessage::default().encode();
    bytes[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
    let err = problem(TfMessage::decode(&bytes));
    assert!(err.contains("sequence of 4294967295 elements"), "{err}");
    let mut array = PoseArray::default().encode();
    let count_at = array.len() - 4;
    array[count_at..].copy_from_slice(&1000u32.to_le_bytes());
    let err = problem(PoseArray::decode(&array));
    assert!(err.contains("needs at least 56000 bytes"), "{err}");
}

#[test]
fn malformed_payloads_are_refused_with_what_is_wrong() {
    let good = pose_stamped("bed").encode();

    let mut encapsulation = good.clone();
    encapsulation[1] = 0x07;
    assert!(problem(PoseStamped::decode(&encapsulation)).contains("encapsulation 0007"));

    let mut no_nul = good.clone();
    no_nul[4 + 15] = b'x';
    assert!(problem(PoseStamped::decode(&no_nul)).contains("does not end with a NUL"));

    let mut not_utf8 = good.clone();
    not_utf8[4 + 12] = 0xff;
    assert!(problem(PoseStamped::decode(&not_utf8)).contains("not UTF-8"));

    let mut trailing = good.clone();
    trailing.extend_from_slice(&[0; 8]);
    assert!(problem(PoseStamped::decode(&trailing)).contains("8 bytes follow the end"));
    // Up to 3 bytes of padding are what writers may add.
    let mut padded = good.clone();
    padded.extend_from_slice(&[0; 3]);
    assert!(PoseStamped::decode(&padded).is_ok());

    let mut roi_flag = CameraInfo::default().encode();
    let last = roi_flag.len() - 1;
    roi_flag[last] = 2;
    assert!(problem(CameraInfo::decode(&roi_flag)).contains("boolean byte is 2"));
}

#[test]
fn big_endian_payloads_decode_too() {
    let mut bytes = vec![0x00, 0x00, 0x00, 0x00];
    bytes.extend_from_slice(&7i32.to_be_bytes());
    bytes.extend_from_slice(&9u32.to_be_bytes());
    assert_eq!(Time::decode(&bytes).unwrap(), Time { sec: 7, nanosec: 9 });
}

/// Decodes `bytes` as every message type; each may fail, none may panic.
fn decode_as_everything(bytes: &[u8]) {
    use padtrack_ros2::msg::{
        CompressedImage, Health, PoseWithCovarianceStamped, RegionOfInterest, TransformStamped,
        Twist,
    };
    let _ = Time::decode(bytes);
    let _ = Header::decode(bytes);
    let _ = PoseStamped::decode(bytes);
    let _ = PoseArray::decode(bytes);
    let _ = PoseWithCovarianceStamped::decode(bytes);
    let _ = TransformStamped::decode(bytes);
    let _ = TfMessage::decode(bytes);
    let _ = Twist::decode(bytes);
    let _ = RegionOfInterest::decode(bytes);
    let _ = CameraInfo::decode(bytes);
    let _ = CompressedImage::decode(bytes);
    let _ = Health::decode(bytes);
}

#[test]
fn corrupted_payloads_never_panic() {
    let seeds = [
        pose_stamped("bedx").encode(),
        PoseArray {
            header: Header::default(),
            poses: vec![Pose::default(); 3],
        }
        .encode(),
        CameraInfo {
            d: vec![1.0; 5],
            ..CameraInfo::default()
        }
        .encode(),
        TfMessage::default().encode(),
    ];
    // xorshift64: a fixed, dependency-free sequence of corruptions.
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for seed in &seeds {
        decode_as_everything(seed);
        for _ in 0..2000 {
            let mut bytes = seed.clone();
            for _ in 0..1 + next() % 4 {
                let at = (next() % bytes.len() as u64) as usize;
                bytes[at] = next() as u8;
            }
            decode_as_everything(&bytes);
        }
    }
}
