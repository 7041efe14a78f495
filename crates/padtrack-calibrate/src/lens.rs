//! Lens intrinsics and distortion from chessboard views (OpenCV calib3d).
//!
//! Per image: findChessboardCorners (adaptive threshold, normalised image,
//! fast check), then cornerSubPix with a half-window of
//! [`SUBPIX_WINDOW_FRACTION`] of the smallest corner spacing, clamped to
//! [[`SUBPIX_WINDOW_MIN_PX`], [`SUBPIX_WINDOW_MAX_PX`]]. Then
//! calibrateCamera (Levenberg–Marquardt) fits fx, fy, cx, cy, skew and the
//! distortion by minimising the reprojection error over all views; each
//! view's error is reported as
//!
//! ```text
//! rms = sqrt( Σᵢ |detectedᵢ − projectᵢ(K, D, R, t)|² / N )
//! ```
//!
//! over its N corners, px.

use std::path::Path;

use opencv::core::{Mat, Point2f, Point3f, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::prelude::*;
use opencv::{calib3d, imgcodecs, imgproc};
use padtrack_geometry::{CameraInfo, Distortion, LensModel};

use crate::board::{BoardSize, check_square_mm};
use crate::error::{Error, Result, opencv};

/// Fewest views with a detected board that calibrateCamera is given: fewer
/// leave the distortion poorly constrained.
pub const MIN_USABLE_VIEWS: usize = 5;
/// cornerSubPix half-window, as a fraction of the smallest corner spacing:
/// large enough to see both edges, small enough to stay inside the
/// neighbouring squares.
pub const SUBPIX_WINDOW_FRACTION: f64 = 0.4;
/// Smallest cornerSubPix half-window, px.
pub const SUBPIX_WINDOW_MIN_PX: i32 = 2;
/// Largest cornerSubPix half-window, px.
pub const SUBPIX_WINDOW_MAX_PX: i32 = 11;
/// cornerSubPix stops when a corner moves less than this, px.
pub const SUBPIX_EPSILON_PX: f64 = 1e-4;
/// cornerSubPix iteration limit.
pub const SUBPIX_MAX_ITERATIONS: i32 = 100;
/// calibrateCamera's Levenberg–Marquardt iteration limit.
pub const CALIBRATE_MAX_ITERATIONS: i32 = 200;

/// The distortion model to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DistortionModel {
    /// k1, k2, p1, p2, k3.
    PlumbBob,
    /// k1, k2, p1, p2, k3, k4, k5, k6 (OpenCV CALIB_RATIONAL_MODEL).
    RationalPolynomial,
}

impl DistortionModel {
    /// calibrateCamera's flags and the number of coefficients.
    fn flags_and_coefficients(self) -> (i32, i32) {
        match self {
            DistortionModel::PlumbBob => (0, 5),
            DistortionModel::RationalPolynomial => (calib3d::CALIB_RATIONAL_MODEL, 8),
        }
    }
}

/// What became of one image handed to [`LensCalibration`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ImageOutcome {
    /// The board was found: the view is used.
    Found,
    /// The image was read but holds no (whole) board.
    NoBoard,
    /// The image could not be decoded; it is skipped.
    Unreadable {
        /// Why.
        reason: String,
    },
}

/// Corners found in one image.
#[derive(Debug)]
struct View {
    name: String,
    corners: Vector<Point2f>,
}

/// The reprojection error of one view.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewError {
    /// The image's name.
    pub name: String,
    /// RMS distance between detected and reprojected corners, px.
    pub rms_px: f64,
}

/// A solved lens calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct LensSolution {
    /// The camera model: image size, intrinsics, distortion, camera name.
    pub camera_info: CameraInfo,
    /// calibrateCamera's RMS reprojection error over all views, px.
    pub rms_px: f64,
    /// Each used view's error, in the order the images were added.
    pub views: Vec<ViewError>,
}

/// A chessboard calibration being gathered: add images, then
/// [`solve`](Self::solve).
#[derive(Debug)]
pub struct LensCalibration {
    board: BoardSize,
    square_mm: f64,
    /// The first decoded image's size and name: every image must match it.
    image_size: Option<(Size, String)>,
    images: usize,
    views: Vec<View>,
    without_board: Vec<String>,
}

/// Smallest distance between neighbouring corners of a detected board, px.
fn min_corner_spacing(corners: &Vector<Point2f>, board: BoardSize) -> f64 {
    let (cols, rows) = (board.cols as usize, board.rows as usize);
    let at = |r: usize, c: usize| corners.get(r * cols + c).ok();
    let mut spacing = f64::INFINITY;
    for r in 0..rows {
        for c in 0..cols {
            let Some(p) = at(r, c) else { continue };
            for q in [
                at(r, c + 1).filter(|_| c + 1 < cols),
                at(r + 1, c).filter(|_| r + 1 < rows),
            ]
            .into_iter()
            .flatten()
            {
                spacing = spacing.min(f64::from(p.x - q.x).hypot(f64::from(p.y - q.y)));
            }
        }
    }
    spacing
}

