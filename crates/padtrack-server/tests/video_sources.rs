//! OpenCV sources: a video file written here, and GStreamer's videotestsrc.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use padtrack_server::source::{CameraSettings, CaptureSource, FrameSource, SourceUri};

use opencv::core::{CV_8UC3, Mat, Scalar, Size};
use opencv::prelude::*;
use opencv::videoio;

const FRAMES: usize = 5;

#[test]
fn a_video_file_is_read_frame_by_frame_with_position_stamps() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("clip.avi");
    let fourcc = videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut writer = videoio::VideoWriter::new_with_backend(
        &path,
        videoio::CAP_OPENCV_MJPEG,
        fourcc,
        25.0,
        Size::new(768, 576),
        true,
    )
    .unwrap();
    assert!(writer.is_opened().unwrap());
    for i in 0..FRAMES {
        let mat = Mat::new_rows_cols_with_default(576, 768, CV_8UC3, Scalar::all(20.0 * i as f64))
            .unwrap();
        writer.write(&mat).unwrap();
    }
    writer.release().unwrap();

    let uri: SourceUri = format!("file:{}", path.display()).parse().unwrap();
    let mut source = CaptureSource::open(uri, CameraSettings::default()).unwrap();
    let mut stamps = Vec::new();
    while let Some(frame) = source.next_frame().unwrap() {
        assert_eq!((frame.image.width(), frame.image.height()), (768, 576));
        stamps.push(frame.meta.capture_ns);
        assert!(stamps.len() <= FRAMES, "the file has {FRAMES} frames");
    }
    assert_eq!(stamps.len(), FRAMES);
    assert!(stamps.windows(2).all(|w| w[1] > w[0]), "{stamps:?}");
}

#[test]
fn a_missing_video_file_is_a_clear_error() {
    let uri: SourceUri = "file:/nonexistent/clip.avi".parse().unwrap();
    let msg = CaptureSource::open(uri, CameraSettings::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("/nonexistent/clip.avi"), "{msg}");
}
