//! Every encoding padtrack reads, written by the mcap crate here and read
//! back pixel for pixel, with both time stamps.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;

use common::*;
use foxglove::messages::{CompressedImage, RawImage};
use padtrack_mcap::cdr::{ROS2_COMPRESSED_IMAGE_SCHEMA, ROS2_IMAGE_SCHEMA};
use padtrack_mcap::pixels::{BayerPattern, mosaic};
use padtrack_mcap::{CompressedFormat, ImageCodec, OpenCvCodec};
use padtrack_types::ImageBgr8;

const W: u32 = 64;
const H: u32 = 48;
const FRAMES: u32 = 6;
/// Log times are 40 ms apart; stamps lag them by 3 ms (a capture clock).
const FRAME_NS: u64 = 40_000_000;
const STAMP_LAG_NS: u64 = 3_000_000;

fn times(i: u32) -> (u64, u64) {
    let log = 1_700_000_000_000_000_000 + u64::from(i) * FRAME_NS;
    (log, log - STAMP_LAG_NS)
}

fn foxglove_raw_file(
    layout: Layout,
    encoding: &str,
    pixels: impl Fn(&ImageBgr8) -> (Vec<u8>, u32),
) -> Vec<u8> {
    let (name, enc, schema) = foxglove_schema::<RawImage>();
    let messages: Vec<(u64, Vec<u8>)> = (0..FRAMES)
        .map(|i| {
            let (log, st) = times(i);
            let (data, step) = pixels(&picture(W, H, i));
            (log, foxglove_raw(W, H, encoding, step, data, st))
        })
        .collect();
    single_topic_file(
        layout,
        "/cam/image_raw",
        &name,
        &enc,
        &schema,
        "protobuf",
        BTreeMap::new(),
        &messages,
    )
}

fn check_exact(bytes: &[u8], expect: impl Fn(u32) -> ImageBgr8) {
    let (frames, report) = read_all(bytes);
    assert!(report.is_clean(), "{:?}", report.problems());
    assert_eq!(frames.len(), FRAMES as usize);
    for (i, (log, st, img)) in frames.iter().enumerate() {
        let (want_log, want_stamp) = times(i as u32);
        assert_eq!((*log, *st), (want_log, Some(want_stamp)));
        assert_eq!(img, &expect(i as u32), "frame {i}");
    }
}

#[test]
fn foxglove_raw_bgr8_in_every_layout() {
    for layout in [
        Layout::Zstd,
        Layout::Lz4,
        Layout::Uncompressed,
        Layout::Unchunked,
        Layout::Unindexed,
    ] {
        let bytes = foxglove_raw_file(layout, "bgr8", |img| (img.data().to_vec(), 3 * W));
        check_exact(&bytes, |i| picture(W, H, i));
    }
}

#[test]
fn foxglove_raw_rgb8_with_row_padding_and_mono8() {
    let padded = foxglove_raw_file(Layout::Zstd, "rgb8", |img| {
        let rgb = bgr_to_rgb(img);
        let step = 3 * W + 5;
        let mut out = Vec::new();
        for row in rgb.chunks(3 * W as usize) {
            out.extend_from_slice(row);
            out.extend_from_slice(&[0xAA; 5]);
        }
        (out, step)
    });
    check_exact(&padded, |i| picture(W, H, i));
    let mono = foxglove_raw_file(Layout::Lz4, "mono8", |img| (to_mono(img), W));
    check_exact(&mono, |i| {
        let g = to_mono(&picture(W, H, i));
        ImageBgr8::from_bytes(W, H, g.iter().flat_map(|&v| [v, v, v]).collect()).unwrap()
    });
}

#[test]
fn foxglove_raw_bayer_is_demosaiced() {
    let bytes = foxglove_raw_file(Layout::Zstd, "bayer_rggb8", |img| {
        (mosaic(img, BayerPattern::Rggb), W)
    });
    let (frames, report) = read_all(&bytes);
    assert!(report.is_clean());
    assert_eq!(frames.len(), FRAMES as usize);
    // Each filter's own channel is kept exactly.
    let original = picture(W, H, 0);
    let img = &frames[0].2;
    assert_eq!((img.width(), img.height()), (W, H));
    assert_eq!(
        img.data()[2],
        original.data()[2],
        "red at the top-left R site"
    );
    assert_eq!(img.data()[3 + 1], original.data()[3 + 1], "green at (1, 0)");
}

#[test]
fn foxglove_compressed_png_is_lossless_and_jpeg_is_close() {
    let (name, enc, schema) = foxglove_schema::<CompressedImage>();
    let mut codec = OpenCvCodec::new();
    for format in [CompressedFormat::Png, CompressedFormat::Jpeg] {
        let messages: Vec<(u64, Vec<u8>)> = (0..FRAMES)
            .map(|i| {
                let (log, st) = times(i);
                let mut data = Vec::new();
                codec.encode(format, &picture(W, H, i), &mut data).unwrap();
                (log, foxglove_compressed(format.name(), data, st))
            })
            .collect();
        let bytes = single_topic_file(
            Layout::Zstd,
            "/cam/compressed",
            &name,
            &enc,
            &schema,
            "protobuf",
            BTreeMap::new(),
            &messages,
        );
        let (frames, report) = read_all(&bytes);
        assert!(report.is_clean(), "{:?}", report.problems());
        assert_eq!(frames.len(), FRAMES as usize);
        for (i, (_, st, img)) in frames.iter().enumerate() {
            assert_eq!(*st, Some(times(i as u32).1));
            let want = picture(W, H, i as u32);
            match format {
                CompressedFormat::Png => assert_eq!(img, &want),
                CompressedFormat::Jpeg => {
                    let mean_err: f64 = img
                        .data()
                        .iter()
                        .zip(want.data())
                        .map(|(a, b)| f64::from((i16::from(*a) - i16::from(*b)).abs()))
                        .sum::<f64>()
                        / want.data().len() as f64;
                    assert!(mean_err < 4.0, "jpeg mean error {mean_err}");
                }
            }
        }
    }
}

