//! Whole-frame and region-of-interest detection of robot pads.
//!
//! Full frame: the image is sampled on a sparse grid whose stride is the
//! smallest circle radius the calibration predicts anywhere in the image
//! (so every circle contains a grid point at least 0.29 R deep); only
//! sampled pixels are classified. Each new colour seed is grown and measured
//! locally ([`crate::circle`]), seeds inside circles already found are
//! skipped. Circles are then paired yellow-to-blue as one assignment for the
//! whole frame (Kuhn–Munkres) on |distance − centre distance|, so pads side
//! by side never cross-pair; lone circles and clutter make no robot.
//!
//! Regions of interest: given predicted circle centres (from the tracker),
//! each circle is measured starting at its prediction, searching a small
//! neighbourhood only if the predicted pixel is not of the colour.

use std::sync::Arc;

use padtrack_geometry::{Camera, PadGeometry, pose_from_centres};
use padtrack_types::{
    BedPoint, BedPose, CircleDetection, ImageBgr8, MAX_ROBOTS_PER_FRAME, PadColour, PadDetection,
    PixelPoint, PoseCovariance, bgr8_len,
};
use pathfinding::prelude::{Matrix, kuhn_munkres};

use crate::circle::{Circle, CircleFinder, CircleLimits, Disc, EdgeChannel, Levels, uncertainty};
use crate::colour::{Classifier, ColourModel, WhiteBalance};
use crate::error::{Error, Result};
use crate::lanes::gather_bgr;
use crate::map::BedMap;

/// Default accepted |yellow–blue distance − centre distance|, as a fraction
/// of the centre distance.
pub const DEFAULT_PAIR_TOLERANCE_FRACTION: f64 = 0.2;
/// Default accepted relative deviation of a circle's area.
pub const DEFAULT_AREA_TOLERANCE: f64 = 0.25;
/// Default accepted relative deviation of a circle's coarse (chord) radius.
pub const DEFAULT_RADIUS_TOLERANCE: f64 = 0.35;
/// Default largest longest/shortest chord ratio.
pub const DEFAULT_MAX_ROUNDNESS: f64 = 1.3;
/// Default most seeds grown per frame (bounds the work on pathological
/// frames such as pure noise).
pub const DEFAULT_MAX_SEEDS: usize = 400;
/// Largest seed budget a [`DetectorConfig`] may ask for (Kuhn–Munkres on
/// the circles found costs O(n³)).
pub const MAX_SEEDS_PER_FRAME: usize = 1024;
/// Most circles one frame keeps: two per robot of
/// [`padtrack_types::MAX_ROBOTS_PER_FRAME`], so no frame reports more
/// robots than a pose datagram may carry. More marks the frame truncated.
pub const MAX_CIRCLES_PER_FRAME: usize = 2 * MAX_ROBOTS_PER_FRAME;
/// Grid stride per smallest expected radius (≤ √2 guarantees a hit).
pub const STRIDE_PER_MIN_RADIUS: f64 = 1.0;
/// Seeds within a found circle's radius plus this margin (px) are skipped.
const SKIP_MARGIN_PX: f64 = 1.5;
/// Grid used to find the smallest expected radius over the image.
const RADIUS_SURVEY_STEPS: usize = 16;
/// Accepted |yellow–blue distance − centre distance| of a pair with a
/// circle measured from its visible boundary only, mm: such a circle is off
/// by at most a few mm, so the tighter test keeps a partly seen pad-coloured
/// object from pairing by chance.
pub const PARTIAL_PAIR_TOLERANCE_MM: f64 = 6.0;
/// A whole measurement with less than this share of the expected area is
/// likely of a circle covered in part: its visible boundary is fitted too,
/// and that fit is kept if it is well conditioned (clean circles measure
/// within a few per cent of 1).
pub const MIN_WHOLE_AREA_RATIO: f64 = 0.9;
/// A whole-fitted circle whose centroid and visible-boundary fit disagree
/// by more than this many σ of their predicted difference (the pad's other
/// circle being partly covered) was reached by the occluder too: the
/// boundary's fit, robust to the occluder's edge, is kept.
pub const CROSS_CHECK_SIGMAS: f64 = 3.0;
/// Integer scale of assignment weights (weights are i64 for Kuhn–Munkres).
const WEIGHT_SCALE: f64 = 1000.0;

