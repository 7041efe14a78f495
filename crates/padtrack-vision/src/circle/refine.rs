//! The sub-pixel stage: local levels, the illumination plane and the
//! soft-mask centroid on the bed (the maths is in the [parent
//! module](super)).

use std::sync::LazyLock;

use padtrack_types::{BedPoint, PadColour};

use super::edge_fit::EdgeFit;
use super::median::{channel_medians, median_f32, median16_f32};
use super::uncertainty;
use super::{
    CB_SCALE, CONVERGED_PX, CR_SCALE, Circle, CircleFinder, Disc, EdgeChannel,
    GLARE_MIN_CHANNEL_LEVEL, GLARE_RIM_MIN_CHANNEL_LEVEL, INTERIOR_SAMPLES, LUMA_WEIGHTS_BGR,
    Levels, MAD_TO_SIGMA, MAX_PASSES, MIN_CONTRAST_GREY, MIN_CONTRAST_SCORE, MIN_CONTRAST_TO_NOISE,
    MIN_CORE_PIXELS, MIN_INTERIOR_FRACTION, OPPOSITE_HUE_FRACTION, RING_OFFSET_PX, RING_SAMPLES,
    Reject, SCORE_QUANTISATION_SIGMA, is_glare, round_i32, ycbcr,
};
use crate::lanes::{Band, BandSums, CoreSums};

/// Fewest interior samples that must be free of glare for the interior
/// fraction to count (of [`INTERIOR_SAMPLES`]).
const MIN_SEEN_INTERIOR_SAMPLES: usize = 4;
/// Radius of the outer interior ring, sampled when glare hides too many of
/// the inner samples, in units of the core radius.
const OUTER_INTERIOR_RADIUS: f64 = 0.8;

/// A core fit whose residual noise exceeds this many times the interior
/// samples' noise has its core searched for glare.
const GLARE_RESIDUAL_RATIO: f32 = 2.0;
/// Floor of the interior noise in that test, grey levels (nine samples
/// may all but agree).
const GLARE_TEST_NOISE_FLOOR: f32 = 2.0;

/// The measuring direction Δ̂ of a set of levels (see [`EdgeChannel`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Direction {
    /// Along the inside-minus-outside colour Δ.
    Colour,
    /// Along the luma weights, signed as Δ's luma.
    Luma,
    /// Along Δ's chroma: s = β·Cb + γ·Cr with (β, γ) ∝ (ΔCb, ΔCr), no
    /// luma at all (Cb = 0.564 (B − Y), Cr = 0.713 (R − Y)).
    Chroma,
}

impl From<EdgeChannel> for Direction {
    fn from(channel: EdgeChannel) -> Self {
        match channel {
            EdgeChannel::Colour => Direction::Colour,
            EdgeChannel::Luma => Direction::Luma,
        }
    }
}

impl Direction {
    /// The unit BGR weights for a colour difference `delta` of length
    /// `delta_norm` (> 0).
    fn unit(self, delta: [f32; 3], delta_norm: f32) -> [f32; 3] {
        let normalised = |w: [f32; 3]| {
            let n = w.iter().map(|x| x * x).sum::<f32>().sqrt();
            if n > 0.0 { w.map(|x| x / n) } else { w }
        };
        let [dy, dcb, dcr] = ycbcr(delta);
        match self {
            Direction::Colour => delta.map(|d| d / delta_norm),
            Direction::Luma => {
                let sign = if dy < 0.0 { -1.0 } else { 1.0 };
                normalised(LUMA_WEIGHTS_BGR.map(|w| sign * w))
            }
            // s = ΔCb·Cb + ΔCr·Cr as BGR weights: Cb = CB_SCALE·(B − Y),
            // Cr = CR_SCALE·(R − Y), Y = Lᵀ·BGR.
            Direction::Chroma => normalised(std::array::from_fn(|c| {
                let (eb, er) = (f32::from(u8::from(c == 0)), f32::from(u8::from(c == 2)));
                dcb * CB_SCALE * (eb - LUMA_WEIGHTS_BGR[c])
                    + dcr * CR_SCALE * (er - LUMA_WEIGHTS_BGR[c])
            })),
        }
    }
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
    /// Whether a core pixel is glare ([`GLARE_MIN_CHANNEL_LEVEL`]; seen
    /// only when the noise is fitted: false otherwise).
    glare_seen: bool,
}

/// One sub-pixel pass.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pass {
    bed: [f64; 2],
    area_mm2: f64,
    sigma_mm: f64,
    /// Share of the band whose weight the circle model gave (glare).
    glare_share: f64,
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

