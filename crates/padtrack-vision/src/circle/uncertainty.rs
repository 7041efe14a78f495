//! The uncertainty of a measured circle centre, and of the pose made of
//! two of them (issue 16: an honest covariance on every pose).
//!
//! A centre's error is modelled as the sum of independent parts, each
//! from what the measurement itself shows:
//!
//! 1. **Image noise** through the estimator (already on the bed: both
//!    estimators work in bed millimetres).
//!    - Soft-mask centroid (`refine`): x̂ = Σ w·A·x / Σ w·A, and only the
//!      unsaturated band weights carry noise, σ_w = σ_s/(s_in − s_out)
//!      with σ_s the score's residual noise in the core's illumination
//!      plane (the frame's own residuals). So
//!      Σ_noise = σ_w²·Σ A²·(x − x̂)(x − x̂)ᵀ / (Σ w·A)², which over the
//!      ring of a whole circle is isotropic: σ_w²·(q/2)/(Σ w·A)²·I with
//!      q = Σ A²·|x − x̂|² over the soft pixels.
//!    - Visible-boundary fit (`partial`): Σ_noise = σ²·(JᵀJ)⁻¹ with J the
//!      Jacobian of the residuals |p − c| − R in c and σ² = Σ e²/(n − 2).
//! 2. **Edge model error**, in raw pixels, independent per circle:
//!    σ_ind² = σ₀² + (k_e·(σ_e − σ_sharp)⁺)² + [glare: σ_g² + (k_g·f_g)²],
//!    with σ_e the edge blur measured on two radial profiles (+u, +v) of the
//!    circle (blur and defocus widen it; σ_sharp
//!    [`SHARP_EDGE_WIDTH_PX`] an in-focus edge), f_g the share of the
//!    band whose weights came from the circle model instead of the colour
//!    (glare masked), σ_g [`GLARE_SEEN_SIGMA_PX`] for any circle with
//!    glare and σ₀ a floor (pixel sampling, the 8-bit levels). Carried to the bed with the Jacobian of the camera's
//!    raw → bed mapping at the centre, J_c = (∂raw/∂bed)⁻¹ (central
//!    differences of `Camera::bed_to_raw`, [`JACOBIAN_STEP_MM`]; for a
//!    soft-mask centroid, inside the image, the same from the bed map's
//!    neighbouring pixels, [`raw_to_bed_metric_from_map`]):
//!    Σ = J_c·σ_ind²·I·J_cᵀ.
//! 3. **Common-mode error**, in raw pixels, shared by the two circles of a
//!    pad (both are measured alike, a few centimetres apart: the
//!    illumination model, the smear of a moving robot about its
//!    mid-exposure pose): σ_com² = σ_c0² + (k_c·w_e)², mapped the same
//!    way, with σ_e here the largest of the two profiles' blur (a motion
//!    smear widens the edges along its direction only). It moves the
//!    midpoint and cancels in the heading.
//! 4. **Radial edge bias of a partial fit**: an edge contour displaced by
//!    β along every normal (blur, the 50 % threshold) moves a fixed-radius
//!    fit by δc = −(JᵀJ)⁻¹·Jᵀ·1·β: nothing for a whole circle (Jᵀ·1 ≈ 0),
//!    up to β for a half one. With σ_β = [`PARTIAL_EDGE_BIAS_PX`] raw px
//!    (mapped by the local mm per px), Σ_bias = σ_β²·g·gᵀ, g = (JᵀJ)⁻¹Jᵀ·1;
//!    a bias that grows linearly along the arc (s from −1 to 1, σ
//!    [`PARTIAL_TILT_SHARE`]·σ_β) moves it sideways: + k_t²σ_β²·h·hᵀ,
//!    h = (JᵀJ)⁻¹Jᵀ·s. σ_β² is the larger of
//!    ([`PARTIAL_BIAS_PER_RESIDUAL`]·the fit's RMS residual)² (a deformed
//!    contour shows as both) and
//!    [`PARTIAL_EDGE_BIAS_PX`]², plus (k_o·o·R)² for a share o of outlier
//!    edge points (the occluder's own edge, [`PARTIAL_OUTLIER_BIAS_RADII`]).
//!    The residual term σ²(JᵀJ)⁻¹ is scaled by
//!    [`PARTIAL_RESIDUAL_CORRELATION`] (neighbouring edge points' errors
//!    are correlated).
//! 5. **Covered area of a full fit**: a soft-mask centroid of a circle
//!    whose area is a share f short of the calibration's (a cover the
//!    area test let through) is off by about f/(1 − f)·0.8·R
//!    ([`MISSING_CENTROID_RADII`]) in an unknown direction: half its
//!    square on each axis.
//!
//! **The pose** (x, y, θ) of yellow Y and blue B (equation 22: midpoint,
//! θ = acos((x_Y − x_B)/ρ) signed by y_Y − y_B, i.e. atan2(d_y, d_x) with
//! d = Y − B, ρ = |d|) is linearised: with
//! G = ∂(x, y, θ)/∂(Y, B) =
//!
//! ```text
//! [ ½     0     ½     0   ]
//! [ 0     ½     0     ½   ]
//! [ −d_y/ρ²  d_x/ρ²  d_y/ρ²  −d_x/ρ² ]
//! ```
//!
//! and the 4×4 covariance of (Y, B)
//! [[A_Y + S, S], [S, A_B + S]] (A the independent parts, S the mean of
//! the two circles' common-mode parts), P = G·Σ·Gᵀ. The x–θ and y–θ cross
//! terms are ½·(A_Y − A_B)·∇θ: non-zero when the circles differ, as when
//! one is partly covered.
//!
//! **The pad's own check** (for a pad with a circle measured from its
//! visible boundary only: an occluder that cut one circle may have
//! covered part of the other one's edge too, unseen by its area test; on
//! whole pads the blur's pull between the two circles would trip it):
//! the centres are D (the calibration's centre distance) apart. The residual r = ρ − D has the predicted variance
//! v = ûᵀ(A_Y + A_B)û (û = d/ρ; the shared part cancels). When r² >
//! 3²·v ([`PAIR_GATE_SIGMAS`]: 0.3 % of honest pads) an error the
//! circles did not see is there, and (r² − v)/2 is added to each circle's
//! independent part on both axes before the propagation. (Errors across
//! the axis escape this check: the detector also checks a whole circle
//! beside a partial one against its own visible boundary,
//! `Detector::cross_checked`.)

