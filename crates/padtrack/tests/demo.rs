//! `padtrack demo` end to end (issue 9): the simulated bed and camera, the
//! tracking pipeline, the formation controller and the robot link over
//! loopback UDP, run by the built binary; the checks read its
//! summary.json (whose fields come from the simulator's truth).
//!
//! Runs are faster than real time (lockstep) and take a few seconds each.

mod common;

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{padtrack_bin, run_padtrack, workspace_root};
use serde_json::Value;

/// Margin beyond the dead zone V_min/K1 within which each robot must end
/// with the default gains (issue 9), mm.
const FORMED_MARGIN_MM: f64 = 15.0;
/// The paper's gains stop their robots at the rim of their 162 mm dead
/// zone. A robot at rest there moves again only once it is farther than the
/// dead zone plus the controller's arrival hysteresis
/// (`padtrack_control::controller::DEFAULT_ARRIVAL_HYSTERESIS_MM`), so a
/// robot that arrived while its virtual point was still moving can rest up
/// to that much beyond the dead zone of its final vertex, mm.
const ARRIVAL_HYSTERESIS_MM: f64 = 5.0;
/// A PNG starts with these bytes.
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
/// Below this size a 1200 × 2400 screenshot would be a blank page.
const MIN_SCREENSHOT_BYTES: u64 = 60_000;

fn demo(args: &[&str], out: &Path) -> Value {
    let mut all = vec!["demo", "--out", out.to_str().unwrap_or("."), "--no-ws"];
    all.extend_from_slice(args);
    let output = run_padtrack(&all);
    assert!(
        output.status.success(),
        "padtrack {all:?} failed: {}\n{}",
        String::from_utf8_lossy(&output.stderr),
        String::from_utf8_lossy(&output.stdout)
    );
    let text = std::fs::read_to_string(out.join("summary.json"))
        .unwrap_or_else(|e| panic!("summary.json missing: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("summary.json is not JSON ({e})"))
}

fn number(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v}"))
}

fn count(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("`{key}` is not a count in {v}"))
}

/// The contract fields of summary.json, exactly.
fn assert_contract(s: &Value) {
    for key in [
        "formation",
        "gains",
        "robots",
        "formation_rms_error_mm",
        "settle_time_s",
        "frames",
        "dropped_frames",
        "latency_p99_ms",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks `{key}`");
    }
    for robot in s["robots"].as_array().unwrap_or(&Vec::new()) {
        for key in ["id", "final_error_mm", "stalls", "max_wheel_speed_mps"] {
            assert!(robot.get(key).is_some(), "a robot lacks `{key}`: {robot}");
        }
    }
}

/// Formed, no stall, no contact, no edge stop, identities kept.
fn assert_formed(s: &Value, bound_mm: f64, label: &str) {
    assert_contract(s);
    let robots = s["robots"].as_array().cloned().unwrap_or_default();
    let expected = if s["formation"] == "square" { 4 } else { 3 };
    assert_eq!(robots.len(), expected, "{label}: {s}");
    for r in &robots {
        let error = number(r, "final_error_mm");
        assert!(
            error <= bound_mm,
            "{label}: robot {} ends {error:.1} mm from its vertex (bound {bound_mm:.1} mm)",
            r["id"]
        );
        assert_eq!(count(r, "stalls"), 0, "{label}: robot {} stalled", r["id"]);
        let speed = number(r, "max_wheel_speed_mps");
        assert!(speed <= 0.31, "{label}: wheel at {speed} m/s");
    }
    assert_eq!(count(s, "contacts"), 0, "{label}: robots touched");
    assert_eq!(
        count(s, "edge_stops"),
        0,
        "{label}: a robot reached the edge"
    );
    assert_eq!(count(s, "watchdog_stops"), 0, "{label}: a watchdog fired");
    assert_eq!(count(s, "id_mismatches"), 0, "{label}: identities swapped");
    assert_eq!(
        count(s, "dropped_frames"),
        0,
        "{label}: lockstep dropped frames"
    );
    // Every frame was tracked, answered and every robot seen in it.
    let frames = count(s, "frames");
    assert!(frames > 0);
    assert_eq!(count(s, "frames_processed"), frames, "{label}");
    assert_eq!(count(s, "command_batches"), frames, "{label}");
    assert_eq!(count(s, "frames_with_all_robots"), frames, "{label}");
    assert!(
        s["settle_time_s"].as_f64().is_some(),
        "{label}: never settled"
    );
    assert!(number(s, "latency_p99_ms") > 0.0);
}

