//! `padtrack pose --yellow U,V --blue U,V`: the pose of one pad, so the
//! conventions of docs/frames.md can be checked by hand.

use std::process::ExitCode;

use anyhow::{Context, Result};
use padtrack_geometry::limits::MAX_ABS_PIXEL_COORDINATE_PX;
use padtrack_types::PixelPoint;
use padtrack_types::output::PixelPoseJson;

use super::common::CalibrationArgs;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Yellow circle centre in raw pixels, `U,V`.
    #[arg(long, value_name = "U,V", value_parser = parse_pixel, allow_hyphen_values = true)]
    yellow: PixelPoint,
    /// Blue circle centre in raw pixels, `U,V`.
    #[arg(long, value_name = "U,V", value_parser = parse_pixel, allow_hyphen_values = true)]
    blue: PixelPoint,
    #[command(flatten)]
    calibration: CalibrationArgs,
}

/// Parses `U,V` into a pixel point, each coordinate finite and within
/// ±[`MAX_ABS_PIXEL_COORDINATE_PX`] (far outside any image).
pub fn parse_pixel(text: &str) -> Result<PixelPoint, String> {
    let (u, v) = text
        .split_once(',')
        .ok_or_else(|| format!("`{text}`: expected U,V (two numbers separated by a comma)"))?;
    let parse = |s: &str, axis: &str| -> Result<f64, String> {
        let x: f64 = s
            .trim()
            .parse()
            .map_err(|_| format!("`{text}`: {axis} `{s}` is not a number"))?;
        if !x.is_finite() {
            Err(format!("`{text}`: {axis} is not finite"))
        } else if x.abs() > MAX_ABS_PIXEL_COORDINATE_PX {
            Err(format!(
                "`{text}`: {axis} is outside ±{MAX_ABS_PIXEL_COORDINATE_PX} px"
            ))
        } else {
            Ok(x)
        }
    };
    Ok(PixelPoint::new(parse(u, "U")?, parse(v, "V")?))
}

pub fn run(args: Args) -> Result<ExitCode> {
    let (_, camera) = args.calibration.load()?;
    let pose = camera
        .pose_from_raw_centres(args.yellow, args.blue)
        .context("cannot compute the pose")?;
    let midpoint = args.yellow.midpoint(&args.blue);
    let out = PixelPoseJson::new(pose, midpoint);
    outln!("{}", serde_json::to_string(&out)?);
    Ok(ExitCode::SUCCESS)
}
