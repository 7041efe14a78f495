//! Flag groups and helpers shared by subcommands.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use padtrack_geometry::{Calibration, Camera, resolve_camera};
use padtrack_server::key::LinkKey;
use padtrack_server::link::LinkSecurity;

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

/// Reads the key file given to `flag` (the error names both).
pub fn load_key(path: &Path, flag: &str) -> Result<LinkKey> {
    LinkKey::load(path).with_context(|| flag.to_owned())
}

/// The robot link's security from `--link-key FILE` and `--insecure-link`
/// (named by `key_flag` and `insecure_flag` in errors): authenticated with
/// a key, unauthenticated only when asked, and locked with neither.
pub fn link_security(
    key: Option<&Path>,
    insecure: bool,
    key_flag: &str,
    insecure_flag: &str,
) -> Result<LinkSecurity> {
    match (key, insecure) {
        (Some(_), true) => bail!("{key_flag} and {insecure_flag} contradict each other: give one"),
        (Some(path), false) => Ok(LinkSecurity::Authenticated(load_key(path, key_flag)?)),
        (None, true) => Ok(LinkSecurity::Insecure),
        (None, false) => Ok(LinkSecurity::Locked),
    }
}
