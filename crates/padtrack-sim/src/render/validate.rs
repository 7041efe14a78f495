//! The accepted range of every [`RenderConfig`] parameter.

use padtrack_types::Nanos;

use super::config::RenderConfig;
use crate::error::{Error, Result, check_range};

/// Largest Gaussian noise σ accepted, grey levels.
pub const MAX_NOISE_SIGMA: f64 = 30.0;
/// Longest exposure accepted, ns (1 s).
pub const MAX_EXPOSURE_NS: Nanos = 1_000_000_000;
/// Largest jitter σ accepted, px.
pub const MAX_JITTER_SIGMA_PX: f64 = 5.0;
/// Largest flicker depth accepted (fraction of the mean light).
pub const MAX_FLICKER_DEPTH: f64 = 0.5;
/// Highest flicker frequency accepted, Hz.
pub const MAX_FLICKER_HZ: f64 = 10_000.0;

impl RenderConfig {
    /// Checks every parameter, naming the first one out of range.
    pub fn validate(&self) -> Result<()> {
        if self.camera.width == 0 || self.camera.height == 0 {
            return Err(Error::Parameter {
                name: "camera",
                problem: "image size must be positive".into(),
            });
        }
        check_range("noise_sigma", self.noise_sigma, 0.0, MAX_NOISE_SIGMA)?;
        check_range("vignetting", self.vignetting, 0.0, 0.95)?;
        check_range("brightness", self.brightness, 0.0, 10.0)?;
        for gain in self.white_balance_bgr {
            check_range("white_balance_bgr", gain, 0.0, 10.0)?;
        }
        check_range("blur_sigma_px", self.blur_sigma_px, 0.0, 10.0)?;
        if self.exposure_ns > MAX_EXPOSURE_NS {
            return Err(Error::Parameter {
                name: "exposure_ns",
                problem: format!("{} is above {MAX_EXPOSURE_NS} ns", self.exposure_ns),
            });
        }
        for s in self.frame_jitter_sigma_px {
            check_range("frame_jitter_sigma_px", s, 0.0, MAX_JITTER_SIGMA_PX)?;
        }
        for s in self.circle_jitter_sigma_px {
            check_range("circle_jitter_sigma_px", s, 0.0, MAX_JITTER_SIGMA_PX)?;
        }
        check_range(
            "line_jitter_sigma_px",
            self.line_jitter_sigma_px,
            0.0,
            MAX_JITTER_SIGMA_PX,
        )?;
        check_range(
            "field_jitter_sigma_px",
            self.field_jitter_sigma_px,
            0.0,
            MAX_JITTER_SIGMA_PX,
        )?;
        check_range("flicker_depth", self.flicker_depth, 0.0, MAX_FLICKER_DEPTH)?;
        check_range("flicker_hz", self.flicker_hz, 0.0, MAX_FLICKER_HZ)?;
        check_range(
            "pad.circle_diameter_mm",
            self.pad.circle_diameter_mm,
            1.0,
            1e3,
        )?;
        check_range(
            "pad.centre_distance_mm",
            self.pad.centre_distance_mm,
            0.0,
            1e3,
        )?;
        check_range("body_diameter_mm", self.body_diameter_mm, 1.0, 1e3)?;
        if self.pad.centre_distance_mm + self.pad.circle_diameter_mm > self.body_diameter_mm {
            return Err(Error::Parameter {
                name: "pad",
                problem: "the pad does not fit on the robot body".into(),
            });
        }
        check_range(
            "motion_sample_spacing_px",
            self.motion_sample_spacing_px,
            0.01,
            100.0,
        )?;
        check_range("floor.contrast", self.floor.contrast, 0.0, 1.0)?;
        for colour in [
            self.palette.yellow_bgr,
            self.palette.blue_bgr,
            self.palette.body_bgr,
            self.floor.light_bgr,
            self.floor.dark_bgr,
        ] {
            for c in colour {
                check_range("colour", c, 0.0, 255.0)?;
            }
        }
        self.room.validate()
    }
}
