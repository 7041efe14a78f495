//! Files written by an independent writer, the Python `mcap` package
//! (installed by scripts/setup into target/pyvenv; `PADTRACK_PYTHON` names
//! another interpreter), read by `padtrack info`, `padtrack replay` and the
//! calibration reader. tests/data/python_writer.py writes one file per
//! writer configuration: chunked and unchunked, no/lz4/zstd compression,
//! every index type alone, all and none, with and without statistics,
//! summary offsets, repeated channels and schemas, and one with no summary
//! section at all; each carries padtrack's calibration attachment (as
//! today's padtrack writes it), another attachment and two metadata
//! records. Its manifest says what each file holds.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use padtrack_geometry::{Calibration, Camera, RobotSpec};
use padtrack_mcap::McapFile;
use padtrack_mcap::writer;
use serde_json::Value;

/// Image size of the generated video, pixels.
const WIDTH: u32 = 64;
const HEIGHT: u32 = 48;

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

/// The interpreter with the `mcap.writer` package.
fn python() -> PathBuf {
    common::python_with("mcap.writer")
}

/// The calibration every generated file carries: a camera of the video's
/// size and a named robot, so that it cannot be mistaken for the default.
fn test_calibration() -> (Calibration, Camera) {
    let camera = Camera {
        width: WIDTH,
        height: HEIGHT,
        ..Camera::default()
    };
    let calibration = Calibration {
        image_width: WIDTH,
        image_height: HEIGHT,
        robots: vec![RobotSpec {
            name: "alpha".into(),
            start: None,
        }],
        ..Calibration::default()
    };
    (calibration, camera)
}

/// Writes the files; returns the manifest.
fn generate(dir: &Path) -> Vec<Value> {
    let (calibration, camera) = test_calibration();
    let document = serde_json::to_vec_pretty(&writer::calibration_document(&camera, &calibration))
        .expect("the document serialises");
    let calibration_path = dir.join("calibration.json");
    std::fs::write(&calibration_path, document).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/python_writer.py");
    let o = Command::new(python())
        .args([p(&script), p(dir), p(&calibration_path)])
        .output()
        .unwrap();
    assert!(o.status.success(), "python_writer.py: {}", text(&o.stderr));
    let manifest: Vec<Value> = serde_json::from_slice(&o.stdout).unwrap();
    assert!(manifest.len() > 40, "{} files", manifest.len());
    manifest
}

/// `[name, media type, bytes]` triples, sorted.
fn attachment_list(v: &Value) -> Vec<(String, String, u64)> {
    let mut list: Vec<_> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|a| match a {
            Value::Array(t) => (
                t[0].as_str().unwrap().to_owned(),
                t[1].as_str().unwrap().to_owned(),
                t[2].as_u64().unwrap(),
            ),
            other => (
                other["name"].as_str().unwrap().to_owned(),
                other["media_type"].as_str().unwrap().to_owned(),
                other["bytes"].as_u64().unwrap(),
            ),
        })
        .collect();
    list.sort();
    list
}

fn topic_counts(info: &Value) -> BTreeMap<String, u64> {
    info["topics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["topic"].as_str().unwrap().to_owned(),
                t["messages"].as_u64().unwrap(),
            )
        })
        .collect()
}

/// Whether the Python writer left a summary section (the footer's
/// summary_start is 0 when there is none): chunk indexes need chunks, the
/// attachment and metadata indexes always have entries.
fn has_summary(entry: &Value) -> bool {
    let flag = |k: &str| entry[k].as_bool().unwrap();
    let indexes = match entry["index_types"].as_str().unwrap() {
        "none" => false,
        "chunk" | "chunk+message" => flag("use_chunking"),
        _ => true,
    };
    indexes || flag("use_statistics") || flag("repeat_channels") || flag("repeat_schemas")
}

