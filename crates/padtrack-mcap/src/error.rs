//! The one error type of padtrack-mcap.

use std::path::PathBuf;

/// Everything that can go wrong reading or writing a recording.
///
/// Each cause is printed once: a variant that wraps another error names
/// only its own context and leaves the cause to the source chain (print
/// with an error-chain printer such as padtrack-server's `error_chain` or
/// anyhow's `{:#}`), or is `transparent`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A recording could not be opened, mapped, read or written.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A file that is not an MCAP recording.
    #[error("{path}: not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// An empty file.
    #[error("{path}: the file is empty")]
    EmptyFile {
        /// The file.
        path: PathBuf,
    },
    /// No topic of the recording carries images padtrack reads.
    #[error(
        "no image topic in the recording (topics: {topics}); padtrack reads {supported}{damage}"
    )]
    NoImageTopic {
        /// The topics there are, with their schemas.
        topics: String,
        /// What padtrack reads ([`crate::video::SUPPORTED_VIDEO`]).
        supported: &'static str,
        /// What is wrong with the file, when it is damaged ("" if not).
        damage: String,
    },
    /// More than one image topic, and none chosen.
    #[error("several image topics ({topics}); choose one with --topic")]
    AmbiguousImageTopic {
        /// The image topics.
        topics: String,
    },
    /// The topic asked for is not in the recording.
    #[error("topic `{topic}` not found (topics: {topics}){damage}")]
    TopicNotFound {
        /// The topic asked for.
        topic: String,
        /// The topics there are.
        topics: String,
        /// What is wrong with the file, when it is damaged ("" if not).
        damage: String,
    },
    /// The topic asked for does not carry images padtrack reads.
    #[error("topic `{topic}` is not a video topic padtrack can read: {reason}")]
    UnsupportedTopic {
        /// The topic.
        topic: String,
        /// Why (its schema or encoding).
        reason: String,
    },
    /// An image message that could not be decoded or encoded.
    #[error("image message")]
    Image(#[from] ImageError),
    /// The mcap crate's writer failed.
    #[error("MCAP write failed")]
    Write(#[from] mcap::McapError),
    /// A message that could not be encoded.
    #[error("cannot encode a {message} message: {reason}")]
    Encode {
        /// Which message (`calibration attachment`, `poses`).
        message: &'static str,
        /// Why.
        reason: String,
    },
    /// The calibration a recording carries is unusable; the message names
    /// the attachment and the key.
    #[error("calibration in the recording: {0}")]
    Calibration(String),
    /// JPEG/PNG encoding or decoding failed.
    #[error("image codec")]
    Codec(#[from] CodecError),
    /// A robot's poses cannot be read out of the recording.
    #[error(transparent)]
    Poses(#[from] crate::poses::PoseError),
}

/// Why one image message could not be turned into a BGR frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ImageError {
    /// The message does not decode as its schema (protobuf or cdr).
    #[error("cannot decode {schema}: {reason}")]
    Malformed {
        /// The schema (`foxglove.RawImage`, `sensor_msgs/msg/Image`, ...).
        schema: &'static str,
        /// The decoder's message.
        reason: String,
    },
    /// A raw image in a pixel encoding padtrack does not read.
    #[error(
        "unknown pixel encoding `{0}` (padtrack reads bgr8, rgb8, mono8, bayer_rggb8/bggr8/gbrg8/grbg8)"
    )]
    UnknownEncoding(String),
    /// A compressed image in a format padtrack does not read.
    #[error("unknown compressed format `{0}` (padtrack reads jpeg and png)")]
    UnknownFormat(String),
    /// A raw image whose data is not `step × height` bytes.
    #[error(
        "{width}x{height} {encoding} image with step {step} needs {needed} bytes, the message has {actual}"
    )]
    WrongDataLength {
        /// Columns, pixels.
        width: u32,
        /// Rows, pixels.
        height: u32,
        /// Pixel encoding.
        encoding: String,
        /// Bytes per row.
        step: u32,
        /// Bytes the size and step need.
        needed: u64,
        /// Bytes the message has.
        actual: usize,
    },
    /// A raw image whose rows overlap.
    #[error("{width}x{height} {encoding} image: step {step} is shorter than a row ({row} bytes)")]
    StepTooShort {
        /// Columns, pixels.
        width: u32,
        /// Rows, pixels.
        height: u32,
        /// Pixel encoding.
        encoding: String,
        /// Bytes per row, as declared.
        step: u32,
        /// Bytes of one row of pixels.
        row: u64,
    },
    /// An image size beyond padtrack's limits, or with a zero side.
    #[error("{0}")]
    BadSize(padtrack_types::ImageLimitError),
    /// A Bayer mosaic of odd size (its 2×2 cells would not tile it).
    #[error("bayer images need an even width and height, got {width}x{height}")]
    OddBayerSize {
        /// Columns, pixels.
        width: u32,
        /// Rows, pixels.
        height: u32,
    },
    /// JPEG/PNG decoding failed.
    #[error(transparent)]
    Codec(#[from] CodecError),
}

/// A JPEG/PNG codec failure.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    /// No codec was compiled in.
    #[error("no JPEG/PNG codec available (padtrack-mcap was built without its `opencv` feature)")]
    Unavailable,
    /// Compressed data that does not decode.
    #[error("{format} data could not be decoded{detail}")]
    Decode {
        /// `JPEG` or `PNG`.
        format: &'static str,
        /// What went wrong, with its leading separator (`: …` or ` (…)`).
        detail: String,
    },
    /// An image that could not be encoded.
    #[error("{format} encoding failed: {detail}")]
    Encode {
        /// `JPEG` or `PNG`.
        format: &'static str,
        /// The codec's message.
        detail: String,
    },
    /// An OpenCV image that is not 8-bit, 3-channel BGR of a size padtrack
    /// takes.
    #[error("an OpenCV image cannot be taken as BGR8: {0}")]
    Layout(String),
}

/// padtrack-mcap's result, with its [`enum@Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn io_error(path: &std::path::Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_owned(),
        source,
    }
}