use padtrack_geometry::Camera;
use padtrack_types::{BedPoint, PoseCovariance};

use super::{CircleFinder, Levels, round_i32};
use crate::map::BedMap;
use padtrack_types::PixelPoint;

/// A 2×2 covariance of a bed point, mm².
pub type Covariance2 = [[f64; 2]; 2];

/// Step of the central differences of the raw ↔ bed Jacobian, mm.
pub const JACOBIAN_STEP_MM: f64 = 1.0;
/// Floor of the independent edge-model error, raw px.
pub const EDGE_FLOOR_SIGMA_PX: f64 = 0.0045;
/// Independent edge-model error per raw px of measured edge width.
pub const EDGE_WIDTH_SIGMA_PER_PX: f64 = 0.03;
/// Independent error when the whole band is glare-masked, raw px (scaled
/// by the masked share).
pub const GLARE_SIGMA_PX: f64 = 1.0;
/// Distance of a covered part's centroid from the circle's centre, radii
/// (a segment of a tenth of the disc lies about 0.8·R out).
pub const MISSING_CENTROID_RADII: f64 = 0.8;
/// Largest missing share counted (the area test rejects more).
const MAX_MISSING_SHARE: f64 = 0.5;
/// A partial fit's radial bias per share of its edge points that were
/// outliers, in circle radii: outliers are the occluder's own edge, and
/// the inliers beside them (where the two edges meet) bias the fit.
pub const PARTIAL_OUTLIER_BIAS_RADII: f64 = 0.025;
/// Independent error of a circle in which glare was seen, raw px: glare
/// left out of the core tilts the illumination plane less well fitted.
pub const GLARE_SEEN_SIGMA_PX: f64 = 0.012;
/// A pad whose centre distance is off by more than this many of its
/// predicted σ has its circles' covariance inflated by the excess.
pub const PAIR_GATE_SIGMAS: f64 = 3.0;
/// Floor of the error shared by a pad's two circles, raw px.
pub const COMMON_FLOOR_SIGMA_PX: f64 = 0.0035;
/// Shared error per raw px of measured edge width beyond
/// [`SHARP_EDGE_WIDTH_PX`].
pub const COMMON_WIDTH_SIGMA_PER_PX: f64 = 0.02;
/// Edge width of an in-focus, still circle, raw px (the soft band of the
/// realistic profile's 0.8 px lens blur): the common-mode width term counts
/// only the widening beyond it.
pub const SHARP_EDGE_WIDTH_PX: f64 = 1.0;
/// σ of the radial bias of a partial fit's edge points, raw px.
pub const PARTIAL_EDGE_BIAS_PX: f64 = 0.025;
/// σ_β of a partial fit per RMS residual of its edge points.
pub const PARTIAL_BIAS_PER_RESIDUAL: f64 = 0.4;
/// σ of the along-the-arc growing bias per σ_β of the uniform one.
pub const PARTIAL_TILT_SHARE: f64 = 0.3;
/// Edge points of a partial fit whose errors are correlated (neighbouring
/// rays cross the same blurred stretch of edge, and the two ray sets
/// overlap): σ²(JᵀJ)⁻¹ is scaled by it.
pub const PARTIAL_RESIDUAL_CORRELATION: f64 = 1.5;
/// Floor of a partial fit's independent error, raw px (the edge points'
/// errors are correlated along the arc, which σ²(JᵀJ)⁻¹ does not know).
pub const PARTIAL_FLOOR_SIGMA_PX: f64 = 0.02;

