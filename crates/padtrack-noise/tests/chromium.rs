//! The report in a real browser: headless Chromium loads it from a file and
//! takes a screenshot. Needs `chromium` on PATH (scripts/setup installs it;
//! CI runs this test, so a missing browser is a failure, not a skip).
#![allow(clippy::expect_used)] // test code: a failed expectation is a failed test

mod common;

use std::process::Command;

use padtrack_noise::{NoiseOptions, analyse, render_html};

/// A PNG starts with these bytes.
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
/// Below this size the screenshot would be a blank page.
const MIN_SCREENSHOT_BYTES: u64 = 50_000;

#[test]
fn report_renders_in_headless_chromium() {
    let a = analyse(&common::paper_white(20_000, 8), &NoiseOptions::default()).expect("analysis");
    let html = render_html(&a, "chromium check").expect("report");
    let dir = tempfile::tempdir().expect("temp dir");
    let page = dir.path().join("report.html");
    let shot = dir.path().join("report.png");
    let profile = dir.path().join("profile");
    std::fs::write(&page, html).expect("write report");
    let output = Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--window-size=1200,3000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("chromium runs (install it with scripts/setup)");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "chromium failed: {stderr}");
    assert!(!stderr.contains("Page load failed"), "{stderr}");
    let png = std::fs::read(&shot).expect("screenshot written");
    assert_eq!(png[..8], PNG_SIGNATURE);
    assert!(
        png.len() as u64 > MIN_SCREENSHOT_BYTES,
        "screenshot only {} bytes",
        png.len()
    );
}
