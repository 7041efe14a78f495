//! `padtrack calibrate --images DIR --board COLSxROWS --square-mm S --out FILE.yaml`:
//! camera intrinsics and lens distortion from chessboard views (OpenCV
//! calib3d: findChessboardCorners, cornerSubPix, calibrateCamera), written as
//! a ROS camera_info YAML that `--camera-info` reads back.

use std::fmt;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::str::FromStr;

use anyhow::{Context, Result, bail};
use opencv::core::{Mat, Point2f, Point3f, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::prelude::*;
use opencv::{calib3d, imgcodecs, imgproc};
use padtrack_geometry::{CameraInfo, Distortion, LensModel};

/// Fewest views with a detected board that calibrateCamera is given: fewer
/// leave the distortion poorly constrained.
pub const MIN_USABLE_VIEWS: usize = 5;
/// Fewest inner corners along either board axis (OpenCV needs > 2).
const MIN_BOARD_CORNERS: u32 = 3;
/// Most inner corners along either board axis (printed boards have tens).
const MAX_BOARD_CORNERS: u32 = 200;
/// Largest chessboard square, mm.
pub const MAX_SQUARE_MM: f64 = 1000.0;
/// File name endings read as images (lower case).
const IMAGE_EXTENSIONS: [&str; 9] = [
    "png", "jpg", "jpeg", "bmp", "tif", "tiff", "pgm", "ppm", "pnm",
];
/// cornerSubPix half-window, px, as a fraction of the smallest corner
/// spacing: large enough to see both edges, small enough to stay inside
/// the neighbouring squares.
const SUBPIX_WINDOW_FRACTION: f64 = 0.4;
/// cornerSubPix half-window bounds, px.
const SUBPIX_WINDOW_MIN_PX: i32 = 2;
const SUBPIX_WINDOW_MAX_PX: i32 = 11;
/// cornerSubPix stops when a corner moves less than this, px.
const SUBPIX_EPSILON_PX: f64 = 1e-4;
const SUBPIX_MAX_ITERATIONS: i32 = 100;
/// calibrateCamera's Levenberg–Marquardt iteration limit.
const CALIBRATE_MAX_ITERATIONS: i32 = 200;

/// Chessboard size in inner corners (where four squares meet), `COLSxROWS`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardSize {
    pub cols: u32,
    pub rows: u32,
}

impl FromStr for BoardSize {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let (c, r) = text
            .split_once(['x', 'X'])
            .ok_or_else(|| format!("`{text}`: expected COLSxROWS inner corners, e.g. 9x6"))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<u32>()
                .map_err(|_| format!("`{text}`: `{s}` is not a whole number"))
        };
        let size = BoardSize {
            cols: parse(c)?,
            rows: parse(r)?,
        };
        if size.cols < MIN_BOARD_CORNERS || size.rows < MIN_BOARD_CORNERS {
            return Err(format!(
                "`{text}`: a board needs at least {MIN_BOARD_CORNERS} inner corners along each axis"
            ));
        }
        if size.cols > MAX_BOARD_CORNERS || size.rows > MAX_BOARD_CORNERS {
            return Err(format!(
                "`{text}`: at most {MAX_BOARD_CORNERS} inner corners along each axis"
            ));
        }
        Ok(size)
    }
}

impl fmt::Display for BoardSize {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.cols, self.rows)
    }
}

impl BoardSize {
    fn cv_size(&self) -> Result<Size> {
        Ok(Size::new(
            i32::try_from(self.cols)?,
            i32::try_from(self.rows)?,
        ))
    }

    /// Corner positions on the board plane (z = 0), mm, in OpenCV's order:
    /// row by row, x along a row.
    fn object_points(&self, square_mm: f64) -> Vector<Point3f> {
        let mut points = Vector::new();
        for row in 0..self.rows {
            for col in 0..self.cols {
                points.push(Point3f::new(
                    (f64::from(col) * square_mm) as f32,
                    (f64::from(row) * square_mm) as f32,
                    0.0,
                ));
            }
        }
        points
    }
}

/// The distortion model to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Model {
    /// k1, k2, p1, p2, k3.
    #[value(name = "plumb_bob")]
    PlumbBob,
    /// k1, k2, p1, p2, k3, k4, k5, k6 (OpenCV CALIB_RATIONAL_MODEL).
    #[value(name = "rational_polynomial")]
    RationalPolynomial,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder of chessboard images (png, jpg, bmp, tif, pgm/ppm), all one size.
    #[arg(long, value_name = "DIR")]
    images: PathBuf,
    /// Board size in inner corners, COLSxROWS (e.g. 9x6 for a 10×7-square board).
    #[arg(long, value_name = "COLSxROWS")]
    board: BoardSize,
    /// Side of one square, mm.
    #[arg(long = "square-mm", value_name = "S", value_parser = parse_square_mm)]
    square_mm: f64,
    /// Where to write the camera_info YAML.
    #[arg(long, value_name = "FILE.yaml")]
    out: PathBuf,
    /// Distortion model to fit.
    #[arg(long, value_enum, default_value = "plumb_bob")]
    model: Model,
    /// camera_name written into the YAML.
    #[arg(long = "camera-name", default_value = "padtrack")]
    camera_name: String,
}

