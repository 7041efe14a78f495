//! Damaged and unusual input: every readable frame is read, the rest is
//! named.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::ops::ControlFlow;

use common::*;
use foxglove::messages::{PosesInFrame, RawImage};
use padtrack_mcap::{
    Damage, Error, McapFile, NoCodec, VideoCheck, VideoOptions, inspect, read_video,
    select_video_topic,
};

const W: u32 = 64;
const H: u32 = 48;
const FRAMES: u32 = 30;

fn raw_file(layout: Layout, encoding: &str) -> Vec<u8> {
    let (name, enc, schema) = foxglove_schema::<RawImage>();
    let messages: Vec<(u64, Vec<u8>)> = (0..FRAMES)
        .map(|i| {
            let t = 1_000 + u64::from(i) * 20_000_000;
            (
                t,
                foxglove_raw(W, H, encoding, 3 * W, picture(W, H, i).into_data(), t),
            )
        })
        .collect();
    single_topic_file(
        layout,
        "/cam",
        &name,
        &enc,
        &schema,
        "protobuf",
        BTreeMap::new(),
        &messages,
    )
}

fn save(bytes: &[u8]) -> (tempfile::TempDir, McapFile) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.mcap");
    std::fs::write(&path, bytes).unwrap();
    let file = McapFile::open(&path).unwrap();
    (dir, file)
}

/// Frame indexes (from the picture pattern's log time) read from `bytes`.
fn read_indexes(bytes: &[u8], options: &VideoOptions) -> (Vec<u32>, padtrack_mcap::ReadReport) {
    let (_dir, file) = save(bytes);
    let topic = select_video_topic(&file, None).unwrap();
    let mut seen = Vec::new();
    let report = read_video(&file, &topic, options, &mut NoCodec, |f| {
        let i = ((f.log_time_ns - 1_000) / 20_000_000) as u32;
        assert_eq!(f.image, &picture(W, H, i), "frame {i} pixels");
        seen.push(i);
        ControlFlow::Continue(())
    })
    .unwrap();
    (seen, report)
}

fn chunk_spans(bytes: &[u8]) -> Vec<(u64, u64)> {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    summary
        .chunk_indexes
        .iter()
        .map(|c| (c.chunk_start_offset, c.chunk_length))
        .collect()
}

#[test]
fn truncated_mid_chunk_keeps_every_complete_chunk() {
    let bytes = raw_file(Layout::Zstd, "bgr8");
    let chunks = chunk_spans(&bytes);
    assert!(
        chunks.len() >= 4,
        "test needs several chunks, got {}",
        chunks.len()
    );
    let (start, len) = chunks[2];
    let cut = &bytes[..(start + len / 2) as usize];
    let (seen, report) = read_indexes(cut, &VideoOptions::default());
    let (_, full) = read_indexes(&bytes, &VideoOptions::default());
    assert!(full.is_clean() && full.finished);
    assert!(!seen.is_empty() && seen.len() < FRAMES as usize);
    assert_eq!(
        seen,
        (0..seen.len() as u32).collect::<Vec<_>>(),
        "frames in order, none missing before the cut"
    );
    assert!(!report.finished);
    assert!(
        matches!(report.damage.as_slice(), [Damage::Truncated { record_offset, .. }] if *record_offset == start),
        "{:?}",
        report.damage
    );
    let text = report.problems().join("\n");
    assert!(
        text.contains("truncated") && text.contains(&start.to_string()),
        "{text}"
    );
}

#[test]
fn corrupt_chunk_is_skipped_and_the_rest_is_read() {
    for layout in [Layout::Zstd, Layout::Lz4, Layout::Uncompressed] {
        let mut bytes = raw_file(layout, "bgr8");
        let chunks = chunk_spans(&bytes);
        let (start, len) = chunks[1];
        // Scribble over the middle of the chunk's data (past its header).
        let mid = (start + len / 2) as usize;
        for b in &mut bytes[mid..mid + 64] {
            *b ^= 0x5A;
        }
        let (seen, report) = read_indexes(&bytes, &VideoOptions::default());
        assert!(report.finished, "{layout:?}");
        let bad: Vec<_> = report
            .damage
            .iter()
            .filter(|d| matches!(d, Damage::BadChunk { offset, .. } if *offset == start))
            .collect();
        assert_eq!(bad.len(), 1, "{layout:?}: {:?}", report.damage);
        // Frames before and after the bad chunk are all there, in order.
        let (_, first_len) = chunks[0];
        assert!(first_len > 0);
        assert!(
            seen.len() < FRAMES as usize && seen.len() > 2,
            "{layout:?}: {seen:?}"
        );
        assert_eq!(seen[0], 0);
        assert_eq!(
            *seen.last().unwrap(),
            FRAMES - 1,
            "{layout:?}: frames after the bad chunk"
        );
        assert!(report.problems().join(" ").contains("corrupt chunk"));
    }
}

#[test]
fn not_mcap_and_empty_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, "this is a text file, not a recording\n").unwrap();
    let err = McapFile::open(&text).unwrap_err();
    assert!(matches!(err, Error::NotMcap { .. }));
    let msg = err.to_string();
    assert!(
        msg.contains("notes.mcap") && msg.contains("not an MCAP file"),
        "{msg}"
    );
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, "").unwrap();
    assert!(
        McapFile::open(&empty)
            .unwrap_err()
            .to_string()
            .contains("empty")
    );
    let missing = McapFile::open(&dir.path().join("nope.mcap"))
        .unwrap_err()
        .to_string();
    assert!(missing.contains("nope.mcap"), "{missing}");
}

