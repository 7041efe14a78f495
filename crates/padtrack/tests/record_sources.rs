//! `padtrack record` takes the daemon's sources too: an image sequence
//! recorded and replayed gives the same poses as detecting the images.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::run_padtrack;

#[test]
fn an_image_sequence_is_recorded_and_replays_to_the_same_poses() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    let out = run_padtrack([
        "sim",
        "render",
        "--out",
        frames.to_str().unwrap(),
        "--frames",
        "4",
        "--robots",
        "2",
        "--profile",
        "ideal",
        "--seed",
        "9",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let recording = dir.path().join("rec.mcap");
    let live = dir.path().join("live.jsonl");
    let out = run_padtrack([
        "record",
        "--source",
        &format!("dir:{}", frames.display()),
        "--out",
        recording.to_str().unwrap(),
        "--jsonl",
        live.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let replayed = dir.path().join("replayed.jsonl");
    let out = run_padtrack([
        "replay",
        recording.to_str().unwrap(),
        "--out",
        dir.path().join("out.mcap").to_str().unwrap(),
        "--jsonl",
        replayed.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let live = std::fs::read_to_string(live).unwrap();
    let replayed = std::fs::read_to_string(replayed).unwrap();
    assert_eq!(live.lines().count(), 4);
    assert_eq!(
        live, replayed,
        "recorded live poses equal the replayed ones"
    );
    for line in live.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(v["robots"].as_array().unwrap().len(), 2, "{line}");
    }
}

#[test]
fn an_unknown_source_scheme_is_refused() {
    let out = run_padtrack(["record", "--source", "rtsp:cam", "--out", "/tmp/never.mcap"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scheme"));
}
