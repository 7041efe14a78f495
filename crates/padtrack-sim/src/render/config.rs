//! Every parameter of the synthetic camera, and the robots' colours.

use padtrack_geometry::{Camera, CameraInfo, PadGeometry};
use padtrack_types::{Nanos, PadColour};
use serde::{Deserialize, Serialize};

use super::floor::FloorStyle;
use super::profiles::Profile;
use super::room::RoomConditions;

/// Pad yellow as the camera sees it at full light, BGR.
pub const PAD_YELLOW_BGR: [f64; 3] = [40.0, 200.0, 230.0];
/// Pad blue as the camera sees it at full light, BGR.
pub const PAD_BLUE_BGR: [f64; 3] = [200.0, 90.0, 30.0];
/// The robots' dark body, BGR.
pub const BODY_BGR: [f64; 3] = [38.0, 36.0, 40.0];

/// Colours of the robots, BGR grey levels at full light.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Palette {
    /// The pad's yellow circle.
    pub yellow_bgr: [f64; 3],
    /// The pad's blue circle.
    pub blue_bgr: [f64; 3],
    /// The robot's body around the pad.
    pub body_bgr: [f64; 3],
}

impl Palette {
    /// The BGR of one pad colour: the one place that maps a [`PadColour`]
    /// to its field.
    pub fn pad_bgr(&self, colour: PadColour) -> [f64; 3] {
        match colour {
            PadColour::Yellow => self.yellow_bgr,
            PadColour::Blue => self.blue_bgr,
        }
    }
}

impl Default for Palette {
    fn default() -> Self {
        Self {
            yellow_bgr: PAD_YELLOW_BGR,
            blue_bgr: PAD_BLUE_BGR,
            body_bgr: BODY_BGR,
        }
    }
}

/// Every parameter of the synthetic camera.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderConfig {
    /// Image size, lens (distortion applied forward) and floor mapping.
    pub camera: Camera,
    /// Gaussian pixel noise per channel, grey levels (σ).
    pub noise_sigma: f64,
    /// Vignetting: fractional light loss at the image corners (0.3 = 30 %).
    pub vignetting: f64,
    /// Global brightness gain.
    pub brightness: f64,
    /// White balance gains, B, G, R.
    pub white_balance_bgr: [f64; 3],
    /// Gaussian lens blur σ, px (combined analytically with the pixel area).
    pub blur_sigma_px: f64,
    /// Exposure time, ns (motion blur; 0 = instantaneous).
    pub exposure_ns: Nanos,
    /// Sub-pixel jitter of the whole frame, σ along u and v, px.
    pub frame_jitter_sigma_px: [f64; 2],
    /// Independent jitter of each pad circle, σ along u and v, px.
    pub circle_jitter_sigma_px: [f64; 2],
    /// Frame grabber line jitter: every scan line is shifted along u by its
    /// own N(0, σ) px per frame (the grabber's line-sync PLL locking onto
    /// analogue video; about 15–40 ns of timing jitter at a 14.75 MHz
    /// pixel clock is 0.2–0.6 px). Moves each circle's centre along u on
    /// its own unless both share scan lines. Robots only: the floor carries
    /// no pose information and is not re-sampled per line.
    pub line_jitter_sigma_px: f64,
    /// Interlace field registration: the odd field (odd v) is shifted along
    /// v against the even field by N(0, σ) px per frame (vertical sync
    /// jitter between the two fields). Moves every circle by about half
    /// of it, the same for all: vertical noise common to both circles.
    /// Robots only, as the line jitter.
    pub field_jitter_sigma_px: f64,
    /// Lighting flicker depth d: the light is 1 + d·sin(2π f t), averaged
    /// over each exposure (fluorescent tubes on mains flicker at twice the
    /// mains frequency). 0 = steady light.
    pub flicker_depth: f64,
    /// Lighting flicker frequency f, Hz (100 on 50 Hz mains).
    pub flicker_hz: f64,
    /// Pad circles and their spacing.
    pub pad: PadGeometry,
    /// Robot body diameter, mm.
    pub body_diameter_mm: f64,
    /// Colours of the pads and the body.
    pub palette: Palette,
    /// The wooden floor's look.
    pub floor: FloorStyle,
    /// Motion-blur sample spacing, px.
    pub motion_sample_spacing_px: f64,
    /// Conditions of a real room (cast, gradient, glare, occluders); all
    /// off in every profile.
    pub room: RoomConditions,
}

impl Default for RenderConfig {
    /// The realistic profile.
    fn default() -> Self {
        Self::profile(Profile::Realistic)
    }
}

impl RenderConfig {
    /// The camera_info to write beside the frames when the lens distorts.
    pub fn camera_info(&self) -> Option<CameraInfo> {
        let lens = self.camera.lens?;
        (!lens.is_ideal()).then(|| CameraInfo {
            image_width: self.camera.width,
            image_height: self.camera.height,
            camera_name: Some("padtrack-sim".into()),
            lens,
        })
    }
}