fn default_gains(formation: &str, seeds: &[u64]) {
    for &seed in seeds {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("temp dir: {e}"));
        let seed_text = seed.to_string();
        let s = demo(
            &[
                "--formation",
                formation,
                "--seed",
                &seed_text,
                "--no-record",
            ],
            dir.path(),
        );
        assert_eq!(s["formation"], formation);
        assert_eq!(s["gains"], "default");
        let bound = number(&s, "dead_zone_mm") + FORMED_MARGIN_MM;
        assert!((number(&s, "dead_zone_mm") - 16.2).abs() < 1e-9);
        assert_formed(&s, bound, &format!("{formation} seed {seed}"));
    }
}

#[test]
fn triangle_forms_with_the_default_gains() {
    default_gains("triangle", &[1, 2, 3]);
}

#[test]
fn square_forms_with_the_default_gains() {
    default_gains("square", &[1, 2, 3]);
}

#[test]
fn paper_gains_end_inside_their_dead_zone() {
    for (formation, seed) in [("triangle", "4"), ("square", "5")] {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("temp dir: {e}"));
        let s = demo(
            &[
                "--formation",
                formation,
                "--gains",
                "paper",
                "--seed",
                seed,
                "--no-record",
            ],
            dir.path(),
        );
        assert_eq!(s["gains"], "paper");
        let dead_zone = number(&s, "dead_zone_mm");
        assert!((dead_zone - 162.0).abs() < 1e-6, "V_min/K1 = {dead_zone}");
        assert_formed(
            &s,
            dead_zone + ARRIVAL_HYSTERESIS_MM,
            &format!("{formation} paper seed {seed}"),
        );
    }
}

/// The same seed gives the same run: every field drawn from simulated time
/// and truth, the trajectories' digest included (wall-clock figures aside).
#[test]
fn the_same_seed_gives_the_same_summary() {
    let mut runs = Vec::new();
    for _ in 0..2 {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("temp dir: {e}"));
        let mut s = demo(
            &["--formation", "square", "--seed", "6", "--duration", "12"],
            dir.path(),
        );
        let obj = s.as_object_mut().unwrap_or_else(|| panic!("not an object"));
        obj.remove("latency_p99_ms");
        obj.remove("timing");
        runs.push(s);
    }
    assert_eq!(runs[0], runs[1]);
    assert_eq!(runs[0]["frames"], 300);
    // A different seed is a different run.
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("temp dir: {e}"));
    let other = demo(
        &[
            "--formation",
            "square",
            "--seed",
            "7",
            "--duration",
            "2",
            "--no-record",
        ],
        dir.path(),
    );
    assert_ne!(other["trajectory_digest"], runs[0]["trajectory_digest"]);
}

/// Killing the controller during the travel phase: every robot still
/// driving is stopped by its own watchdog within the watchdog time of its
/// last command, and the run says so.
#[test]
fn killing_the_controller_stops_every_robot_within_the_watchdog_time() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("temp dir: {e}"));
    let s = demo(
        &[
            "--formation",
            "triangle",
            "--seed",
            "2",
            "--duration",
            "11",
            "--kill-controller-at",
            "9.5",
            "--no-record",
        ],
        dir.path(),
    );
    let kill = &s["controller_kill"];
    assert!(kill.is_object(), "no controller_kill in {s}");
    assert!((number(kill, "killed_at_s") - 9.5).abs() < 0.05, "{kill}");
    let stopped = kill["robots_stopped_by_watchdog"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert!(
        !stopped.is_empty(),
        "no robot was driving at the kill: {kill}"
    );
    let watchdog = number(kill, "watchdog_s");
    let slowest = number(kill, "slowest_stop_after_last_command_s");
    assert!(slowest <= watchdog + 0.001 + 1e-9, "{kill}");
    assert_eq!(kill["all_stopped_within_watchdog"], true, "{kill}");
    assert_eq!(count(&s, "watchdog_stops"), stopped.len() as u64);
    assert_eq!(count(&s, "contacts"), 0);
    assert_eq!(count(&s, "stalls"), 0);
}

