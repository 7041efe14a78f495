/// Everything that can go wrong in padtrack-vision.
///
/// File errors name the file (`source_name`, as the caller gave it) and the
/// offending key, so a user can fix the file directly.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(
        "image is {width}x{height} but the camera calibration is for {expected_width}x{expected_height}"
    )]
    ImageSize {
        width: u32,
        height: u32,
        expected_width: u32,
        expected_height: u32,
    },

    /// An image size beyond the workspace's limit (the cause says which).
    #[error(transparent)]
    ImageLimit(#[from] padtrack_types::ImageLimitError),

    #[error("image buffer has {bytes} bytes but a {width}x{height} BGR8 image needs {needed}")]
    ImageData {
        width: u32,
        height: u32,
        bytes: usize,
        needed: usize,
    },

    #[error("{source_name}: not valid TOML: {message}")]
    Syntax {
        source_name: String,
        message: String,
    },

    #[error("{source_name}: key `{key}`: {problem}")]
    Key {
        source_name: String,
        key: String,
        problem: String,
    },

    #[error("invalid setting `{key}`: {problem}")]
    Config { key: String, problem: String },

    /// The camera model or calibration refused (the cause says why).
    #[error(transparent)]
    Geometry(#[from] padtrack_geometry::Error),

    #[error("colour calibration: {0}")]
    ColourFit(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn key_error(source_name: &str, key: &str, problem: impl Into<String>) -> Error {
    Error::Key {
        source_name: source_name.to_owned(),
        key: key.to_owned(),
        problem: problem.into(),
    }
}
