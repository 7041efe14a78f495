//! Crash-safe recording and `padtrack recover`, checked against a reader
//! padtrack did not write: the Python `mcap` package (installed by
//! scripts/setup into target/pyvenv; `PADTRACK_PYTHON` names another
//! interpreter). A recording killed with SIGKILL streams in Python's
//! non-seeking reader up to its last complete chunk; `recover` finishes it
//! so that Python's usual `make_reader(f).iter_messages()` reads it all.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use serde_json::Value;

/// Longest wait for the killed recorder to have written chunks, s.
const RECORDING_TIMEOUT_S: u64 = 60;
/// Complete chunks the recording must hold before it is killed.
const CHUNKS_BEFORE_KILL: u64 = 3;
/// How often the file is looked at while waiting, ms.
const POLL_MS: u64 = 100;

/// Python that reads an MCAP file three ways and prints one JSON line:
/// the non-seeking (streaming) reader, the usual `make_reader` on the open
/// file (seeking), and whether either stopped on an error.
const PY_READ: &str = r#"
import json, sys
from mcap.reader import make_reader

class Unseekable:
    """A pipe-like view of a file: make_reader picks its streaming reader."""
    def __init__(self, f): self.f = f
    def seekable(self): return False
    def read(self, n=-1): return self.f.read(n)
    def readable(self): return True

def count(reader):
    n, topics, error = 0, {}, None
    try:
        for _schema, channel, _message in reader.iter_messages(log_time_order=False):
            n += 1
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
    except Exception as e:
        error = f"{type(e).__name__}: {e}"
    return {"messages": n, "topics": topics, "error": error}

path = sys.argv[1]
with open(path, "rb") as f:
    streaming = count(make_reader(Unseekable(f)))
with open(path, "rb") as f:
    seeking = count(make_reader(f))
print(json.dumps({"streaming": streaming, "seeking": seeking}))
"#;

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

/// The interpreter with the `mcap` package.
fn python() -> PathBuf {
    common::python_with("mcap")
}

fn python_read(path: &Path) -> Value {
    let o = Command::new(python())
        .args(["-c", PY_READ, p(path)])
        .output()
        .unwrap();
    assert!(o.status.success(), "python failed: {}", text(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn info(path: &Path) -> (Value, Option<i32>) {
    let o = run(&["info", "--json", "--verify", p(path)]);
    let json = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|_| panic!("info printed no JSON: {}", text(&o.stderr)));
    (json, o.status.code())
}

/// Chunks of `path` that are complete on disk (a quick look at the
/// records, not padtrack's reader).
fn complete_chunks(path: &Path) -> u64 {
    let Ok(bytes) = std::fs::read(path) else {
        return 0;
    };
    let mut pos = 8;
    let mut chunks = 0;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap());
        let Some(end) = (pos as u64 + 9).checked_add(len) else {
            break;
        };
        if end > bytes.len() as u64 {
            break;
        }
        chunks += u64::from(bytes[pos] == 0x06);
        pos = end as usize;
    }
    chunks
}

