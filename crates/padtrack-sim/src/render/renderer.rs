//! The frame loop: the baked floor, the noise table, and per frame the
//! robots' motion samples, jitter, flicker and noise.

use std::sync::Arc;

use padtrack_types::{BedPoint, BedPose, FrameMeta, Nanos, PadColour, PixelPoint, RobotId};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StandardNormal};

use super::clutter::ClutterItem;
use super::composite::{Canvas, add_noise, draw_highlight, draw_occluder, draw_robot, finalise_q4};
use super::config::RenderConfig;
use super::edge::EdgeProfile;
use super::floor::Floor;
use super::map::{PixelMap, PixelRect};
use super::room::{Highlight, Occluder, circle_truth, place_highlight, place_occluder};
use super::truth::{FrameTruth, RobotTruth, pad_centres_by_colour};
use crate::error::{Error, Result};
use crate::world::{World, mix_seed};

/// Most poses averaged for motion blur.
pub const MAX_MOTION_SAMPLES: usize = 16;
/// Noise table offsets are drawn in `0..NOISE_OFFSET_RANGE` per frame. A
/// pixel's noise across frames is then a sequence of independent draws from
/// the table (2²¹ + frame-size values); two frames share noise values only
/// when their offsets are close, which for any pair is about as likely as
/// (patch size)/2²¹, negligible for the statistics padtrack measures.
pub const NOISE_OFFSET_RANGE: usize = 1 << 21;
/// Fixed-point scale of the internal images: 1/16 grey level.
pub(super) const Q4: f64 = 16.0;
/// Largest Q4 value written (255 grey levels).
pub(super) const Q4_MAX: f64 = 255.0 * Q4;
/// Noise table values are clipped to ±this many of their units.
const NOISE_CLIP: f64 = 127.0;
/// The noise table's unit is 2^−shift grey levels, the finest for which
/// ±127 units still span this many σ. Values are odd multiples of the
/// unit (the centres of bins two units wide), so adding one to a whole grey
/// level never ties when rounding: the noise stays exactly zero-mean.
const NOISE_SPAN_SIGMAS: f64 = 5.0;
/// Finest noise unit: 2^−4 grey level (Q4).
pub(super) const MAX_NOISE_SHIFT: u32 = 4;
/// Fixed-point scale of the per-frame flicker gain (1/256).
pub(super) const FLICKER_Q8: f64 = 256.0;
/// Extra pixels around a robot's box (rounding of the mapped outline).
const BOX_MARGIN_PX: f64 = 1.5;
/// Stream numbers of the seed's independent random streams.
const STREAM_NOISE_TABLE: u64 = 0x0A15E;
const STREAM_FLOOR: u64 = 0xF100;
const STREAM_FRAME: u64 = 0xF4A3E << 20;
/// Line and field jitter draw from their own stream, so that switching them
/// on leaves every other draw of a frame as it was.
const STREAM_LINES: u64 = 0x11E5 << 40;
/// Glare and occluders draw from their own stream too.
const STREAM_ROOM: u64 = 0x400A << 44;

/// g_c = brightness × white balance_c (× cast_c(t) when there is a cast).
fn channel_gain_at(config: &RenderConfig, capture_ns: Nanos) -> [f64; 3] {
    match &config.room.cast {
        None => std::array::from_fn(|c| config.brightness * config.white_balance_bgr[c]),
        Some(cast) => {
            let cast = cast.at(capture_ns);
            std::array::from_fn(|c| config.brightness * config.white_balance_bgr[c] * cast[c])
        }
    }
}

/// Number of bytes of a BGR8 frame of the given size.
pub fn frame_len_bytes(width: u32, height: u32) -> usize {
    width as usize * height as usize * 3
}

/// One sampled pose of a robot's shapes, bed mm.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ShapeSample {
    pub(super) body: [f64; 2],
    /// Each colour's circle centre, indexed by [`PadColour::index`].
    pub(super) pads: [[f64; 2]; PadColour::ALL.len()],
}

/// A robot as drawn in this frame.
#[derive(Debug, Clone)]
pub(super) struct RobotDraw {
    pub(super) samples: [ShapeSample; MAX_MOTION_SAMPLES],
    pub(super) count: usize,
    pub(super) rect: Option<PixelRect>,
    /// d(bed mm)/d(raw px) at the robot, for the per-line shifts.
    pub(super) jacobian: [[f64; 2]; 2],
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
    /// brightness × white balance × cast, per channel, as baked into `base`.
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
        let gradient = config.room.gradient;
        if config.vignetting > 0.0 || gradient.is_some() {
            for v in 0..height {
                for u in 0..width {
                    let (du, dv) = (u as f64 - centre.0, v as f64 - centre.1);
                    let r2 = (du * du + dv * dv) / corner2.max(1.0);
                    let light = gradient.map_or(1.0, |g| g.gain(u as f64, v as f64, width, height));
                    vignette[v * width + u] = ((1.0 - config.vignetting * r2) * light) as f32;
                }
            }
        }
        let channel_gain = channel_gain_at(&config, 0);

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

    /// The parameters the camera was built with.
    pub fn config(&self) -> &RenderConfig {
        &self.config
    }

    /// The camera's pixel map (shareable with other renderers).
    pub fn map(&self) -> &Arc<PixelMap> {
        &self.map
    }

    /// The things on the floor that are not pads.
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

