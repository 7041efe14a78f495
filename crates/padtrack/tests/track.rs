//! `padtrack track`: the daemon on dir: and sim: sources, pose datagrams to
//! a UDP client, SIGTERM during a recording, bad configs.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{padtrack_bin, run_padtrack, workspace_root};
use padtrack_protocol::client::PoseClient;

/// Longest a test waits for the daemon.
const DAEMON_BUDGET: Duration = Duration::from_secs(60);

fn render_frames(dir: &std::path::Path, frames: u32, robots: u32) {
    let out = run_padtrack([
        "sim",
        "render",
        "--out",
        dir.to_str().unwrap(),
        "--frames",
        &frames.to_string(),
        "--robots",
        &robots.to_string(),
        "--profile",
        "ideal",
        "--seed",
        "3",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_dir_source_publishes_every_frame_to_a_udp_client() {
    let dir = tempfile::tempdir().unwrap();
    render_frames(dir.path(), 8, 2);
    let mut client = PoseClient::bind("127.0.0.1:0".parse().unwrap()).unwrap();
    let addr = client.local_addr().unwrap();
    let mut child = Command::new(padtrack_bin())
        .args([
            "track",
            "--source",
            &format!("dir:{}", dir.path().display()),
            "--publish",
            &format!("udp://{addr}"),
            "--no-ws",
            "--flat-out",
        ])
        .current_dir(workspace_root())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut got = Vec::new();
    let deadline = Instant::now() + DAEMON_BUDGET;
    while got.len() < 8 && Instant::now() < deadline {
        if let Some(d) = client.recv_timeout(Duration::from_secs(5)).unwrap() {
            got.push(d);
        } else {
            break;
        }
    }
    let status = child.wait().unwrap();
    assert!(status.success());
    assert_eq!(got.len(), 8);
    for (i, d) in got.iter().enumerate() {
        assert_eq!(d.v, 1);
        assert_eq!(d.seq, i as u64);
        assert_eq!(d.robots.len(), 2, "{:?}", d.robots);
        assert!(d.publish_ns > 0);
        for r in &d.robots {
            assert!(r.quality > 0.0 && r.quality <= 1.0);
            assert!(r.u_px > 0.0 && r.v_px > 0.0);
        }
    }
    // Each rendered frame places the robots afresh: check the poses
    // against the renderer's ground truth.
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("truth.json")).unwrap())
            .unwrap();
    for (d, t) in got.iter().zip(truth.as_array().unwrap()) {
        for robot in t["robots"].as_array().unwrap() {
            let (x, y) = (
                robot["x_mm"].as_f64().unwrap(),
                robot["y_mm"].as_f64().unwrap(),
            );
            let nearest = d
                .robots
                .iter()
                .map(|r| (r.x_mm - x).hypot(r.y_mm - y))
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest < 1.0,
                "frame {}: robot at ({x}, {y}) missed by {nearest} mm",
                d.seq
            );
        }
    }
}

#[test]
fn sigterm_during_a_recording_leaves_a_complete_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("live.mcap");
    let mut child = Command::new(padtrack_bin())
        .args([
            "track",
            "--source",
            "sim:realistic",
            "--robots",
            "2",
            "--no-ws",
            "--sim-command-addr",
            "127.0.0.1:0",
            "--record",
            out.to_str().unwrap(),
        ])
        .current_dir(workspace_root())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let signalled = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(
            signalled.elapsed() < DAEMON_BUDGET,
            "daemon ignored SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    assert!(status.success(), "exit status {status:?}");
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .expect("summary readable")
        .expect("summary written");
    let stats = summary.stats.expect("statistics");
    assert!(stats.message_count > 0);
    let topics: Vec<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    for t in ["/camera/image", "/padtrack/poses", "/padtrack/annotations"] {
        assert!(topics.contains(&t), "{t} in {topics:?}");
    }
}