/// A circle centre's covariance on the bed, split as the pose needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentreCovariance {
    /// The part independent of the other circle of the pad, mm².
    pub independent: Covariance2,
    /// The part shared with the other circle of the pad, mm².
    pub common: Covariance2,
}

impl CentreCovariance {
    /// The centre's whole covariance, mm².
    pub fn total(&self) -> Covariance2 {
        add(self.independent, self.common)
    }
}

/// a + b.
pub fn add(a: Covariance2, b: Covariance2) -> Covariance2 {
    std::array::from_fn(|i| std::array::from_fn(|j| a[i][j] + b[i][j]))
}

/// s·a.
fn scale(a: Covariance2, s: f64) -> Covariance2 {
    a.map(|row| row.map(|v| v * s))
}

/// The square root of the larger eigenvalue: the standard uncertainty
/// along the worst direction.
pub fn larger_sigma(c: &Covariance2) -> f64 {
    let mean = 0.5 * (c[0][0] + c[1][1]);
    let spread = (0.25 * (c[0][0] - c[1][1]).powi(2) + c[0][1] * c[1][0]).sqrt();
    (mean + spread).max(0.0).sqrt()
}

/// J·Jᵀ for the raw → bed Jacobian J at a bed point (mm² per px²): what an
/// isotropic 1 px² raw covariance becomes on the bed. `None` where the
/// camera cannot map the neighbourhood.
pub fn raw_to_bed_metric(camera: &Camera, bed: BedPoint) -> Option<Covariance2> {
    let h = JACOBIAN_STEP_MM;
    let at = |dx: f64, dy: f64| camera.bed_to_raw(BedPoint::new(bed.x_mm + dx, bed.y_mm + dy));
    let (xp, xm, yp, ym) = (
        at(h, 0.0).ok()?,
        at(-h, 0.0).ok()?,
        at(0.0, h).ok()?,
        at(0.0, -h).ok()?,
    );
    // K = ∂raw/∂bed by columns; J = K⁻¹.
    let k = [
        [(xp.u - xm.u) / (2.0 * h), (yp.u - ym.u) / (2.0 * h)],
        [(xp.v - xm.v) / (2.0 * h), (yp.v - ym.v) / (2.0 * h)],
    ];
    let det = k[0][0] * k[1][1] - k[0][1] * k[1][0];
    if !det.is_finite() || det == 0.0 {
        return None;
    }
    let j = [
        [k[1][1] / det, -k[0][1] / det],
        [-k[1][0] / det, k[0][0] / det],
    ];
    Some(std::array::from_fn(|r| {
        std::array::from_fn(|c| j[r][0] * j[c][0] + j[r][1] * j[c][1])
    }))
}

/// Half-length of each edge profile about the circle's edge, raw px.
pub const EDGE_PROFILE_HALF_PX: i32 = 4;

