//! The synthetic ceiling camera: 768×576 BGR8 frames of the bed.
//!
//! Image formation, per raw pixel p (all effects are parameters of
//! [`RenderConfig`]):
//!
//! ```text
//! I_c(p) = round( g_c · V(p) · S_c(bed(p − δ)) + n_c(p) )
//! ```
//!
//! - bed(·): the camera's inverse map (lens distortion from a camera_info,
//!   then the floor mapping), precomputed once per camera ([`PixelMap`]);
//! - S: the scene radiance in bed millimetres: wooden floor with clutter
//!   (baked once), each robot's dark body and its pad (two circles, yellow
//!   ahead of blue along the heading). Edges use analytic coverage from the
//!   signed distance ([`edge`]), including the lens blur σ_b, so positions
//!   are sub-pixel exact. Motion blur averages the coverage over poses
//!   sampled evenly through the exposure (as many as the motion needs,
//!   ≤ [`MAX_MOTION_SAMPLES`]);
//! - V(p) = 1 − a·(r/r_corner)²: vignetting, a the loss at the corners;
//! - g_c = brightness × white balance of channel c;
//! - δ: the frame's sub-pixel jitter, N(0, σ_j) per axis; each pad circle
//!   can also get its own jitter (air turbulence, segmentation residue);
//!   robots' scan lines can be shifted each on its own along u (frame
//!   grabber line jitter) and the odd field along v (interlace field
//!   jitter);
//! - g_c also carries the light's flicker, 1 + d·sin(2π f t) averaged over
//!   the exposure (quantised to 1/256);
//! - n_c(p): Gaussian noise, σ grey levels, from a precomputed table read at
//!   a random offset per frame (see [`NOISE_OFFSET_RANGE`]).
//!
//! The floor (with clutter) is precomputed as 8-bit values; robots are
//! drawn in fixed point Q4 (1/16 grey level) and rounded once, after the
//! noise is added. Every random draw of frame `seq` comes from (seed, seq),
//! so a frame is reproducible bit for bit on its own.
//!
//! Speed: per frame the work is one pass over the image (floor + noise, a
//! byte each: memory bound) plus the robots' bounding boxes.

pub mod clutter;
pub mod edge;
pub mod floor;
pub mod map;

use std::str::FromStr;
use std::sync::Arc;

use padtrack_geometry::{Camera, CameraInfo, Distortion, LensModel, PadGeometry};
use padtrack_types::{BedPoint, BedPose, FrameMeta, Nanos, PixelPoint, RobotId};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};
use serde::{Deserialize, Serialize};

pub use clutter::{ClutterItem, ClutterKind};
pub use edge::EdgeProfile;
pub use floor::FloorStyle;
pub use map::{PixelMap, PixelRect};

use crate::error::{Error, Result, check_range};
use crate::world::{DEFAULT_BODY_DIAMETER_MM, World, mix_seed};
use floor::Floor;