fn check_info(path: &Path, entry: &Value, verify: bool) {
    let name = entry["file"].as_str().unwrap();
    let mut args = vec!["info", "--json"];
    if verify {
        args.push("--verify");
    }
    args.push(p(path));
    let o = run(&args);
    let what = format!("{name} (info{})", if verify { " --verify" } else { "" });
    assert!(o.status.success(), "{what}: {}", text(&o.stderr));
    let info: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(info["messages"], entry["messages"], "{what}");
    assert_eq!(info["finished"], true, "{what}");
    assert_eq!(info["damaged"], false, "{what}");
    assert_eq!(info["start_ns"], entry["start_ns"], "{what}");
    assert_eq!(info["end_ns"], entry["end_ns"], "{what}");
    let expected_topics: BTreeMap<String, u64> =
        serde_json::from_value(entry["topics"].clone()).unwrap();
    assert_eq!(topic_counts(&info), expected_topics, "{what}");
    assert_eq!(
        attachment_list(&info["attachments"]),
        attachment_list(&entry["attachments"]),
        "{what}"
    );
    assert_eq!(info["metadata"], entry["metadata"], "{what}");
    assert_eq!(info["video_readable"], true, "{what}: {}", info["video"]);
    assert_eq!(
        info["summary"].is_null(),
        !has_summary(entry),
        "{what}: {}",
        info["summary"]
    );
    if !info["summary"].is_null() {
        let summary = &info["summary"];
        assert_eq!(
            summary["statistics"], entry["use_statistics"],
            "{what}: {summary}"
        );
        let index = entry["index_types"].as_str().unwrap();
        let chunked = entry["use_chunking"].as_bool().unwrap();
        let has_chunk_index = chunked && matches!(index, "all" | "chunk" | "chunk+message");
        assert_eq!(
            summary["chunk_indexes"].as_u64().unwrap() > 0,
            has_chunk_index,
            "{what}: {summary}"
        );
        assert_eq!(
            summary["attachment_indexes"].as_u64().unwrap(),
            if matches!(index, "all" | "attachment") {
                2
            } else {
                0
            },
            "{what}: {summary}"
        );
        assert_eq!(
            summary["metadata_indexes"].as_u64().unwrap(),
            if matches!(index, "all" | "metadata") {
                2
            } else {
                0
            },
            "{what}: {summary}"
        );
    }
}

/// The text status line says what the file has, never more.
fn check_status_line(path: &Path, entry: &Value) {
    let o = run(&["info", p(path)]);
    let out = text(&o.stdout);
    let status = out
        .lines()
        .find(|l| l.starts_with("status:"))
        .unwrap_or_else(|| panic!("no status line in {out}"));
    assert!(status.contains("finished"), "{status}");
    assert!(!status.contains("summary and indexes"), "{status}");
    assert_eq!(
        status.contains("no summary section"),
        !has_summary(entry),
        "{}: {status}",
        entry["file"]
    );
    if entry["use_statistics"] == true {
        assert!(status.contains("statistics"), "{status}");
    } else {
        assert!(!status.contains("statistics"), "{status}");
    }
}

fn check_replay(dir: &Path, path: &Path, entry: &Value) {
    let name = entry["file"].as_str().unwrap();
    let out = dir.join(format!("{name}.replayed.mcap"));
    let o = run(&["replay", p(path), "--out", p(&out)]);
    let stderr = text(&o.stderr);
    assert!(o.status.success(), "{name}: replay failed: {stderr}");
    assert!(
        stderr.contains(&format!(
            "{} frames tracked",
            entry["topics"]["/camera/image"]
        )),
        "{name}: {stderr}"
    );
    assert!(
        stderr.contains("calibration from the recording"),
        "{name}: the calibration attachment was not found: {stderr}"
    );
    std::fs::remove_file(&out).unwrap();
}

fn check_calibration_reader(path: &Path, entry: &Value) {
    let file = McapFile::open(path).unwrap();
    let (calibration, camera) = writer::read_calibration(&file)
        .unwrap_or_else(|| panic!("{}: no calibration found", entry["file"]))
        .unwrap();
    let (expected_calibration, expected_camera) = test_calibration();
    assert_eq!(camera, expected_camera, "{}", entry["file"]);
    assert_eq!(calibration.robots, expected_calibration.robots);
}

#[test]
fn python_writer_files_are_read_by_info_replay_and_the_calibration_reader() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = generate(dir.path());
    // Every file with PADTRACK_PYTHON_WRITER_ALL=1; by default the status
    // line of the first few (with and without statistics and a summary)
    // and `replay` on the half the manifest marks.
    let all = std::env::var_os("PADTRACK_PYTHON_WRITER_ALL").is_some();
    for (i, entry) in manifest.iter().enumerate() {
        let path = dir.path().join(entry["file"].as_str().unwrap());
        check_info(&path, entry, false);
        check_info(&path, entry, true);
        check_calibration_reader(&path, entry);
        if all || i < 4 || i + 1 == manifest.len() {
            check_status_line(&path, entry);
        }
        if all || entry["replay"] == true {
            check_replay(dir.path(), &path, entry);
        }
    }
}
