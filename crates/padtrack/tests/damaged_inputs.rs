//! Issue 14's damaged recordings through every command that reads MCAP
//! (`replay`, `info`, `noise`), run as a user runs them and under a memory
//! limit (`ulimit -v`, RLIMIT_AS): each ends in a result or a clear error,
//! never a panic, an abort or a huge allocation, and every command reads
//! what any command can.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Address space a command may use under test, KiB: the 2 GiB a bomb
/// asked for, or the 4 TB of a bit flip, cannot fit.
const ADDRESS_SPACE_KIB: u64 = 1536 * 1024;
/// Bit flips per damaged copy (the figure).
const FLIPS: usize = 32;
/// Damaged copies `noise` and `replay` read; `PADTRACK_DAMAGED_COPIES`
/// scales it up.
const DEFAULT_COPIES: u64 = 6;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_padtrack")
}

/// Runs padtrack under the memory limit.
fn limited(args: &[&str]) -> Output {
    let mut script = format!("ulimit -v {ADDRESS_SPACE_KIB}; exec \"$0\"");
    for i in 0..args.len() {
        script.push_str(&format!(" \"${}\"", i + 1));
    }
    Command::new("bash")
        .arg("-c")
        .arg(script)
        .arg(bin())
        .args(args)
        .output()
        .unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

fn sample() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/sample.mcap")
}

/// Top-level records: (offset, opcode, body length).
fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((pos, bytes[pos], len));
        if bytes[pos] == 0x02 {
            break;
        }
        pos += 9 + len;
    }
    out
}

/// `bytes` with the length of its first MessageIndex record set to
/// 2^64 − 1 (the reproduction).
fn bad_message_index_length(bytes: &[u8]) -> Vec<u8> {
    let at = records(bytes).into_iter().find(|r| r.1 == 0x07).unwrap().0;
    let mut bad = bytes.to_vec();
    bad[at + 1..at + 9].copy_from_slice(&u64::MAX.to_le_bytes());
    bad
}

/// A seeded xorshift: the same damaged copies on every run.
struct Flips(u64);

impl Flips {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    fn damage(&mut self, bytes: &[u8], flips: usize) -> Vec<u8> {
        let mut bad = bytes.to_vec();
        for _ in 0..flips {
            let at = (self.next() % bad.len() as u64) as usize;
            bad[at] ^= 1 << (self.next() % 8);
        }
        bad
    }
}

