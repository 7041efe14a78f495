/// Everything that can go wrong in padtrack-vision.
///
/// File errors name the file (`source_name`, as the caller gave it) and the
/// offending key, so a user can fix the file directly.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An image of another size than the camera's.
    #[error(
        "image is {width}x{height} but the camera calibration is for {expected_width}x{expected_height}"
    )]
    ImageSize {
        /// The image's width, px.
        width: u32,
        /// The image's height, px.
        height: u32,
        /// The calibration's width, px.
        expected_width: u32,
        /// The calibration's height, px.
        expected_height: u32,
    },

    /// An image size beyond the workspace's limit (the cause says which).
    #[error(transparent)]
    ImageLimit(#[from] padtrack_types::ImageLimitError),

    /// An image buffer of the wrong length for its size.
    #[error("image buffer has {bytes} bytes but a {width}x{height} BGR8 image needs {needed}")]
    ImageData {
        /// The image's width, px.
        width: u32,
        /// The image's height, px.
        height: u32,
        /// Bytes in the buffer.
        bytes: usize,
        /// Bytes a BGR8 image of that size needs.
        needed: usize,
    },

    /// A file that is not TOML.
    #[error("{source_name}: not valid TOML: {message}")]
    Syntax {
        /// The file, as the caller named it.
        source_name: String,
        /// The parser's message.
        message: String,
    },

    /// A file's key with a missing or wrong value.
    #[error("{source_name}: key `{key}`: {problem}")]
    Key {
        /// The file, as the caller named it.
        source_name: String,
        /// The offending key.
        key: String,
        /// What is wrong with it.
        problem: String,
    },

    /// A setting out of its range.
    #[error("invalid setting `{key}`: {problem}")]
    Config {
        /// The setting.
        key: String,
        /// What is wrong with it.
        problem: String,
    },

    /// The camera model or calibration refused (the cause says why).
    #[error(transparent)]
    Geometry(#[from] padtrack_geometry::Error),

    /// Colours could not be fitted to the frames (the message says why).
    #[error("colour calibration: {0}")]
    ColourFit(String),
}

/// padtrack-vision's result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn key_error(source_name: &str, key: &str, problem: impl Into<String>) -> Error {
    Error::Key {
        source_name: source_name.to_owned(),
        key: key.to_owned(),
        problem: problem.into(),
    }
}
