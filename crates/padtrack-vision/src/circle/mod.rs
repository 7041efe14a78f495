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
//!
//! 3. **Partial** ([`CircleFinder::partial`]): a circle that failed the
//!    full measurement (covered in part, or cut by the image border) is
//!    fitted from its visible boundary with the known radius (RANSAC, then
//!    least squares on the bed) and kept only when the fit is well
//!    conditioned; its [`Circle::visible_fraction`] is below 1.
//!
//! Glare (near-white pixels, [`GLARE_MIN_CHANNEL_LEVEL`]) is left out:
//! chords bridge it, interior samples of glare (and of its rim: no darker
//! than the pad in any channel) are not counted, and in a circle with
//! glare the plane fit skips glare and rim pixels
//! ([`GLARE_RIM_MIN_CHANNEL_LEVEL`]) and band pixels of either get the
//! weight of the current circle model instead of their colour's.
//!
//! The stages live along those seams: [`chord`] (the coarse walk),
//! [`disc`] (the per-pass disc rasteriser), [`refine`] (levels, the
//! illumination plane, the soft-mask centroid), [`partial`] (the
//! visible-boundary fit), [`median`] (the branch-free medians of the
//! ring samples) and [`uncertainty`] (each centre's covariance and the
//! pose's).

mod chord;
mod disc;
mod edge_fit;
mod median;
mod partial;
mod refine;
pub mod uncertainty;

use padtrack_geometry::Camera;
use padtrack_types::{BedPoint, ImageBgr8, PadColour, PixelPoint};

use crate::colour::Classifier;
use crate::map::BedMap;

pub(crate) use disc::Disc;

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
/// A pixel whose smallest channel reaches this grey level is whitened:
/// of no pad colour, far brighter in every channel than either pad's
/// weakest one (≈ 40 and 30 grey levels on the realistic palette, 52 at
/// +30 % brightness or a 25 % cast) and than the robots' dark body; a pad
/// pixel blended with about 30 % white reaches it. Whitened pixels next to
/// near-white ones ([`GLARE_PEAK_MIN_CHANNEL_LEVEL`]) are glare and are
/// left out of the measurement.
pub const GLARE_MIN_CHANNEL_LEVEL: u8 = 100;
/// A run of whitened pixels is glare only if one of them is near-white,
/// with its smallest channel at least this (a light floor, ≈ 110–145 at
/// its lightest, is not).
pub const GLARE_PEAK_MIN_CHANNEL_LEVEL: u8 = 170;
/// In a circle with glare, a pixel whose smallest channel reaches this
/// grey level is the highlight's rim, the pad blended with white: brighter
/// in every channel than the pad, the dark body or any blend of the two
/// (smallest channels ≈ 30–52, see [`GLARE_MIN_CHANNEL_LEVEL`]), yet short
/// of whitened. Like glare it is left out of the illumination plane's fit
/// (on one side of the core it tilts the plane, and with it every band
/// weight) and gets the model's weight in the band.
pub const GLARE_RIM_MIN_CHANNEL_LEVEL: u8 = 70;
/// Non-colour pixels a walk across a circle bridges.
const WALK_GAP_PX: i32 = 1;
/// Whitened pixels a walk bridges before it meets a near-white one (the
/// rim where a highlight blends into the pad); a longer run without one is
/// a light floor, and the walk stops in it. Three: a chord through the
/// edge of a highlight may cross four whitened pixels of which none is
/// near-white before the pad resumes (after the one non-colour pixel of
/// [`WALK_GAP_PX`]); a light floor's run is longer.
const WALK_RIM_PX: i32 = 3;

/// Whether a pixel is whitened (see [`GLARE_MIN_CHANNEL_LEVEL`]).
#[inline(always)]
pub(crate) fn is_glare(b: u8, g: u8, r: u8) -> bool {
    b.min(g).min(r) >= GLARE_MIN_CHANNEL_LEVEL
}