fn copies() -> u64 {
    std::env::var("PADTRACK_DAMAGED_COPIES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_COPIES)
}

/// Ended by itself with a status (not a signal: no abort) and, on failure,
/// a message naming the file.
fn assert_clean_end(o: &Output, file: &Path, what: &str) {
    let err = text(&o.stderr);
    assert!(
        o.status.code().is_some(),
        "{what}: killed by a signal: {err}"
    );
    assert!(!err.contains("panicked"), "{what}: {err}");
    if !o.status.success() && o.status.code() != Some(2) && o.status.code() != Some(3) {
        assert!(
            err.contains(p(file)),
            "{what}: the error names no file: {err}"
        );
    }
}

fn frames_tracked(stderr: &str) -> u64 {
    stderr
        .lines()
        .find_map(|l| l.strip_prefix("padtrack replay: "))
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

#[test]
fn one_bad_length_in_the_sample_still_replays_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad-length.mcap");
    std::fs::write(
        &bad,
        bad_message_index_length(&std::fs::read(sample()).unwrap()),
    )
    .unwrap();
    let out = dir.path().join("out.mcap");
    let o = limited(&["replay", p(&bad), "--out", p(&out)]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    // Before issue 14: "0 frames tracked" (the scanner stopped at the bad
    // length and hid the rest of the file).
    assert_eq!(frames_tracked(&err), 40, "{err}");
    assert!(err.contains("bad record length"), "{err}");
    let o = limited(&["info", "--verify", p(&bad)]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stdout));
    assert!(text(&o.stdout).contains("damage:"));
}

#[test]
fn the_lz4_bomb_is_refused_by_every_command_within_the_memory_limit() {
    // Magic, Header, one lz4 chunk of a 3-byte frame claiming 2^31 bytes,
    // DataEnd: 116 bytes.
    let mut frame = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
    std::io::Write::write_all(&mut frame, b"pad").unwrap();
    let (frame, result) = frame.finish();
    result.unwrap();
    let mut f = b"\x89MCAP0\r\n".to_vec();
    f.push(0x01);
    f.extend(8u64.to_le_bytes());
    f.extend([0u8; 8]);
    let mut body = Vec::new();
    body.extend([0u8; 16]);
    body.extend((1u64 << 31).to_le_bytes());
    body.extend([0u8; 4]);
    body.extend(3u32.to_le_bytes());
    body.extend(b"lz4");
    body.extend((frame.len() as u64).to_le_bytes());
    body.extend(&frame);
    f.push(0x06);
    f.extend((body.len() as u64).to_le_bytes());
    f.extend(body);
    f.push(0x0F);
    f.extend(4u64.to_le_bytes());
    f.extend([0u8; 4]);
    assert_eq!(f.len(), 116);
    let dir = tempfile::tempdir().unwrap();
    let bomb = dir.path().join("bomb.mcap");
    std::fs::write(&bomb, &f).unwrap();
    let out = dir.path().join("out.mcap");
    for args in [
        vec!["info", p(&bomb)],
        vec!["info", "--verify", p(&bomb)],
        vec!["replay", p(&bomb), "--out", p(&out)],
        vec!["noise", p(&bomb)],
    ] {
        let o = limited(&args);
        assert_clean_end(&o, &bomb, &args.join(" "));
        let said = text(&o.stdout) + &text(&o.stderr);
        assert!(
            said.contains("MAX_CHUNK_UNCOMPRESSED_BYTES")
                || (args[0] != "info" && said.contains(p(&bomb))),
            "{}: {said}",
            args.join(" ")
        );
    }
    let o = limited(&["info", "--verify", p(&bomb)]);
    assert_eq!(o.status.code(), Some(2));
}

/// A padtrack recording with pose topics and a calibration: what `noise`
/// reads.
fn pose_recording(dir: &Path) -> PathBuf {
    let path = dir.join("poses.mcap");
    let o = Command::new(bin())
        .args([
            "record",
            "--source",
            "sim:ideal",
            "--robots",
            "1",
            "--frames",
            "150",
            "--compress",
            "jpeg",
            "--out",
            p(&path),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    path
}

#[test]
fn noise_reads_what_replay_reads() {
    let dir = tempfile::tempdir().unwrap();
    let intact = pose_recording(dir.path());
    let reference = limited(&["noise", p(&intact), "--json", "-"]);
    assert!(reference.status.success(), "{}", text(&reference.stderr));
    // One impossible MessageIndex length: the mcap crate's linear reader
    // panicked on it (add overflow); the salvaging reader loses nothing.
    let bad = dir.path().join("bad-length.mcap");
    std::fs::write(
        &bad,
        bad_message_index_length(&std::fs::read(&intact).unwrap()),
    )
    .unwrap();
    let o = limited(&["noise", p(&bad), "--json", "-"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(o.stdout, reference.stdout, "same poses, same analysis");
    assert!(text(&o.stderr).contains("bad record length"));
    // Random bit flips: a result or a clear error, within the memory limit.
    // 32 flips hit most chunks of this small file (a chunk failing its CRC
    // is skipped whole); one flip costs at most one chunk, so noise still
    // has its series.
    let bytes = std::fs::read(&intact).unwrap();
    let mut flips = Flips(0x5EED_0000_0014);
    for i in 0..copies() {
        let damaged = dir.path().join(format!("flipped-{i}.mcap"));
        std::fs::write(&damaged, flips.damage(&bytes, FLIPS)).unwrap();
        let o = limited(&["noise", p(&damaged), "--json", "-"]);
        assert_clean_end(&o, &damaged, &format!("noise on copy {i}"));
        let out = dir.path().join("out.mcap");
        let o = limited(&["replay", p(&damaged), "--out", p(&out)]);
        assert_clean_end(&o, &damaged, &format!("replay on copy {i}"));
    }
    // One flipped byte costs at most its chunk: in the last chunk of
    // messages it shortens the series, which noise still analyses.
    let mut one = bytes.clone();
    let last_chunk = records(&bytes).into_iter().rfind(|r| r.1 == 0x06).unwrap();
    one[last_chunk.0 + 9 + last_chunk.2 / 2] ^= 0x04;
    let damaged = dir.path().join("one-flip.mcap");
    std::fs::write(&damaged, &one).unwrap();
    let o = limited(&["noise", p(&damaged), "--json", "-"]);
    let err = text(&o.stderr);
    assert!(o.status.success(), "noise on one flipped byte: {err}");
    assert!(
        err.contains(&format!("corrupt chunk at byte {}", last_chunk.0)),
        "{err}"
    );
    assert_ne!(o.stdout, reference.stdout, "a shorter series");
}

#[test]
fn a_cut_jpeg_recording_says_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let intact = pose_recording(dir.path());
    let bytes = std::fs::read(&intact).unwrap();
    let chunks: Vec<(usize, usize)> = records(&bytes)
        .into_iter()
        .filter(|r| r.1 == 0x06)
        .map(|r| (r.0, r.2))
        .collect();
    // Cut inside each of the first chunks (definitions, then frames).
    for (i, &(start, len)) in chunks.iter().take(4).enumerate() {
        let cut = dir.path().join(format!("cut-{i}.mcap"));
        std::fs::write(&cut, &bytes[..start + 9 + len / 2]).unwrap();
        let out = dir.path().join("out.mcap");
        let o = limited(&["replay", p(&cut), "--out", p(&out)]);
        assert_clean_end(&o, &cut, &format!("replay of cut {i}"));
        let err = text(&o.stderr);
        assert!(err.contains("truncated"), "cut {i}: {err}");
        if err.contains("no image topic") {
            assert!(err.contains("damaged"), "cut {i}: {err}");
        }
    }
}
