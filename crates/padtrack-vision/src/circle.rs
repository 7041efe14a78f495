//! Finding and measuring one colour circle.
//!
//! 1. **Coarse** ([`CircleFinder::coarse`]): from a seed pixel of the colour,
//!    pixels are classified on demand along chords (WhyCon style: nothing is
//!    classified that the walk does not reach). The midpoint of a horizontal
//!    chord is the centre's u, of a vertical chord through it the centre's v;
//!    two rounds and two diagonal chords give a centre to about half a pixel,
//!    a radius, and a roundness (longest / shortest of four chords).
//! 2. **Sub-pixel** ([`CircleFinder::refine`]): a soft-mask centroid on the
//!    bed. With s the linear colour score (see [`crate::colour`]), s_in and
//!    s_out the local levels inside and just outside the circle (medians of
//!    a few samples), every pixel gets the weight
//!
//!    ```text
//!    w = 1                                   r ≤ r_c − BAND_INNER_PX
//!    w = clamp((s − s_out)/(s_in − s_out))   r_c − BAND_INNER_PX < r ≤ r_c + BAND_OUTER_PX
//!    w = 0                                   beyond
//!    ```
//!
//!    (r from the current centre estimate in raw pixels), so only edge pixels
//!    carry noise, as in the Cramér–Rao analysis of a disc (for radius R,
//!    edge width σ_e, noise σ_n and contrast ΔI the bound is about
//!    (σ_n/ΔI)·√(2σ_e/(√π·R)) px). The centre is
//!
//!    ```text
//!    x̂ = Σ w·A·x / Σ w·A     (A, x: the pixel's bed footprint, crate::map)
//!    ```
//!
//!    i.e. the centroid of the disc *on the bed*, undistorted and
//!    area-weighted, which is the circle's centre. Σ w·A is the circle's area
//!    in mm², checked against the calibration's circle. Its uncertainty
//!    follows from the noise σ_w = σ_s/(s_in − s_out) of the unsaturated
//!    weights: σ_x = σ_w·√(Σ A²(x − x̂)²)/Σ w·A. The pass is repeated around
//!    the new centre until it moves less than [`CONVERGED_PX`].

use std::sync::LazyLock;

use padtrack_geometry::Camera;
use padtrack_types::{BedPoint, ImageBgr8, PadColour, PixelPoint};

use crate::colour::Classifier;
use crate::lanes::{Band, BandSums, CoreSums, Quads, Runs};
use crate::map::BedMap;
use wide::bytemuck::cast;
use wide::{f32x4, i32x4, u8x16};

/// Inner half-width of the soft band, raw pixels: pixels deeper than this
/// inside the estimated edge count fully.
pub const BAND_INNER_PX: f64 = 1.5;
/// Outer half-width of the soft band, raw pixels: pixels farther out count 0.
pub const BAND_OUTER_PX: f64 = 2.0;
/// Radius offset of the ring that samples the outside level, raw pixels.
pub const RING_OFFSET_PX: f64 = 3.0;
/// Samples on the outside ring.
const RING_SAMPLES: usize = 16;
/// Samples of the inside level (one at the centre, a ring of 8).
const INTERIOR_SAMPLES: usize = 9;
/// A centre that moves less than this between passes has converged, raw px.
pub const CONVERGED_PX: f64 = 0.02;
/// A circle's sampled levels (ring and interior samples, colour direction,
/// noise) are reused while the pass centre stays within this of where they
/// were measured, raw px: moving by d changes the plane's level at the
/// centre by only γ·d (≈ 10⁻³·d at 35 % vignetting).
pub const REUSE_LEVELS_MAX_SHIFT_PX: f64 = 0.5;
/// Sub-pixel passes at most per circle.
pub const MAX_PASSES: usize = 4;
/// Non-colour pixels tolerated in a row while walking a chord.
const CHORD_GAP_PX: i32 = 1;
/// Smallest inside-minus-outside hue score accepted (opponent units, see
/// [`crate::colour`]).
pub const MIN_CONTRAST_SCORE: f32 = 12.0;
/// Smallest inside-minus-outside colour difference accepted, grey levels.
pub const MIN_CONTRAST_GREY: f32 = 15.0;
/// A band pixel whose hue score is below −this × the circle's hue contrast
/// is of the opposite colour and gets weight 0.
pub const OPPOSITE_HUE_FRACTION: f32 = 0.08;
/// Smallest contrast-to-noise ratio accepted.
pub const MIN_CONTRAST_TO_NOISE: f32 = 4.0;
/// Fraction of interior samples that must be of the colour.
pub const MIN_INTERIOR_FRACTION: f64 = 0.75;
/// Noise floor of the score in the uncertainty estimate (score units): the
/// 8-bit quantisation, about 1/√12 of a level per channel.
const SCORE_QUANTISATION_SIGMA: f32 = 0.6;
/// Fewest core pixels for an illumination-gradient fit.
const MIN_CORE_PIXELS: f64 = 12.0;
/// MAD → σ for Gaussian noise.
const MAD_TO_SIGMA: f32 = 1.4826;

/// Why a candidate was not taken as a circle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// The circle or its measuring window is cut by the image border.
    Border,
    /// Radius or area far from the calibration's circle.
    Size,
    /// Not round, or the seed is not inside the blob.
    Shape,
    /// Too little colour contrast against the surroundings.
    Contrast,
    /// The interior is not uniformly of the colour.
    Interior,
    /// The centre cannot be mapped through the camera.
    Unmappable,
}

/// The coarse stage's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coarse {
    pub u: f64,
    pub v: f64,
    pub radius_px: f64,
    /// Longest over shortest of four chords (1 for a disc).
    pub roundness: f64,
    /// Bounding box explored, for skipping further seeds (u0, v0, u1, v1).
    pub explored: [i32; 4],
}

