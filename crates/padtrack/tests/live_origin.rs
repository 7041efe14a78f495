//! `padtrack track`'s Foxglove WebSocket refuses browser pages from other
//! origins (HTTP 403) and serves localhost pages, `--ws-allow-origin`
//! origins and native clients (no Origin header). Spoken as raw HTTP, the
//! way a browser's handshake arrives.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{assert_clean_failure, padtrack_bin, run_padtrack, workspace_root};

/// Longest the test waits for the daemon to listen.
const START_BUDGET: Duration = Duration::from_secs(30);

struct Daemon(Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The status code of a WebSocket handshake with this Origin (or none).
fn handshake_status(port: u16, origin: Option<&str>) -> Option<u16> {
    let mut stream = TcpStream::connect(("127.0.0.1", port)).ok()?;
    stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let origin = origin.map_or_else(String::new, |o| format!("Origin: {o}\r\n"));
    let request = format!(
        "GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\
         Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n{origin}\r\n"
    );
    stream.write_all(request.as_bytes()).ok()?;
    let mut head = [0u8; 12];
    stream.read_exact(&mut head).ok()?;
    // "HTTP/1.1 403"
    std::str::from_utf8(&head[9..12]).ok()?.parse().ok()
}

#[test]
fn the_daemons_live_view_refuses_other_origins() {
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let _daemon = Daemon(
        Command::new(padtrack_bin())
            .args([
                "track",
                "--source",
                "sim:ideal",
                "--robots",
                "1",
                "--duration",
                "20",
            ])
            .args([
                "--sim-command-addr",
                "127.0.0.1:0",
                "--ws",
                &format!("127.0.0.1:{port}"),
            ])
            .args(["--ws-allow-origin", "https://app.foxglove.dev"])
            .current_dir(workspace_root())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let started = Instant::now();
    let first = loop {
        if let Some(status) = handshake_status(port, None) {
            break status;
        }
        assert!(
            started.elapsed() < START_BUDGET,
            "the live view never listened"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(first, 101, "a native client is served");
    assert_eq!(
        handshake_status(port, Some("https://evil.example")),
        Some(403)
    );
    assert_eq!(
        handshake_status(port, Some("http://localhost:5173")),
        Some(101)
    );
    assert_eq!(
        handshake_status(port, Some("https://app.foxglove.dev")),
        Some(101)
    );
    assert_eq!(
        handshake_status(port, Some("http://app.foxglove.dev")),
        Some(403)
    );
}

#[test]
fn a_malformed_allowed_origin_is_refused_by_name() {
    let out = run_padtrack([
        "track",
        "--source",
        "sim:ideal",
        "--sim-command-addr",
        "127.0.0.1:0",
        "--ws",
        "127.0.0.1:0",
        "--ws-allow-origin",
        "app.foxglove.dev",
        "--duration",
        "1",
    ]);
    assert_clean_failure(
        &out,
        &["--ws-allow-origin", "app.foxglove.dev", "scheme://host"],
    );
    let out = run_padtrack(["demo", "--no-record", "--ws-allow-origin", "ftp://x"]);
    assert_clean_failure(&out, &["--ws-allow-origin", "ftp://x"]);
}