#[test]
fn a_bad_config_names_the_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("track.toml");
    std::fs::write(&config, "[source]\nuri = \"sim:realistic\"\nfps = -1.0\n").unwrap();
    let out = run_padtrack(["track", "--config", config.to_str().unwrap(), "--no-ws"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("track.toml") && err.contains("source.fps"),
        "{err}"
    );
    let out = run_padtrack(["track", "--source", "ftp:somewhere", "--no-ws"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown scheme"));
}

#[test]
fn typed_config_keys_are_refused_with_the_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    for (text, key) in [
        (
            "[source]\nuri = \"sim:ideal\"\n[ws]\naddr = \"localhost\"\n",
            "ws.addr",
        ),
        (
            "[source]\nuri = \"sim:ideal\"\n[sim]\ncommand_addr = \"9871\"\n",
            "sim.command_addr",
        ),
        (
            "[source]\nuri = \"sim:ideal\"\n[record]\nfile = \"x.mcap\"\ncompress = \"gif\"\n",
            "record.compress",
        ),
        ("[source]\nuri = \"ftp:somewhere\"\n", "source.uri"),
    ] {
        let config = dir.path().join("typed.toml");
        std::fs::write(&config, text).unwrap();
        let out = run_padtrack(["track", "--config", config.to_str().unwrap(), "--no-ws"]);
        assert_eq!(out.status.code(), Some(1), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("typed.toml") && err.contains(&format!("key `{key}`")),
            "{text}: {err}"
        );
    }
}

/// Runs the daemon until it exits by itself, collecting pose datagrams.
fn run_and_collect(
    args: &[&str],
    wanted: usize,
) -> (
    std::process::ExitStatus,
    Vec<padtrack_protocol::datagram::PoseDatagram>,
) {
    let mut client = PoseClient::bind("127.0.0.1:0".parse().unwrap()).unwrap();
    let addr = client.local_addr().unwrap();
    let publish = format!("udp://{addr}");
    let mut child = Command::new(padtrack_bin())
        .arg("track")
        .args(args)
        .args(["--publish", &publish, "--no-ws"])
        .current_dir(workspace_root())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut got = Vec::new();
    let deadline = Instant::now() + DAEMON_BUDGET;
    while got.len() < wanted && Instant::now() < deadline {
        match client.recv_timeout(Duration::from_secs(10)).unwrap() {
            Some(d) => got.push(d),
            None => break,
        }
    }
    (child.wait().unwrap(), got)
}

#[test]
fn a_gstreamer_test_pipeline_is_tracked() {
    let (status, got) = run_and_collect(
        &[
            "--source",
            "gst:videotestsrc pattern=ball is-live=false ! video/x-raw,width=768,height=576 ! videoconvert ! appsink",
            "--duration",
            "2",
        ],
        5,
    );
    assert!(status.success());
    assert!(got.len() >= 5, "{} datagrams", got.len());
    assert!(
        got.iter().all(|d| d.robots.is_empty()),
        "no pads in a test pattern"
    );
}

#[test]
fn the_sample_recording_is_tracked_from_an_mcap_source() {
    let sample = workspace_root().join("recordings/sample.mcap");
    let source = format!("mcap:{}", sample.display());
    let (status, got) = run_and_collect(&["--source", &source, "--flat-out"], usize::MAX);
    assert!(status.success());
    assert!(got.len() > 10, "{} datagrams", got.len());
    let seen = got.iter().filter(|d| !d.robots.is_empty()).count();
    assert_eq!(seen, got.len(), "every frame of the sample shows robots");
}

#[test]
fn latency_settings_are_taken_from_flags_and_bad_ones_refused() {
    let sample = workspace_root().join("recordings/sample.mcap");
    let source = format!("mcap:{}", sample.display());
    // Granted (root, CAP_SYS_NICE) or refused with a warning: poses flow.
    let (status, got) = run_and_collect(
        &[
            "--source",
            &source,
            "--flat-out",
            "--realtime-priority",
            "40",
            "--latency-cpu",
            "0",
        ],
        usize::MAX,
    );
    assert!(status.success());
    assert!(got.len() > 10, "{} datagrams", got.len());
    for bad in ["0", "100", "high"] {
        let out = run_padtrack(["track", "--source", &source, "--realtime-priority", bad]);
        assert!(!out.status.success(), "priority {bad} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--realtime-priority"), "{err}");
    }
}
