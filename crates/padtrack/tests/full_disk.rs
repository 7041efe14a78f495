//! A disk that fills up under `record` and `track --record`, for real: the
//! built binary runs in a child process whose file-size limit
//! (RLIMIT_FSIZE, set by util-linux `prlimit`, with SIGXFSZ ignored so the
//! write fails with EFBIG instead of killing the process) stops its writes
//! part-way, exactly where a full disk would (the same write(2) failing,
//! EFBIG for ENOSPC). No root, no tmpfs. `/dev/full` gives the real ENOSPC
//! where no partial file is needed.
//!
//! Each must name the file and the cause once, finish the file with what
//! fit (read back by the mcap crate to its end), and `track` must go on
//! tracking while it says the recording stopped.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{padtrack_bin, workspace_root};
use padtrack_protocol::client::PoseClient;

/// The mcap crate's words around an I/O error: printed once at most.
const MCAP_IO_PHRASE: &str = "I/O error from writing, or reading a compression stream";
/// What the kernel says when a write passes RLIMIT_FSIZE.
const EFBIG_TEXT: &str = "File too large";
/// Longest a test waits for the daemon.
const DAEMON_BUDGET: Duration = Duration::from_secs(60);

/// Runs padtrack with files limited to `limit_bytes`.
fn limited(limit_bytes: u64, args: &[&str]) -> Command {
    assert!(
        Command::new("prlimit")
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success()),
        "prlimit (util-linux) is needed: scripts/setup installs it"
    );
    let mut command = Command::new("sh");
    // `trap '' XFSZ` sets SIGXFSZ to ignored, which exec keeps.
    command
        .arg("-c")
        .arg(r#"trap '' XFSZ; exec prlimit --fsize="$0" "$@""#)
        .arg(limit_bytes.to_string())
        .arg(padtrack_bin())
        .args(args)
        .current_dir(workspace_root());
    command
}

