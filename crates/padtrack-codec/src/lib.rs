//! Compressed cameras: frames passed through the codecs a USB or IP camera
//! (MJPEG, H.264) or a recording (CompressedImage, video files) applies,
//! so that padtrack's tests run on the project's own compressed frames
//! with the simulator's exact truth (docs/vision.md, "Compressed frames").
//!
//! - [`JpegCamera`]: each frame through OpenCV's JPEG encoder (libjpeg,
//!   4:2:0 chroma subsampling: Cb and Cr at half resolution in both
//!   directions, 8 × 8 block quantisation at the given quality) and back
//!   through its decoder, as `imdecode` gives a `v4l2:` MJPEG frame.
//! - [`video_round_trip`]: a clip through one of FFmpeg's video encoders
//!   (MPEG-4 part 2, H.264) by OpenCV's `VideoWriter`, written to a file and
//!   read back with `VideoCapture`: inter-frame prediction included.
//!
//! OpenCV sits here, at the edge: padtrack-sim stays free of it, and a
//! [`Compression`] is pure data a profile can carry.

#![warn(missing_docs)]

mod error;
mod jpeg;
mod video;

pub use error::{Error, Result};
pub use jpeg::JpegCamera;
pub use video::{VideoCodec, video_round_trip};

use serde::{Deserialize, Serialize};

/// Lowest JPEG quality accepted (libjpeg's scale, 1–100).
pub const MIN_JPEG_QUALITY: u8 = 1;
/// Highest JPEG quality accepted.
pub const MAX_JPEG_QUALITY: u8 = 100;

/// How a camera compresses its frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "kind", deny_unknown_fields)]
pub enum Compression {
    /// Every frame a JPEG of this quality with 4:2:0 chroma (MJPEG).
    Jpeg {
        /// libjpeg quality, [`MIN_JPEG_QUALITY`]–[`MAX_JPEG_QUALITY`].
        quality: u8,
    },
    /// A video stream (4:2:0, inter-frame prediction).
    Video {
        /// The encoder.
        codec: VideoCodec,
    },
}

impl Compression {
    /// A short name for tables and test output (`jpeg90`, `mp4v`, `h264`).
    pub fn label(&self) -> String {
        match self {
            Compression::Jpeg { quality } => format!("jpeg{quality}"),
            Compression::Video { codec } => codec.name().to_owned(),
        }
    }
}

impl std::str::FromStr for Compression {
    type Err = Error;

    /// `jpegQ` (Q the quality, e.g. `jpeg90`), or a video codec's name
    /// ([`VideoCodec::name`]).
    fn from_str(s: &str) -> Result<Self> {
        if let Some(q) = s.strip_prefix("jpeg") {
            let quality = q.parse::<u8>().map_err(|_| Error::Parse(s.to_owned()))?;
            check_quality(quality)?;
            return Ok(Compression::Jpeg { quality });
        }
        VideoCodec::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .map(|codec| Compression::Video { codec })
            .ok_or_else(|| Error::Parse(s.to_owned()))
    }
}

/// Checks a JPEG quality against the accepted range.
pub(crate) fn check_quality(quality: u8) -> Result<()> {
    if (MIN_JPEG_QUALITY..=MAX_JPEG_QUALITY).contains(&quality) {
        Ok(())
    } else {
        Err(Error::Quality(quality))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compressions_parse_from_their_labels() {
        for c in [
            Compression::Jpeg { quality: 75 },
            Compression::Jpeg { quality: 100 },
            Compression::Video {
                codec: VideoCodec::Mpeg4,
            },
            Compression::Video {
                codec: VideoCodec::H264,
            },
        ] {
            assert_eq!(c.label().parse::<Compression>().ok(), Some(c));
        }
        for bad in ["jpeg0", "jpeg101", "jpeg", "png", "jpegx"] {
            assert!(bad.parse::<Compression>().is_err(), "{bad}");
        }
    }
}