/// A walk from inside a circle outward, one pixel per step: it goes on
/// while the colour lasts, bridging gaps of [`WALK_GAP_PX`] other pixels
/// and runs of whitened pixels that reach a near-white one within
/// [`WALK_RIM_PX`]: a highlight on the pad hides its colour, not its
/// extent. A whitened run that ends the walk is glare at
/// the pad's edge (a highlight is where the glossy pad is) if it holds a
/// near-white pixel, and the walk ends where it ends; otherwise (a light
/// floor) and for a run that goes on to the walk's limit, the walk ends at
/// its last pixel of the colour.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Walk {
    /// Last step of the colour.
    last: i32,
    /// Last step of the colour or whitened.
    reach: i32,
    /// Whether the run since `last` holds a near-white pixel.
    peak: bool,
    /// Whether glare was bridged between pixels of the colour.
    bridged: bool,
}

impl Walk {
    /// A walk whose steps up to `last` were all of the colour or bridged
    /// non-colour gaps with no whitened pixel among them (see
    /// [`CircleFinder::run`]'s plain loop).
    #[inline(always)]
    pub(crate) fn after(last: i32) -> Self {
        Self {
            last,
            reach: last,
            peak: false,
            bridged: false,
        }
    }

    /// Whether step `k` is still to be looked at.
    #[inline(always)]
    pub(crate) fn goes_on(&self, k: i32) -> bool {
        k - self.reach <= WALK_GAP_PX + 1
            && (self.peak || k - self.last <= WALK_GAP_PX + 1 + WALK_RIM_PX)
    }

    /// Step `k`: a pixel of the colour or not, and its BGR.
    #[inline(always)]
    pub(crate) fn step(&mut self, k: i32, of_colour: bool, b: u8, g: u8, r: u8) {
        if of_colour {
            self.bridged |= self.peak;
            (self.last, self.reach, self.peak) = (k, k, false);
        } else if is_glare(b, g, r) {
            self.reach = k;
            self.peak |= b.min(g).min(r) >= GLARE_PEAK_MIN_CHANNEL_LEVEL;
        }
    }

    /// The walk ended on its own: the edge's step and whether glare was met.
    pub(crate) fn end(&self) -> (i32, bool) {
        if self.peak && self.reach > self.last {
            (self.reach, true)
        } else {
            (self.last, self.bridged)
        }
    }

    /// The walk was cut (limit or border) in a whitened run: the colour's
    /// last step; `None` if it was cut in the colour.
    pub(crate) fn cut(&self) -> Option<i32> {
        (self.reach > self.last).then_some(self.last)
    }
}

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

/// A measured circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// The pad colour measured.
    pub colour: PadColour,
    /// Centre on the bed, mm.
    pub bed: BedPoint,
    /// Centre in raw (distorted) pixels.
    pub raw: PixelPoint,
    /// Standard uncertainty of the bed centre along its worst direction
    /// (the larger axis of [`Self::covariance`]), mm.
    pub sigma_mm: f64,
    /// `sigma_mm` in raw pixels at the centre, px.
    pub sigma_px: f64,
    /// Covariance of the bed centre, split into the part independent of
    /// the pad's other circle and the shared part (see [`uncertainty`]).
    pub covariance: uncertainty::CentreCovariance,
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
    /// Share of the circle's outline the measurement saw: 1 for the full
    /// soft-mask measurement, the fitted visible arc (in (0, 1)) for a
    /// circle measured from its visible boundary only (covered or cut by
    /// the image border), whose centre is less certain.
    pub visible_fraction: f64,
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
    /// Fraction of interior samples of the colour (glare samples left out).
    interior_fraction: f64,
    /// Whether glare was seen in or around the circle (on a chord or a
    /// sample): the pass then leaves glare pixels out of the plane fit and
    /// gives them the model's weight in the band (see `refine`).
    glare: bool,
    /// The edge blur (mean, largest) measured with these levels, raw px
    /// (see `uncertainty`; NaN until measured): reused with them, as the
    /// circle barely moved.
    edge_blur_px: [f32; 2],
    /// The raw → bed metric JᵀJ at the centre, mm² per px² (see
    /// `uncertainty`; NaN until measured): reused with the levels, since
    /// within [`REUSE_LEVELS_MAX_SHIFT_PX`] the map's Jacobian does not
    /// change measurably, which spares the tracking path four map reads a
    /// circle.
    bed_metric: [[f64; 2]; 2],
}