fn stderr_of(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// Every message of a finished MCAP file, read by the mcap crate to the
/// end without an error: (topic, count).
fn topics(bytes: &[u8]) -> BTreeMap<String, u64> {
    let mut counts = BTreeMap::new();
    for message in mcap::MessageStream::new(bytes).unwrap() {
        let message = message.unwrap_or_else(|e| panic!("the file does not read to its end: {e}"));
        *counts.entry(message.channel.topic.clone()).or_insert(0) += 1;
    }
    counts
}

/// The `padtrack-drops` metadata of a file (a linear read: a sealed file
/// has no summary to index it).
fn drops_metadata(bytes: &[u8]) -> BTreeMap<String, String> {
    let mut found = None;
    for record in mcap::read::LinearReader::new(bytes).unwrap() {
        if let mcap::records::Record::Metadata(m) = record.unwrap() {
            if m.name == "padtrack-drops" {
                found = Some(m.metadata);
            }
        }
    }
    found.expect("a padtrack-drops metadata record")
}

/// The number just before `words` in `text` ("… 12 frames that fit").
fn number_before(text: &str, words: &str) -> u64 {
    let at = text
        .find(words)
        .unwrap_or_else(|| panic!("`{words}` not in: {text}"));
    let digits: String = text[..at]
        .trim_end()
        .chars()
        .rev()
        .take_while(char::is_ascii_digit)
        .collect();
    digits
        .chars()
        .rev()
        .collect::<String>()
        .parse()
        .unwrap_or_else(|_| panic!("no number before `{words}` in: {text}"))
}

fn assert_one_clear_error(stderr: &str, path: &Path, cause: &str) {
    assert!(!stderr.contains("panicked"), "{stderr}");
    let error = stderr
        .lines()
        .find(|l| l.starts_with("padtrack: error: "))
        .unwrap_or_else(|| panic!("no error line: {stderr}"));
    assert!(error.contains(&path.display().to_string()), "{error}");
    assert!(error.contains(cause), "{error}");
    assert!(error.matches(MCAP_IO_PHRASE).count() <= 1, "{error}");
    assert_eq!(error.matches(cause).count(), 1, "{error}");
}

#[test]
fn record_on_a_disk_that_fills_up_names_the_file_and_keeps_what_fit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("full.mcap");
    // Raw 768×576 frames (1.3 MB) through lz4: the limit falls a few
    // chunks in.
    let output = limited(
        12_000_000,
        &[
            "record",
            "--source",
            "sim:ideal",
            "--frames",
            "40",
            "--chunk-compression",
            "lz4",
            "--out",
            out.to_str().unwrap(),
        ],
    )
    .output()
    .unwrap();
    let stderr = stderr_of(&output);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert_one_clear_error(&stderr, &out, EFBIG_TEXT);
    let attempted = number_before(&stderr, "frames; the file was finished");
    let kept = number_before(&stderr, "frames that fit");
    assert!(kept > 0 && kept <= attempted && attempted < 40, "{stderr}");

    let bytes = std::fs::read(&out).unwrap();
    assert!(bytes.len() <= 12_000_000);
    let counts = topics(&bytes);
    assert_eq!(counts.get("/padtrack/poses"), Some(&kept), "{counts:?}");
    // A frame is kept with its poses; its image may have made it alone.
    let images = counts.get("/camera/image").copied().unwrap_or(0);
    assert!(images == kept || images == kept + 1, "{counts:?}");
    let metadata = drops_metadata(&bytes);
    assert_eq!(metadata["frames_in_file"], kept.to_string());
    assert_eq!(metadata["frames_in"], attempted.to_string());
    assert!(
        metadata["stopped.record"].contains(EFBIG_TEXT),
        "{metadata:?}"
    );
    // padtrack's own reader takes it too.
    let info = Command::new(padtrack_bin())
        .args(["info", out.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(text.contains("padtrack-drops"), "{text}");
}

#[test]
fn record_to_a_full_device_names_it_and_enospc() {
    let full = Path::new("/dev/full");
    assert!(full.exists(), "/dev/full is part of every Linux system");
    for args in [
        vec![
            "record",
            "--source",
            "sim:ideal",
            "--frames",
            "3",
            "--out",
            "/dev/full",
        ],
        // `track` lost the cause once: it must name it at start-up.
        vec![
            "track",
            "--source",
            "sim:ideal",
            "--no-ws",
            "--duration",
            "1",
            "--record",
            "/dev/full",
        ],
    ] {
        let output = Command::new(padtrack_bin())
            .args(&args)
            .current_dir(workspace_root())
            .output()
            .unwrap();
        let stderr = stderr_of(&output);
        assert_eq!(output.status.code(), Some(1), "{args:?}: {stderr}");
        assert_one_clear_error(&stderr, full, "No space left on device");
    }
}

/// The parts of `track`'s exit line about the recorder.
#[derive(Debug)]
struct RecorderLine {
    handed: u64,
    kept: u64,
    after_stop: u64,
}

fn recorder_line(stderr: &str) -> (u64, RecorderLine) {
    let exit = stderr
        .lines()
        .find(|l| l.starts_with("padtrack: ") && l.contains(" frames in, "))
        .unwrap_or_else(|| panic!("no exit line: {stderr}"));
    let processed = number_before(exit, "processed");
    let record = &exit[exit.find("record: ").expect("record counts")..];
    (
        processed,
        RecorderLine {
            handed: number_before(record, "handed"),
            kept: number_before(record, "kept"),
            after_stop: number_before(record, "after it stopped"),
        },
    )
}

#[test]
fn track_goes_on_tracking_when_its_recording_fills_the_disk() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("live.mcap");
    let mut client = PoseClient::bind("127.0.0.1:0".parse().unwrap()).unwrap();
    let publish = format!("udp://{}", client.local_addr().unwrap());
    // 50 raw frames a second (66 MB/s) against 8 MB: the recorder stops
    // within the first quarter second; the run lasts two.
    let mut child = limited(
        8_000_000,
        &[
            "track",
            "--source",
            "sim:ideal",
            "--fps",
            "50",
            "--duration",
            "2",
            "--no-ws",
            "--sim-command-addr",
            "127.0.0.1:0",
            "--publish",
            &publish,
            "--record",
            out.to_str().unwrap(),
        ],
    )
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let deadline = Instant::now() + DAEMON_BUDGET;
    let mut datagrams = 0u64;
    while Instant::now() < deadline {
        match client.recv_timeout(Duration::from_millis(200)).unwrap() {
            Some(_) => datagrams += 1,
            None => {
                if child.try_wait().unwrap().is_some() {
                    break;
                }
            }
        }
    }
    let output = child.wait_with_output().unwrap();
    let stderr = stderr_of(&output);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert_one_clear_error(&stderr, &out, EFBIG_TEXT);
    assert!(
        stderr.contains("sink record stopped, tracking goes on without it"),
        "{stderr}"
    );
    let (processed, record) = recorder_line(&stderr);
    assert!(record.after_stop > 0, "{record:?}: {stderr}");
    assert_eq!(record.handed, processed);
    // Poses went out all along, long after the recording stopped.
    assert!(
        datagrams > record.handed - record.after_stop,
        "{datagrams} datagrams, {record:?}"
    );
    // The file holds exactly the frames the exit line says were kept.
    let bytes = std::fs::read(&out).unwrap();
    let counts = topics(&bytes);
    assert_eq!(
        counts.get("/padtrack/poses").copied().unwrap_or(0),
        record.kept
    );
    let metadata = drops_metadata(&bytes);
    assert_eq!(metadata["frames_in_file"], record.kept.to_string());
    assert!(
        metadata["stopped.record"].contains(EFBIG_TEXT),
        "{metadata:?}"
    );
}