/// Pad yellow as the camera sees it at full light, BGR.
pub const PAD_YELLOW_BGR: [f64; 3] = [40.0, 200.0, 230.0];
/// Pad blue as the camera sees it at full light, BGR.
pub const PAD_BLUE_BGR: [f64; 3] = [200.0, 90.0, 30.0];
/// The robots' dark body, BGR.
pub const BODY_BGR: [f64; 3] = [38.0, 36.0, 40.0];
/// Most poses averaged for motion blur.
pub const MAX_MOTION_SAMPLES: usize = 16;
/// Default spacing of motion-blur poses: the largest displacement of any
/// body point between two samples, px.
pub const DEFAULT_MOTION_SAMPLE_SPACING_PX: f64 = 0.25;
/// Noise table offsets are drawn in `0..NOISE_OFFSET_RANGE` per frame. A
/// pixel's noise across frames is then a sequence of independent draws from
/// the table (2²¹ + frame-size values); two frames share noise values only
/// when their offsets are close, which for any pair is about as likely as
/// (patch size)/2²¹, negligible for the statistics padtrack measures.
pub const NOISE_OFFSET_RANGE: usize = 1 << 21;
/// Fixed-point scale of the internal images: 1/16 grey level.
const Q4: f64 = 16.0;
/// Largest Q4 value written (255 grey levels).
const Q4_MAX: f64 = 255.0 * Q4;
/// Noise table values are clipped to ±this many of their units.
const NOISE_CLIP: f64 = 127.0;
/// The noise table's unit is 2^−shift grey levels, the finest for which
/// ±127 units still span this many σ. Values are odd multiples of the
/// unit (the centres of bins two units wide), so adding one to a whole grey
/// level never ties when rounding: the noise stays exactly zero-mean.
const NOISE_SPAN_SIGMAS: f64 = 5.0;
/// Finest noise unit: 2^−4 grey level (Q4).
const MAX_NOISE_SHIFT: u32 = 4;
/// Largest Gaussian noise σ accepted, grey levels.
pub const MAX_NOISE_SIGMA: f64 = 30.0;
/// Longest exposure accepted, ns (1 s).
pub const MAX_EXPOSURE_NS: Nanos = 1_000_000_000;
/// Largest jitter σ accepted, px.
pub const MAX_JITTER_SIGMA_PX: f64 = 5.0;
/// Flicker of fluorescent light on 50 Hz mains, Hz (twice the mains).
pub const MAINS_FLICKER_HZ: f64 = 100.0;
/// Largest flicker depth accepted (fraction of the mean light).
pub const MAX_FLICKER_DEPTH: f64 = 0.5;
/// Highest flicker frequency accepted, Hz.
pub const MAX_FLICKER_HZ: f64 = 10_000.0;
/// Fixed-point scale of the per-frame flicker gain (1/256).
const FLICKER_Q8: f64 = 256.0;
/// Extra pixels around a robot's box (rounding of the mapped outline).
const BOX_MARGIN_PX: f64 = 1.5;
/// Stream numbers of the seed's independent random streams.
const STREAM_NOISE_TABLE: u64 = 0x0A15E;
const STREAM_FLOOR: u64 = 0xF100;
const STREAM_FRAME: u64 = 0xF4A3E << 20;
/// Line and field jitter draw from their own stream, so that switching them
/// on leaves every other draw of a frame as it was.
const STREAM_LINES: u64 = 0x11E5 << 40;

/// Number of bytes of a BGR8 frame of the given size.
pub fn frame_len_bytes(width: u32, height: u32) -> usize {
    width as usize * height as usize * 3
}

/// Colours of the robots, BGR grey levels at full light.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Palette {
    pub yellow_bgr: [f64; 3],
    pub blue_bgr: [f64; 3],
    pub body_bgr: [f64; 3],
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
    pub const ALL: [Profile; 3] = [Profile::Ideal, Profile::Realistic, Profile::Paper];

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
    pub palette: Palette,
    pub floor: FloorStyle,
    /// Motion-blur sample spacing, px.
    pub motion_sample_spacing_px: f64,
}

impl Default for RenderConfig {
    /// The realistic profile.
    fn default() -> Self {
        Self::profile(Profile::Realistic)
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
        Ok(())
    }
}

/// The yellow and blue circle centres of a robot at `pose`: yellow ahead of
/// the reference point by half the spacing along the heading, blue behind.
pub fn pad_centres(pose: BedPose, pad: &PadGeometry) -> (BedPoint, BedPoint) {
    let (s, c) = pose.theta_rad.sin_cos();
    let h = 0.5 * pad.centre_distance_mm;
    (
        BedPoint::new(pose.x_mm + h * c, pose.y_mm + h * s),
        BedPoint::new(pose.x_mm - h * c, pose.y_mm - h * s),
    )
}

/// Ground truth of one robot in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotTruth {
    pub id: RobotId,
    /// True bed pose at the middle of the exposure.
    pub pose: BedPose,
    /// Raw (distorted) pixel of the yellow circle's centre at mid-exposure,
    /// jitter included. A blob's centroid near the margins differs from it
    /// by the lens' centroid bias.
    pub yellow_px: PixelPoint,
    /// Raw pixel of the blue circle's centre, as `yellow_px`.
    pub blue_px: PixelPoint,
    /// Poses averaged for motion blur.
    pub motion_samples: usize,
}

/// What a frame shows, carried with it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// Sequence number and capture time (middle of the exposure), ns.
    pub meta: FrameMeta,
    pub exposure_ns: Nanos,
    /// The frame's jitter (δu, δv), px.
    pub jitter_px: [f64; 2],
    pub robots: Vec<RobotTruth>,
}

/// One sampled pose of a robot's shapes, bed mm.
#[derive(Debug, Clone, Copy, Default)]
struct ShapeSample {
    body: [f64; 2],
    yellow: [f64; 2],
    blue: [f64; 2],
}

