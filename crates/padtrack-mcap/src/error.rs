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
    #[error("{path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap { path: PathBuf },
    #[error("{path}: the file is empty")]
    EmptyFile { path: PathBuf },
    #[error(
        "no image topic in the recording (topics: {topics}); padtrack reads {supported}{damage}"
    )]
    NoImageTopic {
        topics: String,
        supported: &'static str,
        /// What is wrong with the file, when it is damaged ("" if not).
        damage: String,
    },
    #[error("several image topics ({topics}); choose one with --topic")]
    AmbiguousImageTopic { topics: String },
    #[error("topic `{topic}` not found (topics: {topics}){damage}")]
    TopicNotFound {
        topic: String,
        topics: String,
        /// What is wrong with the file, when it is damaged ("" if not).
        damage: String,
    },
    #[error("topic `{topic}` is not a video topic padtrack can read: {reason}")]
    UnsupportedTopic { topic: String, reason: String },
    #[error("image message")]
    Image(#[from] ImageError),
    #[error("MCAP write failed")]
    Write(#[from] mcap::McapError),
    #[error("cannot encode a {message} message: {reason}")]
    Encode {
        message: &'static str,
        reason: String,
    },
    #[error("calibration in the recording: {0}")]
    Calibration(String),
    #[error("image codec")]
    Codec(#[from] CodecError),
    /// A robot's poses cannot be read out of the recording.
    #[error(transparent)]
    Poses(#[from] crate::poses::PoseError),
}

/// Why one image message could not be turned into a BGR frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ImageError {
    #[error("cannot decode {schema}: {reason}")]
    Malformed {
        schema: &'static str,
        reason: String,
    },
    #[error(
        "unknown pixel encoding `{0}` (padtrack reads bgr8, rgb8, mono8, bayer_rggb8/bggr8/gbrg8/grbg8)"
    )]
    UnknownEncoding(String),
    #[error("unknown compressed format `{0}` (padtrack reads jpeg and png)")]
    UnknownFormat(String),
    #[error(
        "{width}x{height} {encoding} image with step {step} needs {needed} bytes, the message has {actual}"
    )]
    WrongDataLength {
        width: u32,
        height: u32,
        encoding: String,
        step: u32,
        needed: u64,
        actual: usize,
    },
    #[error("{width}x{height} {encoding} image: step {step} is shorter than a row ({row} bytes)")]
    StepTooShort {
        width: u32,
        height: u32,
        encoding: String,
        step: u32,
        row: u64,
    },
    #[error("{0}")]
    BadSize(padtrack_types::ImageLimitError),
    #[error("bayer images need an even width and height, got {width}x{height}")]
    OddBayerSize { width: u32, height: u32 },
    #[error(transparent)]
    Codec(#[from] CodecError),
}

/// A JPEG/PNG codec failure.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    #[error("no JPEG/PNG codec available (padtrack-mcap was built without its `opencv` feature)")]
    Unavailable,
    #[error("{format} data could not be decoded{detail}")]
    Decode {
        format: &'static str,
        detail: String,
    },
    #[error("{format} encoding failed: {detail}")]
    Encode {
        format: &'static str,
        detail: String,
    },
    /// An OpenCV image that is not 8-bit, 3-channel BGR of a size padtrack
    /// takes.
    #[error("an OpenCV image cannot be taken as BGR8: {0}")]
    Layout(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn io_error(path: &std::path::Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_owned(),
        source,
    }
}
