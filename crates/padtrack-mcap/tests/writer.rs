//! Recordings padtrack writes: what Foxglove and the MCAP tools find in them.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::io::Cursor;
use std::ops::ControlFlow;

use common::picture;
use foxglove::Decode;
use foxglove::messages::{
    CameraCalibration, FrameTransforms, ImageAnnotations, PoseInFrame, PosesInFrame,
};
use padtrack_geometry::{Calibration, Camera};
use padtrack_mcap::writer::{self, ImageOutput, RecordingOptions, RecordingWriter};
use padtrack_mcap::{
    CompressedFormat, McapFile, OpenCvCodec, VideoOptions, read_video, select_video_topic,
};
use padtrack_types::{
    BedPose, CircleDetection, PadColour, PadDetection, PixelPoint, RobotId, RobotPose,
};

const W: u32 = 64;
const H: u32 = 48;

fn circle(colour: PadColour, u: f64, v: f64) -> CircleDetection {
    CircleDetection {
        colour,
        centre: PixelPoint::new(u, v),
        centre_sigma_px: 0.01,
        radius_px: 10.0,
        area_px: 314.0,
    }
}

fn robot(id: u32, x_mm: f64, theta: f64, t: u64) -> (RobotPose, PadDetection) {
    let pad = PadDetection {
        yellow: circle(PadColour::Yellow, 20.0, 10.0),
        blue: circle(PadColour::Blue, 10.0, 10.0),
    };
    let pose = RobotPose {
        id: Some(RobotId(id)),
        name: None,
        pose: BedPose::new(x_mm, 250.0, theta),
        pixel: pad.midpoint_px(),
        quality: 1.0,
        capture_ns: t,
        covariance: None,
        predicted: false,
    };
    (pose, pad)
}

fn record(images: ImageOutput, frames: u32) -> Vec<u8> {
    let mut w = RecordingWriter::new(
        Cursor::new(Vec::new()),
        RecordingOptions {
            images,
            ..Default::default()
        },
    )
    .unwrap();
    w.write_metadata(
        writer::METADATA_NAME,
        BTreeMap::from([("version".into(), "test".into())]),
    )
    .unwrap();
    w.write_calibration(
        &Camera {
            width: W,
            height: H,
            ..Camera::default()
        },
        &Calibration::default(),
        0,
    )
    .unwrap();
    let mut codec = OpenCvCodec::new();
    for i in 0..frames {
        let t = 1_000_000_000 + u64::from(i) * 20_000_000;
        w.write_image(t, t, &picture(W, H, i), &mut codec).unwrap();
        let (a, pa) = robot(3, 1000.0 + f64::from(i), 0.5, t);
        let (b, pb) = robot(7, 2000.0, -1.0, t);
        w.write_tracking(t, t, &[a, b], &[pa, pb]).unwrap();
    }
    w.finish().unwrap().into_inner()
}

fn messages(bytes: &[u8], topic: &str) -> Vec<(u64, Vec<u8>, String)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| {
            (
                m.log_time,
                m.data.to_vec(),
                m.channel.schema.as_ref().unwrap().name.clone(),
            )
        })
        .collect()
}

