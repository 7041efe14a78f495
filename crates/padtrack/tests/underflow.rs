//! Counts and spans read from files cannot underflow: a recording whose
//! Statistics record ends before it starts.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::run_padtrack;

/// Opcode of an MCAP Statistics record.
const STATISTICS_OPCODE: u8 = 0x0B;
/// Offset of `message_start_time` in a Statistics body: message count (8),
/// schema count (2), channel, attachment, metadata and chunk counts (4 each).
const START_TIME_OFFSET: usize = 8 + 2 + 4 * 4;
/// A Footer record with its prefix, and the closing magic.
const FOOTER_RECORD_BYTES: usize = 9 + 20;
const MAGIC_BYTES: usize = 8;

fn u64_at(bytes: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap())
}

/// `info` once panicked ("attempt to subtract with overflow") on a file
/// whose statistics say its messages end before they start.
#[test]
fn info_survives_statistics_that_end_before_they_start() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("stats.mcap");
    let out = run_padtrack([
        "record",
        "--source",
        "sim:ideal",
        "--frames",
        "3",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut bytes = std::fs::read(&path).unwrap();
    let footer = bytes.len() - MAGIC_BYTES - FOOTER_RECORD_BYTES;
    let mut pos = usize::try_from(u64_at(&bytes, footer + 9)).unwrap();
    let mut patched = false;
    while pos < footer {
        let length = usize::try_from(u64_at(&bytes, pos + 1)).unwrap();
        if bytes[pos] == STATISTICS_OPCODE {
            let start = pos + 9 + START_TIME_OFFSET;
            bytes[start..start + 8].copy_from_slice(&u64::MAX.to_le_bytes());
            patched = true;
        }
        pos += 9 + length;
    }
    assert!(patched, "no Statistics record in the summary");
    std::fs::write(&path, &bytes).unwrap();
    for args in [vec!["info"], vec!["info", "--json"]] {
        let mut all = args.clone();
        all.push(path.to_str().unwrap());
        let out = run_padtrack(&all);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert_ne!(out.status.code(), Some(101), "{args:?}: {stderr}");
    }
}