/// A robot as drawn in this frame.
#[derive(Debug, Clone)]
struct RobotDraw {
    samples: [ShapeSample; MAX_MOTION_SAMPLES],
    count: usize,
    rect: Option<PixelRect>,
    /// d(bed mm)/d(raw px) at the robot, for the per-line shifts.
    jacobian: [[f64; 2]; 2],
}

/// The camera: precomputed floor, noise table and scratch buffers.
#[derive(Debug)]
pub struct Renderer {
    config: RenderConfig,
    seed: u64,
    map: Arc<PixelMap>,
    edge: EdgeProfile,
    width: usize,
    height: usize,
    /// Vignetting gain V(p) per pixel.
    vignette: Vec<f32>,
    /// brightness × white balance, per channel.
    channel_gain: [f64; 3],
    /// Floor radiance without clutter, BGR per pixel.
    floor_radiance: Vec<f32>,
    clutter: Vec<ClutterItem>,
    /// Sensor image of the empty floor (with clutter), BGR8.
    base: Vec<u8>,
    /// Jittered copy of `base` (only used when the frame jitters).
    shifted: Vec<u8>,
    /// Scratch: the frame without noise inside the robots' boxes, Q4 BGR.
    clean: Vec<u16>,
    /// Gaussian noise in units of 2^−noise_shift grey levels.
    noise: Vec<i8>,
    noise_shift: u32,
    draws: Vec<RobotDraw>,
    /// Per scan line (u, v) shift of this frame (line and field jitter), px.
    row_shift_px: Vec<[f64; 2]>,
}

impl Renderer {
    /// Builds the camera: maps every pixel, paints the floor, draws the
    /// noise table. Takes some tens of milliseconds (more with a
    /// distorting lens); share the map with [`Self::with_map`].
    pub fn new(config: RenderConfig, seed: u64) -> Result<Self> {
        config.validate()?;
        let map = Arc::new(PixelMap::new(&config.camera));
        Self::with_map(config, map, seed)
    }

    /// As [`Self::new`] with a precomputed map of the same camera.
    pub fn with_map(config: RenderConfig, map: Arc<PixelMap>, seed: u64) -> Result<Self> {
        config.validate()?;
        if *map.camera() != config.camera {
            return Err(Error::Parameter {
                name: "map",
                problem: "the pixel map was computed for another camera".into(),
            });
        }
        let width = map.width();
        let height = map.height();
        let n = width * height;

        let centre = ((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0);
        let corner2 = centre.0 * centre.0 + centre.1 * centre.1;
        let mut vignette = vec![1.0f32; n];
        if config.vignetting > 0.0 {
            for v in 0..height {
                for u in 0..width {
                    let (du, dv) = (u as f64 - centre.0, v as f64 - centre.1);
                    let r2 = (du * du + dv * dv) / corner2.max(1.0);
                    vignette[v * width + u] = (1.0 - config.vignetting * r2) as f32;
                }
            }
        }
        let channel_gain: [f64; 3] =
            std::array::from_fn(|c| config.brightness * config.white_balance_bgr[c]);

        let floor = Floor::new(config.floor, mix_seed(seed, STREAM_FLOOR));
        let mut floor_radiance = vec![0.0f32; 3 * n];
        let (bx, by) = (map.bed_x_mm(), map.bed_y_mm());
        for i in 0..n {
            if bx[i].is_finite() {
                let c = floor.colour(bx[i], by[i]);
                for k in 0..3 {
                    floor_radiance[3 * i + k] = c[k] as f32;
                }
            }
        }

        let noise_shift = if config.noise_sigma > 0.0 {
            let units = NOISE_CLIP / (NOISE_SPAN_SIGMAS * config.noise_sigma);
            ((units.log2().floor() + 1.0).max(0.0) as u32).min(MAX_NOISE_SHIFT)
        } else {
            0
        };
        let noise = if config.noise_sigma > 0.0 {
            let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, STREAM_NOISE_TABLE));
            let scale = f64::from(1u32 << noise_shift);
            let normal =
                Normal::new(0.0, config.noise_sigma * scale).map_err(|e| Error::Parameter {
                    name: "noise_sigma",
                    problem: e.to_string(),
                })?;
            (0..3 * n + NOISE_OFFSET_RANGE)
                .map(|_| {
                    let x: f64 = normal.sample(&mut rng);
                    (2.0 * (0.5 * x).floor() + 1.0).clamp(-NOISE_CLIP, NOISE_CLIP) as i8
                })
                .collect()
        } else {
            Vec::new()
        };

