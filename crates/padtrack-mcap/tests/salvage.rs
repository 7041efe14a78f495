//! Hostile and damaged files (issue 14): decompression bombs, impossible
//! lengths, cut files, flipped bytes. Every damaged file is made here by a
//! small generator, from files the mcap crate or padtrack's writer wrote.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet};
use std::io::{Cursor, Seek, SeekFrom, Write};
use std::ops::ControlFlow;
use std::path::Path;
use std::rc::Rc;

use common::*;
use foxglove::messages::RawImage;
use padtrack_mcap::container::{
    MAX_CHUNK_UNCOMPRESSED_BYTES, RawMessage, RecordVisitor, ScanOutcome, Scanner,
};
use padtrack_mcap::summary::{SummaryRead, read_summary};
use padtrack_mcap::writer::{ImageOutput, RecordingOptions, RecordingWriter};
use padtrack_mcap::{
    Damage, McapFile, NoCodec, Resync, VideoOptions, inspect, read_video, select_video_topic,
};

const W: u32 = 64;
const H: u32 = 48;

/// Every message a scan hands out: (channel, sequence, log time).
#[derive(Default)]
struct Collect {
    messages: Vec<(u16, u32, u64)>,
    offsets: Vec<u64>,
}

impl RecordVisitor for Collect {
    fn message(&mut self, m: &RawMessage<'_>) -> ControlFlow<()> {
        self.messages.push((m.channel_id, m.sequence, m.log_time));
        self.offsets.push(m.file_offset);
        ControlFlow::Continue(())
    }
}

fn scan(bytes: &[u8]) -> (Collect, ScanOutcome) {
    let mut collect = Collect::default();
    let outcome = Scanner::new().scan(bytes, &mut collect).unwrap();
    (collect, outcome)
}

/// Top-level records of an intact file: (offset, opcode, body length).
fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let opcode = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((pos, opcode, len));
        if opcode == mcap::records::op::FOOTER {
            break;
        }
        match (pos + 9).checked_add(len) {
            Some(next) => pos = next,
            None => break,
        }
    }
    out
}

fn sample() -> Vec<u8> {
    std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/sample.mcap"))
        .unwrap()
}

fn save(dir: &tempfile::TempDir, name: &str, bytes: &[u8]) -> McapFile {
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    McapFile::open(&path).unwrap()
}

fn frames_read(file: &McapFile) -> (u64, padtrack_mcap::ReadReport) {
    let topic = select_video_topic(file, None).unwrap();
    let mut n = 0;
    let report = read_video(file, &topic, &VideoOptions::default(), &mut NoCodec, |_| {
        n += 1;
        ControlFlow::Continue(())
    })
    .unwrap();
    (n, report)
}

fn put_u64(bytes: &mut [u8], at: usize, value: u64) {
    bytes[at..at + 8].copy_from_slice(&value.to_le_bytes());
}

/// Magic, an empty Header record, one chunk of `compression` whose data is
/// `data` and whose header declares `declared` uncompressed bytes, and a
/// DataEnd: a file cut before its summary.
fn one_chunk_file(compression: &str, data: &[u8], declared: u64) -> Vec<u8> {
    let mut f = mcap::MAGIC.to_vec();
    f.push(mcap::records::op::HEADER);
    f.extend(8u64.to_le_bytes());
    f.extend([0u8; 8]);
    let mut body = Vec::new();
    body.extend(0u64.to_le_bytes()); // message start time
    body.extend(0u64.to_le_bytes()); // message end time
    body.extend(declared.to_le_bytes());
    body.extend(0u32.to_le_bytes()); // no CRC
    body.extend((compression.len() as u32).to_le_bytes());
    body.extend(compression.as_bytes());
    body.extend((data.len() as u64).to_le_bytes());
    body.extend(data);
    f.push(mcap::records::op::CHUNK);
    f.extend((body.len() as u64).to_le_bytes());
    f.extend(body);
    f.push(mcap::records::op::DATA_END);
    f.extend(4u64.to_le_bytes());
    f.extend([0u8; 4]);
    f
}

fn lz4_frame(content: &[u8]) -> Vec<u8> {
    let mut encoder = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
    encoder.write_all(content).unwrap();
    let (bytes, result) = encoder.finish();
    result.unwrap();
    bytes
}

/// The bomb: one lz4 chunk of a few bytes claiming 2^31
/// uncompressed bytes (116 bytes in all).
fn lz4_bomb() -> Vec<u8> {
    one_chunk_file("lz4", &lz4_frame(b"pad"), 1 << 31)
}