/// A measured circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    pub colour: PadColour,
    /// Centre on the bed, mm.
    pub bed: BedPoint,
    /// Centre in raw (distorted) pixels.
    pub raw: PixelPoint,
    /// Standard uncertainty of each bed coordinate, mm.
    pub sigma_mm: f64,
    /// Standard uncertainty of each raw pixel coordinate, px.
    pub sigma_px: f64,
    /// Radius in raw pixels (from the measured area).
    pub radius_px: f64,
    /// Soft-mask area on the bed, mm².
    pub area_mm2: f64,
    /// Soft-mask area in raw pixels.
    pub area_px: f64,
    /// Measured over expected area (1 for the calibration's circle).
    pub area_ratio: f64,
    /// Inside-minus-outside colour score.
    pub contrast: f64,
    /// The levels of the last pass (reusable in the next frame).
    pub levels: Levels,
}

/// The core's illumination plane.
#[derive(Debug, Clone, Copy)]
struct CoreFit {
    /// Score at the centre.
    level: f32,
    /// Gradient of the score relative to `level`, per raw pixel (u, v).
    relative_gradient: [f32; 2],
    /// Residual noise of the score, grey levels (when fitted).
    sigma: Option<f32>,
}

/// A circle's local levels, measured around one centre: the fixed work of
/// a pass (ring and interior samples, their medians, the measuring
/// direction) and the core's residual noise. Reused for a circle that
/// barely moved ([`REUSE_LEVELS_MAX_SHIFT_PX`]); the illumination plane
/// (and with it the inside and outside levels) is fitted on every pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Levels {
    /// Raw centre the levels were measured around, px.
    at: [f64; 2],
    /// Unit measuring direction Δ̂ in BGR.
    dir: [f32; 3],
    /// Score of the interior median colour (reference of the core fit).
    s_ref: f32,
    /// Noise of the interior samples (MAD), used when the core is too small.
    interior_noise: f32,
    /// Scores of the outside ring samples and their offsets from `at`, px.
    ring_scores: [f32; RING_SAMPLES],
    ring_offsets: [[f32; 2]; RING_SAMPLES],
    /// Score at the centre (the core plane's level).
    s_in: f32,
    /// Outside level at the centre's illumination.
    s_out: f32,
    /// Relative illumination gradient per raw px (u, v).
    gradient: [f32; 2],
    /// Residual noise of the score.
    noise: f32,
    /// Inside-minus-outside hue score.
    hue_contrast: f32,
    /// Fraction of interior samples of the colour.
    interior_fraction: f64,
}

impl Levels {
    /// Raw centre the levels were measured around, px.
    pub fn measured_at(&self) -> PixelPoint {
        PixelPoint::new(self.at[0], self.at[1])
    }

    fn usable_at(&self, u: f64, v: f64) -> bool {
        let (du, dv) = (u - self.at[0], v - self.at[1]);
        du * du + dv * dv <= REUSE_LEVELS_MAX_SHIFT_PX * REUSE_LEVELS_MAX_SHIFT_PX
    }
}

/// One sub-pixel pass.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pass {
    bed: [f64; 2],
    area_mm2: f64,
    sigma_mm: f64,
}

/// The pixels of one pass around (uc, vc) with radius r_c, raw px: the
/// band out to r_c + [`BAND_OUTER_PX`] (without the core) as quads of up to
/// four pixels, and the core r < r_c − [`BAND_INNER_PX`] as one run per row.
/// Computed once per pass, four rows at a time, for both the plane fit and
/// the centroid, with the core's pixel-count moments and bed footprint,
/// which depend on the geometry only. One `Disc` serves every pass and
/// circle; its buffers are kept, from frame to frame by a tracker
/// ([`crate::MeasureScratch`]).
#[derive(Debug, Clone, Default)]
pub(crate) struct Disc {
    uc: f64,
    vc: f64,
    r_c: f64,
    r_in: f64,
    /// The band: left and right of the core, whole rows above and below.
    band: Quads,
    /// The core, one run per row.
    core: Runs,
    /// Over the core pixels, (du, dv) from the centre: Σ 1, Σ du, Σ dv,
    /// Σ du², Σ dv².
    core_moments: [f64; 5],
    /// Over the core pixels' bed footprints: Σ A, Σ A·x, Σ A·y.
    core_footprint: [f64; 3],
}

impl Disc {
    /// An empty disc, to be [`Self::set`] (reused by the passes of every
    /// refinement it is handed to).
    pub(crate) fn new() -> Self {
        Self::default()
    }

