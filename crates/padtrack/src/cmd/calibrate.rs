//! `padtrack calibrate --images DIR --board COLSxROWS --square-mm S --out FILE.yaml`:
//! camera intrinsics and lens distortion from chessboard views
//! (padtrack-calibrate's [`LensCalibration`]), written as a ROS camera_info
//! YAML that `--camera-info` reads back.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use padtrack_calibrate::{
    BoardSize, DistortionModel, ImageOutcome, LensCalibration, MAX_SQUARE_MM,
};

/// File name endings read as images (lower case).
const IMAGE_EXTENSIONS: [&str; 9] = [
    "png", "jpg", "jpeg", "bmp", "tif", "tiff", "pgm", "ppm", "pnm",
];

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

impl From<Model> for DistortionModel {
    fn from(model: Model) -> Self {
        match model {
            Model::PlumbBob => DistortionModel::PlumbBob,
            Model::RationalPolynomial => DistortionModel::RationalPolynomial,
        }
    }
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

pub fn run(args: Args) -> Result<ExitCode> {
    let images = list_images(&args.images)?;
    if images.is_empty() {
        bail!(
            "--images {}: no image files ({}) in the folder",
            args.images.display(),
            IMAGE_EXTENSIONS.join(", ")
        );
    }
    let mut calibration = LensCalibration::new(args.board, args.square_mm)?;
    let progress = crate::progress::bar(Some(images.len() as u64), "images");
    for path in &images {
        let outcome = calibration
            .add_image_file(path)
            .with_context(|| format!("--images {}", args.images.display()))?;
        if let ImageOutcome::Unreadable { reason } = outcome {
            let name = path
                .file_name()
                .unwrap_or(path.as_os_str())
                .to_string_lossy();
            progress.suspend(|| eprintln!("calibrate: skipping {name}: {reason}"));
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    let solving = crate::progress::spinner("calibrateCamera");
    let solution = calibration
        .solve(args.model.into(), Some(args.camera_name.clone()))
        .with_context(|| format!("--images {}", args.images.display()));
    solving.finish_and_clear();
    let solution = solution?;
    let info = &solution.camera_info;
    let lens = info.lens;

    outln!(
        "calibrate: {} board ({} mm squares) found in {} of {} images ({}x{} px)",
        args.board,
        args.square_mm,
        solution.views.len(),
        images.len(),
        info.image_width,
        info.image_height
    );
    for view in &solution.views {
        outln!("  {:<32} {:.4} px", view.name, view.rms_px);
    }
    for name in calibration.images_without_board() {
        outln!("  {name:<32} no board");
    }
    outln!(
        "RMS reprojection error: {:.4} px over {} views",
        solution.rms_px,
        solution.views.len()
    );
    outln!(
        "fx {:.3}  fy {:.3}  cx {:.3}  cy {:.3}  {} {:?}",
        lens.fx,
        lens.fy,
        lens.cx,
        lens.cy,
        lens.distortion.model_name(),
        lens.distortion.ros_coefficients()
    );
    std::fs::write(&args.out, info.to_yaml())
        .with_context(|| format!("--out {}: cannot write", args.out.display()))?;
    outln!("wrote {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}