#[test]
fn recording_has_summary_zstd_chunks_and_foxglove_messages() {
    let bytes = record(ImageOutput::Raw, 5);
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("summary written");
    assert!(!summary.chunk_indexes.is_empty());
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );
    // Definitions sit in small chunks of their own (no messages, so no
    // message indexes); every chunk of messages is indexed.
    let indexed = summary
        .chunk_indexes
        .iter()
        .filter(|c| !c.message_index_offsets.is_empty())
        .count();
    assert!(indexed > 0 && indexed < summary.chunk_indexes.len());
    let per_chunk: u64 = summary
        .chunk_indexes
        .iter()
        .filter(|c| !c.message_index_offsets.is_empty())
        .map(|c| {
            summary
                .read_message_indexes(&bytes, c)
                .unwrap()
                .values()
                .map(|entries| entries.len() as u64)
                .sum::<u64>()
        })
        .sum();
    assert_eq!(per_chunk, summary.stats.as_ref().unwrap().message_count);
    assert_eq!(
        summary.attachment_indexes[0].name,
        writer::CALIBRATION_ATTACHMENT
    );
    assert_eq!(summary.metadata_indexes[0].name, writer::METADATA_NAME);

    let poses = messages(&bytes, writer::POSES_TOPIC);
    assert_eq!(poses.len(), 5);
    assert_eq!(poses[0].2, "foxglove.PosesInFrame");
    let p = PosesInFrame::decode(&poses[0].1[..]).unwrap();
    assert_eq!(p.frame_id, "bed");
    let first = p.poses[0].position.unwrap();
    assert_eq!((first.x, first.y, first.z), (1.0, 0.25, 0.0));
    let q = p.poses[0].orientation.unwrap();
    assert!((q.z - 0.25f64.sin()).abs() < 1e-15 && (q.w - 0.25f64.cos()).abs() < 1e-15);

    let r3 = messages(&bytes, "/padtrack/robot/3/pose");
    assert_eq!(r3.len(), 5);
    let last = PoseInFrame::decode(&r3[4].1[..]).unwrap();
    assert_eq!(last.pose.unwrap().position.unwrap().x, 1.004);
    assert_eq!(messages(&bytes, "/padtrack/robot/7/pose").len(), 5);

    let tf = FrameTransforms::decode(&messages(&bytes, writer::TRANSFORMS_TOPIC)[0].1[..]).unwrap();
    let children: Vec<_> = tf
        .transforms
        .iter()
        .map(|t| (t.parent_frame_id.as_str(), t.child_frame_id.as_str()))
        .collect();
    assert_eq!(children, [("bed", "robot_3"), ("bed", "robot_7")]);

    let ann =
        ImageAnnotations::decode(&messages(&bytes, writer::ANNOTATIONS_TOPIC)[0].1[..]).unwrap();
    assert_eq!(ann.circles.len(), 4);
    let c = ann.circles[0].position.unwrap();
    assert_eq!((c.x, c.y, ann.circles[0].diameter), (20.5, 10.5, 20.0));
    assert_eq!(ann.texts.len(), 2);
    // Stamped like the image, so Foxglove pairs them.
    assert_eq!(ann.timestamp.unwrap().total_nanos(), 1_000_000_000);

    let cal =
        CameraCalibration::decode(&messages(&bytes, writer::CALIBRATION_TOPIC)[0].1[..]).unwrap();
    assert_eq!(
        (cal.width, cal.height, cal.k.len(), cal.p.len()),
        (W, H, 9, 12)
    );
    let attachment = mcap::read::attachment(&bytes, &summary.attachment_indexes[0]).unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&attachment.data).unwrap();
    assert_eq!(doc["bed"]["type"], "scale");
    assert_eq!(doc["bed"]["mm_per_px"][0], 3.229);
    let (cal, camera) = writer::calibration_from_document(&doc).unwrap();
    assert_eq!(
        camera,
        Camera {
            width: W,
            height: H,
            ..Camera::default()
        }
    );
    assert_eq!(cal.pad, Calibration::default().pad);
}

#[test]
fn calibration_with_a_lens_and_robots_round_trips_through_the_attachment() {
    let text = "[image]\nwidth = 768\nheight = 576\n[[robots]]\nname = \"alpha\"\nstart_mm = [100.0, 200.0]\n";
    let cal = Calibration::from_toml(text, "c.toml").unwrap();
    let info = padtrack_geometry::CameraInfo::from_yaml(
        "image_width: 768\nimage_height: 576\ncamera_matrix: {rows: 3, cols: 3, data: [700, 0, 384, 0, 702, 288, 0, 0, 1]}\n\
         distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [-0.2, 0.05, 0, 0, 0]}\n",
        "cam.yaml",
    )
    .unwrap();
    let camera = cal.camera(Some((&info, "cam.yaml"))).unwrap();
    let doc = writer::calibration_document(&camera, &cal);
    let (back_cal, back_camera) = doc.into_calibration().unwrap();
    assert_eq!(back_camera, camera);
    assert_eq!(back_cal.robots, cal.robots);
    let msg = writer::calibration_from_document(&serde_json::json!({"image_width": 0}))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("image_width"), "{msg}");
}

