//! MCAP recordings for padtrack.
//!
//! - [`video`]: find the camera topic of a recording and read its frames as
//!   BGR8, whatever labs recorded: foxglove.RawImage / CompressedImage
//!   (protobuf) or ROS 2 sensor_msgs/msg/Image / CompressedImage (cdr, see
//!   [`cdr`]); bgr8, rgb8, mono8, bayer_*8 ([`pixels`]), jpeg and png
//!   ([`codec`]). Each frame keeps its log time and its own stamp.
//! - [`container`]: the damage-tolerant record scan under it (chunked or
//!   not, zstd, lz4, indexed or not; truncated and corrupt files yield what
//!   is readable and say what is not).
//! - [`writer`]: Foxglove-ready recordings of frames, poses, overlays,
//!   transforms and calibration, through foxglove::messages and the mcap
//!   crate.
//! - [`info`]: what a file holds and whether padtrack can read its video
//!   (`info::output`: the `padtrack info --json` document).
//! - [`poses`]: one robot's poses out of a padtrack recording, back in raw
//!   pixels (what `padtrack noise FILE.mcap` analyses).
//! - [`recover`]: a damaged or unfinished file rewritten as a finished one.
//! - [`summary`]: the summary section, read with every length checked.
//!
//! JPEG/PNG go through the [`codec::ImageCodec`] trait; the `opencv`
//! feature (default) provides [`codec::OpenCvCodec`].

#![warn(missing_docs)]

mod bytes;
pub mod cdr;
pub mod codec;
pub mod container;
mod error;
pub mod info;
mod lz4_frame;
pub mod pixels;
pub mod poses;
pub mod recover;
pub mod summary;
pub mod video;
pub mod writer;

#[cfg(feature = "opencv")]
pub use codec::OpenCvCodec;
pub use codec::{CompressedFormat, ImageCodec, NoCodec};
pub use container::{Damage, Resync, ScanOutcome};
pub use error::{CodecError, Error, ImageError, Result};
pub use info::{FileInfo, SummaryContents, TopicInfo, VideoCheck, inspect};
pub use video::{
    ImageKind, McapFile, ReadReport, VideoFrame, VideoOptions, VideoTopic, read_video,
    select_video_topic,
};
pub use writer::{ImageOutput, RecordingOptions, RecordingWriter};
