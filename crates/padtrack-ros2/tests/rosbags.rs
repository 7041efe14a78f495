//! What padtrack encodes, decoded by a CDR implementation not written
//! here: the Python `rosbags` package (pure Python, ROS 2 Jazzy's message
//! definitions, its own CDR deserialiser and serialiser and RIHS01 hasher),
//! installed by scripts/setup into target/pyvenv.
//!
//! For every message rosbags must (1) decode exactly the values encoded,
//! (2) re-serialise them to exactly padtrack's bytes (so both agree on
//! every alignment gap) and (3) compute the same type hash.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use padtrack_ros2::convert::{bed_pose_to_ros, covariance_to_ros, yaw_to_quaternion};
use padtrack_ros2::msg::{
    CameraInfo, CompressedImage, HEALTH_MSG_DEFINITION, Header, Health, HealthLevel, Message,
    Point, Pose, PoseArray, PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion,
    RegionOfInterest, TfMessage, Time, Transform, TransformStamped, Twist, Vector3,
};
use padtrack_types::{BedPose, PoseCovariance};
use serde_json::{Value, json};

/// The venv's interpreter (`PADTRACK_PYTHON` overrides it), checked to
/// import rosbags; fails naming scripts/setup without it.
fn python_with_rosbags() -> PathBuf {
    let python = std::env::var_os("PADTRACK_PYTHON").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/pyvenv/bin/python3"),
        PathBuf::from,
    );
    let ok = Command::new(&python)
        .args(["-c", "import rosbags.typesys"])
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        ok,
        "{}: no Python with the `rosbags` package; run scripts/setup (or set PADTRACK_PYTHON)",
        python.display()
    );
    python
}

/// A float as the Python side writes it: its bits.
fn f(value: f64) -> Value {
    json!(format!("f64:{:016x}", value.to_bits()))
}

fn floats(values: &[f64]) -> Value {
    Value::Array(values.iter().copied().map(f).collect())
}

trait Json {
    fn json(&self) -> Value;
}

impl Json for Time {
    fn json(&self) -> Value {
        json!({"sec": self.sec, "nanosec": self.nanosec})
    }
}
impl Json for Header {
    fn json(&self) -> Value {
        json!({"stamp": self.stamp.json(), "frame_id": self.frame_id})
    }
}
impl Json for Point {
    fn json(&self) -> Value {
        json!({"x": f(self.x), "y": f(self.y), "z": f(self.z)})
    }
}
impl Json for Vector3 {
    fn json(&self) -> Value {
        json!({"x": f(self.x), "y": f(self.y), "z": f(self.z)})
    }
}
impl Json for Quaternion {
    fn json(&self) -> Value {
        json!({"x": f(self.x), "y": f(self.y), "z": f(self.z), "w": f(self.w)})
    }
}
impl Json for Pose {
    fn json(&self) -> Value {
        json!({"position": self.position.json(), "orientation": self.orientation.json()})
    }
}
impl Json for PoseStamped {
    fn json(&self) -> Value {
        json!({"header": self.header.json(), "pose": self.pose.json()})
    }
}
impl Json for PoseArray {
    fn json(&self) -> Value {
        let poses: Vec<Value> = self.poses.iter().map(Json::json).collect();
        json!({"header": self.header.json(), "poses": poses})
    }
}
impl Json for PoseWithCovariance {
    fn json(&self) -> Value {
        json!({"pose": self.pose.json(), "covariance": floats(&self.covariance)})
    }
}
impl Json for PoseWithCovarianceStamped {
    fn json(&self) -> Value {
        json!({"header": self.header.json(), "pose": self.pose.json()})
    }
}
impl Json for Transform {
    fn json(&self) -> Value {
        json!({"translation": self.translation.json(), "rotation": self.rotation.json()})
    }
}
impl Json for TransformStamped {
    fn json(&self) -> Value {
        json!({
            "header": self.header.json(),
            "child_frame_id": self.child_frame_id,
            "transform": self.transform.json(),
        })
    }
}
impl Json for TfMessage {
    fn json(&self) -> Value {
        let transforms: Vec<Value> = self.transforms.iter().map(Json::json).collect();
        json!({"transforms": transforms})
    }
}
impl Json for Twist {
    fn json(&self) -> Value {
        json!({"linear": self.linear.json(), "angular": self.angular.json()})
    }
}
impl Json for RegionOfInterest {
    fn json(&self) -> Value {
        json!({
            "x_offset": self.x_offset, "y_offset": self.y_offset,
            "height": self.height, "width": self.width, "do_rectify": self.do_rectify,
        })
    }
}
impl Json for CameraInfo {
    fn json(&self) -> Value {
        json!({
            "header": self.header.json(),
            "height": self.height, "width": self.width,
            "distortion_model": self.distortion_model,
            "d": floats(&self.d), "k": floats(&self.k), "r": floats(&self.r), "p": floats(&self.p),
            "binning_x": self.binning_x, "binning_y": self.binning_y,
            "roi": self.roi.json(),
        })
    }
}
impl Json for CompressedImage {
    fn json(&self) -> Value {
        json!({"header": self.header.json(), "format": self.format, "data": self.data})
    }
}
impl Json for Health {
    fn json(&self) -> Value {
        json!({
            "header": self.header.json(),
            "level": self.level as u8,
            "message": self.message,
            "frame_rate_hz": f(self.frame_rate_hz),
            "robots_tracked": self.robots_tracked,
            "robots_predicted": self.robots_predicted,
            "frames_processed": self.frames_processed,
            "frames_dropped": self.frames_dropped,
        })
    }
}

