//! padtrack-calibrate: calibrating padtrack's camera, an edge crate
//! (OpenCV allowed, as in padtrack-mcap's codec).
//!
//! - [`board`]: the chessboard ([`BoardSize`] in inner corners, `COLSxROWS`,
//!   and the corners' positions on the board plane);
//! - [`lens`]: lens intrinsics and distortion from chessboard views
//!   ([`LensCalibration`]): corners found by OpenCV's findChessboardCorners,
//!   refined by cornerSubPix, solved by calibrateCamera, returned as a
//!   [`padtrack_geometry::CameraInfo`] with the RMS reprojection error of
//!   every view.
//!
//! The floor calibration (issue 18) belongs here too.

#![warn(missing_docs)]

pub mod board;
mod error;
pub mod lens;

pub use board::{BoardSize, MAX_BOARD_CORNERS, MAX_SQUARE_MM, MIN_BOARD_CORNERS};
pub use error::{Error, Result};
pub use lens::{
    DistortionModel, ImageOutcome, LensCalibration, LensSolution, MIN_USABLE_VIEWS, ViewError,
};