fn termination(max_iterations: i32, epsilon: f64) -> Result<TermCriteria> {
    TermCriteria::new(
        TermCriteria_Type::COUNT as i32 | TermCriteria_Type::EPS as i32,
        max_iterations,
        epsilon,
    )
    .map_err(opencv("termination criteria"))
}

/// RMS distance, px, between detected corners and the calibrated model's
/// reprojection of the board in one view.
fn view_rms(
    object: &Vector<Point3f>,
    detected: &Vector<Point2f>,
    rvec: &Mat,
    tvec: &Mat,
    camera_matrix: &Mat,
    dist_coeffs: &Mat,
) -> Result<f64> {
    let mut projected = Vector::<Point2f>::new();
    calib3d::project_points_def(
        object,
        rvec,
        tvec,
        camera_matrix,
        dist_coeffs,
        &mut projected,
    )
    .map_err(opencv("projectPoints"))?;
    let sum_sq: f64 = detected
        .iter()
        .zip(projected.iter())
        .map(|(d, p)| f64::from(d.x - p.x).powi(2) + f64::from(d.y - p.y).powi(2))
        .sum();
    Ok((sum_sq / detected.len().max(1) as f64).sqrt())
}

fn out_of_range(what: &'static str, value: i32) -> Error {
    Error::OutOfRange {
        what,
        value: i64::from(value),
    }
}

impl LensCalibration {
    /// A calibration with this board of `square_mm` squares (checked: finite,
    /// > 0, at most [`crate::MAX_SQUARE_MM`]).
    pub fn new(board: BoardSize, square_mm: f64) -> Result<Self> {
        Ok(Self {
            board,
            square_mm: check_square_mm(square_mm)?,
            image_size: None,
            images: 0,
            views: Vec::new(),
            without_board: Vec::new(),
        })
    }

    /// Reads an image file (grey) and looks for the board in it, under the
    /// file's name. An undecodable file is [`ImageOutcome::Unreadable`];
    /// one of another size than the first is an error.
    pub fn add_image_file(&mut self, path: &Path) -> Result<ImageOutcome> {
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let decoded = match path.to_str() {
            None => Err("path is not valid UTF-8".to_owned()),
            Some(text) => match imgcodecs::imread(text, imgcodecs::IMREAD_GRAYSCALE) {
                Ok(m) if !m.empty() => Ok(m),
                Ok(_) => Err("not a decodable image".to_owned()),
                Err(e) => Err(e.to_string()),
            },
        };
        self.images += 1;
        match decoded {
            Ok(image) => self.add_decoded(name, &image),
            Err(reason) => {
                self.without_board.push(name);
                Ok(ImageOutcome::Unreadable { reason })
            }
        }
    }

    /// Looks for the board in one 8-bit grey image called `name`.
    pub fn add_image(&mut self, name: &str, grey: &Mat) -> Result<ImageOutcome> {
        self.images += 1;
        self.add_decoded(name.to_owned(), grey)
    }

    fn add_decoded(&mut self, name: String, image: &Mat) -> Result<ImageOutcome> {
        let size = image
            .size()
            .map_err(opencv(format!("{name}: image size")))?;
        match &self.image_size {
            None => self.image_size = Some((size, name.clone())),
            Some((first, first_name)) if *first != size => {
                return Err(Error::ImageSizeMismatch {
                    name,
                    width: size.width,
                    height: size.height,
                    first_name: first_name.clone(),
                    first_width: first.width,
                    first_height: first.height,
                });
            }
            Some(_) => {}
        }
        match self.find_corners(&name, image)? {
            Some(corners) => {
                self.views.push(View { name, corners });
                Ok(ImageOutcome::Found)
            }
            None => {
                self.without_board.push(name);
                Ok(ImageOutcome::NoBoard)
            }
        }
    }

    /// The board's corners, refined to sub-pixel, or `None` without a
    /// whole board.
    fn find_corners(&self, name: &str, image: &Mat) -> Result<Option<Vector<Point2f>>> {
        let mut corners = Vector::<Point2f>::new();
        let flags = calib3d::CALIB_CB_ADAPTIVE_THRESH
            | calib3d::CALIB_CB_NORMALIZE_IMAGE
            | calib3d::CALIB_CB_FAST_CHECK;
        let found =
            calib3d::find_chessboard_corners(image, self.board.cv_size()?, &mut corners, flags)
                .map_err(opencv(format!("{name}: chessboard search failed")))?;
        if !found || corners.len() != self.board.corner_count() {
            return Ok(None);
        }
        let half_window =
            (SUBPIX_WINDOW_FRACTION * min_corner_spacing(&corners, self.board)).floor();
        let half_window = (half_window as i32).clamp(SUBPIX_WINDOW_MIN_PX, SUBPIX_WINDOW_MAX_PX);
        imgproc::corner_sub_pix(
            image,
            &mut corners,
            Size::new(half_window, half_window),
            Size::new(-1, -1),
            termination(SUBPIX_MAX_ITERATIONS, SUBPIX_EPSILON_PX)?,
        )
        .map_err(opencv(format!("{name}: corner refinement failed")))?;
        Ok(Some(corners))
    }