fn bad_chunk_reason(outcome: &ScanOutcome) -> String {
    outcome
        .damage
        .iter()
        .find_map(|d| match d {
            Damage::BadChunk { reason, .. } => Some(reason.clone()),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no bad chunk in {:?}", outcome.damage))
}

#[test]
fn decompression_bombs_are_refused_before_anything_is_allocated() {
    let bomb = lz4_bomb();
    assert_eq!(bomb.len(), 116, "the issue's 116-byte file");
    let (_, outcome) = scan(&bomb);
    let reason = bad_chunk_reason(&outcome);
    assert!(
        reason.contains("2147483648") && reason.contains("MAX_CHUNK_UNCOMPRESSED_BYTES"),
        "{reason}"
    );
    // Under the limit, but more than the compressed bytes can hold.
    for (compression, data) in [
        ("lz4", lz4_frame(b"pad")),
        ("zstd", zstd::bulk::compress(b"pad", 3).unwrap()),
    ] {
        let file = one_chunk_file(compression, &data, MAX_CHUNK_UNCOMPRESSED_BYTES);
        let reason = bad_chunk_reason(&scan(&file).1);
        assert!(
            reason.contains("can hold at most"),
            "{compression}: {reason}"
        );
    }
    // A zstd frame that declares its content size: that size, exactly.
    let mut declared = Vec::new();
    let mut encoder = zstd::stream::write::Encoder::new(&mut declared, 3).unwrap();
    encoder.set_pledged_src_size(Some(3)).unwrap();
    encoder.include_contentsize(true).unwrap();
    encoder.write_all(b"pad").unwrap();
    encoder.finish().unwrap();
    let reason = bad_chunk_reason(&scan(&one_chunk_file("zstd", &declared, 4)).1);
    assert!(reason.contains("can hold at most 3"), "{reason}");
    // Every command's reader reports the bomb and goes on.
    let dir = tempfile::tempdir().unwrap();
    let file = save(&dir, "bomb.mcap", &bomb);
    for verify in [false, true] {
        let info = inspect(&file, &mut NoCodec, verify).unwrap();
        assert!(
            info.damage
                .iter()
                .any(|d| matches!(d, Damage::BadChunk { .. })),
            "{:?}",
            info.damage
        );
    }
}

/// The environment variable that makes this test binary a memory-limited
/// child running the bombs.
const CHILD_ENV: &str = "PADTRACK_MCAP_BOMB_CHILD";
/// Address space the child may use, bytes: the 2 GiB a bomb asked for
/// cannot fit, the test binary with OpenCV mapped does.
const CHILD_ADDRESS_SPACE_BYTES: u64 = 1536 << 20;
/// Peak resident memory the child may reach, KiB: the bombs add nothing
/// measurable to a test binary's own.
const CHILD_PEAK_RSS_KIB: u64 = 200 * 1024;

fn peak_rss_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap()
}

#[test]
fn bombs_stay_small_under_a_memory_limit() {
    if std::env::var_os(CHILD_ENV).is_some() {
        let limit = rustix::process::Rlimit {
            current: Some(CHILD_ADDRESS_SPACE_BYTES),
            maximum: Some(CHILD_ADDRESS_SPACE_BYTES),
        };
        rustix::process::setrlimit(rustix::process::Resource::As, limit).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let mut files = vec![lz4_bomb()];
        for declared in [1 << 31, MAX_CHUNK_UNCOMPRESSED_BYTES, u64::MAX] {
            files.push(one_chunk_file("lz4", &lz4_frame(b"pad"), declared));
            files.push(one_chunk_file(
                "zstd",
                &zstd::bulk::compress(&[0u8; 4096], 19).unwrap(),
                declared,
            ));
            files.push(one_chunk_file("", b"pad", declared));
        }
        for (i, bytes) in files.iter().enumerate() {
            let (_, outcome) = scan(bytes);
            assert!(!outcome.damage.is_empty());
            let file = save(&dir, &format!("bomb{i}.mcap"), bytes);
            inspect(&file, &mut NoCodec, true).unwrap();
        }
        println!("peak_rss_kib={}", peak_rss_kib());
        return;
    }
    let output = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "bombs_stay_small_under_a_memory_limit",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "child failed: {stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let peak: u64 = stdout
        .lines()
        .find_map(|l| l.split("peak_rss_kib=").nth(1))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no peak in {stdout}"));
    eprintln!("peak resident memory of the bomb child: {peak} KiB");
    assert!(peak < CHILD_PEAK_RSS_KIB, "{peak} KiB");
}

/// The first MessageIndex record of `bytes`: its offset.
fn first_message_index(bytes: &[u8]) -> usize {
    records(bytes)
        .into_iter()
        .find(|r| r.1 == mcap::records::op::MESSAGE_INDEX)
        .unwrap()
        .0
}

#[test]
fn one_impossible_length_in_the_sample_costs_no_frame() {
    let intact = sample();
    let dir = tempfile::tempdir().unwrap();
    let (all, report) = frames_read(&save(&dir, "intact.mcap", &intact));
    assert!(report.is_clean() && all == 40, "{all} frames, {report:?}");
    let at = first_message_index(&intact);
    let mut bad = intact.clone();
    put_u64(&mut bad, at + 1, u64::MAX);
    // With the summary (and its chunk indexes), and without it: the file
    // cut after its data section, and a summary whose CRC fails.
    let summary_start = match read_summary(&intact) {
        SummaryRead::Readable(s) => s.summary_start as usize,
        other => panic!("{other:?}"),
    };
    let no_summary = bad[..summary_start].to_vec();
    let mut bad_crc = bad.clone();
    let crc_at = bad_crc.len() - 8 - 4;
    bad_crc[crc_at] ^= 0xFF;
    for (name, bytes) in [
        ("bad.mcap", &bad),
        ("cut.mcap", &no_summary),
        ("bad-crc.mcap", &bad_crc),
    ] {
        let (frames, report) = frames_read(&save(&dir, name, bytes));
        assert_eq!(frames, all, "{name}: {report:?}");
        let damage = report
            .damage
            .iter()
            .find(|d| matches!(d, Damage::BadLength { .. }))
            .unwrap_or_else(|| panic!("{name}: {:?}", report.damage));
        match damage {
            Damage::BadLength {
                offset, resumed_at, ..
            } => {
                assert_eq!(*offset, at as u64, "{name}");
                assert!(resumed_at.is_some_and(|r| r > at as u64), "{name}");
            }
            _ => unreachable!(),
        }
        let text = damage.to_string();
        assert!(
            text.contains(&at.to_string()) && text.contains("skipped"),
            "{text}"
        );
        assert!(
            !report
                .damage
                .iter()
                .any(|d| matches!(d, Damage::Truncated { .. })),
            "{name}: a bad length is not a truncation: {:?}",
            report.damage
        );
    }
}

#[test]
fn a_bad_chunk_length_resyncs_through_the_summary_or_by_scanning() {
    let intact = sample();
    let chunks: Vec<usize> = records(&intact)
        .into_iter()
        .filter(|r| r.1 == mcap::records::op::CHUNK)
        .map(|r| r.0)
        .collect();
    assert!(chunks.len() > 3);
    let (reference, _) = scan(&intact);
    // The second chunk's length set past the end: only it may be lost.
    let victim = chunks[1];
    let mut bad = intact.clone();
    put_u64(&mut bad, victim + 1, u64::MAX - 7);
    let (read, outcome) = scan(&bad);
    let lost_offsets: BTreeSet<u64> = reference
        .offsets
        .iter()
        .zip(&reference.messages)
        .filter(|(_, m)| !read.messages.contains(m))
        .map(|(o, _)| *o)
        .collect();
    assert!(
        lost_offsets.iter().all(|&o| o == victim as u64),
        "lost messages outside the bad chunk: {lost_offsets:?}"
    );
    assert!(outcome.finished);
    // With the summary the resync lands at a record after the chunk; the
    // chunk header still knows its own size, so it is even read whole.
    assert!(read.messages.len() + 40 >= reference.messages.len());
    let via: Vec<Option<Resync>> = outcome
        .damage
        .iter()
        .filter_map(|d| match d {
            Damage::BadLength { via, .. } => Some(*via),
            _ => None,
        })
        .collect();
    let repaired = outcome.damage.iter().any(
        |d| matches!(d, Damage::BadRecord { reason, .. } if reason.contains("read by the header")),
    );
    assert!(repaired || !via.is_empty(), "{:?}", outcome.damage);
}

/// A RecordingWriter output that can be looked at while being written.
#[derive(Clone, Default)]
struct Shared(Rc<RefCell<Cursor<Vec<u8>>>>);

impl Shared {
    fn bytes(&self) -> Vec<u8> {
        self.0.borrow().get_ref().clone()
    }
}

impl Write for Shared {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Shared {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.0.borrow_mut().seek(pos)
    }
}

/// A padtrack recording of `frames` raw frames in chunks of about three
/// frames, and the bytes on "disk" after each frame.
fn padtrack_recording(
    frames: u32,
    compression: Option<mcap::Compression>,
) -> (Vec<u8>, Vec<Vec<u8>>) {
    recording_in_chunks_of(frames, 3, compression)
}

/// A padtrack recording of `frames` raw frames, chunks closing after about
/// `chunk_frames` frames.
fn recording_in_chunks_of(
    frames: u32,
    chunk_frames: u32,
    compression: Option<mcap::Compression>,
) -> (Vec<u8>, Vec<Vec<u8>>) {
    let out = Shared::default();
    let mut w = RecordingWriter::new(
        out.clone(),
        RecordingOptions {
            images: ImageOutput::Raw,
            chunk_bytes: u64::from(chunk_frames) * u64::from(3 * W * H),
            max_chunk_ns: u64::MAX,
            compression,
            ..RecordingOptions::default()
        },
    )
    .unwrap();
    w.write_metadata("padtrack", BTreeMap::from([("tool".into(), "test".into())]))
        .unwrap();
    let mut snapshots = Vec::new();
    for i in 0..frames {
        let t = 1_000 + u64::from(i) * 40_000_000;
        w.write_image(t, t, &picture(W, H, i), &mut NoCodec)
            .unwrap();
        w.write_tracking(t, t, &[], &[]).unwrap();
        snapshots.push(out.bytes());
    }
    w.finish().unwrap();
    (out.bytes(), snapshots)
}

#[test]
fn a_recording_cut_at_any_moment_ends_on_a_whole_chunk() {
    for compression in [
        Some(mcap::Compression::Zstd),
        Some(mcap::Compression::Lz4),
        None,
    ] {
        let (finished, snapshots) = padtrack_recording(12, compression);
        let (all, outcome) = scan(&finished);
        assert!(outcome.finished && outcome.damage.is_empty());
        let mut seen_before = 0;
        for (i, cut) in snapshots.iter().enumerate() {
            // What a hard kill leaves: no placeholder, no half chunk, so
            // nothing is truncated and only the footer is missing.
            let (read, outcome) = scan(cut);
            assert!(
                matches!(outcome.damage.as_slice(), [Damage::Unfinished { .. }]),
                "{compression:?} after frame {i}: {:?}",
                outcome.damage
            );
            // A kill loses at most the chunk in progress (about three
            // frames of three messages: image, poses, overlay).
            assert!(read.messages.len() >= seen_before);
            seen_before = read.messages.len();
            assert!(
                read.messages.len() + 3 * 4 >= 3 * (i + 1),
                "{compression:?}: {} messages after frame {i}",
                read.messages.len()
            );
            assert!(read.messages.iter().all(|m| all.messages.contains(m)));
        }
    }
}

#[test]
fn any_flipped_byte_costs_at_most_the_chunk_it_lies_in() {
    let (finished, _) = padtrack_recording(10, Some(mcap::Compression::Lz4));
    let summary_start = match read_summary(&finished) {
        SummaryRead::Readable(s) => s.summary_start as usize,
        other => panic!("{other:?}"),
    };
    let unfinished = finished[..summary_start].to_vec();
    for bytes in [&finished, &unfinished] {
        let (reference, _) = scan(bytes);
        let spans: Vec<(usize, usize)> = records(bytes)
            .into_iter()
            .filter(|r| r.1 == mcap::records::op::CHUNK)
            .map(|r| (r.0, r.0 + 9 + r.2))
            .collect();
        let chunk_of = |at: usize| spans.iter().find(|s| s.0 <= at && at < s.1).map(|s| s.0);
        for at in (8..bytes.len()).step_by(13) {
            let mut bad = bytes.clone();
            bad[at] ^= 0x10;
            let (read, _) = scan(&bad);
            let hit = chunk_of(at);
            for (message, &offset) in reference.messages.iter().zip(&reference.offsets) {
                if Some(offset as usize) != hit {
                    assert!(
                        read.messages.contains(message),
                        "flip at byte {at} (chunk {hit:?}) lost {message:?} of the chunk at {offset}"
                    );
                }
            }
        }
    }
}

#[test]
fn a_cut_chunk_yields_its_complete_records() {
    for compression in [
        Some(mcap::Compression::Zstd),
        Some(mcap::Compression::Lz4),
        None,
    ] {
        // Chunks of 40 frames: 368 kB, several zstd blocks of 128 kiB.
        let (finished, _) = recording_in_chunks_of(90, 40, compression);
        let (reference, _) = scan(&finished);
        let chunks: Vec<(usize, usize)> = records(&finished)
            .into_iter()
            .filter(|r| r.1 == mcap::records::op::CHUNK)
            .map(|r| (r.0, r.2))
            .collect();
        // The biggest chunk, cut 32 bytes short (a zstd block can hold
        // most of a chunk of these pictures).
        let &(start, len) = chunks.iter().max_by_key(|c| c.1).unwrap();
        let cut = &finished[..start + 9 + len - 32];
        let (read, outcome) = scan(cut);
        let salvaged = outcome
            .damage
            .iter()
            .find_map(|d| match d {
                Damage::Truncated {
                    record_offset,
                    salvaged_messages,
                    ..
                } if *record_offset == start as u64 => Some(*salvaged_messages),
                _ => None,
            })
            .unwrap_or_else(|| panic!("{compression:?}: {:?}", outcome.damage));
        assert!(salvaged > 0, "{compression:?}");
        let before = reference
            .offsets
            .iter()
            .filter(|&&o| (o as usize) < start)
            .count();
        assert_eq!(read.messages.len() as u64, before as u64 + salvaged);
        assert!(read.messages.iter().all(|m| reference.messages.contains(m)));
    }
}

#[test]
fn a_chunk_left_by_a_killed_seeking_writer_is_salvaged() {
    // mcap's seeking writer writes a placeholder length of u64::MAX and
    // comes back to it when the chunk closes: a kill leaves it.
    let out = Shared::default();
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Lz4))
        .chunk_size(Some(64 << 20))
        .create(out.clone())
        .unwrap();
    let (name, enc, schema) = foxglove_schema::<RawImage>();
    let sid = w.add_schema(&name, &enc, &schema).unwrap();
    let ch = w
        .add_channel(sid, "/cam", "protobuf", &BTreeMap::new())
        .unwrap();
    for i in 0..40u32 {
        let t = u64::from(i) + 1;
        let data = foxglove_raw(W, H, "bgr8", 3 * W, picture(W, H, i).into_data(), t);
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i,
                log_time: t,
                publish_time: t,
            },
            &data,
        )
        .unwrap();
    }
    let killed = out.bytes();
    let chunk = records(&killed)
        .into_iter()
        .find(|r| r.1 == mcap::records::op::CHUNK)
        .unwrap();
    assert_eq!(chunk.2, u64::MAX as usize, "placeholder length");
    let dir = tempfile::tempdir().unwrap();
    let (frames, report) = frames_read(&save(&dir, "killed.mcap", &killed));
    assert!(frames > 10, "{frames} frames, {:?}", report.damage);
    assert!(
        matches!(report.damage.as_slice(), [Damage::Truncated { salvaged_messages, .. }] if *salvaged_messages == frames),
        "{:?}",
        report.damage
    );
    drop(w);
}