/// Settings of a [`Detector`].
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorConfig {
    /// The pad colours.
    pub colours: ColourModel,
    /// Accepted |yellow–blue distance − centre distance|, mm; `None`: 20 %
    /// of the calibration's centre distance.
    pub pair_tolerance_mm: Option<f64>,
    /// Accepted relative deviation of a circle's area.
    pub area_tolerance: f64,
    /// Accepted relative deviation of a circle's coarse (chord) radius.
    pub radius_tolerance: f64,
    /// Largest longest/shortest chord ratio.
    pub max_roundness: f64,
    /// Seeds grown per frame at most, 1 to [`MAX_SEEDS_PER_FRAME`].
    pub max_seeds: usize,
    /// Grid stride override, px; `None`: from the smallest expected radius.
    pub stride_px: Option<u32>,
    /// The channel circles are measured in: [`EdgeChannel::Luma`] for
    /// frames whose chroma was subsampled (JPEG, video).
    pub edges: EdgeChannel,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            colours: ColourModel::default(),
            pair_tolerance_mm: None,
            area_tolerance: DEFAULT_AREA_TOLERANCE,
            radius_tolerance: DEFAULT_RADIUS_TOLERANCE,
            max_roundness: DEFAULT_MAX_ROUNDNESS,
            max_seeds: DEFAULT_MAX_SEEDS,
            stride_px: None,
            edges: EdgeChannel::default(),
        }
    }
}

/// One robot found in a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotDetection {
    /// Both circles in raw pixels.
    pub pad: PadDetection,
    /// Pose on the bed (midpoint, heading by equation 22).
    pub pose: BedPose,
    /// Yellow circle's centre on the bed, mm.
    pub yellow_mm: BedPoint,
    /// Blue circle's centre on the bed, mm.
    pub blue_mm: BedPoint,
    /// Standard uncertainty of the midpoint along its worst direction (the
    /// larger axis of the covariance's position block), mm.
    pub position_sigma_mm: f64,
    /// Standard uncertainty of the heading (√ of the covariance's θθ
    /// entry), rad.
    pub heading_sigma_rad: f64,
    /// Covariance of the pose's (x, y, θ): both centres' covariances
    /// through equation 22 (see [`crate::uncertainty`]).
    pub covariance: PoseCovariance,
    /// In [0, 1]: 1 for circles of exactly the expected area and distance.
    pub quality: f64,
    /// The yellow and the blue circle's levels (reused by the tracker).
    pub levels: [Levels; 2],
    /// The smaller of the two circles' [`Circle::visible_fraction`]: 1 when
    /// both were measured whole; below 1 the pose comes from a partly
    /// covered or border-cut circle's visible arc and deserves a larger
    /// uncertainty (issue 16).
    pub visible_fraction: f64,
}

impl RobotDetection {
    /// Midpoint of the raw circle centres, px.
    pub fn pixel(&self) -> PixelPoint {
        self.pad.midpoint_px()
    }
}

/// Everything found in one full frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameDetections {
    /// The robots, sorted by x then y.
    pub robots: Vec<RobotDetection>,
    /// Every accepted circle, paired or not.
    pub circles: Vec<Circle>,
    /// Seeds grown (a measure of the work done).
    pub seeds: usize,
    /// Whether the seed budget (or [`MAX_CIRCLES_PER_FRAME`]) ran out
    /// before the scan ended.
    pub truncated: bool,
}

/// Where the tracker expects a pad's circles (raw pixels), with the levels
/// of its yellow and blue circle from an earlier frame (borrowed: no copy
/// per frame), reused while a circle is near where they were measured.
#[derive(Debug, Clone, Copy)]
pub struct PadPrediction<'a> {
    /// Predicted raw centre of the yellow circle, px.
    pub yellow: PixelPoint,
    /// Predicted raw centre of the blue circle, px.
    pub blue: PixelPoint,
    /// Last radius of the yellow circle, px.
    pub yellow_radius_px: f64,
    /// Last radius of the blue circle, px.
    pub blue_radius_px: f64,
    /// The yellow and blue circles' last levels.
    pub levels: Option<&'a [Levels; 2]>,
}