    /// The board looked for.
    pub fn board(&self) -> BoardSize {
        self.board
    }

    /// Names of the images with a board, in the order added.
    pub fn views_found(&self) -> impl Iterator<Item = &str> {
        self.views.iter().map(|v| v.name.as_str())
    }

    /// Names of the images without a board (undecodable ones included).
    pub fn images_without_board(&self) -> &[String] {
        &self.without_board
    }

    /// The image size, px, once one image was decoded.
    pub fn image_size(&self) -> Option<(u32, u32)> {
        self.image_size
            .as_ref()
            .and_then(|(s, _)| Some((u32::try_from(s.width).ok()?, u32::try_from(s.height).ok()?)))
    }

    /// Fits the camera to every view found (at least [`MIN_USABLE_VIEWS`]).
    pub fn solve(
        &self,
        model: DistortionModel,
        camera_name: Option<String>,
    ) -> Result<LensSolution> {
        let Some((size, _)) = self.image_size else {
            return Err(Error::NothingDecoded {
                images: self.images,
            });
        };
        if self.views.is_empty() {
            return Err(Error::NoBoardFound {
                board: self.board,
                images: self.images,
            });
        }
        if self.views.len() < MIN_USABLE_VIEWS {
            return Err(Error::TooFewViews {
                board: self.board,
                found: self.views.len(),
                images: self.images,
                needed: MIN_USABLE_VIEWS,
                found_in: self.views_found().collect::<Vec<_>>().join(", "),
                not_found_in: self.without_board.join(", "),
            });
        }
        let object = self.board.object_points(self.square_mm);
        let object_points: Vector<Vector<Point3f>> =
            self.views.iter().map(|_| object.clone()).collect();
        let image_points: Vector<Vector<Point2f>> =
            self.views.iter().map(|v| v.corners.clone()).collect();
        let (flags, coefficient_count) = model.flags_and_coefficients();
        let matrices = || opencv("calibration matrices");
        let mut camera_matrix = Mat::eye(3, 3, opencv::core::CV_64F)
            .and_then(|m| m.to_mat())
            .map_err(matrices())?;
        let mut dist_coeffs = Mat::zeros(1, coefficient_count, opencv::core::CV_64F)
            .and_then(|m| m.to_mat())
            .map_err(matrices())?;
        let mut rvecs = Vector::<Mat>::new();
        let mut tvecs = Vector::<Mat>::new();
        let rms_px = calib3d::calibrate_camera(
            &object_points,
            &image_points,
            size,
            &mut camera_matrix,
            &mut dist_coeffs,
            &mut rvecs,
            &mut tvecs,
            flags,
            termination(CALIBRATE_MAX_ITERATIONS, f64::EPSILON)?,
        )
        .map_err(opencv("calibrateCamera failed"))?;

        let k = |r: i32, c: i32| -> Result<f64> {
            camera_matrix
                .at_2d::<f64>(r, c)
                .copied()
                .map_err(opencv("camera matrix"))
        };
        let mut d = [0.0; 8];
        for (i, slot) in (0..coefficient_count).zip(d.iter_mut()) {
            *slot = *dist_coeffs
                .at::<f64>(i)
                .map_err(opencv("distortion coefficients"))?;
        }
        let distortion = match model {
            DistortionModel::PlumbBob => Distortion::PlumbBob([d[0], d[1], d[2], d[3], d[4]]),
            DistortionModel::RationalPolynomial => Distortion::RationalPolynomial(d),
        };
        let mut lens = LensModel::new(k(0, 0)?, k(1, 1)?, k(0, 2)?, k(1, 2)?, distortion)
            .map_err(Error::UnusableCamera)?;
        lens.skew = k(0, 1)?;
        let camera_info = CameraInfo {
            image_width: u32::try_from(size.width)
                .map_err(|_| out_of_range("image width", size.width))?,
            image_height: u32::try_from(size.height)
                .map_err(|_| out_of_range("image height", size.height))?,
            camera_name,
            lens,
        };
        let mut views = Vec::with_capacity(self.views.len());
        for (i, view) in self.views.iter().enumerate() {
            let pose = |v: &Vector<Mat>| v.get(i).map_err(opencv("view pose"));
            views.push(ViewError {
                name: view.name.clone(),
                rms_px: view_rms(
                    &object,
                    &view.corners,
                    &pose(&rvecs)?,
                    &pose(&tvecs)?,
                    &camera_matrix,
                    &dist_coeffs,
                )?,
            });
        }
        Ok(LensSolution {
            camera_info,
            rms_px,
            views,
        })
    }
}