/// [`raw_to_bed_metric`] from the bed map's pixel grid, for a centre
/// inside the image with a pixel's margin (the soft-mask centroid's): the
/// Jacobian's columns are central differences of neighbouring pixels'
/// footprint centroids, J = [(x(u+1) − x(u−1))/2, (x(v+1) − x(v−1))/2],
/// four table reads instead of four lens evaluations. `None` at the
/// border or where the map has no footprint.
pub fn raw_to_bed_metric_from_map(map: &BedMap, raw: PixelPoint) -> Option<Covariance2> {
    let (u, v) = (round_i32(raw.u), round_i32(raw.v));
    if u < 1 || v < 1 || u + 1 >= map.width() as i32 || v + 1 >= map.height() as i32 {
        return None;
    }
    let at = |du: i32, dv: i32| map.pixel_bed((u + du) as usize, (v + dv) as usize);
    let (xp, xm, yp, ym) = (at(1, 0)?, at(-1, 0)?, at(0, 1)?, at(0, -1)?);
    let j = [
        [0.5 * (xp[0] - xm[0]), 0.5 * (yp[0] - ym[0])],
        [0.5 * (xp[1] - xm[1]), 0.5 * (yp[1] - ym[1])],
    ];
    let metric: Covariance2 =
        std::array::from_fn(|r| std::array::from_fn(|c| j[r][0] * j[c][0] + j[r][1] * j[c][1]));
    metric
        .iter()
        .flatten()
        .all(|m| m.is_finite())
        .then_some(metric)
}

impl CircleFinder<'_> {
    /// The edge's blur σ_e along two image axes from the centre (+u, +v:
    /// a blur or smear widens both sides of a circle alike), raw px, as
    /// (mean, largest); measured once per set of levels and reused with
    /// them. Each profile's pixels
    /// within [`EDGE_PROFILE_HALF_PX`] of the edge get the soft weight
    /// w = clamp((s − s_out)/(s_in − s_out)) of the levels; for an edge
    /// blurred by a Gaussian of σ_e (w = Φ(−r/σ_e)), ∫ w(1 − w) dr =
    /// σ_e/√π, so σ_e = √π·Σ w(1 − w) over the unit-spaced pixels. A
    /// motion smear widens the edges along its direction: the largest.
    /// `None` when a profile leaves the image.
    pub(super) fn edge_blur_px(
        &self,
        levels: &Levels,
        uc: f64,
        vc: f64,
        r_c: f64,
    ) -> Option<(f64, f64)> {
        let contrast = levels.s_in - levels.s_out;
        if contrast.is_nan() || contrast <= 0.0 {
            return None;
        }
        let (cu, cv) = (round_i32(uc), round_i32(vc));
        let from = round_i32(r_c) - EDGE_PROFILE_HALF_PX;
        let to = from + 2 * EDGE_PROFILE_HALF_PX;
        // Both ends of every profile inside the image: checked once.
        if from < 0 || !self.inside(cu + to, cv + to) {
            return None;
        }
        let inv = 1.0 / contrast;
        let d = levels.dir.map(|c| c * inv);
        let offset = levels.s_out * inv;
        let row = 3 * self.width as isize;
        let centre = 3 * (cv as isize * self.width as isize + cu as isize);
        let mut widths = [0.0f64; 2];
        // (pixel stride, gradient along the profile, the centre's offset
        // from its pixel along it).
        let profiles = [
            (3, levels.gradient[0], (uc - f64::from(cu)) as f32),
            (row, levels.gradient[1], (vc - f64::from(cv)) as f32),
        ];
        for (width, (stride, gradient, offset_px)) in widths.iter_mut().zip(profiles) {
            let mut sum = 0.0f32;
            for k in from..=to {
                let i = (centre + stride * k as isize) as usize;
                let (b, g, r) = (self.data[i], self.data[i + 1], self.data[i + 2]);
                let score = d[0] * f32::from(b) + d[1] * f32::from(g) + d[2] * f32::from(r);
                // The plane's illumination at the pixel's distance.
                let corr = 1.0 - gradient * (k as f32 - offset_px);
                let w = (score * corr - offset).clamp(0.0, 1.0);
                sum += w * (1.0 - w);
            }
            *width = f64::from(sum) * std::f64::consts::PI.sqrt();
        }
        let mean = 0.5 * (widths[0] + widths[1]);
        let largest = widths.iter().copied().fold(0.0, f64::max);
        Some((mean, largest))
    }
}

/// The share of a soft band of radius `r_c` px that `pixels` band pixels
/// make: over its area 2π·r_c·(BAND_INNER_PX + BAND_OUTER_PX), at most 1.
pub fn band_share(pixels: usize, r_c: f64) -> f64 {
    let band_px = std::f64::consts::TAU * r_c * (super::BAND_INNER_PX + super::BAND_OUTER_PX);
    if band_px > 0.0 {
        (pixels as f64 / band_px).min(1.0)
    } else {
        1.0
    }
}

