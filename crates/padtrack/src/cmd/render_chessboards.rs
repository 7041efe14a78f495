//! `padtrack render-chessboards` (hidden): synthetic chessboard views seen
//! through a known camera_info (padtrack-sim's chessboard renderer), for
//! `calibrate`'s tests and the bundled samples in calibration/samples/:
//! each view blurred by the optics (OpenCV, Gaussian σ
//! [`BLUR_SIGMA_PX`]) and written as PNG. Nothing is random: the same
//! flags give the same bytes.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use opencv::core::{BORDER_REPLICATE, CV_8UC1, Mat, Scalar, Size, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use padtrack_geometry::CameraInfo;
use padtrack_sim::chessboard::{BLUR_SIGMA_PX, Chessboard, ChessboardRenderer, VIEW_COUNT};

use padtrack_calibrate::BoardSize;

/// PNG compression level of the views (0-9: smallest files).
const PNG_COMPRESSION_LEVEL: i32 = 9;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder to write view_NN.png into (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// camera_info YAML of the camera that "takes" the views.
    #[arg(long = "camera-info", value_name = "FILE")]
    camera_info: PathBuf,
    /// Board size in inner corners, COLSxROWS.
    #[arg(long, value_name = "COLSxROWS", default_value = "9x6")]
    board: BoardSize,
    /// Side of one square, mm.
    #[arg(long = "square-mm", value_name = "S", default_value_t = 25.0)]
    square_mm: f64,
    /// Number of views (the first N of padtrack-sim's built-in poses).
    #[arg(long, default_value_t = 12)]
    views: usize,
    /// Also write the true raw-pixel position of every inner corner, per
    /// view in OpenCV's order, as JSON: {"view_00.png": [[u, v], ...], ...}.
    #[arg(long = "truth-corners", value_name = "FILE.json")]
    truth_corners: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let path = args.camera_info.display().to_string();
    let text = super::common::read_config(&args.camera_info)?;
    let info = CameraInfo::from_yaml(&text, &path)?;
    if args.views == 0 || args.views > VIEW_COUNT {
        bail!("--views {}: choose 1 to {}", args.views, VIEW_COUNT);
    }
    if !(args.square_mm.is_finite() && args.square_mm > 0.0) {
        bail!("--square-mm {}: must be a positive number", args.square_mm);
    }
    super::common::check_flag(
        "--square-mm",
        args.square_mm,
        0.0,
        padtrack_calibrate::MAX_SQUARE_MM,
        "mm",
    )?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("--out {}: cannot create", args.out.display()))?;
    let (width, height) = (info.image_width, info.image_height);
    let renderer = ChessboardRenderer::new(
        info.lens,
        width,
        height,
        Chessboard {
            inner_cols: args.board.cols,
            inner_rows: args.board.rows,
            square_mm: args.square_mm,
        },
    )?;
    let (rows, cols) = (i32::try_from(height)?, i32::try_from(width)?);
    let mut truth = serde_json::Map::new();
    let progress = crate::progress::bar(Some(args.views as u64), "views");
    for index in 0..args.views {
        let view = renderer.render(index)?;
        let sharp = Mat::new_rows_cols_with_data(rows, cols, &view.pixels)?.try_clone()?;
        let mut blurred = Mat::new_rows_cols_with_default(rows, cols, CV_8UC1, Scalar::all(0.0))?;
        imgproc::gaussian_blur(
            &sharp,
            &mut blurred,
            Size::new(0, 0),
            BLUR_SIGMA_PX,
            BLUR_SIGMA_PX,
            BORDER_REPLICATE,
        )?;
        let name = format!("view_{index:02}.png");
        truth.insert(name.clone(), serde_json::json!(view.corners_px));
        let file = args.out.join(&name);
        let file_text = file.to_str().context("output path is not valid UTF-8")?;
        let mut params = Vector::<i32>::new();
        params.push(imgcodecs::IMWRITE_PNG_COMPRESSION);
        params.push(PNG_COMPRESSION_LEVEL);
        if !imgcodecs::imwrite(file_text, &blurred, &params)? {
            bail!("{}: cannot write", file.display());
        }
        progress.suspend(|| -> Result<()> {
            outln!("wrote {}", file.display());
            Ok(())
        })?;
        progress.inc(1);
    }
    progress.finish_and_clear();
    if let Some(path) = &args.truth_corners {
        let json = serde_json::to_string(&truth)?;
        std::fs::write(path, json)
            .with_context(|| format!("--truth-corners {}: cannot write", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