    /// The disc around (uc, vc), which [`CircleFinder::check_reach`] has
    /// kept inside the image of `width` columns.
    fn set(&mut self, uc: f64, vc: f64, r_c: f64, width: usize, map: &BedMap) {
        let r_out = r_c + BAND_OUTER_PX;
        let r_in = (r_c - BAND_INNER_PX).max(0.0);
        let v0 = ceil_i32(vc - r_out);
        let rows = floor_i32(vc + r_out) - v0 + 1;
        (self.uc, self.vc, self.r_c, self.r_in) = (uc, vc, r_c, r_in);
        // At most ⌈n/4⌉ ≤ n/4 + 1 quads per run of n pixels, two band runs
        // per row within its 2·r_out + 1 pixels; one core run per row.
        let rows_len = usize::try_from(rows).unwrap_or(0);
        let quads_per_row = (0.25 * (2.0 * r_out + 1.0)) as usize + 3;
        let mut band = self.band.writer(rows_len * quads_per_row);
        let mut core = self.core.writer(rows_len);
        // The core's moments, four rows at a time (f32 is ample: they are
        // sums of a few hundred small numbers).
        let mut moments = [f32x4::ZERO; 5];
        let mut footprint = [0f64; 3];
        // Bounds relative to iu = ⌊uc⌋ and lifted by `lift` whole pixels,
        // so that every value truncated below is positive (truncation is
        // then ⌊·⌋): one conversion per bound and lane, no libm. In f32: a
        // pixel within ≈ 10⁻⁴ px of a boundary may fall either way.
        let iu = floor_i32(uc);
        let lift = ceil_i32(r_out) + 2;
        let fu = f32x4::splat((uc - f64::from(iu) + f64::from(lift)) as f32);
        let base = i32x4::splat(iu - lift);
        let one = i32x4::splat(1);
        let dv0 = (f64::from(v0) - vc) as f32;
        let (r_out2, r_in2) = (
            f32x4::splat((r_out * r_out) as f32),
            f32x4::splat((r_in * r_in) as f32),
        );
        let lane = f32x4::new([0.0, 1.0, 2.0, 3.0]);
        let frac_u = f32x4::splat((uc - f64::from(iu)) as f32);
        let floor = |x: f32x4| x.fast_trunc_int();
        let ceil = |x: f32x4| {
            let t = x.fast_trunc_int();
            t - cast::<f32x4, i32x4>(f32x4::from_i32x4(t).simd_lt(x))
        };
        for block in (0..rows).step_by(4) {
            let dv = f32x4::splat(dv0 + block as f32) + lane;
            let dv2 = dv * dv;
            let h_out = (r_out2 - dv2).fast_max(f32x4::ZERO).sqrt();
            let h_in = (r_in2 - dv2).fast_max(f32x4::ZERO).sqrt();
            let in_band: i32x4 = cast(dv2.simd_le(r_out2));
            let in_core: i32x4 = cast(dv2.simd_lt(r_in2));
            let u0 = base + ceil(fu - h_out);
            let u1 = in_band.select(base + floor(fu + h_out) + one, u0);
            let core0 = in_core.select(base + floor(fu - h_in) + one, u1);
            let core1 = in_core.select(base + ceil(fu + h_in), u1);
            // A core thinner than a pixel may round to core1 < core0.
            let thickness = core1 - core0;
            let core1 = core0 + (thickness & thickness.simd_gt(i32x4::ZERO));
            // Σ 1, du, dv, du², dv² over the row's core pixels du = du0 + k,
            // k = 0 … m − 1, in closed form (m = 0 off the core and past the
            // last row).
            let live = lane.simd_lt(f32x4::splat((rows - block) as f32));
            let m = f32x4::from_i32x4(core1 - core0) & live;
            let du0 = f32x4::from_i32x4(core0 - i32x4::splat(iu)) - frac_u;
            let sum_k = f32x4::splat(0.5) * m * (m - f32x4::ONE);
            let sum_k2 = (m - f32x4::ONE) * m * (m + m - f32x4::ONE) * f32x4::splat(1.0 / 6.0);
            moments[0] += m;
            moments[1] += m * du0 + sum_k;
            moments[2] += m * dv;
            moments[3] += m * du0 * du0 + (du0 + du0) * sum_k + sum_k2;
            moments[4] += m * dv2;
            // Each run's du at its first pixel, and the rows' dv.
            let du_at = |x: i32x4| (f32x4::from_i32x4(x - i32x4::splat(iu)) - frac_u).to_array();
            let (du_u0, du_core0, du_core1) = (du_at(u0), du_at(core0), du_at(core1));
            let dv = dv.to_array();
            let [u0, core0, core1, u1] = [u0, core0, core1, u1].map(|x| x.to_array());
            for j in 0..(rows - block).min(4) as usize {
                let v = v0 + block + j as i32;
                let row = v as usize * width;
                let (a, c0, c1, b) = (u0[j], core0[j], core1[j], u1[j]);
                if c0 > a {
                    band.push_run(row + a as usize, (c0 - a) as usize, du_u0[j], dv[j]);
                }
                if b > c1 {
                    band.push_run(row + c1 as usize, (b - c1) as usize, du_core1[j], dv[j]);
                }
                if c1 > c0 {
                    core.push_run(row + c0 as usize, (c1 - c0) as usize, du_core0[j], dv[j]);
                    let (a, ax, ay) = map.span(v as usize, c0 as usize, c1 as usize);
                    footprint[0] += a;
                    footprint[1] += ax;
                    footprint[2] += ay;
                }
            }
        }
        band.finish();
        drop(core);
        self.core_moments = moments.map(|m| f64::from(m.reduce_add()));
        self.core_footprint = footprint;
    }
}

/// Limits the measurement checks against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleLimits {
    /// The calibration's circle radius, mm.
    pub radius_mm: f64,
    /// Accepted relative deviation of the area from π·radius².
    pub area_tolerance: f64,
    /// Accepted relative deviation of the chord radius from the expected.
    pub radius_tolerance: f64,
    /// Largest accepted longest/shortest chord ratio.
    pub max_roundness: f64,
}

/// Finds and measures circles in one image.
#[derive(Debug, Clone, Copy)]
pub struct CircleFinder<'a> {
    pub data: &'a [u8],
    pub width: i32,
    pub height: i32,
    pub classifier: &'a Classifier,
    pub map: &'a BedMap,
    pub camera: &'a Camera,
    pub limits: CircleLimits,
}

/// ⌊x⌋ without a libm call (baseline x86-64 has no rounding instruction).
#[inline(always)]
fn floor_i32(x: f64) -> i32 {
    let t = x as i32;
    if f64::from(t) > x { t - 1 } else { t }
}

/// ⌈x⌉ without a libm call.
#[inline(always)]
fn ceil_i32(x: f64) -> i32 {
    let t = x as i32;
    if f64::from(t) < x { t + 1 } else { t }
}

/// Nearest integer (halves up) without a libm call.
#[inline(always)]
fn round_i32(x: f64) -> i32 {
    floor_i32(x + 0.5)
}

/// Unit directions of the ring samples: `n` angles from `phase`.
fn directions<const N: usize>(phase: f64) -> [(f64, f64); N] {
    std::array::from_fn(|k| {
        let phi = phase + std::f64::consts::TAU * k as f64 / N as f64;
        (phi.cos(), phi.sin())
    })
}