fn parse_square_mm(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 && s <= MAX_SQUARE_MM => Ok(s),
        _ => Err(format!(
            "`{text}`: expected a positive number of millimetres, at most {MAX_SQUARE_MM}"
        )),
    }
}

/// Corners found in one image.
#[derive(Debug)]
struct View {
    name: String,
    corners: Vector<Point2f>,
}

/// What became of each image, in file order.
#[derive(Debug)]
enum Outcome {
    Found(View),
    NoBoard(String),
    Unreadable(String, String),
}

fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("--images {}: cannot list the folder", dir.display()))?;
    let mut images = Vec::new();
    for entry in entries {
        let path = entry
            .with_context(|| format!("--images {}: cannot list the folder", dir.display()))?
            .path();
        let is_image = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()));
        if is_image && path.is_file() {
            images.push(path);
        }
    }
    images.sort();
    Ok(images)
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

fn detect(
    path: &Path,
    board: BoardSize,
    image_size: &mut Option<(Size, String)>,
) -> Result<Outcome> {
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let Some(path_text) = path.to_str() else {
        return Ok(Outcome::Unreadable(name, "path is not valid UTF-8".into()));
    };
    let image = match imgcodecs::imread(path_text, imgcodecs::IMREAD_GRAYSCALE) {
        Ok(m) if !m.empty() => m,
        Ok(_) => return Ok(Outcome::Unreadable(name, "not a decodable image".into())),
        Err(e) => return Ok(Outcome::Unreadable(name, e.to_string())),
    };
    let size = image.size()?;
    match image_size {
        None => *image_size = Some((size, name.clone())),
        Some((first, first_name)) if *first != size => bail!(
            "{}: image is {}x{} but {first_name} is {}x{}; calibrate one camera at one resolution",
            path.display(),
            size.width,
            size.height,
            first.width,
            first.height
        ),
        Some(_) => {}
    }
    let mut corners = Vector::<Point2f>::new();
    let flags = calib3d::CALIB_CB_ADAPTIVE_THRESH
        | calib3d::CALIB_CB_NORMALIZE_IMAGE
        | calib3d::CALIB_CB_FAST_CHECK;
    let found = calib3d::find_chessboard_corners(&image, board.cv_size()?, &mut corners, flags)
        .with_context(|| format!("{}: chessboard search failed", path.display()))?;
    if !found || corners.len() != (board.cols * board.rows) as usize {
        return Ok(Outcome::NoBoard(name));
    }
    let half_window = (SUBPIX_WINDOW_FRACTION * min_corner_spacing(&corners, board)).floor();
    let half_window = (half_window as i32).clamp(SUBPIX_WINDOW_MIN_PX, SUBPIX_WINDOW_MAX_PX);
    let criteria = TermCriteria::new(
        TermCriteria_Type::COUNT as i32 | TermCriteria_Type::EPS as i32,
        SUBPIX_MAX_ITERATIONS,
        SUBPIX_EPSILON_PX,
    )?;
    imgproc::corner_sub_pix(
        &image,
        &mut corners,
        Size::new(half_window, half_window),
        Size::new(-1, -1),
        criteria,
    )
    .with_context(|| format!("{}: corner refinement failed", path.display()))?;
    Ok(Outcome::Found(View { name, corners }))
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
    )?;
    let sum_sq: f64 = detected
        .iter()
        .zip(projected.iter())
        .map(|(d, p)| f64::from(d.x - p.x).powi(2) + f64::from(d.y - p.y).powi(2))
        .sum();
    Ok((sum_sq / detected.len().max(1) as f64).sqrt())
}

