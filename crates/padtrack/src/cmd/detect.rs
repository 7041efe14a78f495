//! `padtrack detect [--calibration FILE] [--camera-info FILE] [--colours FILE]
//! [--sequence] IMAGE...`: robots in images, one JSON line per image in
//! argument order:
//!
//! ```text
//! {"image": "<path as given>", "robots": [{"x_mm", "y_mm", "theta_rad", "u_px", "v_px", …}, …]}
//! ```
//!
//! With `--sequence` the images are one video in order and each robot also
//! has its tracker `"id"` (and `"name"` when the calibration names it). An
//! image that cannot be read, decoded or has the wrong size prints
//! `{"image": …, "error": "…"}`; the run goes on and exits non-zero at the end.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Result, bail};
use opencv::core::{Mat, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;
use padtrack_server::tracking::{Tracking, TrackingSettings};
use padtrack_types::{ImageBgr8, Nanos, seconds_to_ns};
use padtrack_vision::ColourModel;
use padtrack_vision::EdgeMode;
use padtrack_vision::output::{DetectLine, DetectionJson};

use super::common::{CalibrationArgs, MAX_IMAGE_FILE_BYTES, check_flag};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Images to analyse (PNG, JPEG, BMP, … anything OpenCV decodes).
    #[arg(value_name = "IMAGE", required = true)]
    images: Vec<PathBuf>,
    #[command(flatten)]
    calibration: CalibrationArgs,
    #[command(flatten)]
    colours: ColoursArg,
    /// Treat the images as one video in order: track identities.
    #[arg(long)]
    sequence: bool,
    /// Time between consecutive images of a sequence, ms.
    #[arg(long, value_name = "MS", default_value_t = 20.0)]
    frame_interval_ms: f64,
    /// How long a lost robot keeps its id, s.
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    keep_lost_s: f64,
    /// Search the whole frame at least every N frames (else only near the
    /// predictions while every robot is tracked).
    #[arg(long, value_name = "N", default_value_t = padtrack_vision::tracker::DEFAULT_FULL_FRAME_EVERY)]
    full_frame_every: u32,
    /// The channel circles are measured in: `auto` (from each image's
    /// chroma: luma for JPEG and video frames), `colour` or `luma`.
    #[arg(long, value_name = "MODE", default_value_t = EdgeMode::Auto)]
    edges: EdgeMode,
}

/// Nanoseconds per millisecond.
const NS_PER_MS: f64 = 1e6;
/// Longest `--frame-interval-ms`, ms (an hour between images).
const MAX_FRAME_INTERVAL_MS: f64 = 3_600_000.0;

/// `--colours FILE`, shared with other vision subcommands.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ColoursArg {
    /// Colours file (TOML, see calibration/colours.toml); default: built in.
    #[arg(long, value_name = "FILE")]
    pub colours: Option<PathBuf>,
}

impl ColoursArg {
    pub fn load(&self) -> Result<ColourModel> {
        match &self.colours {
            None => Ok(ColourModel::default()),
            Some(path) => {
                let text = super::common::read_config(path)?;
                Ok(ColourModel::from_toml(&text, &path.display().to_string())?)
            }
        }
    }
}

/// Reads (a regular file of at most [`MAX_IMAGE_FILE_BYTES`]) and decodes
/// an image file into a packed BGR8 buffer; the error says what is wrong
/// (the caller names the file).
pub fn load_image(path: &Path) -> Result<ImageBgr8, String> {
    let bytes = padtrack_files::read_bytes(path, MAX_IMAGE_FILE_BYTES)
        .map_err(|e| format!("cannot read the file: {}", e.problem))?;
    if let Some(format) = padtrack_mcap::codec::sniff_format(&bytes) {
        padtrack_mcap::codec::check_declared_size(format, &bytes).map_err(|e| e.to_string())?;
    }
    let buffer = Vector::<u8>::from_iter(bytes);
    let mat = imgcodecs::imdecode(&buffer, imgcodecs::IMREAD_COLOR)
        .map_err(|e| format!("cannot decode: {e}"))?;
    if mat.empty() {
        return Err("not an image OpenCV can decode (PNG, JPEG, BMP, TIFF, …)".into());
    }
    mat_to_image(&mat)
}

fn mat_to_image(mat: &Mat) -> Result<ImageBgr8, String> {
    let mut image = ImageBgr8::default();
    padtrack_mcap::codec::bgr_mat_into(mat, &mut image).map_err(|e| e.to_string())?;
    Ok(image)
}

pub fn run(args: Args) -> Result<ExitCode> {
    let (calibration, camera) = args.calibration.load()?;
    let colours = args.colours.load()?;
    if !(args.frame_interval_ms.is_finite() && args.frame_interval_ms > 0.0) {
        bail!("--frame-interval-ms must be a positive number of milliseconds");
    }
    check_flag(
        "--frame-interval-ms",
        args.frame_interval_ms,
        0.0,
        MAX_FRAME_INTERVAL_MS,
        "ms",
    )?;
    if !(args.keep_lost_s.is_finite() && args.keep_lost_s >= 0.0) {
        bail!("--keep-lost-s must be a non-negative number of seconds");
    }
    check_flag(
        "--keep-lost-s",
        args.keep_lost_s,
        0.0,
        padtrack_server::config::MAX_KEEP_LOST_S,
        "s",
    )?;
    if args.full_frame_every == 0 {
        bail!("--full-frame-every 0: expected at least 1 frame");
    }
    let tracking = TrackingSettings {
        colours,
        keep_lost_ns: seconds_to_ns(args.keep_lost_s),
        full_frame_every: args.full_frame_every,
        edges: args.edges,
        ..TrackingSettings::default()
    };
    let mut tracking = Tracking::new(&calibration, camera, &tracking)?;
    let frame_ns = (args.frame_interval_ms * NS_PER_MS).round() as Nanos;
    let mut failures = 0usize;
    let mut frame_index = 0u64;
    for path in &args.images {
        let result = load_image(path).and_then(|image| {
            // Each image may come from another camera or file format:
            // its own chroma evidence picks the edge channel.
            tracking.choose_edges(&image).map_err(|e| e.to_string())?;
            if args.sequence {
                let capture_ns = frame_index.saturating_mul(frame_ns);
                let step = tracking
                    .tracker
                    .process(&tracking.detector, &image, capture_ns)
                    .map_err(|e| e.to_string())?;
                frame_index += 1;
                Ok(step.robots.iter().map(DetectionJson::from).collect())
            } else {
                let found = tracking
                    .detector
                    .detect(&image)
                    .map_err(|e| e.to_string())?;
                Ok(found.robots.iter().map(DetectionJson::from).collect())
            }
        });
        if result.is_err() {
            failures += 1;
            // A sequence goes on: the missing frame still takes its time.
            if args.sequence {
                frame_index += 1;
            }
        }
        let line = DetectLine::new(path.display().to_string(), result);
        outln!("{}", serde_json::to_string(&line)?);
    }
    if failures > 0 {
        eprintln!(
            "padtrack: {failures} of {} images failed",
            args.images.len()
        );
        Ok(ExitCode::FAILURE)
    } else {
        Ok(ExitCode::SUCCESS)
    }
}