/// Unit directions of the outside ring and of the interior ring.
type RingDirections = (
    [(f64, f64); RING_SAMPLES],
    [(f64, f64); INTERIOR_SAMPLES - 1],
);

static RING_DIRECTIONS: LazyLock<RingDirections> =
    LazyLock::new(|| (directions(0.0), directions(std::f64::consts::PI / 8.0)));

impl<'a> CircleFinder<'a> {
    pub fn new(
        image: &'a ImageBgr8,
        classifier: &'a Classifier,
        map: &'a BedMap,
        camera: &'a Camera,
        limits: CircleLimits,
    ) -> Self {
        Self {
            data: image.data(),
            width: image.width() as i32,
            height: image.height() as i32,
            classifier,
            map,
            camera,
            limits,
        }
    }

    #[inline(always)]
    fn bgr(&self, u: i32, v: i32) -> (u8, u8, u8) {
        let i = 3 * (v as usize * self.width as usize + u as usize);
        (self.data[i], self.data[i + 1], self.data[i + 2])
    }

    #[inline(always)]
    fn inside(&self, u: i32, v: i32) -> bool {
        u >= 0 && v >= 0 && u < self.width && v < self.height
    }

    /// Whether pixel (u, v), inside the image, is of the colour.
    #[inline(always)]
    pub fn is(&self, colour: PadColour, u: i32, v: i32) -> bool {
        let (b, g, r) = self.bgr(u, v);
        self.classifier.is(colour, b, g, r)
    }

    /// Expected circle radius in raw pixels at a pixel.
    pub fn expected_radius_px(&self, u: i32, v: i32) -> f64 {
        let u = u.clamp(0, self.width - 1) as usize;
        let v = v.clamp(0, self.height - 1) as usize;
        let mm = self.map.mm_per_px(u, v);
        if mm > 0.0 {
            self.limits.radius_mm / mm
        } else {
            0.0
        }
    }

    /// Steps from (u0, v0) along (du, dv) while the colour lasts (bridging
    /// gaps of [`CHORD_GAP_PX`]); returns the last step of the colour, or
    /// `Err` if the walk reached the border or went past `max` steps.
    fn run(
        &self,
        colour: PadColour,
        u0: i32,
        v0: i32,
        du: i32,
        dv: i32,
        max: i32,
    ) -> Result<i32, Reject> {
        let mut last = 0;
        let mut k = 1;
        while k - last <= CHORD_GAP_PX + 1 {
            if k > max {
                return Err(Reject::Size);
            }
            let (u, v) = (u0 + k * du, v0 + k * dv);
            if !self.inside(u, v) {
                return Err(Reject::Border);
            }
            if self.is(colour, u, v) {
                last = k;
            }
            k += 1;
        }
        Ok(last)
    }

    /// The coarse stage from a seed pixel of the colour.
    pub fn coarse(&self, colour: PadColour, u0: i32, v0: i32) -> Result<Coarse, Reject> {
        let r_exp = self.expected_radius_px(u0, v0);
        let max = ceil_i32(2.0 * r_exp * (1.0 + self.limits.radius_tolerance)) + 2;
        let mut explored = [u0, v0, u0, v0];
        let mut grow = |u: i32, v: i32| {
            explored[0] = explored[0].min(u);
            explored[1] = explored[1].min(v);
            explored[2] = explored[2].max(u);
            explored[3] = explored[3].max(v);
        };
        // Two rounds of horizontal then vertical chords.
        let (mut uc, mut vc) = (u0, v0);
        let (mut cu, mut cv) = (f64::from(u0), f64::from(v0));
        let mut chord_h = 0.0;
        let mut chord_v = 0.0;
        for _ in 0..2 {
            let l = self.run(colour, uc, vc, -1, 0, max)?;
            let r = self.run(colour, uc, vc, 1, 0, max)?;
            grow(uc - l, vc);
            grow(uc + r, vc);
            cu = f64::from(uc) + 0.5 * f64::from(r - l);
            chord_h = f64::from(l + r + 1);
            uc = round_i32(cu);
            if !self.is(colour, uc, vc) {
                return Err(Reject::Shape);
            }
            let t = self.run(colour, uc, vc, 0, -1, max)?;
            let b = self.run(colour, uc, vc, 0, 1, max)?;
            grow(uc, vc - t);
            grow(uc, vc + b);
            cv = f64::from(vc) + 0.5 * f64::from(b - t);
            chord_v = f64::from(t + b + 1);
            vc = round_i32(cv);
            if !self.is(colour, uc, vc) {
                return Err(Reject::Shape);
            }
        }
        let diag_max = ceil_i32(f64::from(max) / std::f64::consts::SQRT_2) + 1;
        let a = self.run(colour, uc, vc, 1, 1, diag_max)?;
        let b = self.run(colour, uc, vc, -1, -1, diag_max)?;
        let c = self.run(colour, uc, vc, 1, -1, diag_max)?;
        let d = self.run(colour, uc, vc, -1, 1, diag_max)?;
        let chord_d1 = f64::from(a + b + 1) * std::f64::consts::SQRT_2;
        let chord_d2 = f64::from(c + d + 1) * std::f64::consts::SQRT_2;
        let chords = [chord_h, chord_v, chord_d1, chord_d2];
        let longest = chords.iter().copied().fold(0.0, f64::max);
        let shortest = chords.iter().copied().fold(f64::INFINITY, f64::min);
        let radius_px = 0.125 * chords.iter().sum::<f64>();
        let r_exp = self.expected_radius_px(uc, vc);
        let coarse = Coarse {
            u: cu,
            v: cv,
            radius_px,
            roundness: longest / shortest.max(1.0),
            explored,
        };
        if (radius_px - r_exp).abs() > self.limits.radius_tolerance * r_exp {
            return Err(Reject::Size);
        }
        if coarse.roundness > self.limits.max_roundness {
            return Err(Reject::Shape);
        }
        Ok(coarse)
    }