/// One message to hand to rosbags: its type, bytes, hash and fields.
struct Case {
    type_name: &'static str,
    bytes: Vec<u8>,
    hash: String,
    fields: Value,
}

fn case<M: Message + Json>(message: &M) -> Case {
    Case {
        type_name: M::type_name(),
        bytes: message.encode(),
        hash: M::type_hash().to_string(),
        fields: message.json(),
    }
}

fn header(frame_id: &str, n: i32) -> Header {
    Header {
        stamp: Time {
            sec: 1_766_000_000 + n,
            nanosec: 123_456_789 + n as u32,
        },
        frame_id: frame_id.into(),
    }
}

/// A pose per index, all fields distinct (odd lengths of frame ids below
/// put the doubles at every alignment gap).
fn pose(i: usize) -> Pose {
    bed_pose_to_ros(&BedPose::new(
        12.5 * i as f64 - 400.0,
        1000.0 / (i as f64 + 3.0),
        (i as f64 * 0.37) % 6.0 - 3.0,
    ))
}

fn transform(i: usize) -> TransformStamped {
    let p = pose(i);
    TransformStamped {
        header: header(&"b".repeat(i % 4 + 1), i as i32),
        child_frame_id: format!("robot_{i}"),
        transform: Transform {
            translation: Vector3 {
                x: p.position.x,
                y: p.position.y,
                z: 0.0,
            },
            rotation: p.orientation,
        },
    }
}

