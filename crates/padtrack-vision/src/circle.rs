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

use padtrack_geometry::Camera;
use padtrack_types::{BedPoint, ImageBgr8, PadColour, PixelPoint};

use crate::colour::Classifier;
use crate::map::BedMap;

/// Inner half-width of the soft band, raw pixels: pixels deeper than this
/// inside the estimated edge count fully.
pub const BAND_INNER_PX: f64 = 2.0;
/// Outer half-width of the soft band, raw pixels: pixels farther out count 0.
pub const BAND_OUTER_PX: f64 = 2.5;
/// Radius offset of the ring that samples the outside level, raw pixels.
pub const RING_OFFSET_PX: f64 = 3.0;
/// Samples on the outside ring.
const RING_SAMPLES: usize = 24;
/// Samples of the inside level (one at the centre, two rings of 8).
const INTERIOR_SAMPLES: usize = 17;
/// A centre that moves less than this between passes has converged, raw px.
pub const CONVERGED_PX: f64 = 0.02;
/// Sub-pixel passes at most per circle.
pub const MAX_PASSES: usize = 4;
/// Non-colour pixels tolerated in a row while walking a chord.
const CHORD_GAP_PX: i32 = 1;
/// Smallest inside-minus-outside score accepted (score units, 0–765 scale).
pub const MIN_CONTRAST_SCORE: f32 = 12.0;
/// Smallest contrast-to-noise ratio accepted.
pub const MIN_CONTRAST_TO_NOISE: f32 = 4.0;
/// Fraction of interior samples that must be of the colour.
pub const MIN_INTERIOR_FRACTION: f64 = 0.75;
/// Noise floor of the score in the uncertainty estimate (score units): the
/// 8-bit quantisation, about 1/√12 of a level per channel.
const SCORE_QUANTISATION_SIGMA: f32 = 0.6;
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
}

/// Running sums of one pass, relative to a reference bed point.
#[derive(Debug, Default, Clone, Copy)]
struct Sums {
    /// Σ w·A (mm²).
    w_sum: f64,
    /// Σ w·A·(x − x_ref), Σ w·A·(y − y_ref).
    mx: f64,
    my: f64,
    /// Σ A²(x − x_ref)², Σ A²(y − y_ref)² over unsaturated pixels.
    qx: f64,
    qy: f64,
}

impl Sums {
    #[inline(always)]
    fn add_soft(&mut self, w: f64, a: f64, ex: f64, ey: f64) {
        if w > 0.0 {
            self.w_sum += w * a;
            self.mx += w * ex;
            self.my += w * ey;
            if w < 1.0 {
                self.qx += ex * ex;
                self.qy += ey * ey;
            }
        }
    }

    #[inline(always)]
    fn add_core(&mut self, a: f64, ex: f64, ey: f64) {
        self.w_sum += a;
        self.mx += ex;
        self.my += ey;
    }
}

/// One sub-pixel pass.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pass {
    bed: [f64; 2],
    area_mm2: f64,
    sigma_mm: f64,
    contrast: f32,
    interior_fraction: f64,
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

fn median(values: &mut [f32]) -> f32 {
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f32::total_cmp);
    *m
}