/// The buffers of the sub-pixel measurement (each pass's pixel runs), kept
/// by a caller that measures frame after frame ([`Detector::detect_near`])
/// so that none is allocated per frame.
#[derive(Debug, Clone, Default)]
pub struct MeasureScratch {
    disc: Disc,
}

/// The pad detector of one camera: its undistortion map, colours and limits.
#[derive(Debug, Clone)]
pub struct Detector {
    camera: Camera,
    pad: PadGeometry,
    map: Arc<BedMap>,
    classifier: Classifier,
    config: DetectorConfig,
    limits: CircleLimits,
    pair_tolerance_mm: f64,
    stride: usize,
    min_radius_px: f64,
}

fn check_seeds(max_seeds: usize) -> Result<()> {
    if (1..=MAX_SEEDS_PER_FRAME).contains(&max_seeds) {
        Ok(())
    } else {
        Err(Error::Config {
            key: "max_seeds".into(),
            problem: format!("{max_seeds} is not in 1..={MAX_SEEDS_PER_FRAME}"),
        })
    }
}

fn check_fraction(key: &str, value: f64, max: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 && value <= max {
        Ok(())
    } else {
        Err(Error::Config {
            key: key.to_owned(),
            problem: format!("{value} is not in (0, {max}]"),
        })
    }
}

impl Detector {
    /// Builds the detector (and the camera's undistortion map: about one
    /// lens inversion per pixel, done once).
    pub fn new(camera: Camera, pad: PadGeometry, config: DetectorConfig) -> Result<Self> {
        // Sizes and numbers first: the map below allocates per pixel.
        camera.validate("calibration")?;
        config.colours.validate("colours")?;
        check_seeds(config.max_seeds)?;
        check_fraction("area_tolerance", config.area_tolerance, 0.9)?;
        check_fraction("radius_tolerance", config.radius_tolerance, 0.9)?;
        if !(config.max_roundness.is_finite() && config.max_roundness >= 1.0) {
            return Err(Error::Config {
                key: "max_roundness".into(),
                problem: format!("{} is not ≥ 1", config.max_roundness),
            });
        }
        let pair_tolerance_mm = config
            .pair_tolerance_mm
            .unwrap_or(DEFAULT_PAIR_TOLERANCE_FRACTION * pad.centre_distance_mm);
        check_fraction(
            "pair_tolerance_mm",
            pair_tolerance_mm,
            pad.centre_distance_mm,
        )?;
        let map = BedMap::new(&camera)?;
        let radius_mm = 0.5 * pad.circle_diameter_mm;
        // Smallest expected radius over a survey grid of the image.
        let mut min_radius_px = f64::INFINITY;
        for j in 0..=RADIUS_SURVEY_STEPS {
            for i in 0..=RADIUS_SURVEY_STEPS {
                let u = (i * (map.width() - 1)) / RADIUS_SURVEY_STEPS;
                let v = (j * (map.height() - 1)) / RADIUS_SURVEY_STEPS;
                let mm = map.mm_per_px(u, v);
                if mm > 0.0 {
                    min_radius_px = min_radius_px.min(radius_mm / mm);
                }
            }
        }
        if !min_radius_px.is_finite() {
            return Err(Error::Config {
                key: "camera".into(),
                problem: "no pixel of the image maps onto the bed".into(),
            });
        }
        let stride = match config.stride_px {
            Some(s) if s >= 1 => s as usize,
            Some(_) => {
                return Err(Error::Config {
                    key: "stride_px".into(),
                    problem: "must be at least 1".into(),
                });
            }
            None => ((min_radius_px * STRIDE_PER_MIN_RADIUS).floor() as usize).max(1),
        };
        Ok(Self {
            classifier: Classifier::new(&config.colours),
            limits: CircleLimits {
                radius_mm,
                area_tolerance: config.area_tolerance,
                radius_tolerance: config.radius_tolerance,
                max_roundness: config.max_roundness,
                edges: config.edges,
            },
            camera,
            pad,
            map: Arc::new(map),
            config,
            pair_tolerance_mm,
            stride,
            min_radius_px,
        })
    }