/// The covariance of a soft-mask centroid: `noise_sigma_mm` the isotropic
/// noise term on the bed (see the module's docs), `edge_blur_px` the mean
/// and largest edge blur (`CircleFinder::edge_blur_px`), `glare` the share of the band the circle model
/// stood in for when glare was seen in the circle (`None` without glare), `area_ratio` the measured over the expected area,
/// `radius_mm` the circle's, `metric` from [`raw_to_bed_metric`].
pub fn full_fit(
    noise_sigma_mm: f64,
    edge_blur_px: (f64, f64),
    glare: Option<f64>,
    area_ratio: f64,
    radius_mm: f64,
    metric: Covariance2,
) -> CentreCovariance {
    // A covered part (area share f short of the circle's, its centroid
    // about MISSING_CENTROID_RADII·R out) moves the centroid by
    // f/(1 − f)·MISSING_CENTROID_RADII·R in an unknown direction: half
    // of its square on each axis.
    let missing = (1.0 - area_ratio).clamp(0.0, MAX_MISSING_SHARE);
    let shift = missing / (1.0 - missing) * MISSING_CENTROID_RADII * radius_mm;
    let noise = noise_sigma_mm * noise_sigma_mm + 0.5 * shift * shift;
    let (mean_blur, largest_blur) = edge_blur_px;
    let independent_px2 = EDGE_FLOOR_SIGMA_PX.powi(2)
        + (EDGE_WIDTH_SIGMA_PER_PX * (mean_blur - SHARP_EDGE_WIDTH_PX).max(0.0)).powi(2)
        + glare.map_or(0.0, |share| {
            GLARE_SEEN_SIGMA_PX.powi(2) + (GLARE_SIGMA_PX * share.clamp(0.0, 1.0)).powi(2)
        });
    let widening = (largest_blur - SHARP_EDGE_WIDTH_PX).max(0.0);
    let common_px2 = COMMON_FLOOR_SIGMA_PX.powi(2) + (COMMON_WIDTH_SIGMA_PER_PX * widening).powi(2);
    CentreCovariance {
        independent: add([[noise, 0.0], [0.0, noise]], scale(metric, independent_px2)),
        common: scale(metric, common_px2),
    }
}

/// The covariance of a fixed-radius fit of a visible boundary: `normal`
/// JᵀJ as (a₁₁, a₁₂, a₂₂), `radial` Jᵀ·1 (the residuals' gradient summed
/// over the inliers) and `tilt` Jᵀ·s (s from −1 at the arc's start to 1
/// at its end: a bias that grows along the arc moves the centre
/// sideways), `residual_variance` σ² = Σ e²/(n − 2), mm²,
/// `outlier_share` the share of the edge points that were outliers,
/// `radius_mm` the circle's,
/// `mm_per_px` at the centre. `None` when JᵀJ is singular.
#[allow(clippy::too_many_arguments)]
pub fn partial_fit(
    normal: [f64; 3],
    [radial, tilt]: [[f64; 2]; 2],
    residual_variance: f64,
    outlier_share: f64,
    radius_mm: f64,
    mm_per_px: f64,
    metric: Covariance2,
) -> Option<CentreCovariance> {
    let [a, b, c] = normal;
    let det = a * c - b * b;
    if !det.is_finite() || det <= 0.0 {
        return None;
    }
    let inverse = [[c / det, -b / det], [-b / det, a / det]];
    let solve = |v: [f64; 2]| {
        [
            inverse[0][0] * v[0] + inverse[0][1] * v[1],
            inverse[1][0] * v[0] + inverse[1][1] * v[1],
        ]
    };
    let (g, h) = (solve(radial), solve(tilt));
    let t = PARTIAL_TILT_SHARE * PARTIAL_TILT_SHARE;
    // The contour's radial bias is of the size of its residuals (a
    // deformed contour shows as both), at least the blur's share.
    let bias = (PARTIAL_BIAS_PER_RESIDUAL.powi(2) * residual_variance)
        .max((PARTIAL_EDGE_BIAS_PX * mm_per_px).powi(2))
        + (PARTIAL_OUTLIER_BIAS_RADII * outlier_share.clamp(0.0, 1.0) * radius_mm).powi(2);
    let bias_cov = [
        [
            bias * (g[0] * g[0] + t * h[0] * h[0]),
            bias * (g[0] * g[1] + t * h[0] * h[1]),
        ],
        [
            bias * (g[1] * g[0] + t * h[1] * h[0]),
            bias * (g[1] * g[1] + t * h[1] * h[1]),
        ],
    ];
    let independent = add(
        add(
            scale(inverse, PARTIAL_RESIDUAL_CORRELATION * residual_variance),
            bias_cov,
        ),
        scale(metric, PARTIAL_FLOOR_SIGMA_PX.powi(2)),
    );
    Some(CentreCovariance {
        independent,
        common: scale(metric, COMMON_FLOOR_SIGMA_PX.powi(2)),
    })
}

