//! The coarse stage: chords walked from a seed pixel of the colour.
//!
//! From the seed (u₀, v₀) a horizontal chord [u₀ − l, u₀ + r] gives the
//! centre's u as its midpoint u₀ + (r − l)/2; a vertical chord through it
//! gives v the same way; two rounds of both, then the two diagonals. With
//! the four chord lengths c_h, c_v, c_d1, c_d2 (diagonals scaled by √2) the
//! radius is r = (c_h + c_v + c_d1 + c_d2)/8 and the roundness
//! max(c)/min(c) (1 for a disc). Pixels are classified only where a walk
//! reaches, and a walk ([`Walk`]) bridges gaps of one non-colour pixel and
//! runs of glare: a highlight on the pad hides its colour, not its extent.
//! A chord through glare marks the circle as glared, so the sub-pixel stage
//! leaves glare pixels out.

use padtrack_types::PadColour;

use super::{
    CircleFinder, GLARE_RIM_MIN_CHANNEL_LEVEL, Reject, WALK_GAP_PX, Walk, ceil_i32, is_glare,
    round_i32,
};

/// The coarse stage's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Coarse {
    /// Centre's u, raw px (midpoint of the last horizontal chord).
    pub(crate) u: f64,
    /// Centre's v, raw px (midpoint of the last vertical chord).
    pub(crate) v: f64,
    /// Mean of the four chord lengths over two, raw px.
    pub(crate) radius_px: f64,
    /// Longest over shortest of four chords (1 for a disc).
    pub(crate) roundness: f64,
    /// Bounding box explored, for skipping further seeds (u0, v0, u1, v1).
    pub(crate) explored: [i32; 4],
    /// Whether a chord crossed glare.
    pub(crate) glare: bool,
}

impl CircleFinder<'_> {
    /// Whether pixel (u, v), inside the image, is of the colour or glare
    /// (or, once glare was met, of its rim:
    /// [`GLARE_RIM_MIN_CHANNEL_LEVEL`]).
    #[inline(always)]
    fn is_colour_or_glare(&self, colour: PadColour, u: i32, v: i32, glare: bool) -> bool {
        let (b, g, r) = self.bgr(u, v);
        self.classifier.is(colour, b, g, r)
            || is_glare(b, g, r)
            || (glare && b.min(g).min(r) >= GLARE_RIM_MIN_CHANNEL_LEVEL)
    }

    /// Steps from (u0, v0) along (du, dv) while the colour lasts (a
    /// [`Walk`], setting `glare` when it met glare); returns the last step
    /// of the colour (or of glare at the edge), or `Err` if the walk reached
    /// the border or went past `max` steps in the colour.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn run(
        &self,
        colour: PadColour,
        u0: i32,
        v0: i32,
        du: i32,
        dv: i32,
        max: i32,
        glare: &mut bool,
    ) -> Result<i32, Reject> {
        // Until a whitened pixel is met a `Walk` keeps reach = last and no
        // peak, so this plain loop (the colour with gaps of one pixel) is
        // the same walk without its bookkeeping: clean pads never leave it.
        // A whitened pixel hands the walk on to `walk_on` where it is.
        // `limit`: steps left in the image along (du, dv) (each −1, 0 or 1)
        // and within `max`, so one comparison per step makes both tests.
        let room = |p: i32, d: i32, n: i32| match d {
            _ if !(0..n).contains(&p) => 0,
            1 => n - 1 - p,
            -1 => p,
            _ => i32::MAX,
        };
        let limit = max
            .min(room(u0, du, self.width))
            .min(room(v0, dv, self.height));
        let step = 3 * (dv as isize * self.width as isize + du as isize);
        let mut at = 3 * (v0 as isize * self.width as isize + u0 as isize);
        let mut last = 0;
        let mut k = 1;
        while k - last <= WALK_GAP_PX + 1 {
            if k > limit {
                return Err(if k > max {
                    Reject::Size
                } else {
                    Reject::Border
                });
            }
            at += step;
            let p = &self.data[at as usize..at as usize + 3];
            let (b, g, r) = (p[0], p[1], p[2]);
            if self.classifier.is(colour, b, g, r) {
                last = k;
            } else if is_glare(b, g, r) {
                return self.walk_on(colour, (u0, v0), (du, dv), max, Walk::after(last), k, glare);
            }
            k += 1;
        }
        Ok(last)
    }

    /// [`Self::run`]'s walk from step `k` on, in state `walk`, once it has
    /// met a whitened pixel (rare: out of line, so that the plain loop
    /// inlines small).
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn walk_on(
        &self,
        colour: PadColour,
        (u0, v0): (i32, i32),
        (du, dv): (i32, i32),
        max: i32,
        mut walk: Walk,
        mut k: i32,
        glare: &mut bool,
    ) -> Result<i32, Reject> {
        while walk.goes_on(k) {
            let (u, v) = (u0 + k * du, v0 + k * dv);
            if k > max || !self.inside(u, v) {
                return walk.cut().ok_or(if k > max {
                    Reject::Size
                } else {
                    Reject::Border
                });
            }
            let (b, g, r) = self.bgr(u, v);
            walk.step(k, self.classifier.is(colour, b, g, r), b, g, r);
            k += 1;
        }
        let (end, met_glare) = walk.end();
        *glare |= met_glare;
        Ok(end)
    }

    /// The coarse stage from a seed pixel of the colour: the chords' centre,
    /// radius and roundness, rejected when the radius is off the expected
    /// by more than the radius tolerance or the roundness is above the limit.
    pub(crate) fn coarse(&self, colour: PadColour, u0: i32, v0: i32) -> Result<Coarse, Reject> {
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
        let mut glare = false;
        for _ in 0..2 {
            let l = self.run(colour, uc, vc, -1, 0, max, &mut glare)?;
            let r = self.run(colour, uc, vc, 1, 0, max, &mut glare)?;
            grow(uc - l, vc);
            grow(uc + r, vc);
            cu = f64::from(uc) + 0.5 * f64::from(r - l);
            chord_h = f64::from(l + r + 1);
            uc = round_i32(cu);
            if !self.is_colour_or_glare(colour, uc, vc, glare) {
                return Err(Reject::Shape);
            }
            let t = self.run(colour, uc, vc, 0, -1, max, &mut glare)?;
            let b = self.run(colour, uc, vc, 0, 1, max, &mut glare)?;
            grow(uc, vc - t);
            grow(uc, vc + b);
            cv = f64::from(vc) + 0.5 * f64::from(b - t);
            chord_v = f64::from(t + b + 1);
            vc = round_i32(cv);
            if !self.is_colour_or_glare(colour, uc, vc, glare) {
                return Err(Reject::Shape);
            }
        }
        let diag_max = ceil_i32(f64::from(max) / std::f64::consts::SQRT_2) + 1;
        let a = self.run(colour, uc, vc, 1, 1, diag_max, &mut glare)?;
        let b = self.run(colour, uc, vc, -1, -1, diag_max, &mut glare)?;
        let c = self.run(colour, uc, vc, 1, -1, diag_max, &mut glare)?;
        let d = self.run(colour, uc, vc, -1, 1, diag_max, &mut glare)?;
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
            glare,
        };
        if (radius_px - r_exp).abs() > self.limits.radius_tolerance * r_exp {
            return Err(Reject::Size);
        }
        if coarse.roundness > self.limits.max_roundness {
            return Err(Reject::Shape);
        }
        Ok(coarse)
    }
}