    /// Sub-pixel measurement starting from a centre and radius in raw px;
    /// `prior` levels (of the same circle in an earlier frame) are used
    /// instead of re-measuring while the centre is within
    /// [`REUSE_LEVELS_MAX_SHIFT_PX`] of where they were measured.
    pub fn refine(
        &self,
        colour: PadColour,
        u: f64,
        v: f64,
        radius_px: f64,
        prior: Option<&Levels>,
    ) -> Result<Circle, Reject> {
        self.refine_in(&mut Disc::new(), colour, u, v, radius_px, prior)
    }

    /// [`Self::refine`] with a caller's (reused) [`Disc`].
    pub(crate) fn refine_in(
        &self,
        disc: &mut Disc,
        colour: PadColour,
        u: f64,
        v: f64,
        radius_px: f64,
        prior: Option<&Levels>,
    ) -> Result<Circle, Reject> {
        let (mut u, mut v, mut r) = (u, v, radius_px);
        let mut last = None;
        // Kept in place across passes (a `Levels` is a few hundred bytes).
        let mut levels: Option<Levels> = None;
        for _ in 0..MAX_PASSES {
            self.check_reach(u, v, r)?;
            disc.set(u, v, r, self.width as usize, self.map);
            let pass_levels: &Levels = match prior {
                Some(l) if l.usable_at(u, v) => {
                    let l = levels.insert(*l);
                    self.fit_plane(l, disc, false)?;
                    l
                }
                _ => levels.insert(self.levels(colour, disc)?),
            };
            let pass = self.pass(colour, disc, pass_levels)?;
            let raw = self
                .camera
                .bed_to_raw(BedPoint::new(pass.bed[0], pass.bed[1]))
                .map_err(|_| Reject::Unmappable)?;
            if !raw.u.is_finite()
                || !raw.v.is_finite()
                || !self.inside(round_i32(raw.u), round_i32(raw.v))
            {
                return Err(Reject::Unmappable);
            }
            // √(du² + dv²) rather than libm's hypot (no overflow here: px).
            let (du, dv) = (raw.u - u, raw.v - v);
            let shift = (du * du + dv * dv).sqrt();
            let mm = self
                .map
                .mm_per_px(round_i32(raw.u) as usize, round_i32(raw.v) as usize);
            if mm.is_nan() || mm <= 0.0 {
                return Err(Reject::Unmappable);
            }
            let r_new = (pass.area_mm2.max(0.0) / std::f64::consts::PI).sqrt() / mm;
            (u, v, r) = (raw.u, raw.v, r_new);
            last = Some((pass, raw, mm));
            if shift < CONVERGED_PX {
                break;
            }
            if shift > radius_px {
                // The blob is not where the seed said: not a circle here.
                return Err(Reject::Shape);
            }
        }
        let (Some((pass, raw, mm)), Some(levels)) = (last, levels) else {
            return Err(Reject::Shape);
        };
        let expected_area = std::f64::consts::PI * self.limits.radius_mm * self.limits.radius_mm;
        let area_ratio = pass.area_mm2 / expected_area;
        if (area_ratio - 1.0).abs() > self.limits.area_tolerance {
            return Err(Reject::Size);
        }
        if levels.interior_fraction < MIN_INTERIOR_FRACTION {
            return Err(Reject::Interior);
        }
        Ok(Circle {
            colour,
            bed: BedPoint::new(pass.bed[0], pass.bed[1]),
            raw,
            sigma_mm: pass.sigma_mm,
            sigma_px: pass.sigma_mm / mm,
            radius_px: r,
            area_mm2: pass.area_mm2,
            area_px: pass.area_mm2 / (mm * mm),
            area_ratio,
            contrast: f64::from(levels.s_in - levels.s_out),
            levels,
        })
    }

    /// The BGR of the pixels nearest (u + ρ·d.0, v + ρ·d.1) for each
    /// direction d, and their offsets from (u, v).
    #[inline(always)]
    fn ring<const N: usize>(
        &self,
        u: f64,
        v: f64,
        rho: f64,
        directions: &[(f64, f64); N],
    ) -> ([[u8; 3]; N], [[f32; 2]; N]) {
        let mut samples = [[0u8; 3]; N];
        let mut offsets = [[0f32; 2]; N];
        for ((d, slot), off) in directions
            .iter()
            .zip(samples.iter_mut())
            .zip(offsets.iter_mut())
        {
            let pu = round_i32(u + rho * d.0);
            let pv = round_i32(v + rho * d.1);
            let (b, g, r) = self.bgr(pu, pv);
            *slot = [b, g, r];
            *off = [(f64::from(pu) - u) as f32, (f64::from(pv) - v) as f32];
        }
        (samples, offsets)
    }

    /// Least-squares plane s ≈ s₀ + g·(p − c) over the core pixels
    /// (|p − c| < r_in) of the disc, in the measuring direction `dir`; its
    /// residual noise too when `NOISE` (that needs Σ s², a fifth of the loop).
    fn core_fit<const NOISE: bool>(
        &self,
        dir: &[f32; 3],
        s_ref: f32,
        disc: &Disc,
    ) -> Option<CoreFit> {
        let [n, su, sv, suu, svv] = disc.core_moments;
        let mut sums = CoreSums::new(dir, s_ref);
        sums.add::<NOISE>(self.data, &disc.core);
        // Sums of s′ = s − s_ref (the regression below is shift-invariant
        // but for the level).
        let [ss, ssu, ssv, sss] = sums.totals();
        if n < MIN_CORE_PIXELS {
            return None;
        }
        // Centred regression (the cross term Σ du·dv vanishes on a disc).
        let (mu, mv, ms) = (su / n, sv / n, ss / n);
        let cuu = suu - n * mu * mu;
        let cvv = svv - n * mv * mv;
        let csu = ssu - n * ms * mu;
        let csv = ssv - n * ms * mv;
        let css = sss - n * ms * ms;
        if !(cuu > 0.0 && cvv > 0.0) {
            return None;
        }
        let (gu, gv) = (csu / cuu, csv / cvv);
        let level = ms - gu * mu - gv * mv + f64::from(s_ref);
        if level.is_nan() || level <= 0.0 {
            return None;
        }
        let residual = (css - gu * csu - gv * csv).max(0.0) / (n - 3.0);
        Some(CoreFit {
            level: level as f32,
            relative_gradient: [(gu / level) as f32, (gv / level) as f32],
            sigma: NOISE.then(|| residual.sqrt() as f32),
        })
    }

