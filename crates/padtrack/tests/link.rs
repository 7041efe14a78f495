//! The authenticated robot link from the command line: `padtrack keygen`
//! makes private key files, `track --link-key` refuses readable ones, and
//! a `sim:` daemon's robots move only for commands tagged under the key,
//! while its pose datagrams carry tags under `--publish-key`.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::net::UdpSocket;
use std::os::unix::fs::PermissionsExt;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use common::{assert_clean_failure, padtrack_bin, run_padtrack, workspace_root};
use padtrack_protocol::client::PoseClient;
use padtrack_protocol::key::LinkKey;
use padtrack_protocol::link::{CommandSigner, encode_command, new_session_number};
use padtrack_types::{RobotId, StepperCommand, WheelCommand, WheelDirection};

/// Longest the test waits for the daemon's datagrams.
const DAEMON_BUDGET: Duration = Duration::from_secs(30);

fn mode(path: &std::path::Path) -> u32 {
    std::fs::metadata(path).unwrap().permissions().mode() & 0o777
}

#[test]
fn keygen_makes_private_keys_and_refuses_to_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("link.key");
    let out = run_padtrack(["keygen", "--out", path.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(mode(&path), 0o600);
    let first = LinkKey::load(&path).unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains(&first.id()));

    let again = run_padtrack(["keygen", "--out", path.to_str().unwrap()]);
    assert_eq!(again.status.code(), Some(1));
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("link.key") && err.contains("--force"), "{err}");
    assert_eq!(LinkKey::load(&path).unwrap(), first, "the key was kept");

    let forced = run_padtrack(["keygen", "--out", path.to_str().unwrap(), "--force"]);
    assert!(forced.status.success());
    assert_ne!(LinkKey::load(&path).unwrap(), first);
    assert_eq!(mode(&path), 0o600);
}

#[test]
fn readable_or_bogus_key_files_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("shared.key");
    LinkKey::generate()
        .unwrap()
        .write_new(&path, false)
        .unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
    let key = path.to_str().unwrap();
    let out = run_padtrack([
        "track",
        "--source",
        "sim:ideal",
        "--no-ws",
        "--link-key",
        key,
    ]);
    assert_clean_failure(&out, &["--link-key", "shared.key", "0644", "chmod 600"]);
    let out = run_padtrack(["demo", "--no-ws", "--no-record", "--link-key", "/dev/zero"]);
    assert_clean_failure(&out, &["--link-key", "/dev/zero", "not a regular file"]);
    let out = run_padtrack([
        "track",
        "--source",
        "sim:ideal",
        "--no-ws",
        "--publish-key",
        "/nonexistent.key",
    ]);
    assert_clean_failure(&out, &["--publish-key", "/nonexistent.key"]);
}

/// Stops the daemon when the test ends, however it ends.
struct Daemon(Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn forward(robot: u32) -> WheelCommand {
    // 0.053 m/s: below the steppers' 0.12 m/s pull-in, so no stall from rest.
    let run = StepperCommand::Run {
        direction: WheelDirection::Forward,
        interval_t: 20_000,
    };
    WheelCommand {
        robot: RobotId(robot),
        seq: 1,
        left: run,
        right: run,
    }
}

#[test]
fn sim_robots_move_only_for_commands_under_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let key_path = dir.path().join("link.key");
    let key = LinkKey::generate().unwrap();
    key.write_new(&key_path, false).unwrap();
    let mut client = PoseClient::bind("127.0.0.1:0".parse().unwrap())
        .unwrap()
        .with_key(key.clone());
    let publish = format!("udp://{}", client.local_addr().unwrap());
    // A free port for the robots (bound and released).
    let command_addr = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let _daemon = Daemon(
        Command::new(padtrack_bin())
            .args([
                "track",
                "--source",
                "sim:ideal",
                "--robots",
                "1",
                "--seed",
                "2",
                "--no-ws",
            ])
            .args(["--link-key", key_path.to_str().unwrap()])
            .args(["--publish-key", key_path.to_str().unwrap()])
            .args([
                "--sim-command-addr",
                &command_addr.to_string(),
                "--publish",
                &publish,
            ])
            .args(["--duration", "20"])
            .current_dir(workspace_root())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
    let started = Instant::now();
    // Where robot 1 is now: from the first tagged datagram published after
    // the call (older ones wait in the socket's buffer).
    let position = |client: &mut PoseClient| {
        let asked_ns = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap()
            .as_nanos() as u64;
        loop {
            assert!(started.elapsed() < DAEMON_BUDGET, "no pose datagrams");
            if let Some(d) = client.recv_timeout(Duration::from_secs(5)).unwrap()
                && d.publish_ns > asked_ns
                && let Some(r) = d.robots.first()
            {
                return (r.x_mm, r.y_mm);
            }
        }
    };
    let at_start = position(&mut client);
    // Forgeries for half a second: unauthenticated, and under another key.
    let mut stranger =
        CommandSigner::with_session(LinkKey::from_bytes([9; 32]), new_session_number().unwrap());
    // `--robots 1` places robot 1.
    let id = 1;
    for _ in 0..25 {
        let mut plain = forward(id);
        plain.seq = 0x1000_0000;
        sender
            .send_to(&encode_command(&plain).unwrap(), command_addr)
            .unwrap();
        let forged = stranger.frame(&forward(id)).unwrap();
        sender.send_to(forged.as_slice(), command_addr).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let after_forgeries = position(&mut client);
    let moved = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1);
    assert!(
        moved(at_start, after_forgeries) < 2.0,
        "forged commands moved the robot {} mm",
        moved(at_start, after_forgeries)
    );
    // Genuine commands, every 20 ms (under the 250 ms watchdog), for 1 s.
    let mut controller = CommandSigner::with_session(key, new_session_number().unwrap());
    for _ in 0..50 {
        let frame = controller.frame(&forward(id)).unwrap();
        sender.send_to(frame.as_slice(), command_addr).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let after_commands = position(&mut client);
    assert!(
        moved(after_forgeries, after_commands) > 20.0,
        "genuine commands moved the robot only {} mm",
        moved(after_forgeries, after_commands)
    );
    assert_eq!(client.stats.forged, 0, "every datagram was tagged");
}