impl<'a> CircleFinder<'a> {
    pub fn new(
        image: &'a ImageBgr8,
        classifier: &'a Classifier,
        map: &'a BedMap,
        camera: &'a Camera,
        limits: CircleLimits,
    ) -> Self {
        Self {
            data: &image.data,
            width: image.width as i32,
            height: image.height as i32,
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
        if mm > 0.0 { self.limits.radius_mm / mm } else { 0.0 }
    }

    /// Steps from (u0, v0) along (du, dv) while the colour lasts (bridging
    /// gaps of [`CHORD_GAP_PX`]); returns the last step of the colour, or
    /// `Err` if the walk reached the border or went past `max` steps.
    fn run(&self, colour: PadColour, u0: i32, v0: i32, du: i32, dv: i32, max: i32) -> Result<i32, Reject> {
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
        let max = (2.0 * r_exp * (1.0 + self.limits.radius_tolerance)).ceil() as i32 + 2;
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
            uc = cu.round() as i32;
            if !self.is(colour, uc, vc) {
                return Err(Reject::Shape);
            }
            let t = self.run(colour, uc, vc, 0, -1, max)?;
            let b = self.run(colour, uc, vc, 0, 1, max)?;
            grow(uc, vc - t);
            grow(uc, vc + b);
            cv = f64::from(vc) + 0.5 * f64::from(b - t);
            chord_v = f64::from(t + b + 1);
            vc = cv.round() as i32;
            if !self.is(colour, uc, vc) {
                return Err(Reject::Shape);
            }
        }
        let diag_max = (f64::from(max) / std::f64::consts::SQRT_2).ceil() as i32 + 1;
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

    /// Sub-pixel measurement starting from a centre and radius in raw px.
    pub fn refine(&self, colour: PadColour, u: f64, v: f64, radius_px: f64) -> Result<Circle, Reject> {
        let (mut u, mut v, mut r) = (u, v, radius_px);
        let mut last = None;
        for _ in 0..MAX_PASSES {
            let pass = self.pass(colour, u, v, r)?;
            let raw = self
                .camera
                .bed_to_raw(BedPoint::new(pass.bed[0], pass.bed[1]))
                .map_err(|_| Reject::Unmappable)?;
            if !raw.u.is_finite() || !raw.v.is_finite() || !self.inside(raw.u.round() as i32, raw.v.round() as i32) {
                return Err(Reject::Unmappable);
            }
            let shift = (raw.u - u).hypot(raw.v - v);
            let mm = self.map.mm_per_px(raw.u.round() as usize, raw.v.round() as usize);
            if !(mm > 0.0) {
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
        let Some((pass, raw, mm)) = last else {
            return Err(Reject::Shape);
        };
        let expected_area = std::f64::consts::PI * self.limits.radius_mm * self.limits.radius_mm;
        let area_ratio = pass.area_mm2 / expected_area;
        if (area_ratio - 1.0).abs() > self.limits.area_tolerance {
            return Err(Reject::Size);
        }
        if pass.interior_fraction < MIN_INTERIOR_FRACTION {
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
            contrast: f64::from(pass.contrast),
        })
    }

    /// Samples the score at (u + ρ cos φ, v + ρ sin φ) for n angles.
    fn ring(&self, colour: PadColour, u: f64, v: f64, rho: f64, n: usize, phase: f64, out: &mut [f32]) -> usize {
        let test = self.classifier.test(colour);
        let mut inside = 0;
        for (k, slot) in out.iter_mut().enumerate().take(n) {
            let phi = phase + std::f64::consts::TAU * k as f64 / n as f64;
            let pu = (u + rho * phi.cos()).round() as i32;
            let pv = (v + rho * phi.sin()).round() as i32;
            let (b, g, r) = self.bgr(pu, pv);
            *slot = test.score(b, g, r);
            if self.classifier.is(colour, b, g, r) {
                inside += 1;
            }
        }
        inside
    }

    fn pass(&self, colour: PadColour, uc: f64, vc: f64, r_c: f64) -> Result<Pass, Reject> {
        let r_out = r_c + BAND_OUTER_PX;
        let r_in = (r_c - BAND_INNER_PX).max(0.0);
        let reach = r_c + RING_OFFSET_PX + 1.0;
        if uc - reach < 0.0
            || vc - reach < 0.0
            || uc + reach > f64::from(self.width - 1)
            || vc + reach > f64::from(self.height - 1)
        {
            return Err(Reject::Border);
        }
        // Local levels and noise.
        let mut ring = [0f32; RING_SAMPLES];
        self.ring(colour, uc, vc, r_c + RING_OFFSET_PX, RING_SAMPLES, 0.0, &mut ring);
        let mut interior = [0f32; INTERIOR_SAMPLES];
        let mut inside = self.ring(colour, uc, vc, 0.0, 1, 0.0, &mut interior[..1]);
        inside += self.ring(colour, uc, vc, 0.35 * r_in, 8, 0.0, &mut interior[1..9]);
        inside += self.ring(colour, uc, vc, 0.8 * r_in, 8, std::f64::consts::PI / 8.0, &mut interior[9..]);
        let s_out = median(&mut ring);
        let s_in = median(&mut interior);
        let contrast = s_in - s_out;
        let mut dev = [0f32; INTERIOR_SAMPLES];
        for (d, s) in dev.iter_mut().zip(interior.iter()) {
            *d = (s - s_in).abs();
        }
        let noise = (MAD_TO_SIGMA * median(&mut dev)).max(SCORE_QUANTISATION_SIGMA);
        if !(contrast >= MIN_CONTRAST_SCORE && contrast >= MIN_CONTRAST_TO_NOISE * noise) {
            return Err(Reject::Contrast);
        }
        let inv = 1.0 / contrast;
        let test = self.classifier.test(colour);
        // Reference bed point near the centre keeps the sums well conditioned.
        let (ru, rv) = (uc.round() as usize, vc.round() as usize);
        let [xc, yc] = self.map.pixel_bed(ru, rv).ok_or(Reject::Unmappable)?;

        let mut acc = Sums::default();
        let v0 = (vc - r_out).ceil() as i32;
        let v1 = (vc + r_out).floor() as i32;
        let r_out2 = r_out * r_out;
        let r_in2 = r_in * r_in;
        let width = self.width as usize;
        for v in v0..=v1 {
            let dv = f64::from(v) - vc;
            let dv2 = dv * dv;
            if dv2 > r_out2 {
                continue;
            }
            let half_out = (r_out2 - dv2).sqrt();
            let u0 = (uc - half_out).ceil() as i32;
            let u1 = (uc + half_out).floor() as i32;
            let vu = v as usize;
            let row = &self.data[3 * vu * width..3 * (vu + 1) * width];
            let mut band = |acc: &mut Sums, u: i32| {
                let i = 3 * u as usize;
                let s = test.score(row[i], row[i + 1], row[i + 2]);
                let w = f64::from(((s - s_out) * inv).clamp(0.0, 1.0));
                let (a, ax, ay) = self.map.pixel(u as usize, vu);
                acc.add_soft(w, a, ax - xc * a, ay - yc * a);
            };
            if dv2 < r_in2 {
                let half_in = (r_in2 - dv2).sqrt();
                // Pixels with |u − uc| < half_in are core: [core0, core1).
                let core0 = ((uc - half_in).floor() as i32 + 1).max(u0);
                let core1 = ((uc + half_in).ceil() as i32).min(u1 + 1).max(core0);
                for u in u0..core0 {
                    band(&mut acc, u);
                }
                for u in core1..=u1 {
                    band(&mut acc, u);
                }
                let (a, ax, ay) = self.map.span(vu, core0 as usize, core1 as usize);
                acc.add_core(a, ax - xc * a, ay - yc * a);
            } else {
                for u in u0..=u1 {
                    band(&mut acc, u);
                }
            }
        }
        let Sums { w_sum, mx, my, qx, qy } = acc;
        if !(w_sum > 0.0) {
            return Err(Reject::Contrast);
        }
        let sigma_w = f64::from(noise * inv);
        let sigma_mm = sigma_w * (0.5 * (qx + qy)).sqrt() / w_sum;
        Ok(Pass {
            bed: [xc + mx / w_sum, yc + my / w_sum],
            area_mm2: w_sum,
            sigma_mm,
            contrast,
            interior_fraction: inside as f64 / INTERIOR_SAMPLES as f64,
        })
    }
}