pub fn run(args: Args) -> Result<ExitCode> {
    let images = list_images(&args.images)?;
    if images.is_empty() {
        bail!(
            "--images {}: no image files ({}) in the folder",
            args.images.display(),
            IMAGE_EXTENSIONS.join(", ")
        );
    }
    let mut image_size = None;
    let mut views = Vec::new();
    let mut no_board = Vec::new();
    let progress = crate::progress::bar(Some(images.len() as u64), "images");
    for path in &images {
        match detect(path, args.board, &mut image_size)? {
            Outcome::Found(view) => views.push(view),
            Outcome::NoBoard(name) => no_board.push(name),
            Outcome::Unreadable(name, why) => {
                progress.suspend(|| eprintln!("calibrate: skipping {name}: {why}"));
                no_board.push(name);
            }
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    let Some((size, _)) = image_size else {
        bail!(
            "--images {}: none of the {} image files could be decoded",
            args.images.display(),
            images.len()
        );
    };
    if views.is_empty() {
        bail!(
            "--images {}: no {} chessboard (inner corners) found in any of the {} images; \
             check --board (count inner corners, not squares) and the lighting",
            args.images.display(),
            args.board,
            images.len()
        );
    }
    if views.len() < MIN_USABLE_VIEWS {
        bail!(
            "--images {}: the {} board was found in only {} of {} images ({}); at least {MIN_USABLE_VIEWS} \
             usable views are needed; no board in: {}",
            args.images.display(),
            args.board,
            views.len(),
            images.len(),
            views
                .iter()
                .map(|v| v.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            no_board.join(", ")
        );
    }

    let object = args.board.object_points(args.square_mm);
    let object_points: Vector<Vector<Point3f>> = views.iter().map(|_| object.clone()).collect();
    let image_points: Vector<Vector<Point2f>> = views.iter().map(|v| v.corners.clone()).collect();
    let (flags, coefficient_count) = match args.model {
        Model::PlumbBob => (0, 5),
        Model::RationalPolynomial => (calib3d::CALIB_RATIONAL_MODEL, 8),
    };
    let mut camera_matrix = Mat::eye(3, 3, opencv::core::CV_64F)?.to_mat()?;
    let mut dist_coeffs = Mat::zeros(1, coefficient_count, opencv::core::CV_64F)?.to_mat()?;
    let mut rvecs = Vector::<Mat>::new();
    let mut tvecs = Vector::<Mat>::new();
    let criteria = TermCriteria::new(
        TermCriteria_Type::COUNT as i32 | TermCriteria_Type::EPS as i32,
        CALIBRATE_MAX_ITERATIONS,
        f64::EPSILON,
    )?;
    let solving = crate::progress::spinner("calibrateCamera");
    let rms = calib3d::calibrate_camera(
        &object_points,
        &image_points,
        size,
        &mut camera_matrix,
        &mut dist_coeffs,
        &mut rvecs,
        &mut tvecs,
        flags,
        criteria,
    )
    .context("calibrateCamera failed")?;
    solving.finish_and_clear();

    let k = |r: i32, c: i32| -> Result<f64> { Ok(*camera_matrix.at_2d::<f64>(r, c)?) };
    let mut d = [0.0; 8];
    for (i, slot) in d.iter_mut().enumerate().take(coefficient_count as usize) {
        *slot = *dist_coeffs.at::<f64>(i as i32)?;
    }
    let distortion = match args.model {
        Model::PlumbBob => Distortion::PlumbBob([d[0], d[1], d[2], d[3], d[4]]),
        Model::RationalPolynomial => Distortion::RationalPolynomial(d),
    };
    let mut lens = LensModel::new(k(0, 0)?, k(1, 1)?, k(0, 2)?, k(1, 2)?, distortion)
        .context("calibrateCamera returned an unusable camera")?;
    lens.skew = k(0, 1)?;
    let info = CameraInfo {
        image_width: u32::try_from(size.width)?,
        image_height: u32::try_from(size.height)?,
        camera_name: Some(args.camera_name.clone()),
        lens,
    };

    outln!(
        "calibrate: {} board ({} mm squares) found in {} of {} images ({}x{} px)",
        args.board,
        args.square_mm,
        views.len(),
        images.len(),
        size.width,
        size.height
    );
    for (i, view) in views.iter().enumerate() {
        let error = view_rms(
            &object,
            &view.corners,
            &rvecs.get(i)?,
            &tvecs.get(i)?,
            &camera_matrix,
            &dist_coeffs,
        )?;
        outln!("  {:<32} {error:.4} px", view.name);
    }
    for name in &no_board {
        outln!("  {name:<32} no board");
    }
    outln!(
        "RMS reprojection error: {rms:.4} px over {} views",
        views.len()
    );
    outln!(
        "fx {:.3}  fy {:.3}  cx {:.3}  cy {:.3}  {} {:?}",
        lens.fx,
        lens.fy,
        lens.cx,
        lens.cy,
        distortion.model_name(),
        distortion.ros_coefficients()
    );
    std::fs::write(&args.out, info.to_yaml())
        .with_context(|| format!("--out {}: cannot write", args.out.display()))?;
    outln!("wrote {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_board_sizes() {
        assert_eq!(
            "9x6".parse::<BoardSize>(),
            Ok(BoardSize { cols: 9, rows: 6 })
        );
        assert_eq!(
            "7X5".parse::<BoardSize>(),
            Ok(BoardSize { cols: 7, rows: 5 })
        );
        for bad in ["9", "9x", "x6", "2x6", "9x6x3", "-1x6", "a x b"] {
            assert!(bad.parse::<BoardSize>().is_err(), "{bad}");
        }
    }

    #[test]
    fn object_points_are_row_major() {
        let board = BoardSize { cols: 3, rows: 2 };
        let points = board.object_points(10.0);
        assert_eq!(points.len(), 6);
        let p = points.get(4).unwrap();
        assert_eq!((p.x, p.y, p.z), (10.0, 10.0, 0.0));
    }
}