    /// The same camera and map with other settings (no map rebuild: cheap).
    pub fn with_config(&self, config: DetectorConfig) -> Result<Self> {
        config.colours.validate("colours")?;
        check_seeds(config.max_seeds)?;
        check_fraction("area_tolerance", config.area_tolerance, 0.9)?;
        check_fraction("radius_tolerance", config.radius_tolerance, 0.9)?;
        let pair_tolerance_mm = config
            .pair_tolerance_mm
            .unwrap_or(DEFAULT_PAIR_TOLERANCE_FRACTION * self.pad.centre_distance_mm);
        check_fraction(
            "pair_tolerance_mm",
            pair_tolerance_mm,
            self.pad.centre_distance_mm,
        )?;
        let stride = match config.stride_px {
            Some(0) => {
                return Err(Error::Config {
                    key: "stride_px".into(),
                    problem: "must be at least 1".into(),
                });
            }
            Some(s) => s as usize,
            None => ((self.min_radius_px * STRIDE_PER_MIN_RADIUS).floor() as usize).max(1),
        };
        Ok(Self {
            classifier: Classifier::new(&config.colours),
            limits: CircleLimits {
                area_tolerance: config.area_tolerance,
                radius_tolerance: config.radius_tolerance,
                max_roundness: config.max_roundness.max(1.0),
                edges: config.edges,
                ..self.limits
            },
            camera: self.camera,
            pad: self.pad,
            map: Arc::clone(&self.map),
            config,
            pair_tolerance_mm,
            stride,
            min_radius_px: self.min_radius_px,
        })
    }

    /// The same detector judging colours after `balance` (a white-balance
    /// correction, see [`crate::colour::adapt`]): no map rebuild, cheap.
    pub fn with_white_balance(&self, balance: WhiteBalance) -> Self {
        Self {
            classifier: Classifier::balanced(&self.config.colours, balance),
            ..self.clone()
        }
    }

    /// The camera model.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The pad's geometry.
    pub fn pad(&self) -> &PadGeometry {
        &self.pad
    }

    /// The detector's settings.
    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    /// The colour tests.
    pub fn classifier(&self) -> &Classifier {
        &self.classifier
    }

    /// Grid stride of the full-frame scan, px.
    pub fn stride_px(&self) -> usize {
        self.stride
    }

    /// Smallest circle radius the calibration predicts in the image, px.
    pub fn min_radius_px(&self) -> f64 {
        self.min_radius_px
    }

    /// Accepted |yellow–blue distance − centre distance|, mm.
    pub fn pair_tolerance_mm(&self) -> f64 {
        self.pair_tolerance_mm
    }

    fn check_image(&self, image: &ImageBgr8) -> Result<()> {
        if image.width() != self.camera.width || image.height() != self.camera.height {
            return Err(Error::ImageSize {
                width: image.width(),
                height: image.height(),
                expected_width: self.camera.width,
                expected_height: self.camera.height,
            });
        }
        // The size equals the validated camera's, so the product fits.
        let needed = bgr8_len(image.width(), image.height()).unwrap_or(usize::MAX);
        if image.data().len() != needed {
            return Err(Error::ImageData {
                width: image.width(),
                height: image.height(),
                bytes: image.data().len(),
                needed,
            });
        }
        Ok(())
    }

    fn finder<'a>(&'a self, image: &'a ImageBgr8) -> CircleFinder<'a> {
        CircleFinder::new(
            image,
            &self.classifier,
            &self.map,
            &self.camera,
            self.limits,
        )
    }