/// The recording has the video, the poses, the commands and the formation
/// scene; the report renders in headless Chromium.
#[test]
fn recording_and_report_open() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("temp dir: {e}"));
    let out = dir.path();
    let output = run_padtrack([
        "demo",
        "--out",
        out.to_str().unwrap_or("."),
        "--ws",
        "127.0.0.1:0",
        "--duration",
        "6",
        "--seed",
        "3",
    ]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    for needle in [
        "triangle",
        "report.html",
        "demo.mcap",
        "summary.json",
        "ws://127.0.0.1:",
    ] {
        assert!(
            stdout.contains(needle),
            "`{needle}` not in the output:\n{stdout}"
        );
    }
    let mcap = out.join("demo.mcap");
    let info = run_padtrack(["info", "--json", mcap.to_str().unwrap_or(".")]);
    assert!(
        info.status.success(),
        "{}",
        String::from_utf8_lossy(&info.stderr)
    );
    let info: Value = serde_json::from_slice(&info.stdout).unwrap_or(Value::Null);
    let topics = info["topics"].as_array().cloned().unwrap_or_default();
    let messages = |topic: &str| {
        topics
            .iter()
            .find(|t| t["topic"] == topic)
            .and_then(|t| t["messages"].as_u64())
            .unwrap_or(0)
    };
    // 6 s at 25 fps; images at 5 Hz.
    assert_eq!(messages("/padtrack/poses"), 150);
    assert_eq!(messages("/padtrack/commands"), 150);
    assert_eq!(messages("/padtrack/formation"), 150);
    assert_eq!(messages("/camera/image/compressed"), 30);
    assert_eq!(messages("/padtrack/scene"), 1);
    assert_drops_accounted(out, &mcap, 150);

    let report = out.join("report.html");
    let html = std::fs::read_to_string(&report).unwrap_or_default();
    for needle in [
        "<svg",
        "Formation error",
        "Wheel speeds",
        "Headings",
        "latency",
    ] {
        assert!(html.contains(needle), "report lacks `{needle}`");
    }
    // Self-contained: nothing fetched, nothing run.
    for needle in ["src=\"http", "href=\"http", "<script", "<link", "@import"] {
        assert!(!html.contains(needle), "report has `{needle}`");
    }
    let shot = out.join("report.png");
    let profile = tempfile::tempdir().unwrap_or_else(|e| panic!("temp dir: {e}"));
    let chromium = Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--window-size=1200,2400",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", report.display()))
        .output()
        .unwrap_or_else(|e| panic!("chromium (scripts/setup installs it) does not run: {e}"));
    let stderr = String::from_utf8_lossy(&chromium.stderr);
    assert!(chromium.status.success(), "chromium failed: {stderr}");
    let png = std::fs::read(&shot).unwrap_or_default();
    assert!(
        png.len() >= 8 && png[..8] == PNG_SIGNATURE,
        "no PNG written"
    );
    assert!(
        png.len() as u64 > MIN_SCREENSHOT_BYTES,
        "screenshot only {} bytes",
        png.len()
    );
}

/// summary.json's `drops` and `timing` and the recording's
/// `padtrack-drops` metadata account for every frame: the lockstep
/// recorder kept all `frames`.
fn assert_drops_accounted(out: &Path, mcap: &Path, frames: u64) {
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap_or_default();
    let s: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
    let drops = &s["drops"];
    assert!(drops.is_object(), "no drops in {s}");
    for key in [
        "frames_dropped",
        "frames_failed",
        "datagram_send_errors",
        "datagrams_lost",
        "command_send_errors",
    ] {
        assert_eq!(count(drops, key), 0, "{key}: {drops}");
    }
    assert_eq!(count(&s, "datagrams_lost"), 0);
    assert!(drops["recording_stopped"].is_null(), "{drops}");
    // The machine-dependent counts are with the timing.
    let timing = &s["timing"];
    assert_eq!(count(timing, "frames_recorded"), frames, "{timing}");
    assert_eq!(count(timing, "recorder_messages_dropped"), 0, "{timing}");
    let sinks = timing["sinks"].as_array().cloned().unwrap_or_default();
    let names: Vec<&str> = sinks.iter().filter_map(|k| k["name"].as_str()).collect();
    assert_eq!(names, ["foxglove", "record"], "{timing}");
    for sink in &sinks {
        assert_eq!(count(sink, "handed"), frames, "{sink}");
        assert_eq!(
            count(sink, "handed"),
            count(sink, "consumed")
                + count(sink, "queue_dropped")
                + count(sink, "failed")
                + count(sink, "after_stop"),
            "{sink}"
        );
    }
    let bytes = std::fs::read(mcap).unwrap_or_default();
    let summary = mcap::Summary::read(&bytes)
        .ok()
        .flatten()
        .unwrap_or_else(|| panic!("demo.mcap has no summary"));
    let index = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "padtrack-drops")
        .unwrap_or_else(|| panic!("demo.mcap has no padtrack-drops metadata"));
    let metadata = mcap::read::metadata(&bytes, index)
        .unwrap_or_else(|e| panic!("padtrack-drops: {e}"))
        .metadata;
    assert_eq!(metadata.get("frames_in_file"), Some(&frames.to_string()));
    assert_eq!(metadata.get("recorder.consumed"), Some(&frames.to_string()));
    assert_eq!(metadata.get("frames_processed"), Some(&frames.to_string()));
}

