//! Flag groups and helpers shared by subcommands.

use std::path::PathBuf;

use anyhow::Result;
use padtrack_geometry::{Calibration, Camera, resolve_camera};

/// `--calibration FILE` and `--camera-info FILE`, accepted by every
/// subcommand that maps pixels to the bed.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct CalibrationArgs {
    /// padtrack calibration file (TOML); default: the paper's bed, ideal lens.
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// ROS camera_info YAML; overrides any camera_info the calibration names.
    #[arg(long = "camera-info", value_name = "FILE")]
    pub camera_info: Option<PathBuf>,
}

impl CalibrationArgs {
    /// Reads and checks both files.
    pub fn load(&self) -> Result<(Calibration, Camera)> {
        Ok(resolve_camera(
            self.calibration.as_deref(),
            self.camera_info.as_deref(),
            |p| std::fs::read_to_string(p),
        )?)
    }
}