        let mut renderer = Self {
            edge: EdgeProfile::new(config.blur_sigma_px),
            config,
            seed,
            map,
            width,
            height,
            vignette,
            channel_gain,
            floor_radiance,
            clutter: Vec::new(),
            base: vec![0; 3 * n],
            shifted: Vec::new(),
            clean: vec![0; 3 * n],
            noise,
            noise_shift,
            draws: Vec::new(),
            row_shift_px: Vec::new(),
        };
        renderer.bake_base();
        Ok(renderer)
    }

    pub fn config(&self) -> &RenderConfig {
        &self.config
    }

    /// The camera's pixel map (shareable with other renderers).
    pub fn map(&self) -> &Arc<PixelMap> {
        &self.map
    }

    pub fn clutter(&self) -> &[ClutterItem] {
        &self.clutter
    }

    /// Bytes of one frame.
    pub fn frame_len(&self) -> usize {
        3 * self.width * self.height
    }

    /// Replaces the clutter on the floor (re-bakes the floor image).
    pub fn set_clutter(&mut self, items: Vec<ClutterItem>) {
        self.clutter = items;
        self.bake_base();
    }

    /// Paints the floor, then the clutter, into the 8-bit base image.
    fn bake_base(&mut self) {
        let n = self.width * self.height;
        let mut radiance = self.floor_radiance.clone();
        let (bx, by, ppm) = (
            self.map.bed_x_mm(),
            self.map.bed_y_mm(),
            self.map.px_per_mm(),
        );
        for item in &self.clutter {
            let (lo, hi) = item.bounds_mm();
            let margin = self.edge.extent_px() + BOX_MARGIN_PX;
            let Some(rect) = self.map.raw_rect_of_bed_rect(lo, hi, margin) else {
                continue;
            };
            for v in rect.v0..rect.v1 {
                for u in rect.u0..rect.u1 {
                    let i = v * self.width + u;
                    let s = f64::from(ppm[i]);
                    if s == 0.0 {
                        continue;
                    }
                    let cov = self
                        .edge
                        .coverage(item.signed_distance_mm(bx[i], by[i]) * s);
                    if cov > 0.0 {
                        for c in 0..3 {
                            let under = f64::from(radiance[3 * i + c]);
                            radiance[3 * i + c] =
                                (under + cov * (item.colour_bgr[c] - under)) as f32;
                        }
                    }
                }
            }
        }
        for i in 0..n {
            let vig = f64::from(self.vignette[i]);
            for c in 0..3 {
                let value = f64::from(radiance[3 * i + c]) * self.channel_gain[c] * vig;
                self.base[3 * i + c] = value.round().clamp(0.0, 255.0) as u8;
            }
        }
    }

    /// Renders the world as seen in the exposure centred on `capture_ns`
    /// into `out` (BGR8, row-major, `frame_len()` bytes). The world must
    /// have been advanced to the end of the exposure, and its history must
    /// reach back to its start.
    pub fn render(
        &mut self,
        world: &World,
        capture_ns: Nanos,
        seq: u64,
        out: &mut [u8],
    ) -> Result<FrameTruth> {
        self.check_buffer(out)?;
        let exposure = self.config.exposure_ns;
        let start = capture_ns.saturating_sub(exposure / 2);
        let end = start.saturating_add(exposure);
        let mut draws = std::mem::take(&mut self.draws);
        draws.clear();
        let mut truths = Vec::with_capacity(world.robots().len());
        for robot in world.robots() {
            let mid = world.pose_at(robot.id, capture_ns)?;
            let count = if exposure == 0 {
                1
            } else {
                let first = world.pose_at(robot.id, start)?;
                let last = world.pose_at(robot.id, end)?;
                self.motion_samples(first, mid, last)
            };
            let mut draw = RobotDraw {
                samples: [ShapeSample::default(); MAX_MOTION_SAMPLES],
                count,
                rect: None,
                jacobian: [[0.0; 2]; 2],
            };
            for k in 0..count {
                let t = if count == 1 {
                    capture_ns
                } else {
                    start + ((2 * k as u64 + 1) * exposure) / (2 * count as u64)
                };
                draw.samples[k] = self.shape_sample(world.pose_at(robot.id, t)?);
            }
            draws.push(draw);
            truths.push((robot.id, mid, count));
        }
        let result = self.finish(draws, &truths, capture_ns, seq, out);
        Ok(result)
    }

    /// Renders robots standing still at the given poses (no motion blur).
    pub fn render_poses(
        &mut self,
        robots: &[(RobotId, BedPose)],
        capture_ns: Nanos,
        seq: u64,
        out: &mut [u8],
    ) -> Result<FrameTruth> {
        self.check_buffer(out)?;
        let mut draws = std::mem::take(&mut self.draws);
        draws.clear();
        let mut truths = Vec::with_capacity(robots.len());
        for &(id, pose) in robots {
            let mut draw = RobotDraw {
                samples: [ShapeSample::default(); MAX_MOTION_SAMPLES],
                count: 1,
                rect: None,
                jacobian: [[0.0; 2]; 2],
            };
            draw.samples[0] = self.shape_sample(pose);
            draws.push(draw);
            truths.push((id, pose, 1));
        }
        Ok(self.finish(draws, &truths, capture_ns, seq, out))
    }

    fn check_buffer(&self, out: &[u8]) -> Result<()> {
        if out.len() == self.frame_len() {
            Ok(())
        } else {
            Err(Error::BufferSize {
                expected: self.frame_len(),
                actual: out.len(),
                width: self.width as u32,
                height: self.height as u32,
            })
        }
    }

    fn shape_sample(&self, pose: BedPose) -> ShapeSample {
        let (yellow, blue) = pad_centres(pose, &self.config.pad);
        ShapeSample {
            body: [pose.x_mm, pose.y_mm],
            yellow: [yellow.x_mm, yellow.y_mm],
            blue: [blue.x_mm, blue.y_mm],
        }
    }

    /// Poses needed so that no body point moves more than the sample
    /// spacing between two samples.
    fn motion_samples(&self, first: BedPose, mid: BedPose, last: BedPose) -> usize {
        let radius = 0.5 * self.config.body_diameter_mm;
        let extent = |a: BedPose, b: BedPose| {
            a.position().distance(&b.position())
                + radius * padtrack_geometry::wrap_angle(b.theta_rad - a.theta_rad).abs()
        };
        let travel_mm = extent(first, mid) + extent(mid, last);
        let travel_px = travel_mm * self.map.px_per_mm_at(mid.position());
        let count = (travel_px / self.config.motion_sample_spacing_px).ceil();
        if count.is_finite() {
            (count as usize).clamp(1, MAX_MOTION_SAMPLES)
        } else {
            MAX_MOTION_SAMPLES
        }
    }

    /// Jitter, robots, noise: the frame from the prepared robot samples.
    fn finish(
        &mut self,
        mut draws: Vec<RobotDraw>,
        truths: &[(RobotId, BedPose, usize)],
        capture_ns: Nanos,
        seq: u64,
        out: &mut [u8],
    ) -> FrameTruth {
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(self.seed, STREAM_FRAME ^ seq));
        let noise_offset = if self.noise.is_empty() {
            0
        } else {
            rng.random_range(0..NOISE_OFFSET_RANGE)
        };
        let mut gaussian = |sigma: f64| {
            if sigma > 0.0 {
                let z: f64 = StandardNormal.sample(&mut rng);
                sigma * z
            } else {
                0.0
            }
        };
        let row_shift_max_px = self.draw_row_shifts(seq);
        let [sju, sjv] = self.config.frame_jitter_sigma_px;
        let jitter = [gaussian(sju), gaussian(sjv)];
        let [scu, scv] = self.config.circle_jitter_sigma_px;
        let mut robots = Vec::with_capacity(truths.len());
        let camera = self.config.camera;
        for (draw, &(id, pose, count)) in draws.iter_mut().zip(truths) {
            let circle_jitter = [
                [gaussian(scu), gaussian(scv)],
                [gaussian(scu), gaussian(scv)],
            ];
            // Pixel-space offsets become bed offsets through the local
            // Jacobian (the offsets are far below a pixel's curvature scale).
            let raw_centre = camera.bed_to_raw(pose.position()).ok();
            let jacobian = raw_centre.and_then(|p| self.map.bed_jacobian(p));
            draw.jacobian = jacobian.unwrap_or([[0.0; 2]; 2]);
            let to_bed = |d: [f64; 2]| match jacobian {
                Some(j) => [
                    j[0][0] * d[0] + j[0][1] * d[1],
                    j[1][0] * d[0] + j[1][1] * d[1],
                ],
                None => [0.0, 0.0],
            };
            let frame_shift = to_bed(jitter);
            let yellow_shift = to_bed([
                jitter[0] + circle_jitter[0][0],
                jitter[1] + circle_jitter[0][1],
            ]);
            let blue_shift = to_bed([
                jitter[0] + circle_jitter[1][0],
                jitter[1] + circle_jitter[1][1],
            ]);
            for s in &mut draw.samples[..draw.count] {
                for k in 0..2 {
                    s.body[k] += frame_shift[k];
                    s.yellow[k] += yellow_shift[k];
                    s.blue[k] += blue_shift[k];
                }
            }
            let (yellow, blue) = pad_centres(pose, &self.config.pad);
            let raw = |p: BedPoint, extra: [f64; 2]| {
                camera
                    .bed_to_raw(p)
                    .map(|r| {
                        PixelPoint::new(r.u + jitter[0] + extra[0], r.v + jitter[1] + extra[1])
                    })
                    .unwrap_or(PixelPoint::new(f64::NAN, f64::NAN))
            };
            robots.push(RobotTruth {
                id,
                pose,
                yellow_px: raw(yellow, circle_jitter[0]),
                blue_px: raw(blue, circle_jitter[1]),
                motion_samples: count,
            });
            draw.rect = self.robot_rect(draw, row_shift_max_px);
        }

        let jittered = jitter != [0.0, 0.0];
        if jittered {
            self.shift_base(jitter);
        }
        let under: &[u8] = if jittered { &self.shifted } else { &self.base };
        let w = self.width;
        let flicker_q8 = (self.flicker_gain(capture_ns) * FLICKER_Q8).round() as u32;
        let flicker = f64::from(flicker_q8) / FLICKER_Q8;
        // Robots are composited over the (jittered, flickering) floor in `clean`.
        for rect in draws.iter().filter_map(|d| d.rect) {
            for v in rect.v0..rect.v1 {
                let row = 3 * (v * w + rect.u0)..3 * (v * w + rect.u1);
                for (q4, &b) in self.clean[row.clone()].iter_mut().zip(&under[row]) {
                    *q4 = ((u32::from(b) * flicker_q8 + 8) >> 4).min(Q4_MAX as u32) as u16;
                }
            }
        }
        let gain = self.channel_gain.map(|g| g * flicker);
        for draw in &draws {
            draw_robot(
                &mut self.clean,
                draw,
                &self.map,
                &self.vignette,
                gain,
                &self.config,
                &self.edge,
                &self.row_shift_px,
                w,
            );
        }
        let noise = if self.noise.is_empty() {
            None
        } else {
            Some(&self.noise[noise_offset..noise_offset + self.frame_len()])
        };
        add_noise(out, under, noise, self.noise_shift, flicker_q8);
        for rect in draws.iter().filter_map(|d| d.rect) {
            for v in rect.v0..rect.v1 {
                let row = 3 * (v * w + rect.u0)..3 * (v * w + rect.u1);
                finalise_q4(
                    &mut out[row.clone()],
                    &self.clean[row.clone()],
                    noise.map(|n| &n[row]),
                    self.noise_shift,
                );
            }
        }
        self.draws = draws;
        FrameTruth {
            meta: FrameMeta {
                seq,
                capture_ns,
                width: self.width as u32,
                height: self.height as u32,
            },
            exposure_ns: self.config.exposure_ns,
            jitter_px: jitter,
            robots,
        }
    }

    /// Raw pixel box of a robot's body over all its samples.
    fn robot_rect(&self, draw: &RobotDraw, extra_margin_px: f64) -> Option<PixelRect> {
        let r = 0.5 * self.config.body_diameter_mm;
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for s in &draw.samples[..draw.count] {
            for k in 0..2 {
                lo[k] = lo[k].min(s.body[k] - r);
                hi[k] = hi[k].max(s.body[k] + r);
            }
        }
        self.map.raw_rect_of_bed_rect(
            BedPoint::new(lo[0], lo[1]),
            BedPoint::new(hi[0], hi[1]),
            self.edge.extent_px() + BOX_MARGIN_PX + extra_margin_px,
        )
    }

    /// Draws this frame's per-line shifts (line jitter along u, field
    /// jitter along v on odd lines) into `row_shift_px`; returns the
    /// largest shift, px (0 and an empty table when both are off).
    fn draw_row_shifts(&mut self, seq: u64) -> f64 {
        self.row_shift_px.clear();
        let line = self.config.line_jitter_sigma_px;
        let field = self.config.field_jitter_sigma_px;
        if line == 0.0 && field == 0.0 {
            return 0.0;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(self.seed, STREAM_LINES ^ seq));
        let z: f64 = StandardNormal.sample(&mut rng);
        let odd_field_dv = field * z;
        let mut max = 0.0f64;
        for v in 0..self.height {
            let z: f64 = StandardNormal.sample(&mut rng);
            let du = line * z;
            let dv = if v % 2 == 1 { odd_field_dv } else { 0.0 };
            max = max.max(du.abs()).max(dv.abs());
            self.row_shift_px.push([du, dv]);
        }
        max
    }

    /// Light level of the exposure centred on `capture_ns` relative to the
    /// mean: the average of 1 + d·sin(2π f t) over the exposure.
    pub fn flicker_gain(&self, capture_ns: Nanos) -> f64 {
        let d = self.config.flicker_depth;
        let f = self.config.flicker_hz;
        if d == 0.0 || f == 0.0 {
            return 1.0;
        }
        let omega = 2.0 * std::f64::consts::PI * f;
        let centre = capture_ns as f64 * 1e-9;
        let half = 0.5 * self.config.exposure_ns as f64 * 1e-9;
        if half == 0.0 {
            return 1.0 + d * (omega * centre).sin();
        }
        // ∫ sin(ωt) dt over [c − h, c + h] / 2h = sin(ωc)·sin(ωh)/(ωh).
        1.0 + d * (omega * centre).sin() * (omega * half).sin() / (omega * half)
    }

    /// `shifted(p) = base(p − δ)`, bilinear, edges clamped.
    fn shift_base(&mut self, jitter: [f64; 2]) {
        let (w, h) = (self.width, self.height);
        self.shifted.resize(3 * w * h, 0);
        let fu = (-jitter[0]).floor();
        let fv = (-jitter[1]).floor();
        let (au, av) = (-jitter[0] - fu, -jitter[1] - fv);
        // Weights in 1/256.
        let wu = (au * 256.0).round() as u32;
        let wv = (av * 256.0).round() as u32;
        let (iu, iv) = (fu as isize, fv as isize);
        let clamp_u = |u: isize| u.clamp(0, w as isize - 1) as usize;
        let clamp_v = |v: isize| v.clamp(0, h as isize - 1) as usize;
        for v in 0..h {
            let v0 = clamp_v(v as isize + iv);
            let v1 = clamp_v(v as isize + iv + 1);
            for u in 0..w {
                let u0 = clamp_u(u as isize + iu);
                let u1 = clamp_u(u as isize + iu + 1);
                for c in 0..3 {
                    let p00 = u32::from(self.base[3 * (v0 * w + u0) + c]);
                    let p01 = u32::from(self.base[3 * (v0 * w + u1) + c]);
                    let p10 = u32::from(self.base[3 * (v1 * w + u0) + c]);
                    let p11 = u32::from(self.base[3 * (v1 * w + u1) + c]);
                    let top = p00 * (256 - wu) + p01 * wu;
                    let bottom = p10 * (256 - wu) + p11 * wu;
                    let value = (top * (256 - wv) + bottom * wv + (1 << 15)) >> 16;
                    self.shifted[3 * (v * w + u) + c] = value.min(255) as u8;
                }
            }
        }
    }
}