    /// Whether a pass around (uc, vc) with radius r_c stays in the image.
    fn check_reach(&self, uc: f64, vc: f64, r_c: f64) -> Result<(), Reject> {
        let reach = r_c + RING_OFFSET_PX + 1.0;
        if uc - reach < 0.0
            || vc - reach < 0.0
            || uc + reach > f64::from(self.width - 1)
            || vc + reach > f64::from(self.height - 1)
        {
            return Err(Reject::Border);
        }
        Ok(())
    }

    /// Measures the local levels around (uc, vc) (inside the image: see
    /// [`Self::check_reach`]).
    fn levels(&self, colour: PadColour, disc: &Disc) -> Result<Levels, Reject> {
        let (uc, vc, r_c, r_in) = (disc.uc, disc.vc, disc.r_c, disc.r_in);
        // Local colours inside and outside (per-channel medians: robust to
        // the neighbouring circle or clutter touching the ring).
        let (ring_dirs, interior_dirs) = &*RING_DIRECTIONS;
        let (ring, ring_offsets) = self.ring(uc, vc, r_c + RING_OFFSET_PX, ring_dirs);
        let (interior_ring, _) = self.ring(uc, vc, 0.5 * r_in, interior_dirs);
        let mut interior = [[0u8; 3]; INTERIOR_SAMPLES];
        let (b, g, r) = self.bgr(round_i32(uc), round_i32(vc));
        interior[0] = [b, g, r];
        interior[1..].copy_from_slice(&interior_ring);
        let inside = interior
            .iter()
            .filter(|p| self.classifier.is(colour, p[0], p[1], p[2]))
            .count();
        let c_out = channel_medians(&ring);
        let c_in = channel_medians(&interior);
        // The measuring direction: inside minus outside colour, unit length,
        // so the score is in grey levels and its contrast is |Δ|.
        let delta: [f32; 3] = std::array::from_fn(|c| f32::from(c_in[c]) - f32::from(c_out[c]));
        let delta_norm = delta.iter().map(|d| d * d).sum::<f32>().sqrt();
        let test = self.classifier.test(colour);
        let hue_contrast =
            test.score(c_in[0], c_in[1], c_in[2]) - test.score(c_out[0], c_out[1], c_out[2]);
        if delta_norm.is_nan()
            || delta_norm < MIN_CONTRAST_GREY
            || hue_contrast.is_nan()
            || hue_contrast < MIN_CONTRAST_SCORE
        {
            return Err(Reject::Contrast);
        }
        let dir: [f32; 3] = std::array::from_fn(|c| delta[c] / delta_norm);
        let project = |p: &[u8; 3]| {
            dir[0] * f32::from(p[0]) + dir[1] * f32::from(p[1]) + dir[2] * f32::from(p[2])
        };
        let s_ref = project(&c_in);
        let interior_noise = {
            let dev = interior.map(|p| (project(&p) - s_ref).abs());
            MAD_TO_SIGMA * median_f32(&dev)
        };
        let mut levels = Levels {
            at: [uc, vc],
            dir,
            s_ref,
            interior_noise,
            ring_scores: ring.map(|p| project(&p)),
            ring_offsets,
            s_in: 0.0,
            s_out: 0.0,
            gradient: [0.0; 2],
            noise: 0.0,
            hue_contrast,
            interior_fraction: inside as f64 / INTERIOR_SAMPLES as f64,
        };
        self.fit_plane(&mut levels, disc, true)?;
        Ok(levels)
    }

    /// The illumination plane of the current frame: fits the disc's core
    /// and sets the inside and outside levels, the gradient and,
    /// when `refit_noise`, the noise (else the noise measured with the
    /// reused levels stays: it only scales the reported uncertainty and
    /// the contrast-to-noise check, never the centre).
    fn fit_plane(&self, levels: &mut Levels, disc: &Disc, refit_noise: bool) -> Result<(), Reject> {
        // The illumination gradient across the circle (vignetting, lamps)
        // from the fully covered core, so that edge pixels are compared with
        // the levels *at their place*: without it the centre is pulled
        // toward the brighter side by ≈ 2·γ·R (0.03 px at 30 % vignetting).
        let core = if refit_noise {
            self.core_fit::<true>(&levels.dir, levels.s_ref, disc)
        } else {
            self.core_fit::<false>(&levels.dir, levels.s_ref, disc)
        };
        let (s_in, gradient, noise) = match core {
            Some(fit) => (
                fit.level,
                fit.relative_gradient,
                fit.sigma.unwrap_or(levels.noise),
            ),
            None => (levels.s_ref, [0.0; 2], levels.interior_noise),
        };
        let noise = noise.max(SCORE_QUANTISATION_SIGMA);
        // Outside level: ring samples brought to the centre's illumination.
        let mut outside = [0f32; RING_SAMPLES];
        for ((o, s), d) in outside
            .iter_mut()
            .zip(levels.ring_scores.iter())
            .zip(levels.ring_offsets.iter())
        {
            *o = s * (1.0 - gradient[0] * d[0] - gradient[1] * d[1]);
        }
        let s_out = median16_f32(&outside);
        let contrast = s_in - s_out;
        if contrast.is_nan()
            || contrast < MIN_CONTRAST_GREY
            || contrast < MIN_CONTRAST_TO_NOISE * noise
        {
            return Err(Reject::Contrast);
        }
        levels.s_in = s_in;
        levels.s_out = s_out;
        levels.gradient = gradient;
        levels.noise = noise;
        Ok(())
    }