#[test]
fn a_killed_recording_streams_in_python_and_recover_finishes_it() {
    // Loudly, before anything runs: the test needs its reference reader.
    python();
    let dir = tempfile::tempdir().unwrap();
    let killed = dir.path().join("killed.mcap");
    let mut child = padtrack()
        .args([
            "record",
            "--source",
            "sim:ideal",
            "--out",
            p(&killed),
            "--duration",
            "600",
            "--fps",
            "20",
            "--realtime",
            "--compress",
            "jpeg",
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while complete_chunks(&killed) < CHUNKS_BEFORE_KILL + 2 {
        assert!(
            started.elapsed() < Duration::from_secs(RECORDING_TIMEOUT_S),
            "the recorder wrote {} chunks in {RECORDING_TIMEOUT_S} s",
            complete_chunks(&killed)
        );
        assert!(child.try_wait().unwrap().is_none(), "record ended early");
        std::thread::sleep(Duration::from_millis(POLL_MS));
    }
    // Rust's kill() is SIGKILL: no handler runs, nothing is finished.
    child.kill().unwrap();
    child.wait().unwrap();

    // padtrack's own reader: not finished, nothing truncated or damaged.
    let (before, code) = info(&killed);
    assert_eq!(before["finished"], false, "{before}");
    assert_eq!(code, Some(3), "info: unfinished but intact: {before}");
    let kept = before["messages"].as_u64().unwrap();
    assert!(kept > 0);

    // Python's streaming reader reads every complete chunk, then stops at
    // the end of the data (no footer): EndOfFile.
    let read = python_read(&killed);
    let streaming = &read["streaming"];
    assert_eq!(streaming["messages"].as_u64(), Some(kept), "{read}");
    assert!(
        streaming["error"]
            .as_str()
            .is_some_and(|e| e.starts_with("EndOfFile")),
        "{read}"
    );
    // The seeking reader looks for a footer first and finds none.
    assert!(read["seeking"]["error"].is_string(), "{read}");

    let recovered = dir.path().join("recovered.mcap");
    let o = run(&["recover", p(&killed), p(&recovered)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let said = text(&o.stderr);
    assert!(
        said.contains(&format!("kept {kept} messages"))
            && said.contains("/camera/image/compressed"),
        "{said}"
    );
    let read = python_read(&recovered);
    for reader in ["streaming", "seeking"] {
        assert_eq!(read[reader]["messages"].as_u64(), Some(kept), "{read}");
        assert!(read[reader]["error"].is_null(), "{read}");
    }
    let (after, code) = info(&recovered);
    assert_eq!(code, Some(0), "{after}");
    assert_eq!(after["finished"], true);
    assert_eq!(after["messages"].as_u64(), Some(kept));
    assert_eq!(after["attachments"][0]["name"], "padtrack-calibration.json");
    assert_eq!(after["metadata"]["padtrack"]["tool"], "padtrack record");
    // The recovered file replays: the tracker sees every frame.
    let replayed = dir.path().join("replayed.mcap");
    let o = run(&["replay", p(&recovered), "--out", p(&replayed)]);
    assert!(o.status.success(), "{}", text(&o.stderr));
}

#[test]
fn recover_keeps_what_damage_spares_and_says_what_was_lost() {
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/sample.mcap");
    let mut bytes = std::fs::read(&sample).unwrap();
    // Scribble over the middle of the third chunk.
    let mut pos = 8;
    let mut chunks = Vec::new();
    while pos + 9 <= bytes.len() && bytes[pos] != 0x0F {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if bytes[pos] == 0x06 {
            chunks.push((pos, len));
        }
        pos += 9 + len;
    }
    let (start, len) = chunks[2];
    for b in &mut bytes[start + len / 2..start + len / 2 + 256] {
        *b ^= 0xA5;
    }
    let dir = tempfile::tempdir().unwrap();
    let damaged = dir.path().join("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();
    let (before, code) = info(&damaged);
    assert_eq!(code, Some(2), "info: damaged: {before}");
    let details = before["damage_details"].as_array().unwrap();
    assert!(
        details
            .iter()
            .any(|d| d["kind"] == "bad_chunk" && d["offset"].as_u64() == Some(start as u64)),
        "{before}"
    );
    let lost = before["messages_lost_known"].as_u64().unwrap();
    assert!(lost > 0, "{before}");

    let recovered = dir.path().join("recovered.mcap");
    let o = run(&["recover", p(&damaged), p(&recovered)]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains(&format!("corrupt chunk at byte {start}")));
    let (after, code) = info(&recovered);
    assert_eq!(code, Some(0), "{after}");
    let (intact, _) = info(&sample);
    assert_eq!(
        after["messages"].as_u64().unwrap() + lost,
        intact["messages"].as_u64().unwrap()
    );
    let read = python_read(&recovered);
    assert_eq!(read["seeking"]["messages"], after["messages"], "{read}");
    // The input is never the output.
    let o = run(&["recover", p(&damaged), p(&damaged)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("the input itself"));
}

#[test]
fn the_daemon_keeps_an_unfinished_recording_it_finds_and_says_how_to_recover_it() {
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/sample.mcap");
    let bytes = std::fs::read(&sample).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let live = dir.path().join("live.mcap");
    // What a hard kill leaves: no footer (here, the sample cut short).
    let unfinished = &bytes[..bytes.len() / 2];
    std::fs::write(&live, unfinished).unwrap();
    let source = format!("mcap:{}", sample.display());
    let o = run(&[
        "track",
        "--source",
        &source,
        "--flat-out",
        "--no-ws",
        "--record",
        p(&live),
    ]);
    let said = text(&o.stderr);
    assert!(o.status.success(), "{said}");
    let kept = dir.path().join("live.unfinished-1.mcap");
    assert!(
        said.contains("unfinished recording")
            && said.contains(&format!("padtrack recover {}", kept.display())),
        "{said}"
    );
    assert_eq!(std::fs::read(&kept).unwrap(), unfinished, "kept untouched");
    let (new, code) = info(&live);
    assert_eq!(code, Some(0), "the new recording is finished: {new}");
    // A finished recording is not unfinished: a second run moves nothing.
    let o = run(&[
        "track",
        "--source",
        &source,
        "--flat-out",
        "--no-ws",
        "--record",
        p(&live),
    ]);
    assert!(o.status.success());
    assert!(!text(&o.stderr).contains("unfinished recording"));
    assert!(!dir.path().join("live.unfinished-2.mcap").exists());
}

#[test]
fn record_keeps_an_unfinished_recording_at_its_out_path() {
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/sample.mcap");
    let bytes = std::fs::read(&sample).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.mcap");
    let unfinished = &bytes[..bytes.len() / 2];
    std::fs::write(&out, unfinished).unwrap();
    let o = run(&[
        "record",
        "--source",
        "sim:ideal",
        "--robots",
        "1",
        "--duration",
        "0.2",
        "--out",
        p(&out),
    ]);
    let said = text(&o.stderr);
    assert!(o.status.success(), "{said}");
    let kept = dir.path().join("run.unfinished-1.mcap");
    assert!(
        said.contains("unfinished recording")
            && said.contains(&format!("padtrack recover {}", kept.display())),
        "{said}"
    );
    assert_eq!(std::fs::read(&kept).unwrap(), unfinished, "kept untouched");
    let (_, code) = info(&out);
    assert_eq!(code, Some(0), "the new recording is finished");
}
