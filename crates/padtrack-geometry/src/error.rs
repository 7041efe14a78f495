use std::fmt;

/// Everything that can go wrong in padtrack-geometry.
///
/// Errors about files name the file (`source_name`, the path as the caller
/// gave it) and the offending key, so a user can fix the file directly.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file's text could not be had.
    #[error("{source_name}: cannot be read: {message}")]
    Read {
        /// The file, as the caller named it.
        source_name: String,
        /// Why.
        message: String,
    },

    /// A file is not well-formed YAML or TOML.
    #[error("{source_name}: not valid {format}: {message}")]
    Syntax {
        /// The file, as the caller named it.
        source_name: String,
        /// The format it should have been in.
        format: FileFormat,
        /// The parser's message (with its line and column).
        message: String,
    },

    /// A key of a file is missing, of the wrong type or out of range.
    #[error("{source_name}: key `{key}`: {problem}")]
    Key {
        /// The file, as the caller named it.
        source_name: String,
        /// The key's dotted path (`bed.mm_per_px`).
        key: String,
        /// What is wrong with its value.
        problem: String,
    },

    /// Lens intrinsics or distortion that are non-finite or implausible.
    #[error("invalid lens: {0}")]
    InvalidLens(String),

    /// A homography that is singular, non-finite or cannot be fitted.
    #[error("homography: {0}")]
    Homography(String),

    /// The two circles of a pad are at the same place, so equation (22)
    /// has no heading.
    #[error("pad centres coincide (distance {distance_mm} mm): no heading can be computed")]
    CoincidentCentres {
        /// Their distance on the bed, millimetres (below the threshold).
        distance_mm: f64,
    },

    /// The circles' bed positions are so far apart (or non-finite) that
    /// their difference overflows.
    #[error(
        "pad centres are not a finite distance apart (Δx = {dx_mm} mm, Δy = {dy_mm} mm): \
         no heading can be computed"
    )]
    CentresOutOfRange {
        /// Yellow minus blue along bed x, millimetres.
        dx_mm: f64,
        /// Yellow minus blue along bed y, millimetres.
        dy_mm: f64,
    },

    /// A camera (size, lens, mapping) that is inconsistent or out of
    /// [`crate::limits`].
    #[error("camera: {0}")]
    Camera(String),

    /// A pixel that has no place on the bed (at infinity through the
    /// homography, or outside the lens model's domain).
    #[error("point ({u}, {v}) cannot be mapped: {reason}")]
    Unmappable {
        /// Column, pixels.
        u: f64,
        /// Row, pixels.
        v: f64,
        /// Why.
        reason: String,
    },
}

/// The text formats padtrack-geometry parses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileFormat {
    /// ROS camera_info files.
    Yaml,
    /// Calibration, colours, formation and daemon configuration files.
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

/// padtrack-geometry's result, with its [`enum@Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn key_error(source_name: &str, key: &str, problem: impl Into<String>) -> Error {
    Error::Key {
        source_name: source_name.to_owned(),
        key: key.to_owned(),
        problem: problem.into(),
    }
}
