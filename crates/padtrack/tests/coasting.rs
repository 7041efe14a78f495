//! Issue 16 end to end: a robot hidden for 0.32 s in a recorded video is
//! coasted by `record` and `replay` (`--jsonl` lines flag its predictions
//! and carry every pose's covariance), and the replayed recording holds
//! the covariances and predictions on its companion channel
//! `/padtrack/poses/covariance`, read back by padtrack's own reader and by
//! the Python mcap reader, while the robot's pose topic keeps measurements
//! only.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;
use std::process::{Command, Output};

use padtrack_mcap::McapFile;
use padtrack_mcap::poses::read_robot_poses;
use padtrack_types::RobotId;
use serde_json::Value;

/// Frames the robot is seen in before it is hidden, and after.
const SEEN_FRAMES: usize = 6;
/// Frames it is hidden in: 8 at 25 Hz, 0.32 s (under the 0.5 s coast time).
const HIDDEN_FRAMES: usize = 8;

fn run(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_padtrack"))
        .args(args)
        .output()
        .expect("padtrack runs");
    assert!(
        out.status.success(),
        "padtrack {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn p(path: &Path) -> &str {
    path.to_str().expect("utf-8 path")
}

fn render(dir: &Path, robots: &str) {
    run(&[
        "sim",
        "render",
        "--out",
        p(dir),
        "--frames",
        "1",
        "--robots",
        robots,
        "--profile",
        "ideal",
        "--scene",
        "static",
        "--seed",
        "3",
    ]);
}

/// A folder of frames: the robot seen, hidden (the empty bed), seen again.
fn occluded_video(dir: &Path) -> std::path::PathBuf {
    let (seen, empty, video) = (dir.join("seen"), dir.join("empty"), dir.join("video"));
    render(&seen, "1");
    render(&empty, "0");
    std::fs::create_dir_all(&video).unwrap();
    for k in 0..2 * SEEN_FRAMES + HIDDEN_FRAMES {
        let hidden = (SEEN_FRAMES..SEEN_FRAMES + HIDDEN_FRAMES).contains(&k);
        let from = if hidden { &empty } else { &seen };
        std::fs::copy(
            from.join("frame0000.png"),
            video.join(format!("frame{k:04}.png")),
        )
        .unwrap();
    }
    video
}

/// Each line's robots, as JSON.
fn robots_per_line(path: &Path) -> Vec<Vec<Value>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|line| {
            let v: Value = serde_json::from_str(line).unwrap();
            v["robots"].as_array().unwrap().clone()
        })
        .collect()
}

fn variance_x(robot: &Value) -> f64 {
    robot["covariance"][0][0].as_f64().expect("a covariance")
}

#[test]
fn a_hidden_robot_is_coasted_through_record_and_replay() {
    let dir = tempfile::tempdir().unwrap();
    let video = occluded_video(dir.path());
    let (rec, live) = (dir.path().join("rec.mcap"), dir.path().join("live.jsonl"));
    run(&[
        "record",
        "--source",
        &format!("dir:{}", p(&video)),
        "--fps",
        "25",
        "--out",
        p(&rec),
        "--jsonl",
        p(&live),
    ]);
    let (out, replayed) = (dir.path().join("out.mcap"), dir.path().join("replay.jsonl"));
    run(&["replay", p(&rec), "--out", p(&out), "--jsonl", p(&replayed)]);
    let lines = robots_per_line(&replayed);
    assert_eq!(lines, robots_per_line(&live), "replay re-runs the live run");
    assert_eq!(lines.len(), 2 * SEEN_FRAMES + HIDDEN_FRAMES);
    let id = lines[0][0]["id"].clone();
    let mut last_variance = 0.0;
    for (k, robots) in lines.iter().enumerate() {
        assert_eq!(robots.len(), 1, "frame {k}: {robots:?}");
        let robot = &robots[0];
        assert_eq!(robot["id"], id, "frame {k} keeps the id");
        let hidden = (SEEN_FRAMES..SEEN_FRAMES + HIDDEN_FRAMES).contains(&k);
        if hidden {
            assert_eq!(robot["predicted"], true, "frame {k}: {robot}");
            assert!(variance_x(robot) > last_variance, "frame {k}: growing");
            last_variance = variance_x(robot);
        } else {
            assert!(robot.get("predicted").is_none(), "frame {k}: {robot}");
            assert!(
                variance_x(robot) > 0.0 && variance_x(robot) < 1.0,
                "{robot}"
            );
        }
    }

    // padtrack's reader: measurements with their covariance, predictions apart.
    let file = McapFile::open(&out).unwrap();
    let robot = RobotId(u32::try_from(id.as_u64().unwrap()).unwrap());
    let poses = read_robot_poses(&file, Some(robot)).unwrap();
    assert_eq!(poses.t_s.len(), 2 * SEEN_FRAMES, "{:?}", poses.problems);
    assert!(
        poses
            .covariance
            .iter()
            .all(|c| c.is_some_and(|c| c.is_valid()))
    );
    assert_eq!(poses.predictions.len(), HIDDEN_FRAMES);
    assert!(poses.predictions.windows(2).all(|w| w[0].t_s < w[1].t_s
        && w[0].covariance.unwrap().0[0][0] < w[1].covariance.unwrap().0[0][0]));
    assert!(poses.problems.is_empty(), "{:?}", poses.problems);

    // The Python mcap reader: the companion channel's schema and messages.
    let python = common::python_with("mcap");
    let script = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    predicted, measured, schema, poses = 0, 0, None, 0
    for s, channel, message in reader.iter_messages():
        if channel.topic == "/padtrack/poses/covariance":
            assert channel.message_encoding == "json"
            schema = (s.name, s.encoding, json.loads(s.data)["type"])
            body = json.loads(message.data)
            for r in body["robots"]:
                assert len(r["covariance"]) == 3 and all(len(row) == 3 for row in r["covariance"])
                assert r["covariance"][0][1] == r["covariance"][1][0]
                if r["predicted"]:
                    predicted += 1
                else:
                    measured += 1
        elif channel.topic.startswith("/padtrack/robot/") and channel.topic.endswith("/pose"):
            poses += 1
print(json.dumps({"predicted": predicted, "measured": measured, "schema": schema, "poses": poses}))
"#;
    let out_py = Command::new(python)
        .args(["-c", script, p(&out)])
        .output()
        .unwrap();
    assert!(
        out_py.status.success(),
        "{}",
        String::from_utf8_lossy(&out_py.stderr)
    );
    let seen: Value = serde_json::from_slice(&out_py.stdout).unwrap();
    assert_eq!(
        seen,
        serde_json::json!({
            "predicted": HIDDEN_FRAMES,
            "measured": 2 * SEEN_FRAMES,
            "schema": ["padtrack.PoseCovariances", "jsonschema", "object"],
            "poses": 2 * SEEN_FRAMES,
        })
    );
}