/// The covariance of the pose (x, y, θ) from the yellow and blue centres
/// and their covariances, checked against the centre distance
/// `check_distance_mm` when given (see the module's docs; the maths is the
/// linearisation of equation 22).
pub fn pose_covariance(
    yellow: BedPoint,
    blue: BedPoint,
    yellow_cov: &CentreCovariance,
    blue_cov: &CentreCovariance,
    check_distance_mm: Option<f64>,
) -> PoseCovariance {
    let (dx, dy) = (yellow.x_mm - blue.x_mm, yellow.y_mm - blue.y_mm);
    let rho2 = (dx * dx + dy * dy).max(f64::MIN_POSITIVE);
    // The known centre distance checks the two centres: along the pad's
    // axis û, r = ρ − D has the variance ûᵀ(A_Y + A_B)û. A residual beyond
    // PAIR_GATE_SIGMAS of it shows an error the circles did not see (a
    // cover the area test let through): its excess, r² − var, is shared
    // by the two circles as isotropic variance.
    let rho = rho2.sqrt();
    let axis = [dx / rho, dy / rho];
    let along = |c: &Covariance2| {
        axis[0] * (c[0][0] * axis[0] + c[0][1] * axis[1])
            + axis[1] * (c[1][0] * axis[0] + c[1][1] * axis[1])
    };
    let predicted = along(&yellow_cov.independent) + along(&blue_cov.independent);
    let residual2 = check_distance_mm.map_or(0.0, |d| (rho - d).powi(2));
    let excess = if residual2 > PAIR_GATE_SIGMAS * PAIR_GATE_SIGMAS * predicted {
        0.5 * (residual2 - predicted)
    } else {
        0.0
    };
    let inflate = |c: &CentreCovariance| CentreCovariance {
        independent: add(c.independent, [[excess, 0.0], [0.0, excess]]),
        common: c.common,
    };
    let (yellow_cov, blue_cov) = (&inflate(yellow_cov), &inflate(blue_cov));
    // Equation 22 linearised over (Y, B) with Σ = [[A_Y, S], [S, A_B]]
    // (S the shared block): the midpoint's gradient is ½[I, I] and the
    // heading's [h, −h] with h = (−Δy, Δx)/ρ², so, in closed form (the same
    // as G Σ Gᵀ, a third of its cost on the tracking path):
    //   P_pp = ¼ (A_Y + A_B + 2S),  P_pθ = ½ (A_Y − A_B) h,
    //   P_θθ = hᵀ (A_Y + A_B − 2S) h.
    let shared = scale(add(yellow_cov.common, blue_cov.common), 0.5);
    let (a_y, a_b) = (
        add(yellow_cov.independent, shared),
        add(blue_cov.independent, shared),
    );
    let h = [-dy / rho2, dx / rho2];
    let sum = |i: usize, j: usize| a_y[i][j] + a_b[i][j];
    let diff = |i: usize, j: usize| a_y[i][j] - a_b[i][j];
    let pp = |i: usize, j: usize| 0.25 * (sum(i, j) + 2.0 * shared[i][j]);
    let p_theta = |i: usize| 0.5 * (diff(i, 0) * h[0] + diff(i, 1) * h[1]);
    let q = |i: usize, j: usize| sum(i, j) - 2.0 * shared[i][j];
    // q is symmetric, so its off-diagonal term counts twice.
    let tt = h[0] * h[0] * q(0, 0) + 2.0 * h[0] * h[1] * q(0, 1) + h[1] * h[1] * q(1, 1);
    let (xy, x_theta, y_theta) = (pp(0, 1), p_theta(0), p_theta(1));
    PoseCovariance([
        [pp(0, 0), xy, x_theta],
        [xy, pp(1, 1), y_theta],
        [x_theta, y_theta, tt],
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use padtrack_geometry::pose_from_centres;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    fn centre(independent: Covariance2, common: Covariance2) -> CentreCovariance {
        CentreCovariance {
            independent,
            common,
        }
    }

    /// The linearised pose covariance against a Monte-Carlo of equation
    /// 22 itself (`pose_from_centres`), with correlated, unequal circle
    /// errors: every entry, cross terms included.
    #[test]
    fn pose_covariance_matches_a_monte_carlo_of_equation_22() {
        let yellow = BedPoint::new(412.0, 233.0);
        let blue = BedPoint::new(412.0 - 75.0 * 0.6, 233.0 - 75.0 * 0.8);
        let cy = centre([[0.04, 0.01], [0.01, 0.02]], [[0.01, 0.0], [0.0, 0.01]]);
        let cb = centre([[0.2, -0.05], [-0.05, 0.1]], [[0.01, 0.0], [0.0, 0.01]]);
        let p = pose_covariance(yellow, blue, &cy, &cb, Some(75.0));
        // Draw (Y, B) from the 4×4 covariance by nalgebra's Cholesky factor.
        let shared = [[0.01, 0.0], [0.0, 0.01]];
        let sigma = nalgebra::Matrix4::from_fn(|i, j| {
            let block = match (i < 2, j < 2) {
                (true, true) => add(cy.independent, shared),
                (false, false) => add(cb.independent, shared),
                _ => shared,
            };
            block[i % 2][j % 2]
        });
        let l = sigma.cholesky().expect("positive definite").l();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(16);
        let truth = pose_from_centres(yellow, blue).unwrap();
        let n = 200_000;
        let mut acc = nalgebra::Matrix3::<f64>::zeros();
        for _ in 0..n {
            let z = nalgebra::Vector4::from_fn(|_, _| StandardNormal.sample(&mut rng));
            let e = l * z;
            let pose = pose_from_centres(
                BedPoint::new(yellow.x_mm + e[0], yellow.y_mm + e[1]),
                BedPoint::new(blue.x_mm + e[2], blue.y_mm + e[3]),
            )
            .unwrap();
            let d = nalgebra::Vector3::new(
                pose.x_mm - truth.x_mm,
                pose.y_mm - truth.y_mm,
                padtrack_geometry::wrap_angle(pose.theta_rad - truth.theta_rad),
            );
            acc += d * d.transpose() / f64::from(n);
        }
        for (i, j) in (0..3).flat_map(|i| (0..3).map(move |j| (i, j))) {
            let scale = (p.0[i][i] * p.0[j][j]).sqrt();
            assert!(
                (acc[(i, j)] - p.0[i][j]).abs() < 0.02 * scale,
                "[{i}][{j}]: Monte-Carlo {} vs linearised {}",
                acc[(i, j)],
                p.0[i][j]
            );
        }
        assert!(p.is_valid());
        // Unequal circles: the position and heading errors are correlated.
        assert!(p.0[0][2].abs() > 0.05 * (p.0[0][0] * p.0[2][2]).sqrt());
    }

    /// The shared part moves the midpoint only: it cancels in the heading.
    #[test]
    fn common_mode_error_leaves_the_heading_alone() {
        let yellow = BedPoint::new(100.0, 0.0);
        let blue = BedPoint::new(25.0, 0.0);
        let none = [[0.0; 2]; 2];
        let common = [[0.5, 0.0], [0.0, 0.5]];
        let p = pose_covariance(
            yellow,
            blue,
            &centre(none, common),
            &centre(none, common),
            Some(75.0),
        );
        assert!((p.0[0][0] - 0.5).abs() < 1e-12 && (p.0[1][1] - 0.5).abs() < 1e-12);
        assert!(p.0[2][2].abs() < 1e-15 && p.0[0][2].abs() < 1e-15);
        // Independent errors: a quarter of the sum on the midpoint, the
        // difference over ρ² on the heading.
        let ind = [[0.5, 0.0], [0.0, 0.5]];
        let p = pose_covariance(
            yellow,
            blue,
            &centre(ind, none),
            &centre(ind, none),
            Some(75.0),
        );
        assert!((p.0[0][0] - 0.25).abs() < 1e-12);
        assert!((p.0[2][2] - 1.0 / 75.0f64.powi(2)).abs() < 1e-15);
    }

    /// A pad whose centre distance is off by more than 3 σ of its
    /// predicted spread has its circles' variance raised by the excess;
    /// one within it, or a pad not checked, keeps its covariance.
    #[test]
    fn the_centre_distance_check_inflates_only_pads_that_disagree() {
        let ind = [[0.01, 0.0], [0.0, 0.01]];
        let none = [[0.0; 2]; 2];
        let c = centre(ind, none);
        let blue = BedPoint::new(0.0, 0.0);
        let far = BedPoint::new(77.0, 0.0);
        let near = BedPoint::new(75.2, 0.0);
        let unchecked = pose_covariance(far, blue, &c, &c, None);
        let within = pose_covariance(near, blue, &c, &c, Some(75.0));
        assert_eq!(within, pose_covariance(near, blue, &c, &c, None));
        let off = pose_covariance(far, blue, &c, &c, Some(75.0));
        // r² = 4 mm², predicted 0.02 mm²: each circle gains (4 − 0.02)/2
        // on each axis, the midpoint a quarter of twice that.
        let expected = 0.25 * 2.0 * (0.01 + 0.5 * (4.0 - 0.02));
        assert!((off.0[0][0] - expected).abs() < 1e-12, "{}", off.0[0][0]);
        assert!((unchecked.0[0][0] - 0.005).abs() < 1e-12);
    }

    /// A half circle's radial bias moves its centre along the visible
    /// arc's axis; a whole circle's does not.
    #[test]
    fn a_half_circle_pays_for_its_radial_bias() {
        let radius = 32.5;
        let normal_and_radial = |from: f64, to: f64| {
            let (mut n, mut r) = ([0.0; 3], [0.0; 2]);
            for k in 0..64 {
                let phi = from + (to - from) * (k as f64 + 0.5) / 64.0;
                let j = [-phi.cos(), -phi.sin()];
                n[0] += j[0] * j[0];
                n[1] += j[0] * j[1];
                n[2] += j[1] * j[1];
                r[0] += j[0];
                r[1] += j[1];
            }
            (n, r)
        };
        let metric = [[1e-6, 0.0], [0.0, 1e-6]];
        let (n, r) = normal_and_radial(0.0, std::f64::consts::TAU);
        let whole = partial_fit(n, [r, [0.0; 2]], 0.0, 0.0, radius, 3.2, metric).unwrap();
        let (n, r) = normal_and_radial(-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
        let half = partial_fit(n, [r, [0.0; 2]], 0.0, 0.0, radius, 3.2, metric).unwrap();
        let bias = (PARTIAL_EDGE_BIAS_PX * 3.2).powi(2);
        assert!(whole.independent[0][0] < 1e-3 * bias);
        // The visible half faces +x: g = (JᵀJ)⁻¹Jᵀ1 = (−4/π·..., 0) ⇒ the
        // x variance is (4/π)²·σ_β² (mean of cos over the half is 2/π, its
        // square's mean ½).
        let expected = bias * (4.0 / std::f64::consts::PI).powi(2);
        assert!(
            (half.independent[0][0] - expected).abs() < 0.01 * expected,
            "{} vs {expected}",
            half.independent[0][0]
        );
        assert!(half.independent[1][1] < 1e-3 * bias);
    }

    /// The bed map's pixel-grid Jacobian agrees with the lens model's
    /// central differences (the map's footprints are the lens model's).
    #[test]
    fn map_and_camera_jacobians_agree() {
        use padtrack_geometry::{Distortion, LensModel};
        let camera = Camera {
            lens: Some(
                LensModel::new(
                    700.0,
                    700.0,
                    384.0,
                    288.0,
                    Distortion::PlumbBob([-0.3, 0.1, 0.0, 0.0, 0.0]),
                )
                .unwrap(),
            ),
            ..Camera::default()
        };
        let map = BedMap::new(&camera).unwrap();
        for (u, v) in [(384.0, 288.0), (40.3, 30.7), (700.2, 520.9), (200.5, 400.1)] {
            let raw = PixelPoint::new(u, v);
            let bed = camera.raw_to_bed(raw).unwrap();
            let from_camera = raw_to_bed_metric(&camera, bed).unwrap();
            let from_map = raw_to_bed_metric_from_map(&map, raw).unwrap();
            for (a, b) in from_camera.iter().flatten().zip(from_map.iter().flatten()) {
                assert!(
                    (a - b).abs() < 0.02 * from_camera[0][0],
                    "{from_camera:?} vs {from_map:?}"
                );
            }
        }
    }

    #[test]
    fn larger_sigma_is_the_major_axis() {
        // Eigenvalues 4 and 1, rotated by 30°.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let m = [
            [4.0 * c * c + s * s, 3.0 * c * s],
            [3.0 * c * s, 4.0 * s * s + c * c],
        ];
        assert!((larger_sigma(&m) - 2.0).abs() < 1e-12);
    }
}