    /// Finds every robot in a full frame.
    pub fn detect(&self, image: &ImageBgr8) -> Result<FrameDetections> {
        self.check_image(image)?;
        let finder = self.finder(image);
        let mut out = FrameDetections::default();
        let mut rejected: Vec<[i32; 4]> = Vec::new();
        // Seeds whose full measurement failed or came out short of area
        // (with that measurement), at most one per seed grown.
        let mut failed: Vec<(PadColour, i32, i32, Option<Circle>)> = Vec::new();
        let mut disc = Disc::new();
        let offset = self.stride / 2;
        let width = image.width() as usize;
        let grid_u: Vec<usize> = (offset..width).step_by(self.stride).collect();
        'scan: for v in (offset..image.height() as usize).step_by(self.stride) {
            let row = &image.data()[3 * v * width..3 * (v + 1) * width];
            for group in grid_u.chunks(4) {
                // Four grid pixels at once: most are floor, which fails the
                // brightness/chroma pre-test; the rest are classified.
                let k: [usize; 4] =
                    std::array::from_fn(|j| v * width + group.get(j).copied().unwrap_or(group[0]));
                let (b, g, r) = gather_bgr(image.data(), k);
                let mut mask = self.classifier.candidates4(b, g, r) & ((1u32 << group.len()) - 1);
                while mask != 0 {
                    let j = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let u = group[j];
                    let i = 3 * u;
                    let Some(colour) = self.classifier.classify(row[i], row[i + 1], row[i + 2])
                    else {
                        continue;
                    };
                    let (ui, vi) = (u as i32, v as i32);
                    if covered_by_circle(&out.circles, ui, vi) || in_any_box(&rejected, ui, vi) {
                        continue;
                    }
                    if out.seeds >= self.config.max_seeds
                        || out.circles.len() >= MAX_CIRCLES_PER_FRAME
                    {
                        out.truncated = true;
                        break 'scan;
                    }
                    out.seeds += 1;
                    let Ok(coarse) = finder.coarse(colour, ui, vi) else {
                        failed.push((colour, ui, vi, None));
                        continue;
                    };
                    match finder.refine(
                        &mut disc,
                        colour,
                        coarse.u,
                        coarse.v,
                        coarse.radius_px,
                        None,
                        coarse.glare,
                    ) {
                        // A circle short of area is likely covered in
                        // part: its visible boundary is measured too.
                        Ok(circle) if circle.area_ratio < MIN_WHOLE_AREA_RATIO => {
                            failed.push((colour, ui, vi, Some(circle)));
                        }
                        Ok(circle) => Self::keep(&mut out.circles, circle),
                        Err(_) => {
                            rejected.push(coarse.explored);
                            failed.push((colour, ui, vi, None));
                        }
                    }
                }
            }
        }
        // Only circles that failed the full measurement pay for the fit of
        // their visible boundary, after the scan, so that every whole
        // measurement comes first.
        let mut partial_explored: Vec<[i32; 4]> = Vec::new();
        for (colour, u, v, whole) in failed {
            if out.circles.len() >= MAX_CIRCLES_PER_FRAME {
                out.truncated = true;
                break;
            }
            if covered_by_circle(&out.circles, u, v) || in_any_box(&partial_explored, u, v) {
                continue;
            }
            match finder.partial(colour, u, v) {
                Ok(circle) => Self::keep(&mut out.circles, circle),
                Err((_, explored)) => {
                    partial_explored.push(explored);
                    if let Some(circle) = whole {
                        Self::keep(&mut out.circles, circle);
                    }
                }
            }
        }
        out.robots = self.pair_in(&out.circles, Some(&finder));
        Ok(out)
    }

    /// Adds a measured circle unless one already found covers it.
    fn keep(circles: &mut Vec<Circle>, circle: Circle) {
        let duplicate = circles
            .iter()
            .any(|c| c.raw.distance(&circle.raw) < c.radius_px.min(circle.radius_px));
        if !duplicate {
            circles.push(circle);
        }
    }

    /// Measures the predicted pads in order into `out` (cleared first; a
    /// reused buffer, so no allocation per frame) and stops at the first
    /// that is not found (or is `None`: not predictable), returning whether
    /// all were found. `scratch` holds the measurement's buffers from frame
    /// to frame.
    pub fn detect_near<'t>(
        &self,
        image: &ImageBgr8,
        targets: impl Iterator<Item = Option<PadPrediction<'t>>>,
        out: &mut Vec<RobotDetection>,
        scratch: &mut MeasureScratch,
    ) -> Result<bool> {
        self.check_image(image)?;
        out.clear();
        let finder = self.finder(image);
        let disc = &mut scratch.disc;
        for target in targets {
            match target.and_then(|t| self.measure_near(&finder, disc, &t)) {
                Some(detection) => out.push(detection),
                None => return Ok(false),
            }
        }
        Ok(true)
    }

    /// One predicted pad measured near its prediction.
    fn measure_near(
        &self,
        finder: &CircleFinder<'_>,
        disc: &mut Disc,
        p: &PadPrediction<'_>,
    ) -> Option<RobotDetection> {
        let (yellow_levels, blue_levels) = match p.levels {
            Some([y, b]) => (Some(y), Some(b)),
            None => (None, None),
        };
        let yellow = self.find_near(
            finder,
            disc,
            PadColour::Yellow,
            p.yellow,
            p.yellow_radius_px,
            yellow_levels,
        )?;
        let blue = self.find_near(
            finder,
            disc,
            PadColour::Blue,
            p.blue,
            p.blue_radius_px,
            blue_levels,
        )?;
        let error = (yellow.bed.distance(&blue.bed) - self.pad.centre_distance_mm).abs();
        if error > self.pair_tolerance(&yellow, &blue) {
            return None;
        }
        self.robot(&yellow, &blue, Some(finder))
    }

    fn find_near(
        &self,
        finder: &CircleFinder<'_>,
        disc: &mut Disc,
        colour: PadColour,
        at: PixelPoint,
        radius_px: f64,
        prior: Option<&Levels>,
    ) -> Option<Circle> {
        let (ui, vi) = (at.u.round() as i32, at.v.round() as i32);
        if !(at.u.is_finite() && at.v.is_finite())
            || ui < 0
            || vi < 0
            || ui >= finder.width
            || vi >= finder.height
        {
            return None;
        }
        let r = if radius_px.is_finite() && radius_px > 1.0 {
            radius_px
        } else {
            finder.expected_radius_px(ui, vi)
        };
        // The first pixel of the colour tried, for the partial fit.
        let mut seed = None;
        if finder.is(colour, ui, vi) {
            seed = Some((ui, vi));
            if let Ok(c) = finder.refine(disc, colour, at.u, at.v, r, prior, false) {
                return Some(c);
            }
        }
        // The prediction missed the colour: a small ring search around it.
        const SEARCH_RINGS: [(f64, usize); 2] = [(0.5, 6), (1.0, 12)];
        for (scale, n) in SEARCH_RINGS {
            for k in 0..n {
                let phi = std::f64::consts::TAU * k as f64 / n as f64;
                let u = (at.u + scale * r * phi.cos()).round() as i32;
                let v = (at.v + scale * r * phi.sin()).round() as i32;
                if u < 0
                    || v < 0
                    || u >= finder.width
                    || v >= finder.height
                    || !finder.is(colour, u, v)
                {
                    continue;
                }
                seed.get_or_insert((u, v));
                if let Ok(coarse) = finder.coarse(colour, u, v) {
                    if let Ok(c) = finder.refine(
                        disc,
                        colour,
                        coarse.u,
                        coarse.v,
                        coarse.radius_px,
                        None,
                        coarse.glare,
                    ) {
                        return Some(c);
                    }
                }
            }
        }
        // Covered or cut by the border: the visible boundary's fit.
        let (u, v) = seed?;
        finder.partial(colour, u, v).ok()
    }

    /// Accepted |distance − centre distance| of a yellow–blue pair, mm:
    /// tighter ([`PARTIAL_PAIR_TOLERANCE_MM`]) when either circle was
    /// measured from its visible boundary only.
    fn pair_tolerance(&self, yellow: &Circle, blue: &Circle) -> f64 {
        if yellow.visible_fraction < 1.0 || blue.visible_fraction < 1.0 {
            self.pair_tolerance_mm.min(PARTIAL_PAIR_TOLERANCE_MM)
        } else {
            self.pair_tolerance_mm
        }
    }

    /// One robot from its two circles; with the frame's `finder`, a whole
    /// circle beside a partly covered one is checked against its own
    /// visible boundary first ([`Self::cross_checked`]).
    fn robot(
        &self,
        yellow: &Circle,
        blue: &Circle,
        finder: Option<&CircleFinder<'_>>,
    ) -> Option<RobotDetection> {
        let checked = |whole: &Circle, partner: &Circle| match finder {
            Some(finder) if whole.visible_fraction >= 1.0 && partner.visible_fraction < 1.0 => {
                Self::cross_checked(finder, whole)
            }
            _ => *whole,
        };
        let (yellow, blue) = (&checked(yellow, blue), &checked(blue, yellow));
        let pose = pose_from_centres(yellow.bed, blue.bed).ok()?;
        let distance = yellow.bed.distance(&blue.bed);
        let pair_error = (distance - self.pad.centre_distance_mm).abs();
        let area_dev = (yellow.area_ratio - 1.0)
            .abs()
            .max((blue.area_ratio - 1.0).abs());
        let quality = (1.0 - area_dev / self.limits.area_tolerance)
            .min(1.0 - pair_error / self.pair_tolerance_mm)
            .clamp(0.0, 1.0);
        // Equation 22 linearised over both centres' covariances.
        let covariance = uncertainty::pose_covariance(
            yellow.bed,
            blue.bed,
            &yellow.covariance,
            &blue.covariance,
            (yellow.visible_fraction < 1.0 || blue.visible_fraction < 1.0)
                .then_some(self.pad.centre_distance_mm),
        );
        let position_sigma_mm = uncertainty::larger_sigma(&[
            [covariance.0[0][0], covariance.0[0][1]],
            [covariance.0[1][0], covariance.0[1][1]],
        ]);
        let heading_sigma_rad = covariance.theta_sigma_rad();
        let detection = |c: &Circle| CircleDetection {
            colour: c.colour,
            centre: c.raw,
            centre_sigma_px: c.sigma_px,
            radius_px: c.radius_px,
            area_px: c.area_px,
        };
        Some(RobotDetection {
            pad: PadDetection {
                yellow: detection(yellow),
                blue: detection(blue),
            },
            pose,
            yellow_mm: yellow.bed,
            blue_mm: blue.bed,
            position_sigma_mm,
            heading_sigma_rad,
            covariance,
            quality,
            levels: [yellow.levels, blue.levels],
            visible_fraction: yellow.visible_fraction.min(blue.visible_fraction),
        })
    }

    /// `whole` (a soft-mask centroid) checked against the fit of its
    /// visible boundary: an occluder that cut the pad's other circle may
    /// reach this one too, too little for its area test (a strip's end, a
    /// finger beside its ring, which tilts the levels), and move its
    /// centroid by a few tenths of a pixel. When the centres differ by d
    /// with d² > [`CROSS_CHECK_SIGMAS`]²·d̂ᵀ(C_whole + C_boundary)d̂, the
    /// boundary's fit (its occluder-robust RANSAC, its larger covariance)
    /// is kept; otherwise, or when the boundary cannot be fitted, `whole`.
    fn cross_checked(finder: &CircleFinder<'_>, whole: &Circle) -> Circle {
        let (u, v) = (whole.raw.u.round() as i32, whole.raw.v.round() as i32);
        if !finder.is(whole.colour, u, v) {
            return *whole;
        }
        let Ok(boundary) = finder.partial(whole.colour, u, v) else {
            return *whole;
        };
        let d = [
            whole.bed.x_mm - boundary.bed.x_mm,
            whole.bed.y_mm - boundary.bed.y_mm,
        ];
        let d2 = d[0] * d[0] + d[1] * d[1];
        if d2 <= 0.0 {
            return *whole;
        }
        let c = uncertainty::add(whole.covariance.total(), boundary.covariance.total());
        let along = (d[0] * (c[0][0] * d[0] + c[0][1] * d[1])
            + d[1] * (c[1][0] * d[0] + c[1][1] * d[1]))
            / d2;
        if d2 > CROSS_CHECK_SIGMAS * CROSS_CHECK_SIGMAS * along {
            return boundary;
        }
        // Within the gate, a difference beyond the predicted one,
        // E|d|² = tr(C_whole + C_boundary), is an error the centroid did
        // not see: shared out on both axes of its independent part.
        let excess = 0.5 * (d2 - (c[0][0] + c[1][1]));
        if excess <= 0.0 {
            return *whole;
        }
        let mut checked = *whole;
        checked.covariance.independent = uncertainty::add(
            checked.covariance.independent,
            [[excess, 0.0], [0.0, excess]],
        );
        checked.sigma_mm = uncertainty::larger_sigma(&checked.covariance.total());
        checked.sigma_px *= checked.sigma_mm / whole.sigma_mm.max(f64::MIN_POSITIVE);
        checked
    }

    /// Pairs yellow and blue circles as one assignment that maximises the
    /// number of pads first and then minimises Σ |distance − centre distance|.
    pub fn pair(&self, circles: &[Circle]) -> Vec<RobotDetection> {
        self.pair_in(circles, None)
    }

    /// [`Self::pair`], with the frame's `finder` for the cross-check of
    /// whole circles beside covered ones.
    fn pair_in(
        &self,
        circles: &[Circle],
        finder: Option<&CircleFinder<'_>>,
    ) -> Vec<RobotDetection> {
        let yellow: Vec<&Circle> = circles
            .iter()
            .filter(|c| c.colour == PadColour::Yellow)
            .collect();
        let blue: Vec<&Circle> = circles
            .iter()
            .filter(|c| c.colour == PadColour::Blue)
            .collect();
        if yellow.is_empty() || blue.is_empty() {
            return Vec::new();
        }
        let tol = self.pair_tolerance_mm;
        // Each valid pair weighs more than the whole cost range, so more
        // pairs always win.
        let base = tol * (yellow.len().min(blue.len()) as f64 + 1.0);
        let weight = |y: &Circle, b: &Circle| -> i64 {
            let err = (y.bed.distance(&b.bed) - self.pad.centre_distance_mm).abs();
            if err <= self.pair_tolerance(y, b) {
                ((base - err) * WEIGHT_SCALE).round() as i64
            } else {
                0
            }
        };
        let transpose = yellow.len() > blue.len();
        let (rows, cols) = if transpose {
            (&blue, &yellow)
        } else {
            (&yellow, &blue)
        };
        let matrix = Matrix::from_fn(rows.len(), cols.len(), |(i, j)| {
            if transpose {
                weight(cols[j], rows[i])
            } else {
                weight(rows[i], cols[j])
            }
        });
        let (_, assignment) = kuhn_munkres(&matrix);
        let mut robots: Vec<RobotDetection> = assignment
            .iter()
            .enumerate()
            .filter(|&(i, &j)| matrix[(i, j)] > 0)
            .filter_map(|(i, &j)| {
                let (y, b) = if transpose {
                    (cols[j], rows[i])
                } else {
                    (rows[i], cols[j])
                };
                self.robot(y, b, finder)
            })
            .collect();
        robots.sort_by(|a, b| {
            a.pose
                .x_mm
                .total_cmp(&b.pose.x_mm)
                .then(a.pose.y_mm.total_cmp(&b.pose.y_mm))
        });
        robots
    }
}

/// Whether pixel (u, v) lies within a found circle (its radius plus
/// [`SKIP_MARGIN_PX`]): a seed there is that circle again.
fn covered_by_circle(circles: &[Circle], u: i32, v: i32) -> bool {
    let (u, v) = (f64::from(u), f64::from(v));
    circles.iter().any(|c| {
        let reach = c.radius_px + SKIP_MARGIN_PX;
        (c.raw.u - u).powi(2) + (c.raw.v - v).powi(2) < reach * reach
    })
}

/// Whether pixel (u, v) lies in one of `boxes` (`[u0, v0, u1, v1]`,
/// inclusive): a region already explored without finding a circle.
fn in_any_box(boxes: &[[i32; 4]], u: i32, v: i32) -> bool {
    boxes
        .iter()
        .any(|b| u >= b[0] && u <= b[2] && v >= b[1] && v <= b[3])
}