#[test]
fn bad_flags_are_named() {
    for (args, needle) in [
        (
            vec!["demo", "--formation", "hexagon", "--no-ws"],
            "--formation hexagon",
        ),
        (vec!["demo", "--gains", "fast", "--no-ws"], "--gains fast"),
        (vec!["demo", "--duration=-3", "--no-ws"], "--duration -3"),
        (vec!["demo", "--duration", "nan", "--no-ws"], "--duration"),
        (
            vec!["demo", "--kill-controller-at", "inf", "--no-ws"],
            "--kill-controller-at",
        ),
    ] {
        let out = run_padtrack(&args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
}

/// Reads one unmasked WebSocket frame from the server: (opcode, payload).
fn read_frame(stream: &mut TcpStream) -> std::io::Result<(u8, Vec<u8>)> {
    let mut head = [0u8; 2];
    stream.read_exact(&mut head)?;
    let len = match head[1] & 0x7f {
        126 => {
            let mut ext = [0u8; 2];
            stream.read_exact(&mut ext)?;
            u64::from(u16::from_be_bytes(ext))
        }
        127 => {
            let mut ext = [0u8; 8];
            stream.read_exact(&mut ext)?;
            u64::from_be_bytes(ext)
        }
        n => u64::from(n),
    };
    let mut payload = vec![0u8; usize::try_from(len).unwrap_or(0)];
    stream.read_exact(&mut payload)?;
    Ok((head[0] & 0x0f, payload))
}

/// In real time the loop runs at the camera's pace and the live view serves
/// the demo's channels (a WebSocket client speaking foxglove.sdk.v1).
#[test]
fn realtime_run_serves_the_live_view() {
    let port = TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .unwrap_or_else(|e| panic!("no free port: {e}"));
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("temp dir: {e}"));
    let ws = format!("127.0.0.1:{port}");
    let child = Command::new(padtrack_bin())
        .args([
            "demo",
            "--realtime",
            "--duration",
            "3",
            "--no-record",
            "--ws",
            &ws,
        ])
        .arg("--out")
        .arg(dir.path())
        .current_dir(workspace_root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start padtrack: {e}"));
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut stream = loop {
        match TcpStream::connect(&ws) {
            Ok(s) => break s,
            Err(e) if Instant::now() > deadline => panic!("no live view on {ws}: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    };
    let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
    let request = format!(
        "GET / HTTP/1.1\r\nHost: {ws}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\
         Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
    );
    stream
        .write_all(request.as_bytes())
        .unwrap_or_else(|e| panic!("handshake: {e}"));
    let mut response = Vec::new();
    let mut byte = [0u8; 1];
    while !response.ends_with(b"\r\n\r\n") && response.len() < 4096 {
        stream
            .read_exact(&mut byte)
            .unwrap_or_else(|e| panic!("handshake response: {e}"));
        response.push(byte[0]);
    }
    let response = String::from_utf8_lossy(&response);
    assert!(response.starts_with("HTTP/1.1 101"), "{response}");
    assert!(response.contains("foxglove.sdk.v1"), "{response}");
    let mut server_info = false;
    let mut topics = std::collections::BTreeSet::new();
    for _ in 0..200 {
        let Ok((opcode, payload)) = read_frame(&mut stream) else {
            break;
        };
        if opcode != 1 {
            continue;
        }
        let message: Value = serde_json::from_slice(&payload).unwrap_or(Value::Null);
        match message["op"].as_str() {
            Some("serverInfo") => server_info = true,
            Some("advertise") => {
                for channel in message["channels"].as_array().cloned().unwrap_or_default() {
                    if let Some(topic) = channel["topic"].as_str() {
                        topics.insert(topic.to_owned());
                    }
                }
            }
            _ => {}
        }
        if server_info
            && topics.contains("/padtrack/commands")
            && topics.contains("/padtrack/formation")
        {
            break;
        }
    }
    assert!(server_info, "no serverInfo");
    for topic in [
        "/padtrack/poses",
        "/padtrack/commands",
        "/padtrack/formation",
    ] {
        assert!(topics.contains(topic), "{topic} not advertised: {topics:?}");
    }
    drop(stream);
    let output = child
        .wait_with_output()
        .unwrap_or_else(|e| panic!("padtrack: {e}"));
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(dir.path().join("summary.json")).unwrap_or_default();
    let s: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
    assert_eq!(s["realtime"], true);
    assert_eq!(count(&s, "frames"), 75);
    assert!(
        s["robots"]
            .as_array()
            .is_some_and(|r| r.iter().any(|r| number(r, "max_wheel_speed_mps") > 0.0)),
        "nobody moved: {s}"
    );
    assert_eq!(count(&s, "contacts"), 0);
    assert_eq!(count(&s, "id_mismatches"), 0);
}