#[test]
fn ros2_image_in_both_byte_orders_and_encodings() {
    for (le, encoding) in [(true, "bgr8"), (false, "rgb8"), (true, "mono8")] {
        let messages: Vec<(u64, Vec<u8>)> = (0..FRAMES)
            .map(|i| {
                let (log, st) = times(i);
                let img = picture(W, H, i);
                let (data, step) = match encoding {
                    "bgr8" => (img.data().to_vec(), 3 * W),
                    "rgb8" => (bgr_to_rgb(&img), 3 * W),
                    _ => (to_mono(&img), W),
                };
                (log, ros_raw(W, H, encoding, step, &data, st, le))
            })
            .collect();
        let bytes = single_topic_file(
            Layout::Zstd,
            "/camera/image_raw",
            "sensor_msgs/msg/Image",
            "ros2msg",
            ROS2_IMAGE_SCHEMA.as_bytes(),
            "cdr",
            ros2_metadata(),
            &messages,
        );
        check_exact(&bytes, |i| {
            let img = picture(W, H, i);
            if encoding == "mono8" {
                let g = to_mono(&img);
                ImageBgr8::from_bytes(W, H, g.iter().flat_map(|&v| [v, v, v]).collect()).unwrap()
            } else {
                img
            }
        });
    }
}

#[test]
fn ros2_compressed_image_jpeg_and_png() {
    let mut codec = OpenCvCodec::new();
    for (le, format, ros_format) in [
        (true, CompressedFormat::Png, "bgr8; png compressed bgr8"),
        (false, CompressedFormat::Jpeg, "jpeg"),
    ] {
        let messages: Vec<(u64, Vec<u8>)> = (0..FRAMES)
            .map(|i| {
                let (log, st) = times(i);
                let mut data = Vec::new();
                codec.encode(format, &picture(W, H, i), &mut data).unwrap();
                (log, ros_compressed(ros_format, &data, st, le))
            })
            .collect();
        let bytes = single_topic_file(
            Layout::Lz4,
            "/camera/image_raw/compressed",
            "sensor_msgs/msg/CompressedImage",
            "ros2msg",
            ROS2_COMPRESSED_IMAGE_SCHEMA.as_bytes(),
            "cdr",
            ros2_metadata(),
            &messages,
        );
        let (frames, report) = read_all(&bytes);
        assert!(report.is_clean(), "{:?}", report.problems());
        assert_eq!(frames.len(), FRAMES as usize);
        for (i, (log, st, img)) in frames.iter().enumerate() {
            assert_eq!((*log, *st), (times(i as u32).0, Some(times(i as u32).1)));
            assert_eq!((img.width(), img.height()), (W, H));
            if format == CompressedFormat::Png {
                assert_eq!(img, &picture(W, H, i as u32));
            }
        }
    }
}

#[test]
fn unset_stamp_falls_back_to_log_time() {
    let (name, enc, schema) = foxglove_schema::<RawImage>();
    let img = picture(W, H, 0);
    let messages = vec![(
        5_000,
        foxglove_raw(W, H, "bgr8", 3 * W, img.data().to_vec(), 0),
    )];
    let bytes = single_topic_file(
        Layout::Zstd,
        "/img",
        &name,
        &enc,
        &schema,
        "protobuf",
        BTreeMap::new(),
        &messages,
    );
    let (frames, _) = read_all(&bytes);
    assert_eq!(frames[0].0, 5_000);
    assert_eq!(frames[0].1, None);
}

/// The scanner lends exactly the messages the mcap crate's own reader
/// yields, in every layout.
#[test]
fn scanner_agrees_with_mcap_message_stream() {
    use padtrack_mcap::container::{RawMessage, RecordVisitor, Scanner};
    struct Collect(Vec<(u16, u32, u64, u64, Vec<u8>)>);
    impl RecordVisitor for Collect {
        fn message(&mut self, m: &RawMessage<'_>) -> std::ops::ControlFlow<()> {
            self.0.push((
                m.channel_id,
                m.sequence,
                m.log_time,
                m.publish_time,
                m.data.to_vec(),
            ));
            std::ops::ControlFlow::Continue(())
        }
    }
    for layout in [
        Layout::Zstd,
        Layout::Lz4,
        Layout::Uncompressed,
        Layout::Unchunked,
        Layout::Unindexed,
    ] {
        let bytes = foxglove_raw_file(layout, "bgr8", |img| (img.data().to_vec(), 3 * W));
        let mut mine = Collect(Vec::new());
        let outcome = Scanner::new().scan(&bytes, &mut mine).unwrap();
        assert!(
            outcome.finished && outcome.damage.is_empty(),
            "{layout:?}: {:?}",
            outcome.damage
        );
        let reference: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (
                    m.channel.id,
                    m.sequence,
                    m.log_time,
                    m.publish_time,
                    m.data.to_vec(),
                )
            })
            .collect();
        assert_eq!(mine.0, reference, "{layout:?}");
    }
}
