//! Helpers shared by the end-to-end tests of the `padtrack` binary: run it
//! (cargo builds it for these tests and names it in
//! `CARGO_BIN_EXE_padtrack`, so `cargo test` alone is always enough), parse
//! what it prints, and check that bad input fails cleanly.

// Each test file uses some of these helpers, never all.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Path of the padtrack binary cargo built for these tests.
pub fn padtrack_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_padtrack"))
}

/// Root of the workspace (for calibration/ and recordings/).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("../.."))
}

/// Runs padtrack with the given arguments, in the workspace root.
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

/// The Python interpreter of the tests (`PADTRACK_PYTHON`, else the venv
/// scripts/setup makes in target/pyvenv), checked to import `module`
/// (`mcap`, `mcap.writer`); fails loudly, naming scripts/setup, without it.
pub fn python_with(module: &str) -> PathBuf {
    let python = std::env::var_os("PADTRACK_PYTHON").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/pyvenv/bin/python3"),
        PathBuf::from,
    );
    let ok = Command::new(&python)
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        ok,
        "{}: no Python with the `mcap` package; run scripts/setup (or set PADTRACK_PYTHON)",
        python.display()
    );
    python
}