#[test]
fn a_summary_that_lies_is_not_used() {
    let intact = sample();
    let footer = intact.len() - 8 - 29;
    let mut out_of_range = intact.clone();
    put_u64(&mut out_of_range, footer + 9, intact.len() as u64 * 2);
    let mut bad_crc = intact.clone();
    bad_crc[footer - 3] ^= 1;
    for bytes in [&out_of_range, &bad_crc] {
        assert!(matches!(read_summary(bytes), SummaryRead::Damaged(_)));
        let (read, outcome) = scan(bytes);
        let (all, _) = scan(&intact);
        assert_eq!(read.messages, all.messages);
        assert!(
            outcome
                .damage
                .iter()
                .any(|d| matches!(d, Damage::BadSummary { .. })),
            "{:?}",
            outcome.damage
        );
    }
    assert!(matches!(read_summary(&intact), SummaryRead::Readable(_)));
    assert!(matches!(
        read_summary(&intact[..intact.len() - 1]),
        SummaryRead::NoFooter
    ));
}

#[test]
fn an_unfinished_recording_is_set_aside_and_a_finished_one_left_alone() {
    use padtrack_mcap::writer::{is_unfinished_recording, set_aside_unfinished};
    let dir = tempfile::tempdir().unwrap();
    let (finished, snapshots) = padtrack_recording(4, None);
    let path = dir.path().join("live.mcap");
    assert!(!is_unfinished_recording(&path).unwrap(), "missing");
    std::fs::write(&path, &finished).unwrap();
    assert_eq!(set_aside_unfinished(&path).unwrap(), None);
    assert!(path.exists());
    for n in 1..=2 {
        std::fs::write(&path, &snapshots[1]).unwrap();
        let aside = set_aside_unfinished(&path).unwrap().expect("set aside");
        let kept = dir.path().join(format!("live.unfinished-{n}.mcap"));
        assert_eq!(aside.kept_as, kept);
        assert!(!path.exists());
        assert_eq!(std::fs::read(&kept).unwrap(), snapshots[1]);
        assert!(aside.to_string().contains("padtrack recover"));
    }
    // Not MCAP: not a recording of ours, left alone.
    std::fs::write(&path, b"notes").unwrap();
    assert_eq!(set_aside_unfinished(&path).unwrap(), None);
}

