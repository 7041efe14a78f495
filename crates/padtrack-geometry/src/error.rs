use std::fmt;

/// Everything that can go wrong in padtrack-geometry.
///
/// Errors about files name the file (`source_name`, the path as the caller
/// gave it) and the offending key, so a user can fix the file directly.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{source_name}: cannot be read: {message}")]
    Read {
        source_name: String,
        message: String,
    },

    #[error("{source_name}: not valid {format}: {message}")]
    Syntax {
        source_name: String,
        format: FileFormat,
        message: String,
    },

    #[error("{source_name}: key `{key}`: {problem}")]
    Key {
        source_name: String,
        key: String,
        problem: String,
    },

    #[error("invalid lens: {0}")]
    InvalidLens(String),

    #[error("homography: {0}")]
    Homography(String),

    #[error("pad centres coincide (distance {distance_mm} mm): no heading can be computed")]
    CoincidentCentres { distance_mm: f64 },

    #[error(
        "pad centres are not a finite distance apart (Δx = {dx_mm} mm, Δy = {dy_mm} mm): \
         no heading can be computed"
    )]
    CentresOutOfRange { dx_mm: f64, dy_mm: f64 },

    #[error("camera: {0}")]
    Camera(String),

    #[error("point ({u}, {v}) cannot be mapped: {reason}")]
    Unmappable { u: f64, v: f64, reason: String },
}

/// The text formats padtrack-geometry parses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileFormat {
    Yaml,
    Toml,
}

impl fmt::Display for FileFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FileFormat::Yaml => write!(f, "YAML"),
            FileFormat::Toml => write!(f, "TOML"),
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn key_error(source_name: &str, key: &str, problem: impl Into<String>) -> Error {
    Error::Key {
        source_name: source_name.to_owned(),
        key: key.to_owned(),
        problem: problem.into(),
    }
}