#[test]
fn raw_and_png_recordings_read_back_pixel_for_pixel() {
    for images in [
        ImageOutput::Raw,
        ImageOutput::Compressed(CompressedFormat::Png),
    ] {
        let bytes = record(images, 4);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        std::fs::write(&path, &bytes).unwrap();
        let file = McapFile::open(&path).unwrap();
        let topic = select_video_topic(&file, None).unwrap();
        assert_eq!(topic.message_count, Some(4));
        let mut n = 0;
        let report = read_video(
            &file,
            &topic,
            &VideoOptions::default(),
            &mut OpenCvCodec::new(),
            |f| {
                assert_eq!(f.image, &picture(W, H, n));
                assert_eq!(f.stamp_ns, Some(1_000_000_000 + u64::from(n) * 20_000_000));
                n += 1;
                ControlFlow::Continue(())
            },
        )
        .unwrap();
        assert!(
            report.is_clean() && report.finished && n == 4,
            "{images:?}: {:?}",
            report.problems()
        );
    }
}

#[test]
fn no_images_mode_writes_poses_only_and_copy_keeps_original_bytes() {
    let bytes = record(ImageOutput::None, 3);
    assert!(messages(&bytes, writer::RAW_IMAGE_TOPIC).is_empty());
    assert_eq!(messages(&bytes, writer::POSES_TOPIC).len(), 3);

    // Copy the images of a raw recording into a new file verbatim.
    let source = record(ImageOutput::Raw, 3);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    std::fs::write(&path, &source).unwrap();
    let file = McapFile::open(&path).unwrap();
    let topic = select_video_topic(&file, None).unwrap();
    let mut out = RecordingWriter::new(
        Cursor::new(Vec::new()),
        RecordingOptions {
            images: ImageOutput::None,
            ..Default::default()
        },
    )
    .unwrap();
    read_video(
        &file,
        &topic,
        &VideoOptions::default(),
        &mut OpenCvCodec::new(),
        |f| {
            out.copy_message(
                &topic.channel,
                f.log_time_ns,
                f.publish_time_ns,
                f.sequence,
                f.message_data,
            )
            .unwrap();
            ControlFlow::Continue(())
        },
    )
    .unwrap();
    let copied = out.finish().unwrap().into_inner();
    assert_eq!(
        messages(&copied, writer::RAW_IMAGE_TOPIC),
        messages(&source, writer::RAW_IMAGE_TOPIC)
    );
}

#[test]
fn a_crash_after_flush_leaves_every_flushed_frame_readable() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let file = std::fs::File::create(&path).unwrap();
    let mut w =
        RecordingWriter::new(std::io::BufWriter::new(file), RecordingOptions::default()).unwrap();
    let mut codec = OpenCvCodec::new();
    for i in 0..6u32 {
        let t = 1 + u64::from(i);
        w.write_image(t, t, &picture(W, H, i), &mut codec).unwrap();
    }
    w.flush().unwrap();
    // The bytes on disk now are what a hard kill would leave.
    let crashed = dir.path().join("crashed.mcap");
    std::fs::copy(&path, &crashed).unwrap();
    drop(w);
    let file = McapFile::open(&crashed).unwrap();
    let topic = select_video_topic(&file, None).unwrap();
    let mut n = 0;
    let report = read_video(&file, &topic, &VideoOptions::default(), &mut codec, |_| {
        n += 1;
        ControlFlow::Continue(())
    })
    .unwrap();
    assert_eq!(n, 6);
    assert!(!report.finished && !report.damage.is_empty());
}

/// Regression (issue 20): the calibration message was logged at the time
/// given to write_calibration (0 here, the wall clock in the demo) while
/// frames used their own clock, so a recording spanned decades. It now
/// takes the first frame's log time and stamp.
#[test]
fn the_calibration_message_is_on_the_frames_timeline() {
    let bytes = record(ImageOutput::None, 3);
    let calibration = messages(&bytes, writer::CALIBRATION_TOPIC);
    assert_eq!(calibration.len(), 1);
    assert_eq!(calibration[0].0, 1_000_000_000);
    let cal = CameraCalibration::decode(&calibration[0].1[..]).unwrap();
    assert_eq!(cal.timestamp.unwrap().total_nanos(), 1_000_000_000);
    let stats = mcap::Summary::read(&bytes).unwrap().unwrap().stats.unwrap();
    assert_eq!(
        (stats.message_start_time, stats.message_end_time),
        (1_000_000_000, 1_040_000_000)
    );

    // A recording with nothing after the calibration still has it.
    let mut w = RecordingWriter::new(Cursor::new(Vec::new()), RecordingOptions::default()).unwrap();
    w.write_calibration(&Camera::default(), &Calibration::default(), 7)
        .unwrap();
    let bytes = w.finish().unwrap().into_inner();
    let calibration = messages(&bytes, writer::CALIBRATION_TOPIC);
    assert_eq!(calibration.len(), 1);
    assert_eq!(calibration[0].0, 7);
}

