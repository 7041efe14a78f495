//! Builders of test recordings, written with the mcap crate directly.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(
    dead_code,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_arguments
)]

use std::collections::BTreeMap;
use std::io::Cursor;

use foxglove::Encode;
use foxglove::messages::{CompressedImage, RawImage, Timestamp};
use padtrack_mcap::cdr::{self, RosCompressedImage, RosHeader, RosImage};
use padtrack_types::ImageBgr8;

/// A deterministic test picture: gradients plus a frame-dependent square.
pub fn picture(w: u32, h: u32, frame: u32) -> ImageBgr8 {
    let mut img = ImageBgr8::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let i = 3 * (y * w + x) as usize;
            let inside = (x / 8 + frame).is_multiple_of(5) && y / 8 % 3 == 0;
            img.data_mut()[i] = (x * 255 / w.max(1)) as u8;
            img.data_mut()[i + 1] = (y * 255 / h.max(1)) as u8;
            img.data_mut()[i + 2] = if inside { 250 } else { ((x + y) % 64) as u8 };
        }
    }
    img
}

pub fn bgr_to_rgb(img: &ImageBgr8) -> Vec<u8> {
    img.data()
        .chunks(3)
        .flat_map(|p| [p[2], p[1], p[0]])
        .collect()
}

pub fn to_mono(img: &ImageBgr8) -> Vec<u8> {
    img.data().chunks(3).map(|p| p[1]).collect()
}

/// Message-level options of a test file.
#[derive(Clone, Copy, Debug)]
pub enum Layout {
    Zstd,
    Lz4,
    Uncompressed,
    Unchunked,
    /// Chunked zstd without summary or indexes.
    Unindexed,
}

pub fn write_options(layout: Layout) -> mcap::WriteOptions {
    let base = mcap::WriteOptions::new()
        .chunk_size(Some(64 * 1024))
        .compression_threads(0);
    match layout {
        Layout::Zstd => base.compression(Some(mcap::Compression::Zstd)),
        Layout::Lz4 => base.compression(Some(mcap::Compression::Lz4)),
        Layout::Uncompressed => base.compression(None),
        Layout::Unchunked => base.use_chunks(false),
        Layout::Unindexed => base
            .compression(Some(mcap::Compression::Zstd))
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .emit_statistics(false)
            .emit_message_indexes(false)
            .emit_chunk_indexes(false)
            .emit_attachment_indexes(false)
            .emit_metadata_indexes(false)
            .repeat_channels(false)
            .repeat_schemas(false),
    }
}

/// A file with one topic; `messages` are (log time, payload).
pub fn single_topic_file(
    layout: Layout,
    topic: &str,
    schema_name: &str,
    schema_encoding: &str,
    schema: &[u8],
    message_encoding: &str,
    metadata: BTreeMap<String, String>,
    messages: &[(u64, Vec<u8>)],
) -> Vec<u8> {
    let mut w = write_options(layout)
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let schema_id = w.add_schema(schema_name, schema_encoding, schema).unwrap();
    let channel = w
        .add_channel(schema_id, topic, message_encoding, &metadata)
        .unwrap();
    for (i, (t, data)) in messages.iter().enumerate() {
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: i as u32,
                log_time: *t,
                publish_time: *t,
            },
            data,
        )
        .unwrap();
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

pub fn foxglove_schema<T: Encode>() -> (String, String, Vec<u8>) {
    let s = T::get_schema().unwrap();
    (s.name, s.encoding, s.data.to_vec())
}

pub fn encode<T: Encode>(m: &T) -> Vec<u8> {
    let mut buf = Vec::new();
    m.encode(&mut buf).unwrap();
    buf
}

pub fn stamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

pub fn foxglove_raw(
    w: u32,
    h: u32,
    encoding: &str,
    step: u32,
    data: Vec<u8>,
    stamp_ns: u64,
) -> Vec<u8> {
    encode(&RawImage {
        timestamp: Some(stamp(stamp_ns)),
        frame_id: "cam".into(),
        width: w,
        height: h,
        encoding: encoding.into(),
        step,
        data: data.into(),
    })
}

pub fn foxglove_compressed(format: &str, data: Vec<u8>, stamp_ns: u64) -> Vec<u8> {
    encode(&CompressedImage {
        timestamp: Some(stamp(stamp_ns)),
        frame_id: "cam".into(),
        data: data.into(),
        format: format.into(),
    })
}

pub fn ros_header(stamp_ns: u64) -> RosHeader<'static> {
    RosHeader {
        sec: (stamp_ns / 1_000_000_000) as i32,
        nanosec: (stamp_ns % 1_000_000_000) as u32,
        frame_id: "camera_optical_frame",
    }
}

pub fn ros_raw(
    w: u32,
    h: u32,
    encoding: &str,
    step: u32,
    data: &[u8],
    stamp_ns: u64,
    le: bool,
) -> Vec<u8> {
    cdr::write_image(
        &RosImage {
            header: ros_header(stamp_ns),
            height: h,
            width: w,
            encoding,
            is_bigendian: u8::from(!le),
            step,
            data,
        },
        le,
    )
}

pub fn ros_compressed(format: &str, data: &[u8], stamp_ns: u64, le: bool) -> Vec<u8> {
    cdr::write_compressed_image(
        &RosCompressedImage {
            header: ros_header(stamp_ns),
            format,
            data,
        },
        le,
    )
}

/// Channel metadata rosbag2 writes.
pub fn ros2_metadata() -> BTreeMap<String, String> {
    BTreeMap::from([(
        "offered_qos_profiles".to_owned(),
        "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n".to_owned(),
    )])
}

/// Reads every frame of the only image topic: (log time, stamp, image).
pub fn read_all(
    bytes: &[u8],
) -> (
    Vec<(u64, Option<u64>, ImageBgr8)>,
    padtrack_mcap::ReadReport,
) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("in.mcap");
    std::fs::write(&path, bytes).unwrap();
    let file = padtrack_mcap::McapFile::open(&path).unwrap();
    let topic = padtrack_mcap::select_video_topic(&file, None).unwrap();
    let mut frames = Vec::new();
    let mut codec = padtrack_mcap::OpenCvCodec::new();
    let report = padtrack_mcap::read_video(
        &file,
        &topic,
        &padtrack_mcap::VideoOptions::default(),
        &mut codec,
        |f| {
            frames.push((f.log_time_ns, f.stamp_ns, f.image.clone()));
            std::ops::ControlFlow::Continue(())
        },
    )
    .unwrap();
    (frames, report)
}