impl CircleFinder<'_> {
    /// Sub-pixel measurement starting from a centre and radius in raw px;
    /// `prior` levels (of the same circle in an earlier frame) are used
    /// instead of re-measuring while the centre is within
    /// [`super::REUSE_LEVELS_MAX_SHIFT_PX`] of where they were measured. `disc`
    /// is the caller's scratch (reused by every pass and circle). `glare`:
    /// the coarse stage saw glare in the circle (see [`Self::glare_sums`]).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn refine(
        &self,
        disc: &mut Disc,
        colour: PadColour,
        u: f64,
        v: f64,
        radius_px: f64,
        prior: Option<&Levels>,
        glare: bool,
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
                _ => levels.insert(self.levels(colour, disc, glare, self.limits.edges.into())?),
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
        let (Some((pass, raw, mm)), Some(mut levels)) = (last, levels) else {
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
        let bed_centroid = BedPoint::new(pass.bed[0], pass.bed[1]);
        if levels.bed_metric[0][0].is_nan() {
            levels.bed_metric = uncertainty::raw_to_bed_metric_from_map(self.map, raw)
                .or_else(|| uncertainty::raw_to_bed_metric(self.camera, bed_centroid))
                .ok_or(Reject::Unmappable)?;
        }
        let metric = levels.bed_metric;
        // A profile off the image (never for a circle whose pass window
        // fitted) counts as sharp.
        if levels.edge_blur_px[0].is_nan() {
            let (mean, largest) = self
                .edge_blur_px(&levels, raw.u, raw.v, r)
                .unwrap_or((0.0, 0.0));
            levels.edge_blur_px = [mean as f32, largest as f32];
        }
        let blur = (
            f64::from(levels.edge_blur_px[0]),
            f64::from(levels.edge_blur_px[1]),
        );
        // In luma, the edge fit's centre and its own noise term replace
        // the centroid's (see `edge_fit`); the rest of the model stays.
        let fit = match self.limits.edges {
            EdgeChannel::Colour => None,
            EdgeChannel::Luma => self
                .edge_fit(colour, disc, &levels, pass.bed, r * mm, blur.0, mm)
                .map(|luma| {
                    self.chroma_fit(colour, disc, &levels, pass.bed, r * mm, mm, raw)
                        .map_or(luma, |chroma| luma.fused(&chroma))
                }),
        };
        // A fitted centre that the camera maps back to a pixel, with its
        // raw point; else the centroid's.
        let fitted = fit.and_then(|fit| {
            let bed = BedPoint::new(fit.centre[0], fit.centre[1]);
            let raw = self.camera.bed_to_raw(bed).ok()?;
            (raw.u.is_finite() && raw.v.is_finite()).then_some((fit, bed, raw))
        });
        let (bed, raw) = fitted.map_or((bed_centroid, raw), |(_, bed, raw)| (bed, raw));
        let mut covariance = uncertainty::full_fit(
            if fitted.is_some() { 0.0 } else { pass.sigma_mm },
            blur,
            levels.glare.then_some(pass.glare_share),
            area_ratio,
            self.limits.radius_mm,
            metric,
        );
        if let Some((fit, _, _)) = fitted {
            covariance.independent = uncertainty::add(covariance.independent, fit.covariance);
        }
        let sigma_mm = uncertainty::larger_sigma(&covariance.total());
        Ok(Circle {
            colour,
            bed,
            raw,
            sigma_mm,
            sigma_px: sigma_mm / mm,
            covariance,
            radius_px: r,
            area_mm2: pass.area_mm2,
            area_px: pass.area_mm2 / (mm * mm),
            area_ratio,
            contrast: f64::from(levels.s_in - levels.s_out),
            levels,
            visible_fraction: 1.0,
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
    /// With `glare`, glare pixels are left out of the fit (one scalar pass
    /// over the core takes their sums off the vector loop's).
    fn core_fit<const NOISE: bool>(
        &self,
        dir: &[f32; 3],
        s_ref: f32,
        disc: &Disc,
        glare: bool,
    ) -> Option<CoreFit> {
        let [mut n, mut su, mut sv, mut suu, mut svv] = disc.core_moments;
        let mut sums = CoreSums::new(dir, s_ref);
        sums.add::<NOISE>(self.data, &disc.core);
        // Sums of s′ = s − s_ref (the regression below is shift-invariant
        // but for the level).
        let [mut ss, mut ssu, mut ssv, mut sss] = sums.totals();
        // Σ du·dv: 0 over a whole disc, not once glare is taken out.
        let mut suv = 0.0;
        if glare {
            disc.core.for_each_pixel(|k, du, dv| {
                let (b, g, r) = (self.data[3 * k], self.data[3 * k + 1], self.data[3 * k + 2]);
                if b.min(g).min(r) < GLARE_RIM_MIN_CHANNEL_LEVEL {
                    return;
                }
                let s =
                    dir[0] * f32::from(b) + dir[1] * f32::from(g) + dir[2] * f32::from(r) - s_ref;
                let (s, du, dv) = (f64::from(s), f64::from(du), f64::from(dv));
                n -= 1.0;
                su -= du;
                sv -= dv;
                suu -= du * du;
                svv -= dv * dv;
                suv -= du * dv;
                ss -= s;
                ssu -= s * du;
                ssv -= s * dv;
                sss -= s * s;
            });
        }
        if n < MIN_CORE_PIXELS {
            return None;
        }
        // Centred regression (the cross term Σ du·dv vanishes on a disc,
        // and is kept when glare was taken out).
        let (mu, mv, ms) = (su / n, sv / n, ss / n);
        let cuu = suu - n * mu * mu;
        let cvv = svv - n * mv * mv;
        let csu = ssu - n * ms * mu;
        let csv = ssv - n * ms * mv;
        let css = sss - n * ms * ms;
        if !(cuu > 0.0 && cvv > 0.0) {
            return None;
        }
        let (gu, gv) = if glare {
            let cuv = suv - n * mu * mv;
            let det = cuu * cvv - cuv * cuv;
            if det.is_nan() || det <= 0.0 {
                return None;
            }
            ((csu * cvv - csv * cuv) / det, (csv * cuu - csu * cuv) / det)
        } else {
            (csu / cuu, csv / cvv)
        };
        let level = ms - gu * mu - gv * mv + f64::from(s_ref);
        if level.is_nan() || level <= 0.0 {
            return None;
        }
        let residual = (css - gu * csu - gv * csv).max(0.0) / (n - 3.0);
        Some(CoreFit {
            level: level as f32,
            relative_gradient: [(gu / level) as f32, (gv / level) as f32],
            sigma: NOISE.then(|| residual.sqrt() as f32),
            glare_seen: NOISE && sums.brightest() >= f32::from(GLARE_MIN_CHANNEL_LEVEL),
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

    /// The edge fit along the circle's chroma ([`Direction::Chroma`]), with
    /// its own levels and blur (the decoded chroma of 2 × 2 pixels comes
    /// from one subsampled value: the fit's correlation term sees it).
    /// `None` when the chroma has too little contrast or the fit fails.
    #[allow(clippy::too_many_arguments)]
    fn chroma_fit(
        &self,
        colour: PadColour,
        disc: &Disc,
        luma: &Levels,
        start: [f64; 2],
        radius_mm: f64,
        mm_per_px: f64,
        raw: padtrack_types::PixelPoint,
    ) -> Option<EdgeFit> {
        let levels = self
            .levels(colour, disc, luma.glare, Direction::Chroma)
            .ok()?;
        let (blur, _) = self.edge_blur_px(&levels, raw.u, raw.v, disc.r_c)?;
        self.edge_fit(colour, disc, &levels, start, radius_mm, blur, mm_per_px)
    }

    /// Measures the local levels around (uc, vc) (inside the image: see
    /// [`Self::check_reach`]).
    fn levels(
        &self,
        colour: PadColour,
        disc: &Disc,
        glare: bool,
        channel: Direction,
    ) -> Result<Levels, Reject> {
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
        // Glare samples say nothing of the circle's colour: they are left
        // out of the interior fraction and stand in the medians for a sample
        // of the colour.
        // A sample at a highlight's rim, the pad blended with white, is
        // neither whitened nor of the colour, but no darker than the pad in
        // any channel: in a circle with glare it is glare's too. (Looked
        // for only when glare was seen: clean circles pay nothing.)
        let glare_seen = glare || interior.iter().any(|p| is_glare(p[0], p[1], p[2]));
        let pad_medians = if glare_seen {
            let mut of_colour = [[0u8; 3]; INTERIOR_SAMPLES];
            let mut n = 0;
            for p in interior
                .iter()
                .filter(|p| self.classifier.is(colour, p[0], p[1], p[2]))
            {
                of_colour[n] = *p;
                n += 1;
            }
            (n > 0).then(|| channel_medians(&of_colour[..n]))
        } else {
            None
        };
        let is_glare_sample = |p: &[u8; 3]| {
            is_glare(p[0], p[1], p[2])
                || pad_medians.is_some_and(|m| {
                    (0..3).all(|c| p[c] >= m[c]) && !self.classifier.is(colour, p[0], p[1], p[2])
                })
        };
        let glare_samples = interior.iter().filter(|p| is_glare_sample(p)).count();
        if glare_samples > 0 {
            let of_colour = interior
                .iter()
                .find(|p| self.classifier.is(colour, p[0], p[1], p[2]))
                .copied();
            if let Some(fill) = of_colour {
                for p in interior.iter_mut().filter(|p| is_glare_sample(p)) {
                    *p = fill;
                }
            }
        }
        // (Whitened ring samples are the floor or clutter outside, not glare.)
        let glare = glare || glare_samples > 0;
        let mut seen = INTERIOR_SAMPLES - glare_samples;
        let mut inside = inside;
        if glare && seen < MIN_SEEN_INTERIOR_SAMPLES {
            // A highlight near the centre hides most of the inner samples:
            // the outer interior is counted too.
            let (outer, _) = self.ring(uc, vc, OUTER_INTERIOR_RADIUS * r_in, ring_dirs);
            seen += outer.iter().filter(|p| !is_glare_sample(p)).count();
            inside += outer
                .iter()
                .filter(|p| self.classifier.is(colour, p[0], p[1], p[2]))
                .count();
        }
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
        let dir = channel.unit(delta, delta_norm);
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
            interior_fraction: if seen >= MIN_SEEN_INTERIOR_SAMPLES {
                inside as f64 / seen as f64
            } else {
                0.0
            },
            glare,
            edge_blur_px: [f32::NAN; 2],
            bed_metric: [[f64::NAN; 2]; 2],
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
        let mut core = if refit_noise {
            self.core_fit::<true>(&levels.dir, levels.s_ref, disc, levels.glare)
        } else {
            self.core_fit::<false>(&levels.dir, levels.s_ref, disc, levels.glare)
        };
        // Glare that no chord or sample met shows as a core residual far
        // above the samples' noise, with a glare pixel in the core (the
        // vector loop's brightest smallest channel: no pass of its own).
        let residual_limit =
            GLARE_RESIDUAL_RATIO * levels.interior_noise.max(GLARE_TEST_NOISE_FLOOR);
        if !levels.glare
            && core
                .is_some_and(|fit| fit.glare_seen && fit.sigma.is_some_and(|s| s > residual_limit))
        {
            levels.glare = true;
            core = self.core_fit::<true>(&levels.dir, levels.s_ref, disc, true);
        }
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

    /// What glare changes in a pass's band sums: a glare pixel's colour
    /// says nothing of the pad under it, so its weight is the model's, the
    /// share of the pixel inside the current circle estimate,
    /// w = clamp(r_c + ½ − r, 0, 1) (r from the current centre, raw px),
    /// instead of the colour's. Such a pixel moves the centre only as far
    /// as the estimate is wrong, and the passes converge on the centre the
    /// visible pixels say. Returns (Δ Σ w·A, Δ Σ w·A·dx, Δ Σ w·A·dy) and
    /// the count of band pixels the model stood in for: one scalar pass
    /// over the band, run only for a circle with glare.
    fn glare_sums(&self, disc: &Disc, band: &Band, gradient: [f32; 2]) -> ([f64; 3], usize) {
        let footprints = self.map.footprints();
        let r_edge = disc.r_c + 0.5;
        let mut delta = [0f64; 3];
        let mut modelled = 0usize;
        disc.band.for_each_pixel(|k, du, dv| {
            let (b, g, r) = (self.data[3 * k], self.data[3 * k + 1], self.data[3 * k + 2]);
            if b.min(g).min(r) < GLARE_RIM_MIN_CHANNEL_LEVEL {
                return;
            }
            modelled += 1;
            let dot = |c: [f32; 3]| c[0] * f32::from(b) + c[1] * f32::from(g) + c[2] * f32::from(r);
            // The vector loop's weight of this pixel (see `lanes::Band`).
            let corr = (1.0 - gradient[1] * dv) - gradient[0] * du;
            let colour_weight = if dot(band.hue) < band.opposite_limit {
                0.0
            } else {
                (dot(band.weight_dir) * corr - band.weight_offset).clamp(0.0, 1.0)
            };
            let (du, dv) = (f64::from(du), f64::from(dv));
            let model_weight = (r_edge - (du * du + dv * dv).sqrt()).clamp(0.0, 1.0);
            let d = (model_weight - f64::from(colour_weight)) * f64::from(footprints.area[k]);
            delta[0] += d;
            delta[1] += d * f64::from(footprints.x[k] - band.xr);
            delta[2] += d * f64::from(footprints.y[k] - band.yr);
        });
        (delta, modelled)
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
        let mut glare_share = 0.0;
        if levels.glare {
            let ([dw, dmx, dmy], modelled) = self.glare_sums(disc, &band, gradient);
            w_sum += dw;
            mx += dmx;
            my += dmy;
            glare_share = uncertainty::band_share(modelled, disc.r_c);
        }
        if w_sum.is_nan() || w_sum <= 0.0 {
            return Err(Reject::Contrast);
        }
        let sigma_w = f64::from(noise * inv);
        let sigma_mm = sigma_w * (0.5 * q).sqrt() / w_sum;
        Ok(Pass {
            bed: [xc + mx / w_sum, yc + my / w_sum],
            area_mm2: w_sum,
            sigma_mm,
            glare_share,
        })
    }
}