/// Composites one robot into `clean` within its box. Linear in the
/// coverages (exact for a linear blur): with c_b, c_y, c_bl the body,
/// yellow and blue coverages averaged over the motion samples,
/// S = F (1 − c_b) + body c_b + (yellow − body) c_y + (blue − body) c_bl.
#[allow(clippy::too_many_arguments)]
fn draw_robot(
    clean: &mut [u16],
    draw: &RobotDraw,
    map: &PixelMap,
    vignette: &[f32],
    channel_gain: [f64; 3],
    config: &RenderConfig,
    edge: &EdgeProfile,
    row_shift_px: &[[f64; 2]],
    width: usize,
) {
    let Some(rect) = draw.rect else {
        return;
    };
    let (bx, by, ppm) = (map.bed_x_mm(), map.bed_y_mm(), map.px_per_mm());
    let body_r = 0.5 * config.body_diameter_mm;
    let circle_r = 0.5 * config.pad.circle_diameter_mm;
    let extent = edge.extent_px();
    let samples = &draw.samples[..draw.count];
    let inv_count = 1.0 / draw.count as f64;
    let palette = &config.palette;
    let body = palette.body_bgr;
    let yellow_minus_body: [f64; 3] = std::array::from_fn(|c| palette.yellow_bgr[c] - body[c]);
    let blue_minus_body: [f64; 3] = std::array::from_fn(|c| palette.blue_bgr[c] - body[c]);
    let j = draw.jacobian;
    for v in rect.v0..rect.v1 {
        // This line shows the scene at p − δ_v: bed(p) − J·δ_v.
        let (ox, oy) = row_shift_px.get(v).map_or((0.0, 0.0), |&[du, dv]| {
            (j[0][0] * du + j[0][1] * dv, j[1][0] * du + j[1][1] * dv)
        });
        for u in rect.u0..rect.u1 {
            let i = v * width + u;
            let s = f64::from(ppm[i]);
            if s == 0.0 {
                continue;
            }
            let (x, y) = (bx[i] - ox, by[i] - oy);
            let (mut cb, mut cy, mut cbl) = (0.0, 0.0, 0.0);
            for sample in samples {
                let d_body = (distance(x, y, sample.body) - body_r) * s;
                if d_body >= extent {
                    continue;
                }
                cb += edge.coverage(d_body);
                cy += edge.coverage((distance(x, y, sample.yellow) - circle_r) * s);
                cbl += edge.coverage((distance(x, y, sample.blue) - circle_r) * s);
            }
            if cb == 0.0 {
                continue;
            }
            let (cb, cy, cbl) = (cb * inv_count, cy * inv_count, cbl * inv_count);
            let vig = f64::from(vignette[i]);
            for c in 0..3 {
                let under = f64::from(clean[3 * i + c]);
                let robot = body[c] * cb + yellow_minus_body[c] * cy + blue_minus_body[c] * cbl;
                let value = under * (1.0 - cb) + Q4 * channel_gain[c] * vig * robot;
                clean[3 * i + c] = value.round().clamp(0.0, Q4_MAX) as u16;
            }
        }
    }
}

