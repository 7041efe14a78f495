/// What can go wrong in padtrack-codec; each variant names the codec or
/// value at fault.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A JPEG quality outside 1–100.
    #[error("JPEG quality {0} is outside 1–100")]
    Quality(u8),

    /// A compression name that is none of the known ones.
    #[error("unknown compression `{0}` (expected jpeg1–jpeg100, mp4v or h264)")]
    Parse(String),

    /// OpenCV failed or refused.
    #[error("{codec}: {detail}")]
    Codec {
        /// The codec (`JPEG`, `mp4v`, …).
        codec: &'static str,
        /// What OpenCV said.
        detail: String,
    },

    /// A decoded frame or clip that does not match what went in.
    #[error("{codec}: {detail}")]
    Mismatch {
        /// The codec.
        codec: &'static str,
        /// What differs.
        detail: String,
    },

    /// The clip's file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The failure.
        source: std::io::Error,
    },
}

/// padtrack-codec's result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// An [`Error::Codec`] from an OpenCV error.
pub(crate) fn opencv(codec: &'static str) -> impl Fn(opencv::Error) -> Error {
    move |e| Error::Codec {
        codec,
        detail: e.to_string(),
    }
}
