//! `padtrack record`, `replay` and `info` as a user runs them: round trips
//! bit for bit, damaged input, and recordings stopped by signals.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// Longest a child process may take to start recording, s.
const START_TIMEOUT_S: u64 = 60;
/// Capture time a stopped recording must reach first, s (past the first
/// flush of `record`).
const RUN_BEFORE_STOP_MS: u64 = 1_600;

fn padtrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_padtrack"))
}

fn run(args: &[&str]) -> Output {
    padtrack().args(args).output().expect("padtrack runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn p(path: &Path) -> &str {
    path.to_str().expect("utf-8 path")
}

fn record(dir: &Path, name: &str, extra: &[&str]) -> (PathBuf, PathBuf) {
    let out = dir.join(format!("{name}.mcap"));
    let jsonl = dir.join(format!("{name}.jsonl"));
    let mut args = vec![
        "record",
        "--source",
        "sim:realistic",
        "--out",
        p(&out),
        "--jsonl",
        p(&jsonl),
    ];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "record failed: {}", text(&o.stderr));
    (out, jsonl)
}

fn info(path: &Path) -> Value {
    let o = run(&["info", "--json", p(path)]);
    assert!(o.status.success(), "info failed: {}", text(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("info prints JSON")
}

fn topic_count(info: &Value, topic: &str) -> u64 {
    info["topics"]
        .as_array()
        .and_then(|t| t.iter().find(|t| t["topic"] == topic))
        .and_then(|t| t["messages"].as_u64())
        .unwrap_or(0)
}

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .expect("jsonl")
        .lines()
        .map(str::to_owned)
        .collect()
}

#[test]
fn record_then_replay_gives_the_live_poses_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    for (name, extra) in [
        ("raw", vec!["--frames", "12"]),
        ("png", vec!["--frames", "6", "--compress", "png"]),
    ] {
        let (rec, live) = record(dir.path(), name, &extra);
        let replayed = dir.path().join(format!("{name}-replay.jsonl"));
        let out = dir.path().join(format!("{name}-replay.mcap"));
        let o = run(&["replay", p(&rec), "--out", p(&out), "--jsonl", p(&replayed)]);
        assert!(o.status.success(), "{name}: {}", text(&o.stderr));
        let live = lines(&live);
        assert!(!live.is_empty());
        assert_eq!(
            lines(&replayed),
            live,
            "{name}: replay differs from the live run"
        );
        let first: Value = serde_json::from_str(&live[0]).unwrap();
        assert_eq!(
            first["robots"].as_array().map(Vec::len),
            Some(3),
            "{name}: {first}"
        );
        for key in ["id", "x_mm", "y_mm", "theta_rad", "u_px", "v_px"] {
            assert!(
                first["robots"][0][key].is_number(),
                "{name}: {key} in {first}"
            );
        }
        assert!(first["log_time_ns"].is_u64());
        let rec_info = info(&rec);
        let out_info = info(&out);
        assert_eq!(out_info["finished"], true);
        assert_eq!(out_info["video_readable"], true, "original images kept");
        assert_eq!(topic_count(&out_info, "/padtrack/poses"), live.len() as u64);
        assert_eq!(topic_count(&rec_info, "/padtrack/poses"), live.len() as u64);
        assert_eq!(
            topic_count(&out_info, "/padtrack/robot/1/pose"),
            live.len() as u64
        );
    }
}