/// Issue 16: covariances and predictions go on the companion channel
/// (/padtrack/poses/covariance) and come back through `read_robot_poses`;
/// a prediction is on no pose topic, so it is never read as a measurement,
/// and an impossible covariance in the file is skipped and reported.
#[test]
fn covariances_and_predictions_round_trip_through_the_companion_channel() {
    use padtrack_mcap::poses::read_robot_poses;
    use padtrack_types::PoseCovariance;
    let covariance = |s: f64| {
        PoseCovariance([
            [s, 0.1 * s, 0.0],
            [0.1 * s, 2.0 * s, 0.0],
            [0.0, 0.0, 1e-4 * s],
        ])
    };
    let mut w = RecordingWriter::new(Cursor::new(Vec::new()), RecordingOptions::default()).unwrap();
    let camera = Camera {
        width: W,
        height: H,
        ..Camera::default()
    };
    w.write_calibration(&camera, &Calibration::default(), 0)
        .unwrap();
    let frames = 10u32;
    for i in 0..frames {
        let t = 1_000_000_000 + u64::from(i) * 40_000_000;
        let (mut a, pa) = robot(3, 10.0 + f64::from(i), 0.5, t);
        a.covariance = Some(covariance(0.01 * f64::from(i + 1)));
        // Robot 3 is hidden in frames 4..7: predicted, with no pad.
        let hidden = (4..7).contains(&i);
        a.predicted = hidden;
        let pads = if hidden { vec![] } else { vec![pa] };
        w.write_tracking(t, t, &[a], &pads).unwrap();
    }
    // A foreign writer's damaged entry: an asymmetric covariance.
    let bad = serde_json::json!({"timestamp_ns": 5, "robots": [{"id": 3, "x_mm": 0.0, "y_mm": 0.0,
        "theta_rad": 0.0, "covariance": [[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        "predicted": true}]});
    w.write_json(
        writer::POSE_COVARIANCE_TOPIC,
        writer::POSE_COVARIANCE_SCHEMA_NAME,
        writer::POSE_COVARIANCE_SCHEMA.as_bytes(),
        &serde_json::to_vec(&bad).unwrap(),
        5,
    )
    .unwrap();
    let bytes = w.finish().unwrap().into_inner();
    assert_eq!(
        messages(&bytes, "/padtrack/robot/3/pose").len(),
        7,
        "measurements only"
    );
    let companion = messages(&bytes, writer::POSE_COVARIANCE_TOPIC);
    assert_eq!(companion.len(), frames as usize + 1);
    assert_eq!(companion[0].2, "padtrack.PoseCovariances");

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cov.mcap");
    std::fs::write(&path, &bytes).unwrap();
    let poses = read_robot_poses(&McapFile::open(&path).unwrap(), Some(RobotId(3))).unwrap();
    assert_eq!(poses.t_s.len(), 7);
    let expected: Vec<_> = (0..frames)
        .filter(|i| !(4..7).contains(i))
        .map(|i| Some(covariance(0.01 * f64::from(i + 1))))
        .collect();
    assert_eq!(poses.covariance, expected);
    let predicted: Vec<_> = poses
        .predictions
        .iter()
        .map(|p| (p.x_mm, p.covariance))
        .collect();
    assert_eq!(
        predicted,
        (4..7)
            .map(|i| (
                10.0 + f64::from(i),
                Some(covariance(0.01 * f64::from(i + 1)))
            ))
            .collect::<Vec<_>>()
    );
    assert!((poses.predictions[0].t_s - 0.16).abs() < 1e-9);
    assert!(
        poses.problems.iter().any(|p| p.contains("not symmetric")),
        "{:?}",
        poses.problems
    );
}
