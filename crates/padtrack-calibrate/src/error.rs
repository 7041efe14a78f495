//! The one error type of padtrack-calibrate.

/// Everything that can go wrong calibrating.
///
/// A variant wrapping another error names only its own context; the cause
/// is left to the source chain.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A board size that is not `COLSxROWS` inner corners within bounds.
    #[error("`{text}`: {reason}")]
    BoardSize {
        /// The text given.
        text: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A chessboard square side that is not a positive, bounded length.
    #[error(
        "square side {square_mm} mm: expected a positive number of millimetres, at most {max_mm}"
    )]
    SquareSize {
        /// The side given, mm.
        square_mm: f64,
        /// The largest side accepted, mm.
        max_mm: f64,
    },
    /// An image of another resolution than the first one.
    #[error(
        "{name}: image is {width}x{height} but {first_name} is {first_width}x{first_height}; \
         calibrate one camera at one resolution"
    )]
    ImageSizeMismatch {
        /// The image's name.
        name: String,
        /// Its width, px.
        width: i32,
        /// Its height, px.
        height: i32,
        /// The first image's name.
        first_name: String,
        /// The first image's width, px.
        first_width: i32,
        /// The first image's height, px.
        first_height: i32,
    },
    /// No image could be decoded.
    #[error("none of the {images} image files could be decoded")]
    NothingDecoded {
        /// How many images were tried.
        images: usize,
    },
    /// The board was found in no image.
    #[error(
        "no {board} chessboard (inner corners) found in any of the {images} images; \
         check the board size (count inner corners, not squares) and the lighting"
    )]
    NoBoardFound {
        /// The board size looked for.
        board: crate::BoardSize,
        /// How many images were tried.
        images: usize,
    },
    /// Too few views with a board to constrain the distortion.
    #[error(
        "the {board} board was found in only {found} of {images} images ({found_in}); at least \
         {needed} usable views are needed; no board in: {not_found_in}"
    )]
    TooFewViews {
        /// The board size looked for.
        board: crate::BoardSize,
        /// Views with a board.
        found: usize,
        /// How many images were tried.
        images: usize,
        /// The least number of views accepted.
        needed: usize,
        /// Names of the views with a board, comma-separated.
        found_in: String,
        /// Names of the images without one, comma-separated.
        not_found_in: String,
    },
    /// An OpenCV call failed.
    #[error("{what}")]
    OpenCv {
        /// What was being done.
        what: String,
        /// OpenCV's error.
        #[source]
        source: opencv::Error,
    },
    /// calibrateCamera returned a camera padtrack-geometry refuses.
    #[error("calibrateCamera returned an unusable camera")]
    UnusableCamera(#[source] padtrack_geometry::Error),
    /// A size that does not fit OpenCV's or the camera model's integers.
    #[error("{what} {value} is out of range")]
    OutOfRange {
        /// What the number is.
        what: &'static str,
        /// The number.
        value: i64,
    },
}

/// Result with this crate's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;

/// Wraps an OpenCV error with what was being done.
pub(crate) fn opencv(what: impl Into<String>) -> impl FnOnce(opencv::Error) -> Error {
    let what = what.into();
    move |source| Error::OpenCv { what, source }
}