#[test]
fn replay_without_images_writes_poses_only() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, _) = record(dir.path(), "r", &["--frames", "4"]);
    let out = dir.path().join("o.mcap");
    let o = run(&["replay", p(&rec), "--out", p(&out), "--no-images"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let i = info(&out);
    assert_eq!(i["video_readable"], false);
    assert_eq!(topic_count(&i, "/padtrack/poses"), 4);
    assert_eq!(topic_count(&i, "/camera/calibration"), 1);
}

#[test]
fn bad_input_gets_clear_errors_and_replay_keeps_what_it_can() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, "definitely not a recording").unwrap();
    let out = dir.path().join("out.mcap");
    let o = run(&["replay", p(&junk), "--out", p(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("not an MCAP file"),
        "{}",
        text(&o.stderr)
    );
    let o = run(&["info", p(&junk)]);
    assert!(!o.status.success() && text(&o.stderr).contains("not an MCAP file"));

    // Truncated in the middle of the file (inside a chunk of frames).
    let (rec, live) = record(dir.path(), "t", &["--frames", "20"]);
    let bytes = std::fs::read(&rec).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let jsonl = dir.path().join("cut.jsonl");
    let o = run(&["replay", p(&cut), "--out", p(&out), "--jsonl", p(&jsonl)]);
    let stderr = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("truncated"), "{stderr}");
    let got = lines(&jsonl);
    assert!(!got.is_empty() && got.len() < 20, "{} frames", got.len());
    assert_eq!(
        got[..],
        lines(&live)[..got.len()],
        "the readable frames track as live"
    );
    assert_eq!(info(&out)["finished"], true, "OUT.mcap is still complete");

    // A corrupt chunk in the middle.
    let mut damaged = bytes.clone();
    let mid = damaged.len() / 2;
    for b in &mut damaged[mid..mid + 256] {
        *b ^= 0xA5;
    }
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, &damaged).unwrap();
    let o = run(&["replay", p(&bad), "--out", p(&out), "--jsonl", p(&jsonl)]);
    let stderr = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("corrupt chunk"), "{stderr}");
    let got = lines(&jsonl);
    assert!(got.len() < 20 && got.len() > 1, "{} frames", got.len());
    assert_eq!(info(&out)["finished"], true);

    // Frames of another size than the calibration.
    let cal = dir.path().join("vga.toml");
    std::fs::write(&cal, "[image]\nwidth = 640\nheight = 480\n").unwrap();
    let o = run(&[
        "replay",
        p(&rec),
        "--out",
        p(&out),
        "--calibration",
        p(&cal),
    ]);
    let stderr = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("768x576")
            && stderr.contains("640x480")
            && stderr.contains("20 frame(s) skipped"),
        "{stderr}"
    );
    assert_eq!(info(&out)["finished"], true);

    // An unknown topic.
    let o = run(&["replay", p(&rec), "--out", p(&out), "--topic", "/nope"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("/nope") && text(&o.stderr).contains("/camera/image"));
}

/// Starts an endless real-time recording and waits until it has run past
/// its first flush.
fn start_recording(out: &Path) -> std::process::Child {
    let child = padtrack()
        .args([
            "record",
            "--source",
            "sim:ideal",
            "--realtime",
            "--fps",
            "10",
            "--out",
            p(out),
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("record starts");
    let deadline = Instant::now() + Duration::from_secs(START_TIMEOUT_S);
    while std::fs::metadata(out).map(|m| m.len()).unwrap_or(0) == 0 {
        assert!(Instant::now() < deadline, "record did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(RUN_BEFORE_STOP_MS));
    child
}

#[test]
fn sigint_and_sigterm_finish_the_recording() {
    let dir = tempfile::tempdir().unwrap();
    for signal in ["-INT", "-TERM"] {
        let out = dir.path().join(format!("sig{signal}.mcap"));
        let child = start_recording(&out);
        let status = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
        let o = child.wait_with_output().unwrap();
        assert!(o.status.success(), "{signal}: {}", text(&o.stderr));
        assert!(text(&o.stderr).contains("stopped by signal"));
        let i = info(&out);
        assert_eq!(i["finished"], true, "{signal}: {i}");
        assert!(i["damage"].as_array().is_some_and(Vec::is_empty), "{i}");
        assert!(topic_count(&i, "/camera/image") >= 5, "{i}");
    }
}

#[test]
fn a_hard_kill_leaves_the_completed_chunks_readable() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("killed.mcap");
    let mut child = start_recording(&out);
    child.kill().unwrap();
    child.wait().unwrap();
    // Not finished, but nothing cut: chunks are written whole (exit 3).
    let o = run(&["info", "--json", p(&out)]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    let i: Value = serde_json::from_slice(&o.stdout).expect("info prints JSON");
    assert_eq!(i["finished"], false, "{i}");
    assert_eq!(i["damaged"], false, "{i}");
    assert!(!i["damage"].as_array().unwrap().is_empty());
    assert_eq!(i["video_readable"], true, "{i}");
    let jsonl = dir.path().join("k.jsonl");
    let replayed = dir.path().join("k-out.mcap");
    let o = run(&[
        "replay",
        p(&out),
        "--out",
        p(&replayed),
        "--jsonl",
        p(&jsonl),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        lines(&jsonl).len() >= 5,
        "frames before the kill are readable"
    );
}

#[test]
fn the_sample_recording_replays() {
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/sample.mcap");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.mcap");
    let jsonl = dir.path().join("s.jsonl");
    let o = run(&[
        "replay",
        p(&sample),
        "--out",
        p(&out),
        "--jsonl",
        p(&jsonl),
        "--no-images",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let sample_info = info(&sample);
    let frames = topic_count(&sample_info, "/camera/image");
    let got = lines(&jsonl);
    assert!(frames >= 20);
    assert_eq!(got.len() as u64, frames);
    for line in &got {
        let v: Value = serde_json::from_str(line).unwrap();
        let robots = v["robots"].as_array().unwrap();
        assert_eq!(robots.len(), 3, "{line}");
        let mut ids: Vec<u64> = robots.iter().map(|r| r["id"].as_u64().unwrap()).collect();
        ids.sort_unstable();
        assert_eq!(ids, [1, 2, 3]);
    }
}