#[test]
fn a_compressed_image_declaring_a_huge_size_is_refused_before_decoding() {
    use padtrack_mcap::codec::declared_size;
    use padtrack_mcap::video::decode_image;
    use padtrack_mcap::{CompressedFormat, ImageCodec, ImageKind, OpenCvCodec};
    let mut codec = OpenCvCodec::new();
    let image = picture(W, H, 3);
    for format in [CompressedFormat::Jpeg, CompressedFormat::Png] {
        let mut bytes = Vec::new();
        codec.encode(format, &image, &mut bytes).unwrap();
        // What OpenCV wrote, read back from the header alone.
        assert_eq!(declared_size(format, &bytes), Some((W, H)), "{format:?}");
        // The same header claiming 60000 × 60000 (3.6 Gpx).
        let mut bomb = bytes.clone();
        match format {
            CompressedFormat::Png => {
                bomb[16..20].copy_from_slice(&60_000u32.to_be_bytes());
                bomb[20..24].copy_from_slice(&60_000u32.to_be_bytes());
            }
            CompressedFormat::Jpeg => {
                let sof = (2..bomb.len() - 1)
                    .find(|&i| bomb[i] == 0xFF && bomb[i + 1] == 0xC0)
                    .unwrap();
                bomb[sof + 5..sof + 7].copy_from_slice(&60_000u16.to_be_bytes());
                bomb[sof + 7..sof + 9].copy_from_slice(&60_000u16.to_be_bytes());
            }
        }
        assert_eq!(declared_size(format, &bomb), Some((60_000, 60_000)));
        let message = foxglove_compressed(format.name(), bomb, 5);
        let mut out = padtrack_types::ImageBgr8::default();
        let err = decode_image(
            ImageKind::FoxgloveCompressed,
            &message,
            &mut codec,
            &mut out,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("60000x60000"), "{err}");
    }
    assert_eq!(declared_size(CompressedFormat::Jpeg, b"\xFF\xD8\xFF"), None);
}