impl Levels {
    /// Levels that are never reused (a circle measured from its visible
    /// boundary has none): measured at no place.
    pub(crate) fn unusable() -> Self {
        Self {
            at: [f64::NAN; 2],
            dir: [0.0; 3],
            s_ref: 0.0,
            interior_noise: 0.0,
            ring_scores: [0.0; RING_SAMPLES],
            ring_offsets: [[0.0; 2]; RING_SAMPLES],
            s_in: 0.0,
            s_out: 0.0,
            gradient: [0.0; 2],
            noise: 0.0,
            hue_contrast: 0.0,
            interior_fraction: 0.0,
            glare: false,
            edge_blur_px: [f32::NAN; 2],
            bed_metric: [[f64::NAN; 2]; 2],
        }
    }

    /// Raw centre the levels were measured around, px.
    pub fn measured_at(&self) -> PixelPoint {
        PixelPoint::new(self.at[0], self.at[1])
    }

    fn usable_at(&self, u: f64, v: f64) -> bool {
        let (du, dv) = (u - self.at[0], v - self.at[1]);
        du * du + dv * dv <= REUSE_LEVELS_MAX_SHIFT_PX * REUSE_LEVELS_MAX_SHIFT_PX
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
    /// The channel the soft mask is measured in.
    pub edges: EdgeChannel,
}

/// The channel whose edges locate a circle: the soft mask's score is the
/// projection of every pixel's BGR on a unit direction Δ̂ (see the module
/// docs), and the choice of Δ̂ decides which of the frame's components the
/// centre is measured from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EdgeChannel {
    /// Δ̂ along the circle's inside-minus-outside colour: the most
    /// contrast, for frames whose three channels all have full resolution
    /// (raw, PNG, uncompressed video).
    #[default]
    Colour,
    /// Δ̂ along the luma Y = 0.299 R + 0.587 G + 0.114 B (BT.601, JPEG's
    /// and MPEG's own), signed as the circle's luma contrast: in a frame
    /// whose chroma was subsampled (4:2:0 JPEG or video) the decoded
    /// R, G, B mix half-resolution, block-quantised Cb and Cr into every
    /// channel, but their projection on the luma weights is the decoded Y
    /// exactly (the YCbCr → RGB matrix's Cb and Cr columns are orthogonal
    /// to them), which keeps full resolution and the finer luma
    /// quantisation.
    Luma,
}

/// BT.601 luma weights in B, G, R order (the weights JPEG's and MPEG's
/// YCbCr use).
pub const LUMA_WEIGHTS_BGR: [f32; 3] = [0.114, 0.587, 0.299];
/// BT.601's Cb = this × (B − Y).
pub(crate) const CB_SCALE: f32 = 0.564;
/// BT.601's Cr = this × (R − Y).
pub(crate) const CR_SCALE: f32 = 0.713;

/// BT.601's (Y, Cb, Cr) of a BGR triple (the chroma unoffset: 0 for grey).
#[inline(always)]
pub(crate) fn ycbcr(bgr: [f32; 3]) -> [f32; 3] {
    let y = (0..3).map(|c| LUMA_WEIGHTS_BGR[c] * bgr[c]).sum::<f32>();
    [y, CB_SCALE * (bgr[0] - y), CR_SCALE * (bgr[2] - y)]
}

/// Finds and measures circles in one image.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CircleFinder<'a> {
    /// The image's BGR8 bytes, row-major.
    data: &'a [u8],
    /// Image width, px.
    pub(crate) width: i32,
    /// Image height, px.
    pub(crate) height: i32,
    classifier: &'a Classifier,
    map: &'a BedMap,
    camera: &'a Camera,
    limits: CircleLimits,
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

impl<'a> CircleFinder<'a> {
    /// A finder over `image` with the colour tests, the camera's bed map
    /// and the limits of the calibration's circle.
    pub(crate) fn new(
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
        // One bounds check for the three bytes.
        let p = &self.data[i..i + 3];
        (p[0], p[1], p[2])
    }

