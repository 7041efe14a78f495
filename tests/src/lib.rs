//! Helpers for padtrack's end-to-end tests (find and run the built
//! binary), the crafted hostile inputs of issue 14 ([`crafted`]) and the
//! seeded mutation harness ([`mutation`], docs/testing.md).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Path of the padtrack binary cargo built for these tests.
pub fn padtrack_bin() -> PathBuf {
    // Integration tests of this package live in target/<profile>/deps; the
    // binary sits one level up.
    let mut dir = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("."));
    dir.pop();
    if dir.ends_with("deps") {
        dir.pop();
    }
    dir.join(format!("padtrack{}", std::env::consts::EXE_SUFFIX))
}

/// Root of the workspace (for calibration/ and recordings/).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".."))
}

/// Runs padtrack with the given arguments.
pub fn run_padtrack<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    Command::new(padtrack_bin())
        .args(args)
        .current_dir(workspace_root())
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", padtrack_bin().display()))
}

/// Parses stdout as one JSON value.
pub fn stdout_json(output: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&output.stdout);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {text}"))
}

/// Fails with a clear message when the binary has not been built (the test
/// command builds it first: `cargo build -p padtrack`).
pub fn require_binary() {
    let bin = padtrack_bin();
    assert!(
        bin.exists(),
        "{} is missing: build it first with `cargo build -p padtrack` (scripts/test does)",
        bin.display()
    );
}

/// Asserts a run failed the way bad input must: exit code 1 (an error, not a
/// crash or a usage error), no panic, and a message on stderr containing
/// every one of `expected` (the file, the key, the problem).
pub fn assert_clean_failure(output: &Output, expected: &[&str]) {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(
        output.status.code(),
        Some(1),
        "expected exit code 1; stderr: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "panicked: {stderr}");
    assert!(
        output.stdout.is_empty(),
        "printed a result despite the error: {}",
        String::from_utf8_lossy(&output.stdout)
    );
    for needle in expected {
        assert!(stderr.contains(needle), "stderr lacks `{needle}`: {stderr}");
    }
}

pub mod crafted;
pub mod mutation;