#[test]
fn a_file_of_broken_records_lists_a_bounded_number_of_them() {
    use padtrack_mcap::container::MAX_DAMAGE_LISTED;
    // Attachments whose CRC fails, one after the other: each is damage.
    let mut f = mcap::MAGIC.to_vec();
    let mut body = Vec::new();
    body.extend([0u8; 16]); // log and create time
    body.extend(1u32.to_le_bytes());
    body.extend(b"a");
    body.extend(0u32.to_le_bytes()); // media type
    body.extend(1u64.to_le_bytes());
    body.push(7);
    body.extend(0xDEAD_BEEFu32.to_le_bytes()); // a CRC that fails
    let records = 3 * MAX_DAMAGE_LISTED;
    for _ in 0..records {
        f.push(mcap::records::op::ATTACHMENT);
        f.extend((body.len() as u64).to_le_bytes());
        f.extend(&body);
    }
    let (_, outcome) = scan(&f);
    assert_eq!(outcome.damage.len(), MAX_DAMAGE_LISTED);
    assert!(
        matches!(&outcome.damage[0], Damage::BadRecord { reason, .. } if reason.contains("CRC mismatch"))
    );
    // Every attachment and the missing footer are accounted for.
    assert_eq!(
        outcome.damage.len() as u64 + outcome.damage_not_listed,
        records as u64 + 1
    );
    assert!(outcome.is_damaged());
}