    #[inline(always)]
    fn inside(&self, u: i32, v: i32) -> bool {
        u >= 0 && v >= 0 && u < self.width && v < self.height
    }

    /// Whether pixel (u, v), inside the image, is of the colour.
    #[inline(always)]
    pub(crate) fn is(&self, colour: PadColour, u: i32, v: i32) -> bool {
        let (b, g, r) = self.bgr(u, v);
        self.classifier.is(colour, b, g, r)
    }

    /// Expected circle radius in raw pixels at a pixel: the calibration's
    /// radius in mm over the bed map's mm per px there (0 where the map has
    /// no scale). Pixels off the image are clamped to its border.
    #[inline]
    pub(crate) fn expected_radius_px(&self, u: i32, v: i32) -> f64 {
        let u = u.clamp(0, self.width - 1) as usize;
        let v = v.clamp(0, self.height - 1) as usize;
        let mm = self.map.mm_per_px(u, v);
        if mm > 0.0 {
            self.limits.radius_mm / mm
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Walks a row of pixels (BGR, 0 = of the colour) as a chord would.
    fn walk(pixels: &[(bool, [u8; 3])]) -> (i32, bool) {
        let mut w = Walk::default();
        for (k, &(of_colour, [b, g, r])) in pixels.iter().enumerate() {
            let k = k as i32 + 1;
            if !w.goes_on(k) {
                return w.end();
            }
            w.step(k, of_colour, b, g, r);
        }
        w.cut().map_or((-1, false), |last| (last, true))
    }

    #[test]
    fn walks_cross_a_highlight_edge_that_holds_no_near_white_pixel() {
        // A column of a blue circle (BGR) whose highlight reaches the pad's
        // edge (tests/real_room.rs, `a_highlight_at_the_pad_edge_...`):
        // four whitened pixels, none near-white, then the pad again. The
        // walk once stopped at the highlight, so the vertical chord was 0 px
        // long on one side and the circle fell to the partial fit, 1.06 mm
        // off.
        const PAD: (bool, [u8; 3]) = (true, [183, 92, 52]);
        const BODY: (bool, [u8; 3]) = (false, [38, 36, 40]);
        let column = [
            (false, [210, 147, 114]),
            (false, [225, 181, 161]),
            (false, [216, 168, 146]),
            (false, [197, 135, 100]),
            PAD,
            PAD,
            PAD,
            BODY,
            BODY,
            BODY,
        ];
        assert_eq!(walk(&column), (7, false));
    }

    #[test]
    fn walks_bridge_glare_on_the_pad_but_stop_on_a_light_floor() {
        const PAD: (bool, [u8; 3]) = (true, [40, 200, 230]);
        const BODY: (bool, [u8; 3]) = (false, [38, 36, 40]);
        const RIM: (bool, [u8; 3]) = (false, [140, 215, 240]);
        const WHITE: (bool, [u8; 3]) = (false, [250, 250, 250]);
        const FLOOR: (bool, [u8; 3]) = (false, [112, 158, 196]);
        // Highlight inside the pad: bridged, the chord goes on to the edge.
        let inside = [
            PAD, PAD, RIM, RIM, WHITE, WHITE, RIM, PAD, PAD, BODY, BODY, BODY,
        ];
        assert_eq!(walk(&inside), (9, true));
        // Highlight at the pad's edge: the edge is where the glare ends.
        let edge = [PAD, PAD, RIM, WHITE, WHITE, BODY, BODY, BODY];
        assert_eq!(walk(&edge), (5, true));
        // A light floor (whitened, never near-white) stops the walk.
        let floor = [PAD, PAD, PAD, FLOOR, FLOOR, FLOOR, FLOOR, FLOOR, PAD, PAD];
        assert_eq!(walk(&floor), (3, false));
        // A clean edge, as before glare was handled.
        let clean = [PAD, PAD, BODY, PAD, BODY, BODY, BODY];
        assert_eq!(walk(&clean), (4, false));
    }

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
}
