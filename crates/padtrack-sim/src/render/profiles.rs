//! Named sets of camera effects ([`Profile`]) and their lenses.

use std::str::FromStr;

use padtrack_geometry::{Camera, Distortion, LensModel, PadGeometry};

use super::config::{Palette, RenderConfig};
use super::floor::FloorStyle;
use super::room::RoomConditions;
use crate::error::{Error, Result};
use crate::world::DEFAULT_BODY_DIAMETER_MM;
use serde::{Deserialize, Serialize};

/// Default spacing of motion-blur poses: the largest displacement of any
/// body point between two samples, px.
pub const DEFAULT_MOTION_SAMPLE_SPACING_PX: f64 = 0.25;
/// Flicker of fluorescent light on 50 Hz mains, Hz (twice the mains).
pub const MAINS_FLICKER_HZ: f64 = 100.0;

/// Named sets of camera effects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// No noise, no distortion, no vignetting, no blur, no motion blur: the
    /// geometry alone (edges still anti-aliased over the pixel area).
    Ideal,
    /// The default: σ = 3 grey levels, 30 % vignetting at the corners,
    /// blur σ 0.8 px, 4 ms exposure, mild barrel distortion.
    Realistic,
    /// The paper's CCD camera and frame grabber: heavier sensor noise, line
    /// and interlace field jitter, per-circle jitter, 100 Hz flicker and a
    /// wide-angle lens, tuned so that a static robot at 500 fps gives the
    /// paper's measured pose noise (see docs/sim.md, docs/noise.md).
    Paper,
}

impl Profile {
    /// Every profile.
    pub const ALL: [Profile; 3] = [Profile::Ideal, Profile::Realistic, Profile::Paper];

    /// The profile's name (lower case, as parsed by `FromStr`).
    pub fn name(self) -> &'static str {
        match self {
            Profile::Ideal => "ideal",
            Profile::Realistic => "realistic",
            Profile::Paper => "paper",
        }
    }
}

impl std::fmt::Display for Profile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Profile {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Profile::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| Error::UnknownProfile(s.to_owned()))
    }
}

/// Principal point of the profiles' lenses: the image centre, px.
const IMAGE_CENTRE_U_PX: f64 = 383.5;
const IMAGE_CENTRE_V_PX: f64 = 287.5;

/// The realistic profile's lens: mild barrel distortion (the corners move
/// about 11 px inward).
pub fn realistic_lens() -> LensModel {
    LensModel {
        fx: 760.0,
        fy: 760.0,
        cx: IMAGE_CENTRE_U_PX,
        cy: IMAGE_CENTRE_V_PX,
        skew: 0.0,
        distortion: Distortion::PlumbBob([-0.06, 0.008, 0.0, 0.0, 0.0]),
    }
}

/// The paper profile's wide-angle lens: stronger barrel distortion (about
/// 30 px at the corners) with a slight decentring.
pub fn paper_lens() -> LensModel {
    LensModel {
        fx: 700.0,
        fy: 700.0,
        cx: IMAGE_CENTRE_U_PX,
        cy: IMAGE_CENTRE_V_PX,
        skew: 0.0,
        distortion: Distortion::PlumbBob([-0.16, 0.03, 0.0004, -0.0003, 0.0]),
    }
}

impl RenderConfig {
    /// The parameters of a named profile.
    pub fn profile(profile: Profile) -> Self {
        let ideal = Self {
            camera: Camera::default(),
            noise_sigma: 0.0,
            vignetting: 0.0,
            brightness: 1.0,
            white_balance_bgr: [1.0; 3],
            blur_sigma_px: 0.0,
            exposure_ns: 0,
            frame_jitter_sigma_px: [0.0; 2],
            circle_jitter_sigma_px: [0.0; 2],
            line_jitter_sigma_px: 0.0,
            field_jitter_sigma_px: 0.0,
            flicker_depth: 0.0,
            flicker_hz: MAINS_FLICKER_HZ,
            pad: PadGeometry::default(),
            body_diameter_mm: DEFAULT_BODY_DIAMETER_MM,
            palette: Palette::default(),
            floor: FloorStyle::default(),
            motion_sample_spacing_px: DEFAULT_MOTION_SAMPLE_SPACING_PX,
            room: RoomConditions::default(),
        };
        match profile {
            Profile::Ideal => ideal,
            Profile::Realistic => Self {
                camera: Camera {
                    lens: Some(realistic_lens()),
                    ..Camera::default()
                },
                noise_sigma: 3.0,
                vignetting: 0.3,
                blur_sigma_px: 0.8,
                exposure_ns: 4_000_000,
                ..ideal
            },
            // A 1990s PAL CCD and analogue frame grabber under fluorescent
            // light, tuned against the paper's measured noise (σ_x = 0.142
            // px, σ_y = 0.154 px, σ_θ = 0.0122 rad, section 7) with the
            // budget of docs/sim.md: per circle an independent 0.19 px
            // (σ_θ ≈ √2·σ_c/ρ, ρ ≈ 23 px), on the midpoint σ_c/√2 ≈ 0.134 px
            // plus the grabber's line jitter (along u) and the interlace
            // field jitter (along v: half of it moves the whole pad), which
            // is what makes σ_y larger than σ_x.
            Profile::Paper => Self {
                camera: Camera {
                    lens: Some(paper_lens()),
                    ..Camera::default()
                },
                noise_sigma: 6.0,
                vignetting: 0.35,
                brightness: 0.92,
                white_balance_bgr: [0.94, 1.0, 1.05],
                blur_sigma_px: 1.0,
                exposure_ns: 20_000_000,
                frame_jitter_sigma_px: [0.0; 2],
                circle_jitter_sigma_px: [0.19, 0.19],
                line_jitter_sigma_px: 0.28,
                field_jitter_sigma_px: 0.17,
                flicker_depth: 0.08,
                flicker_hz: MAINS_FLICKER_HZ,
                ..ideal
            },
        }
    }
}