fn cases() -> Vec<Case> {
    let covariance = PoseCovariance([[4.0, 1.0, 0.02], [1.0, 9.0, -0.03], [0.02, -0.03, 0.0004]]);
    vec![
        case(&Time {
            sec: -5,
            nanosec: 999_999_999,
        }),
        case(&header("bed", 0)),
        case(&Point {
            x: 1.0,
            y: -2.5,
            z: 1e-300,
        }),
        case(&yaw_to_quaternion(2.0)),
        case(&pose(7)),
        case(&PoseStamped {
            header: header("bed", 1),
            pose: pose(1),
        }),
        case(&PoseStamped {
            header: header("odd_frame", 2),
            pose: pose(2),
        }),
        case(&PoseArray {
            header: header("bed", 3),
            poses: vec![],
        }),
        case(&PoseArray {
            header: header("bedx", 4),
            poses: (0..200).map(pose).collect(),
        }),
        case(&PoseWithCovariance {
            pose: pose(5),
            covariance: covariance_to_ros(&covariance, "r5").unwrap(),
        }),
        case(&PoseWithCovarianceStamped {
            header: header("bed", 6),
            pose: PoseWithCovariance {
                pose: pose(6),
                covariance: std::array::from_fn(|i| i as f64 * 0.5 - 3.0),
            },
        }),
        case(&transform(3).transform),
        case(&transform(8)),
        case(&TfMessage { transforms: vec![] }),
        case(&TfMessage {
            transforms: (0..9).map(transform).collect(),
        }),
        case(&Twist {
            linear: Vector3 {
                x: 0.2,
                y: 0.0,
                z: 0.0,
            },
            angular: Vector3 {
                x: 0.0,
                y: 0.0,
                z: -1.25,
            },
        }),
        case(&RegionOfInterest {
            x_offset: 1,
            y_offset: 2,
            height: 3,
            width: 4,
            do_rectify: true,
        }),
        case(&CameraInfo {
            header: header("camera_optical", 9),
            height: 576,
            width: 768,
            distortion_model: "plumb_bob".into(),
            d: vec![-0.21, 0.05, 0.001, -0.0005, 0.0],
            k: [610.0, 0.0, 384.5, 0.0, 612.0, 288.25, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                600.0, 0.0, 380.0, 0.0, 0.0, 601.0, 290.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
            binning_x: 1,
            binning_y: 2,
            roi: RegionOfInterest {
                x_offset: 10,
                y_offset: 20,
                height: 100,
                width: 200,
                do_rectify: false,
            },
        }),
        case(&CameraInfo {
            distortion_model: "equidistant".into(),
            ..CameraInfo::default()
        }),
        case(&CompressedImage {
            header: header("camera_optical", 10),
            format: "jpeg".into(),
            data: (0..10_007u32).map(|i| (i * 31 % 251) as u8).collect(),
        }),
        case(&CompressedImage::default()),
        case(&Health {
            header: header("bed", 11),
            level: HealthLevel::Warn,
            message: "2 robots coasting".into(),
            frame_rate_hz: 499.75,
            robots_tracked: 4,
            robots_predicted: 2,
            frames_processed: 1 << 40,
            frames_dropped: 17,
        }),
    ]
}

#[test]
fn rosbags_decodes_every_message_padtrack_encodes() {
    let python = python_with_rosbags();
    let dir = tempfile::tempdir().unwrap();
    let cases = cases();
    let entries: Vec<Value> = cases
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let file = format!("{i:02}.cdr");
            std::fs::write(dir.path().join(&file), &c.bytes).unwrap();
            json!({"file": file, "type": c.type_name})
        })
        .collect();
    let manifest = dir.path().join("manifest.json");
    std::fs::write(
        &manifest,
        json!({"health_msg": HEALTH_MSG_DEFINITION, "messages": entries}).to_string(),
    )
    .unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/rosbags_decode.py");
    let output = Command::new(&python)
        .arg(&script)
        .arg(&manifest)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "rosbags failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let results: Vec<Value> = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(results.len(), cases.len());
    for (c, result) in cases.iter().zip(&results) {
        let what = format!("{} ({})", c.type_name, result["file"]);
        assert_eq!(
            result["fields"], c.fields,
            "{what}: rosbags decoded other values"
        );
        let hex: String = c.bytes.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(
            result["reencoded"].as_str(),
            Some(hex.as_str()),
            "{what}: rosbags serialises the same values to other bytes"
        );
        assert_eq!(
            result["hash"].as_str(),
            Some(c.hash.as_str()),
            "{what}: type hash"
        );
    }
}

#[test]
fn padtrack_decodes_what_rosbags_serialises() {
    // The other direction: bytes written by rosbags (its re-serialisation
    // of each message) decode here to the original message.
    let python = python_with_rosbags();
    let dir = tempfile::tempdir().unwrap();
    let original = PoseArray {
        header: header("bedxyz", 1),
        poses: (0..3).map(pose).collect(),
    };
    let script = dir.path().join("write.py");
    std::fs::write(
        &script,
        r#"
import sys
import numpy as np
from rosbags.typesys import Stores, get_typestore
ts = get_typestore(Stores.ROS2_JAZZY)
m = ts.types
poses = [m['geometry_msgs/msg/Pose'](
    position=m['geometry_msgs/msg/Point'](x=float(a), y=float(b), z=0.0),
    orientation=m['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=float(c), w=float(d)))
    for a, b, c, d in (map(float, line.split()) for line in sys.stdin if line.strip())]
header = m['std_msgs/msg/Header'](
    stamp=m['builtin_interfaces/msg/Time'](sec=int(sys.argv[1]), nanosec=int(sys.argv[2])),
    frame_id=sys.argv[3])
msg = m['geometry_msgs/msg/PoseArray'](header=header, poses=poses)
sys.stdout.buffer.write(bytes(ts.serialize_cdr(msg, 'geometry_msgs/msg/PoseArray')))
"#,
    )
    .unwrap();
    let stdin: String = original
        .poses
        .iter()
        .map(|p| {
            format!(
                "{:?} {:?} {:?} {:?}\n",
                p.position.x, p.position.y, p.orientation.z, p.orientation.w
            )
        })
        .collect();
    let mut child = Command::new(&python)
        .arg(&script)
        .arg(original.header.stamp.sec.to_string())
        .arg(original.header.stamp.nanosec.to_string())
        .arg(&original.header.frame_id)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::Write;
        child
            .stdin
            .take()
            .unwrap()
            .write_all(stdin.as_bytes())
            .unwrap();
    }
    let output = child.wait_with_output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(PoseArray::decode(&output.stdout).unwrap(), original);
}
