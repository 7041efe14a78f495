//! Every kind of recording padtrack writes, read by Foxglove's own reader:
//! @mcap/core's McapIndexedReader and McapStreamReader with every CRC
//! checked, chunks decompressed by @mcap/support, every message decoded
//! with its schema (tests/js/read_recordings.js; installed by
//! scripts/setup into target/js, `PADTRACK_NODE` names another `node`).
//! The script checks both readers against the Statistics record and each
//! other; this test checks what they read against `padtrack info`.
//!
//! Kinds: `record` (raw frames, zstd; JPEG frames, lz4; PNG, no chunk
//! compression), `track --record` (lz4), `replay`'s output, the demo's
//! recording and a file finished by `padtrack recover`.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn padtrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_padtrack"))
}

fn run(args: &[&str]) -> Output {
    let o = padtrack().args(args).output().expect("padtrack runs");
    assert!(
        o.status.success(),
        "padtrack {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn p(path: &Path) -> &str {
    path.to_str().expect("utf-8 path")
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `node` with @mcap/core installed; fails, saying why, without them.
fn node() -> (PathBuf, PathBuf) {
    let node = std::env::var_os("PADTRACK_NODE").map_or_else(|| "node".into(), PathBuf::from);
    let version = Command::new(&node).arg("--version").output();
    assert!(
        version.as_ref().is_ok_and(|o| o.status.success()),
        "Node.js (`{}`) is missing: Foxglove's MCAP reader cannot check the recordings; \
         run scripts/setup (or set PADTRACK_NODE)",
        node.display()
    );
    let modules = workspace().join("target/js/node_modules");
    assert!(
        modules.join("@mcap/core/package.json").is_file()
            && modules.join("@mcap/support/package.json").is_file(),
        "{}: @mcap/core and @mcap/support are not installed; run scripts/setup",
        modules.display()
    );
    (node, modules)
}

/// The recordings, one of each kind.
fn recordings(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for (name, extra) in [
        ("record-raw-zstd", &[][..]),
        (
            "record-jpeg-lz4",
            &["--compress", "jpeg", "--chunk-compression", "lz4"][..],
        ),
        (
            "record-png-none",
            &["--compress", "png", "--chunk-compression", "none"][..],
        ),
    ] {
        let out = dir.join(format!("{name}.mcap"));
        let mut args = vec![
            "record",
            "--source",
            "sim:realistic",
            "--robots",
            "2",
            "--frames",
            "12",
            "--out",
            p(&out),
        ];
        args.extend_from_slice(extra);
        run(&args);
        files.push(out);
    }
    let replayed = dir.join("replay.mcap");
    run(&["replay", p(&files[0]), "--out", p(&replayed)]);
    files.push(replayed);

    let tracked = dir.join("track.mcap");
    run(&[
        "track",
        "--source",
        "sim:realistic",
        "--robots",
        "2",
        "--no-ws",
        "--sim-command-addr",
        "127.0.0.1:0",
        "--duration",
        "1",
        "--record",
        p(&tracked),
    ]);
    files.push(tracked);

    let demo = dir.join("demo");
    run(&["demo", "--out", p(&demo), "--no-ws", "--duration", "2"]);
    files.push(demo.join("demo.mcap"));

    // A recording cut short (as by a hard kill), finished by `recover`.
    let bytes = std::fs::read(&files[1]).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let recovered = dir.join("recovered.mcap");
    let o = padtrack()
        .args(["recover", p(&cut), p(&recovered)])
        .output()
        .unwrap();
    assert!(
        recovered.is_file(),
        "recover wrote nothing: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    files.push(recovered);
    files
}

fn topics(v: &Value) -> BTreeMap<String, u64> {
    serde_json::from_value(v.clone()).unwrap()
}

#[test]
fn foxglove_reads_every_kind_of_recording_padtrack_writes() {
    let (node, modules) = node();
    let dir = tempfile::tempdir().unwrap();
    let files = recordings(dir.path());
    let script = workspace().join("tests/js/read_recordings.js");
    let mut args = vec![p(&script).to_owned()];
    args.extend(files.iter().map(|f| p(f).to_owned()));
    let o = Command::new(&node)
        .args(&args)
        .env("NODE_PATH", &modules)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        !stdout.is_empty(),
        "read_recordings.js: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let report: Value = serde_json::from_str(&stdout).unwrap();
    for file in &files {
        let r = &report[p(file)];
        assert_eq!(
            r["problems"],
            serde_json::json!([]),
            "{}: Foxglove's reader found problems",
            file.display()
        );
        let indexed = &r["indexed"];
        let info: Value =
            serde_json::from_slice(&run(&["info", "--json", "--verify", p(file)]).stdout).unwrap();
        assert_eq!(indexed["messages"], info["messages"], "{}", file.display());
        assert!(indexed["messages"].as_u64().unwrap() > 0);
        let info_topics: BTreeMap<String, u64> = info["topics"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|t| t["messages"].as_u64().unwrap() > 0)
            .map(|t| {
                (
                    t["topic"].as_str().unwrap().to_owned(),
                    t["messages"].as_u64().unwrap(),
                )
            })
            .collect();
        assert_eq!(
            topics(&indexed["topics"]),
            info_topics,
            "{}",
            file.display()
        );
        // Every message decoded with its schema, by both readers.
        assert_eq!(indexed["decoded"], indexed["topics"]);
        assert_eq!(r["stream"]["decoded"], r["stream"]["topics"]);
        assert_eq!(
            indexed["start_ns"].as_str().unwrap(),
            info["start_ns"].to_string(),
            "{}",
            file.display()
        );
        assert_eq!(
            indexed["end_ns"].as_str().unwrap(),
            info["end_ns"].to_string()
        );
        assert_eq!(indexed["metadata"], info["metadata"], "{}", file.display());
        let names: Vec<&str> = indexed["attachments"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a[0].as_str().unwrap())
            .collect();
        assert!(
            names.contains(&padtrack_mcap::writer::CALIBRATION_ATTACHMENT),
            "{}: {names:?}",
            file.display()
        );
        assert_eq!(
            indexed["attachments"].as_array().unwrap().len(),
            info["attachments"].as_array().unwrap().len()
        );
    }
    assert!(
        o.status.success(),
        "read_recordings.js exited with {:?}",
        o.status
    );
}