#[test]
fn unknown_pixel_encoding_is_skipped_with_its_name() {
    let bytes = raw_file(Layout::Zstd, "yuv422");
    let (seen, report) = read_indexes(&bytes, &VideoOptions::default());
    assert!(seen.is_empty());
    assert_eq!(report.skipped_frames(), u64::from(FRAMES));
    let text = report.problems().join("\n");
    assert!(
        text.contains("yuv422") && text.contains("30 frame(s) skipped"),
        "{text}"
    );
    let (_dir, file) = save(&bytes);
    let info = inspect(&file, &mut NoCodec, false).unwrap();
    match &info.topics[0].video {
        Some(VideoCheck::Unreadable { reason }) => assert!(reason.contains("yuv422")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn frames_of_another_size_than_the_calibration_are_skipped() {
    let bytes = raw_file(Layout::Zstd, "bgr8");
    let options = VideoOptions {
        expected_size: Some((768, 576)),
        ..Default::default()
    };
    let (seen, report) = read_indexes(&bytes, &options);
    assert!(seen.is_empty());
    let text = report.problems().join("\n");
    assert!(text.contains("64x48") && text.contains("768x576"), "{text}");
}

#[test]
fn topic_choice_errors_name_the_topics() {
    // No image topic at all.
    let (name, enc, schema) = foxglove_schema::<PosesInFrame>();
    let bytes = single_topic_file(
        Layout::Zstd,
        "/poses",
        &name,
        &enc,
        &schema,
        "protobuf",
        BTreeMap::new(),
        &[(1, encode(&PosesInFrame::default()))],
    );
    let (_d1, file) = save(&bytes);
    let msg = select_video_topic(&file, None).unwrap_err().to_string();
    assert!(
        msg.contains("/poses") && msg.contains("foxglove.PosesInFrame"),
        "{msg}"
    );
    let msg = select_video_topic(&file, Some("/cam"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("/cam") && msg.contains("not found"), "{msg}");
    let msg = select_video_topic(&file, Some("/poses"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("not an image type"), "{msg}");
    // ROS 1 images.
    let bytes = single_topic_file(
        Layout::Zstd,
        "/ros1",
        "sensor_msgs/Image",
        "ros1msg",
        b"",
        "ros1",
        BTreeMap::new(),
        &[(1, vec![0; 8])],
    );
    let (_d2, file) = save(&bytes);
    let msg = select_video_topic(&file, None).unwrap_err().to_string();
    assert!(msg.contains("/ros1") && msg.contains("ROS 1"), "{msg}");
    // Two image topics: ambiguous until one is named.
    let mut w = write_options(Layout::Zstd)
        .create(std::io::Cursor::new(Vec::new()))
        .unwrap();
    let (name, enc, schema) = foxglove_schema::<RawImage>();
    let sid = w.add_schema(&name, &enc, &schema).unwrap();
    for topic in ["/left", "/right"] {
        let ch = w
            .add_channel(sid, topic, "protobuf", &BTreeMap::new())
            .unwrap();
        let data = foxglove_raw(W, H, "bgr8", 3 * W, picture(W, H, 0).into_data(), 5);
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: 0,
                log_time: 5,
                publish_time: 5,
            },
            &data,
        )
        .unwrap();
    }
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let (_d3, file) = save(&bytes);
    let msg = select_video_topic(&file, None).unwrap_err().to_string();
    assert!(
        msg.contains("/left") && msg.contains("/right") && msg.contains("--topic"),
        "{msg}"
    );
    let topic = select_video_topic(&file, Some("/right")).unwrap();
    let report = read_video(
        &file,
        &topic,
        &VideoOptions::default(),
        &mut NoCodec,
        |_| ControlFlow::Continue(()),
    )
    .unwrap();
    assert_eq!(report.frames, 1);
}

#[test]
fn unfinished_file_without_summary_is_read_and_reported() {
    let bytes = raw_file(Layout::Unindexed, "bgr8");
    // Drop the summary and footer: the data section ends at DataEnd.
    let chunks = {
        use padtrack_mcap::container::{RawMessage, RecordVisitor, Scanner};
        struct Nop;
        impl RecordVisitor for Nop {
            fn message(&mut self, _: &RawMessage<'_>) -> ControlFlow<()> {
                ControlFlow::Continue(())
            }
        }
        Scanner::new().scan(&bytes, &mut Nop).unwrap().chunks
    };
    assert!(chunks > 1);
    // Cut exactly after the last complete chunk: find it by scanning for
    // the DataEnd opcode from the end is fragile; cut at a record boundary
    // by removing the footer and end magic only.
    let footer_and_magic = 9 + 20 + 8;
    let cut = &bytes[..bytes.len() - footer_and_magic];
    let (seen, report) = read_indexes(cut, &VideoOptions::default());
    assert_eq!(seen.len(), FRAMES as usize);
    assert!(!report.finished);
    assert!(
        matches!(report.damage.as_slice(), [Damage::Unfinished { .. }]),
        "{:?}",
        report.damage
    );
}