    /// One soft-mask centroid pass over the disc with the given levels.
    fn pass(&self, colour: PadColour, disc: &Disc, levels: &Levels) -> Result<Pass, Reject> {
        let (uc, vc) = (disc.uc, disc.vc);
        let Levels {
            dir,
            s_out,
            gradient,
            noise,
            hue_contrast,
            ..
        } = *levels;
        let test = self.classifier.test(colour);
        let inv = 1.0 / (levels.s_in - s_out);
        // Reference bed point near the centre keeps the sums well
        // conditioned; rounded to f32 so the f32 band loop and the f64 core
        // spans share it exactly.
        let (ru, rv) = (round_i32(uc) as usize, round_i32(vc) as usize);
        let [xc, yc] = self.map.pixel_bed(ru, rv).ok_or(Reject::Unmappable)?;
        let (xr, yr) = (xc as f32, yc as f32);
        let (xc, yc) = (f64::from(xr), f64::from(yr));
        let band = Band {
            weight_dir: dir.map(|d| d * inv),
            weight_offset: s_out * inv,
            hue: test.coefficients(),
            opposite_limit: -OPPOSITE_HUE_FRACTION * hue_contrast,
            xr,
            yr,
        };

        let mut acc = BandSums::default();
        band.add(
            self.data,
            &self.map.footprints(),
            &disc.band,
            gradient,
            &mut acc,
        );
        // The core counts fully: its footprint sums, about the reference.
        let [a, ax, ay] = disc.core_footprint;
        let (mut w_sum, mut mx, mut my) = (a, ax - xc * a, ay - yc * a);
        let [band_w, band_mx, band_my, q] = acc.totals();
        w_sum += band_w;
        mx += band_mx;
        my += band_my;
        if w_sum.is_nan() || w_sum <= 0.0 {
            return Err(Reject::Contrast);
        }
        let sigma_w = f64::from(noise * inv);
        let sigma_mm = sigma_w * (0.5 * q).sqrt() / w_sum;
        Ok(Pass {
            bed: [xc + mx / w_sum, yc + my / w_sum],
            area_mm2: w_sum,
            sigma_mm,
        })
    }
}

/// Inputs of the sorting network: the ring's sample count.
const NETWORK_INPUTS: usize = RING_SAMPLES;
/// Comparators of Batcher's odd–even merge sort of 16 inputs.
const NETWORK_COMPARATORS: usize = 63;

/// Batcher's odd–even merge sort network for [`NETWORK_INPUTS`] inputs, as
/// (lower, upper) index pairs: applying `min`/`max` to every pair in order
/// sorts any input. Branch-free, so it works lane-wise on SIMD vectors.
const SORTING_NETWORK: [(u8, u8); NETWORK_COMPARATORS] = {
    let n = NETWORK_INPUTS;
    let mut pairs = [(0u8, 0u8); NETWORK_COMPARATORS];
    let mut count = 0;
    let mut p = 1;
    while p < n {
        let mut k = p;
        while k > 0 {
            let mut j = k % p;
            while j + k < n {
                let mut i = 0;
                while i < k && i + j + k < n {
                    if (i + j) / (2 * p) == (i + j + k) / (2 * p) {
                        pairs[count] = ((i + j) as u8, (i + j + k) as u8);
                        count += 1;
                    }
                    i += 1;
                }
                j += 2 * k;
            }
            k /= 2;
        }
        p *= 2;
    }
    assert!(count == NETWORK_COMPARATORS);
    pairs
};

/// Sorts 16 vectors lane-wise (each lane is one channel of every sample).
#[inline(always)]
fn sort_lanes(v: &mut [u8x16; NETWORK_INPUTS]) {
    for &(a, b) in &SORTING_NETWORK {
        let (x, y) = (v[a as usize], v[b as usize]);
        v[a as usize] = x.min(y);
        v[b as usize] = x.max(y);
    }
}

/// Per-channel medians (element ⌊n/2⌋ in sorted order) of up to 16 BGR
/// samples, all three channels at once.
fn channel_medians(samples: &[[u8; 3]]) -> [u8; 3] {
    // Missing samples are +∞ (255) so that they sort last.
    let mut v = [u8x16::splat(u8::MAX); NETWORK_INPUTS];
    for (slot, p) in v.iter_mut().zip(samples) {
        let mut lanes = [u8::MAX; 16];
        lanes[..3].copy_from_slice(p);
        *slot = u8x16::new(lanes);
    }
    sort_lanes(&mut v);
    let m = v[samples.len().min(NETWORK_INPUTS) / 2].to_array();
    [m[0], m[1], m[2]]
}

/// The median (element ⌊n/2⌋ in sorted order) of 16 floats; NaN if any is.
///
/// By ranks, four candidates at a time: the sorted element ⌊n/2⌋ is the
/// largest value with at most ⌊n/2⌋ values below it (ties included), which
/// takes 64 four-lane comparisons and no data-dependent branch.
fn median16_f32(values: &[f32; NETWORK_INPUTS]) -> f32 {
    let candidates: [f32x4; 4] = std::array::from_fn(|m| {
        let mut block = [0f32; 4];
        block.copy_from_slice(&values[4 * m..4 * m + 4]);
        f32x4::new(block)
    });
    if candidates.iter().any(|c| c.is_nan().any()) {
        return f32::NAN;
    }
    // Per candidate lane: minus the count of values below it (a true lane
    // mask is −1 as an integer).
    let mut below = [i32x4::ZERO; 4];
    for &x in values {
        let x = f32x4::splat(x);
        for (b, c) in below.iter_mut().zip(&candidates) {
            *b += cast::<f32x4, i32x4>(x.simd_lt(*c));
        }
    }
    let most_below = i32x4::splat(-((NETWORK_INPUTS / 2) as i32) - 1);
    let lowest = f32x4::splat(f32::NEG_INFINITY);
    let best = below
        .iter()
        .zip(&candidates)
        .map(|(b, c)| cast::<i32x4, f32x4>(b.simd_gt(most_below)).select(*c, lowest))
        .fold(lowest, f32x4::max);
    best.to_array()
        .into_iter()
        .fold(f32::NEG_INFINITY, f32::max)
}