#[inline]
fn distance(x: f64, y: f64, c: [f64; 2]) -> f64 {
    let (dx, dy) = (x - c[0], y - c[1]);
    (dx * dx + dy * dy).sqrt()
}

/// 8-bit floor + noise → 8-bit frame. With noise in units of 2^−shift:
/// round(b + n·2^−shift) = (b·2^shift + n + ½·2^shift) >> shift. With a
/// flicker gain g = flicker_q8/256 ≠ 1 the floor is b·g, rounded to 2^−shift.
fn add_noise(out: &mut [u8], base: &[u8], noise: Option<&[i8]>, shift: u32, flicker_q8: u32) {
    if flicker_q8 != FLICKER_Q8 as u32 {
        let down = 8 - shift;
        let round = (1i32 << down) >> 1;
        let gain = flicker_q8 as i32;
        match noise {
            Some(noise) => {
                let half = (1i32 << shift) >> 1;
                for ((o, &b), &n) in out.iter_mut().zip(base).zip(noise) {
                    let lit = (i32::from(b) * gain + round) >> down;
                    let value = (lit + i32::from(n) + half) >> shift;
                    *o = value.clamp(0, 255) as u8;
                }
            }
            None => {
                for (o, &b) in out.iter_mut().zip(base) {
                    *o = ((u32::from(b) * flicker_q8 + 128) >> 8).min(255) as u8;
                }
            }
        }
        return;
    }
    match noise {
        Some(noise) => {
            let half = (1i16 << shift) >> 1;
            for ((o, &b), &n) in out.iter_mut().zip(base).zip(noise) {
                let value = ((i16::from(b) << shift) + i16::from(n) + half) >> shift;
                *o = value.clamp(0, 255) as u8;
            }
        }
        None => out.copy_from_slice(base),
    }
}

/// Q4 image + noise → 8-bit frame, rounding exactly as [`add_noise`] does
/// for Q4 values that are whole grey levels.
fn finalise_q4(out: &mut [u8], clean: &[u16], noise: Option<&[i8]>, shift: u32) {
    match noise {
        Some(noise) => {
            let up = MAX_NOISE_SHIFT - shift;
            for ((o, &c), &n) in out.iter_mut().zip(clean).zip(noise) {
                let value = (i32::from(c) + (i32::from(n) << up) + 8) >> 4;
                *o = value.clamp(0, 255) as u8;
            }
        }
        None => {
            for (o, &c) in out.iter_mut().zip(clean) {
                *o = ((u32::from(c) + 8) >> 4).min(255) as u8;
            }
        }
    }
}
