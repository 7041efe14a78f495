//! Flag groups and helpers shared by subcommands: the calibration flags,
//! bounded reading of config-like files (through `padtrack-files`), and the
//! range checks of numeric flags.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use padtrack_geometry::{Calibration, Camera, resolve_camera};
use padtrack_protocol::key::LinkKey;
use padtrack_protocol::link::LinkSecurity;

/// Longest `--duration` of a recording or a daemon run, s (a year).
pub const MAX_RUN_DURATION_S: f64 = 31_536_000.0;
/// Largest image file `detect` and `calibrate-colours` read, bytes.
pub use padtrack_files::MAX_IMAGE_FILE_BYTES;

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
        load_camera(self.calibration.as_deref(), self.camera_info.as_deref())
    }
}

/// The calibration and camera from a calibration file and a camera_info
/// file, both read with [`read_config`]'s bounds.
pub fn load_camera(
    calibration: Option<&Path>,
    camera_info: Option<&Path>,
) -> Result<(Calibration, Camera)> {
    // The geometry names the file itself: hand it only what is wrong.
    Ok(resolve_camera(calibration, camera_info, |p| {
        padtrack_files::read_config(p).map_err(|e| e.problem)
    })?)
}

/// Reads a config-like file (colours, daemon config, camera_info): a
/// regular file of at most `padtrack_files::MAX_CONFIG_FILE_BYTES`, as
/// UTF-8 text; the error names the file.
pub fn read_config(path: &Path) -> Result<String> {
    Ok(padtrack_files::read_config(path)?)
}

/// A numeric flag within `[min, max]` (`unit` for the message).
pub fn check_flag(flag: &str, value: f64, min: f64, max: f64, unit: &str) -> Result<f64> {
    if value.is_finite() && (min..=max).contains(&value) {
        Ok(value)
    } else {
        bail!("{flag} {value}: expected {min} to {max} {unit}")
    }
}

/// A count flag within `[min, max]`.
pub fn check_count(flag: &str, value: usize, min: usize, max: usize) -> Result<usize> {
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        bail!("{flag} {value}: expected {min} to {max}")
    }
}

/// Reads the key file given to `flag` (the error names both).
pub fn load_key(path: &Path, flag: &str) -> Result<LinkKey> {
    LinkKey::load(path).with_context(|| flag.to_owned())
}

/// The robot link's security from `--link-key FILE` and `--insecure-link`
/// (named by `key_flag` and `insecure_flag` in errors):
/// [`padtrack_server::config::link_security`].
pub fn link_security(
    key: Option<&Path>,
    insecure: bool,
    key_flag: &str,
    insecure_flag: &str,
) -> Result<LinkSecurity> {
    Ok(padtrack_server::config::link_security(
        key,
        insecure,
        key_flag,
        insecure_flag,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flag_checks_name_the_flag_and_the_range() {
        assert_eq!(check_flag("--fps", 25.0, 0.01, 1000.0, "Hz").unwrap(), 25.0);
        for bad in [0.0, 1e308, f64::NAN, f64::INFINITY, -1.0] {
            let msg = check_flag("--fps", bad, 0.01, 1000.0, "Hz")
                .unwrap_err()
                .to_string();
            assert!(
                msg.starts_with("--fps ") && msg.contains("0.01 to 1000 Hz"),
                "{msg}"
            );
        }
        assert!(check_count("--robots", 65, 0, 64).is_err());
        assert_eq!(check_count("--robots", 64, 0, 64).unwrap(), 64);
    }
}