/// The median (element ⌊n/2⌋ in sorted order) of a few floats, by ranks;
/// NaN if a value is NaN.
fn median_f32<const N: usize>(values: &[f32; N]) -> f32 {
    let mid = N / 2;
    for (i, &x) in values.iter().enumerate() {
        let below = values.iter().filter(|&&y| y < x).count();
        let equal_before = values[..i].iter().filter(|&&y| y == x).count();
        if below + equal_before == mid {
            return x;
        }
    }
    f32::NAN
}

#[cfg(test)]
mod network_tests {
    use super::*;

    #[test]
    fn integer_rounding_matches_libm() {
        for i in -4000..4000 {
            let x = f64::from(i) * 0.137 + 0.25 * f64::from(i % 3);
            assert_eq!(floor_i32(x), x.floor() as i32, "{x}");
            assert_eq!(ceil_i32(x), x.ceil() as i32, "{x}");
            assert_eq!(round_i32(x), (x + 0.5).floor() as i32, "{x}");
        }
        for x in [0.5, -0.5, 1.5, 2.5, -2.5, 767.0, -0.0, 1e6, -1e6] {
            assert_eq!(floor_i32(x), x.floor() as i32, "{x}");
            assert_eq!(ceil_i32(x), x.ceil() as i32, "{x}");
        }
        assert_eq!(floor_i32(f64::NAN), 0);
    }

    #[test]
    fn disc_quads_are_the_band_and_core_pixels() {
        use crate::lanes::Records;
        use std::collections::HashMap;
        let mut state = 99u32;
        let mut next = || {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12345);
            f64::from(state >> 8) / f64::from(1u32 << 24)
        };
        // Bounds are computed in f32: pixels this close to a boundary may
        // fall either way, px.
        const SLACK_PX: f64 = 1e-3;
        const WIDTH: usize = 768;
        let map = BedMap::new(&Camera::default()).expect("map");
        let mut disc = Disc::new();
        for _ in 0..400 {
            let (uc, vc, r_c) = (40.0 + 600.0 * next(), 40.0 + 400.0 * next(), 25.0 * next());
            disc.set(uc, vc, r_c, WIDTH, &map);
            let r_out = r_c + BAND_OUTER_PX;
            let r_in = (r_c - BAND_INNER_PX).max(0.0);
            assert_eq!(disc.band.as_slice().len() % 2, 0);
            let by_pixel = |records: &Records| -> HashMap<usize, (f32, f32)> {
                let pixels = records.pixels().into_iter();
                pixels.map(|(k, du, dv)| (k, (du, dv))).collect()
            };
            let (band, core) = (by_pixel(&disc.band), by_pixel(&disc.core));
            // No pixel twice, none in both.
            assert_eq!(band.len(), disc.band.pixels().len());
            assert_eq!(core.len(), disc.core.pixels().len());
            let (mut n, mut area) = (0.0, 0.0);
            let v_range = (vc - r_out - 2.0) as i32..(vc + r_out + 3.0) as i32;
            for v in v_range {
                let dv = f64::from(v) - vc;
                for u in (uc - r_out - 2.0) as i32..(uc + r_out + 3.0) as i32 {
                    let du = f64::from(u) - uc;
                    let r = (du * du + dv * dv).sqrt();
                    let k = v as usize * WIDTH + u as usize;
                    let (in_band, in_core) = (band.get(&k), core.get(&k));
                    let case = format!("{uc} {vc} {r_c} u {u} v {v}");
                    if (r - r_out).abs() > SLACK_PX && (r - r_in).abs() > SLACK_PX {
                        assert_eq!(in_core.is_some(), r < r_in, "core {case}");
                        assert_eq!(in_band.is_some(), r <= r_out && r >= r_in, "band {case}");
                    }
                    assert!(!(in_band.is_some() && in_core.is_some()), "both {case}");
                    if let Some(&(qu, qv)) = in_band.or(in_core) {
                        assert!((f64::from(qu) - du).abs() < 1e-4, "du {case}");
                        assert!((f64::from(qv) - dv).abs() < 1e-4, "dv {case}");
                    }
                    if in_core.is_some() {
                        n += 1.0;
                        area += map.pixel_area(u as usize, v as usize);
                    }
                }
            }
            // The core's moments and footprint are those of its pixels.
            assert_eq!(disc.core_moments[0], n);
            assert!((disc.core_footprint[0] - area).abs() < 1e-6 * area.max(1.0));
        }
    }

    #[test]
    fn sorting_network_sorts_and_medians_match_sorting() {
        let mut state = 12345u32;
        let mut next = || {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (state >> 16) as u8
        };
        for n in [9usize, 16] {
            for _ in 0..200 {
                let samples: Vec<[u8; 3]> = (0..n).map(|_| [next(), next() % 7, next()]).collect();
                let m = channel_medians(&samples);
                for c in 0..3 {
                    let mut v: Vec<u8> = samples.iter().map(|p| p[c]).collect();
                    v.sort_unstable();
                    assert_eq!(m[c], v[n / 2]);
                }
            }
        }
        for _ in 0..200 {
            let v: [f32; 16] = std::array::from_fn(|_| f32::from(next()) - 100.0);
            let mut sorted = v;
            sorted.sort_by(f32::total_cmp);
            assert_eq!(median16_f32(&v), sorted[8]);
        }
        let mut v = [1.0f32; 16];
        v[3] = f32::NAN;
        assert!(median16_f32(&v).is_nan());
    }
}
