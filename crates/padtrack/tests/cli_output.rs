//! How the binary's output behaves as a Unix tool's: a reader that stops
//! early (`padtrack detect … | head -1`) ends the command quietly with
//! status 0, and logs and progress go to stderr only.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

/// Images given to `detect`: their lines (about 100 bytes each) are many
/// times what a pipe buffers, so the command is still writing when the
/// reader goes away.
const IMAGES: usize = 20_000;

#[test]
fn detect_into_a_closed_pipe_ends_quietly_with_status_0() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.png");
    let mut child = Command::new(env!("CARGO_BIN_EXE_padtrack"))
        .arg("detect")
        .args(std::iter::repeat_n(&missing, IMAGES))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    // `head -1`: one line read, then the pipe closes (the reader drops).
    let first: serde_json::Value = serde_json::from_str(&first).unwrap();
    assert!(first["error"].is_string(), "{first}");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
    assert!(
        !stderr.contains("panicked") && !stderr.contains("error"),
        "{stderr}"
    );
}

#[test]
fn a_finished_detect_run_still_reports_its_failures() {
    // The same images read to the end: the failures count, status 1.
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.png");
    let out = Command::new(env!("CARGO_BIN_EXE_padtrack"))
        .arg("detect")
        .args([&missing, &missing])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 2);
    assert!(String::from_utf8_lossy(&out.stderr).contains("2 of 2 images failed"));
}

#[test]
fn quiet_is_accepted_before_and_after_the_subcommand() {
    for args in [
        [
            "--quiet", "pose", "--yellow", "400,300", "--blue", "380,290",
        ],
        [
            "pose", "--yellow", "400,300", "--blue", "380,290", "--quiet",
        ],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_padtrack"))
            .args(args)
            .output()
            .unwrap();
        assert!(out.status.success(), "{args:?}");
        let pose: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        for key in ["x_mm", "y_mm", "theta_rad", "u_px", "v_px"] {
            assert!(pose[key].is_f64(), "{key} in {pose}");
        }
        assert!(
            out.stderr.is_empty(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