    /// The channel gains of the frame captured at `capture_ns` (the cast
    /// drifts); re-bakes the floor when they changed.
    fn follow_cast(&mut self, capture_ns: Nanos) {
        let gain = channel_gain_at(&self.config, capture_ns);
        if gain != self.channel_gain {
            self.channel_gain = gain;
            self.bake_base();
        }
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
        ShapeSample {
            body: [pose.x_mm, pose.y_mm],
            pads: pad_centres_by_colour(pose, &self.config.pad).map(|p| [p.x_mm, p.y_mm]),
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
        self.follow_cast(capture_ns);
        let (highlights, occluders) = self.place_room(truths, seq);
        let row_shift_max_px = self.draw_row_shifts(seq);
        let [sju, sjv] = self.config.frame_jitter_sigma_px;
        let jitter = [gaussian(sju), gaussian(sjv)];
        let [scu, scv] = self.config.circle_jitter_sigma_px;
        let mut robots = Vec::with_capacity(truths.len());
        let camera = self.config.camera;
        for (draw, &(id, pose, count)) in draws.iter_mut().zip(truths) {
            // Drawn colour by colour, u then v (the order fixes the frame).
            let circle_jitter = PadColour::ALL.map(|_| [gaussian(scu), gaussian(scv)]);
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
            let pad_shift = circle_jitter.map(|d| to_bed([jitter[0] + d[0], jitter[1] + d[1]]));
            for s in &mut draw.samples[..draw.count] {
                for k in 0..2 {
                    s.body[k] += frame_shift[k];
                    for (centre, shift) in s.pads.iter_mut().zip(&pad_shift) {
                        centre[k] += shift[k];
                    }
                }
            }
            let centres = pad_centres_by_colour(pose, &self.config.pad);
            let [yellow, blue] = centres;
            let index = robots.len();
            let circle_r = 0.5 * self.config.pad.circle_diameter_mm;
            let circles = PadColour::ALL.map(|colour| {
                let highlight = highlights
                    .iter()
                    .find(|g| g.robot == index && g.colour == colour);
                circle_truth(
                    &camera,
                    centres[colour.index()],
                    circle_r,
                    &occluders,
                    highlight,
                )
            });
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
                yellow_px: raw(yellow, circle_jitter[PadColour::Yellow.index()]),
                blue_px: raw(blue, circle_jitter[PadColour::Blue.index()]),
                motion_samples: count,
                circles,
            });
            draw.rect = self.robot_rect(draw, row_shift_max_px);
            for occluder in occluders.iter().filter(|o| o.robot == index) {
                let (lo, hi) = occluder.item.bounds_mm();
                let margin = self.edge.extent_px() + BOX_MARGIN_PX;
                if let Some(r) = self.map.raw_rect_of_bed_rect(lo, hi, margin) {
                    draw.rect = Some(draw.rect.map_or(r, |d| d.union(&r)));
                }
            }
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
        let canvas = Canvas {
            map: &self.map,
            vignette: &self.vignette,
            channel_gain: gain,
            config: &self.config,
            edge: &self.edge,
            row_shift_px: &self.row_shift_px,
            width: w,
        };
        for draw in &draws {
            draw_robot(&mut self.clean, draw, &canvas);
        }
        for highlight in &highlights {
            draw_highlight(&mut self.clean, &draws[highlight.robot], highlight, &canvas);
        }
        for occluder in &occluders {
            draw_occluder(&mut self.clean, &occluder.item, &canvas);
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
            highlights,
            occluders,
        }
    }

    /// This frame's highlights and occluders: per robot, in order, from
    /// the room stream of (seed, seq), placed on the circles at
    /// mid-exposure.
    fn place_room(
        &self,
        truths: &[(RobotId, BedPose, usize)],
        seq: u64,
    ) -> (Vec<Highlight>, Vec<Occluder>) {
        let room = &self.config.room;
        let (mut highlights, mut occluders) = (Vec::new(), Vec::new());
        if room.glare.is_none() && room.occlusion.is_none() {
            return (highlights, occluders);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(self.seed, STREAM_ROOM ^ seq));
        let radius_mm = 0.5 * self.config.pad.circle_diameter_mm;
        for (index, &(_, pose, _)) in truths.iter().enumerate() {
            let centres = pad_centres_by_colour(pose, &self.config.pad);
            if let Some(glare) = &room.glare {
                if rng.random_bool(glare.robot_share) {
                    let colour = PadColour::ALL[rng.random_range(0..PadColour::ALL.len())];
                    let [lo, hi] = glare.fraction;
                    let fraction = rng.random_range(lo..=hi);
                    highlights.push(place_highlight(
                        &mut rng,
                        index,
                        colour,
                        centres[colour.index()],
                        radius_mm,
                        fraction,
                        glare.level,
                    ));
                }
            }
            if let Some(occlusion) = &room.occlusion {
                if rng.random_bool(occlusion.robot_share) {
                    let colour = PadColour::ALL[rng.random_range(0..PadColour::ALL.len())];
                    let [lo, hi] = occlusion.fraction;
                    let fraction = rng.random_range(lo..=hi);
                    let shape = occlusion.shapes[rng.random_range(0..occlusion.shapes.len())];
                    let paint = occlusion.colours[rng.random_range(0..occlusion.colours.len())];
                    let item = place_occluder(
                        &mut rng,
                        shape,
                        paint.bgr(),
                        centres[colour.index()],
                        radius_mm,
                        fraction,
                    );
                    occluders.push(Occluder {
                        robot: index,
                        colour,
                        item,
                    });
                }
            }
        }
        (highlights, occluders)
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
