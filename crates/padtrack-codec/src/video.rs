//! Clips through FFmpeg's video encoders (by OpenCV's videoio).

use std::path::Path;

use opencv::core::{Mat, Size, Vec3b};
use opencv::prelude::*;
use opencv::videoio;
use padtrack_types::ImageBgr8;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, opencv};
use crate::jpeg::copy_mat;

/// Frame rate written into the clip's container, frames/s (the encoders'
/// rate control scales with it; 25 is the paper's camera).
pub const CLIP_FRAME_RATE_HZ: f64 = 25.0;
/// Longest clip accepted, frames: a clip is held in memory twice.
pub const MAX_CLIP_FRAMES: usize = 2_000;

/// A video encoder of FFmpeg's, 4:2:0 as cameras and recorders use it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VideoCodec {
    /// MPEG-4 part 2 (`mp4v`) in an MP4 container: FFmpeg's own encoder,
    /// present in every build.
    #[serde(rename = "mp4v")]
    Mpeg4,
    /// H.264 (`avc1`, libx264 where FFmpeg was built with it) in an MP4
    /// container.
    H264,
}

impl VideoCodec {
    /// Every codec.
    pub const ALL: [VideoCodec; 2] = [VideoCodec::Mpeg4, VideoCodec::H264];

    /// The codec's name (`mp4v`, `h264`), as parsed by
    /// [`crate::Compression`].
    pub fn name(self) -> &'static str {
        match self {
            VideoCodec::Mpeg4 => "mp4v",
            VideoCodec::H264 => "h264",
        }
    }

    fn fourcc(self) -> [char; 4] {
        match self {
            VideoCodec::Mpeg4 => ['m', 'p', '4', 'v'],
            VideoCodec::H264 => ['a', 'v', 'c', '1'],
        }
    }
}

/// Encodes `frames` (all of one size) as a clip in `dir` with `codec`
/// (FFmpeg backend) and decodes it again: the frames a camera streaming
/// that codec, or a video recording, would deliver. The clip's file is
/// removed afterwards.
pub fn video_round_trip(
    frames: &[ImageBgr8],
    codec: VideoCodec,
    dir: &Path,
) -> Result<Vec<ImageBgr8>> {
    let name = codec.name();
    let Some(first) = frames.first() else {
        return Ok(Vec::new());
    };
    if frames.len() > MAX_CLIP_FRAMES {
        return Err(Error::Mismatch {
            codec: name,
            detail: format!(
                "{} frames, more than the {MAX_CLIP_FRAMES} a clip holds",
                frames.len()
            ),
        });
    }
    let (width, height) = (first.width(), first.height());
    if let Some(odd) = frames
        .iter()
        .find(|f| (f.width(), f.height()) != (width, height))
    {
        return Err(Error::Mismatch {
            codec: name,
            detail: format!(
                "a {}x{} frame in a {width}x{height} clip",
                odd.width(),
                odd.height()
            ),
        });
    }
    let path = dir.join(format!("padtrack-codec-{}-{name}.mp4", std::process::id()));
    let result = write_clip(frames, codec, &path)
        .and_then(|()| read_clip(&path, frames.len(), codec, width, height));
    let _ = std::fs::remove_file(&path);
    result
}

fn write_clip(frames: &[ImageBgr8], codec: VideoCodec, path: &Path) -> Result<()> {
    let name = codec.name();
    let [a, b, c, d] = codec.fourcc();
    let fourcc = videoio::VideoWriter::fourcc(a, b, c, d).map_err(opencv(name))?;
    let (width, height) = (frames[0].width() as i32, frames[0].height() as i32);
    let path_str = path.to_string_lossy().into_owned();
    let mut writer = videoio::VideoWriter::new_with_backend(
        &path_str,
        videoio::CAP_FFMPEG,
        fourcc,
        CLIP_FRAME_RATE_HZ,
        Size::new(width, height),
        true,
    )
    .map_err(opencv(name))?;
    if !writer.is_opened().map_err(opencv(name))? {
        return Err(Error::Codec {
            codec: name,
            detail: format!("FFmpeg has no encoder for it (writing {path_str})"),
        });
    }
    for frame in frames {
        let mat = Mat::new_rows_cols_with_bytes::<Vec3b>(height, width, frame.data())
            .map_err(opencv(name))?;
        writer.write(&mat).map_err(opencv(name))?;
    }
    writer.release().map_err(opencv(name))?;
    Ok(())
}

fn read_clip(
    path: &Path,
    expected: usize,
    codec: VideoCodec,
    width: u32,
    height: u32,
) -> Result<Vec<ImageBgr8>> {
    let name = codec.name();
    let path_str = path.to_string_lossy().into_owned();
    let mut capture =
        videoio::VideoCapture::from_file(&path_str, videoio::CAP_FFMPEG).map_err(opencv(name))?;
    if !capture.is_opened().map_err(opencv(name))? {
        return Err(Error::Codec {
            codec: name,
            detail: format!("FFmpeg cannot open {path_str}"),
        });
    }
    let mut out = Vec::with_capacity(expected);
    let mut mat = Mat::default();
    while out.len() < expected && capture.read(&mut mat).map_err(opencv(name))? {
        let mut frame = ImageBgr8::new(width, height);
        copy_mat(&mat, &mut frame, name)?;
        out.push(frame);
    }
    if out.len() != expected {
        return Err(Error::Mismatch {
            codec: name,
            detail: format!("{} of {expected} frames came back", out.len()),
        });
    }
    Ok(out)
}
