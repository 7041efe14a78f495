//! The luma edge fit ([`super::EdgeChannel::Luma`]): a circle's centre
//! and radius fitted to its blurred edge by robust Gauss–Newton, on the
//! bed, after the soft-mask centroid converged.
//!
//! In a decoded 4:2:0 frame the luma keeps the detail, but a pad colour's
//! luma contrast can be small (blue against the dark body: ≈ 47 grey
//! levels, against ≈ 170 along its colour): the soft-mask centroid counts
//! every unsaturated band pixel alike, most of them noise, and its pose
//! error was 2.6× the colour's on uncompressed frames. The model instead
//! weights each pixel by how much the edge's position changes it (the
//! Cramér–Rao weighting): with ρ the distance of a pixel's bed point from
//! the centre c, R the radius, σ the measured edge blur and C = s_in − s_out,
//!
//! ```text
//! s′(p) = s_out + C·Φ((R − ρ)/σ),    ρ = |p − c|
//! ```
//!
//! (s′ the luma score brought to the centre's illumination, as in the
//! pass). (c, R) minimise Σ ψ(s′ − model) with Huber's ψ at
//! [`HUBER_SIGMAS`] × the noise, so that a neighbour's light leaking into
//! the band (the yellow circle 3 px from the blue one) and block ringing
//! count as outliers rather than edge. The covariance is σ̂²·(JᵀWJ)⁻¹
//! with σ̂² the residuals' own variance, which grows with the codec's
//! error, times 1 + 2ρ for the correlation ρ of horizontally neighbouring
//! residuals (a codec's errors are shared by neighbouring pixels).

use super::{CircleFinder, Disc, GLARE_RIM_MIN_CHANNEL_LEVEL, Levels, OPPOSITE_HUE_FRACTION};
use padtrack_types::PadColour;

/// Gauss–Newton steps at most.
const MAX_STEPS: usize = 4;
/// A step smaller than this has converged, mm.
const CONVERGED_MM: f64 = 1e-4;
/// A fit that moves the centre farther than this from the centroid has
/// failed (the centroid is within a few tenths of a mm), mm.
const MAX_SHIFT_MM: f64 = 1.5;
/// Huber's threshold, in units of the score's noise.
pub const HUBER_SIGMAS: f64 = 2.0;
/// Smallest edge blur used by the model, raw px: a sharper edge is still
/// spread over its pixel (the box of one pixel has σ = 1/√12 ≈ 0.29).
const MIN_BLUR_PX: f64 = 0.3;
/// Largest variance inflation from correlated residuals: 1 + 2ρ with
/// the neighbours' correlation ρ ≤ 1 (see `edge_fit`).
const MAX_CORRELATION_INFLATION: f64 = 3.0;
/// Fewest pixels for a fit.
const MIN_PIXELS: usize = 24;

/// A fitted edge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct EdgeFit {
    /// Centre on the bed, mm.
    pub centre: [f64; 2],
    /// Covariance of the centre, mm².
    pub covariance: [[f64; 2]; 2],
}

impl EdgeFit {
    /// Two fits of one centre combined by their information:
    /// P = (P₁⁻¹ + P₂⁻¹)⁻¹, c = P·(P₁⁻¹c₁ + P₂⁻¹c₂); `self` when either
    /// covariance cannot be inverted.
    pub fn fused(&self, other: &EdgeFit) -> EdgeFit {
        let (Some(i1), Some(i2)) = (invert2(&self.covariance), invert2(&other.covariance)) else {
            return *self;
        };
        let info = [
            [i1[0][0] + i2[0][0], i1[0][1] + i2[0][1]],
            [i1[1][0] + i2[1][0], i1[1][1] + i2[1][1]],
        ];
        let Some(p) = invert2(&info) else {
            return *self;
        };
        let weighted: [f64; 2] = std::array::from_fn(|i| {
            (0..2)
                .map(|j| i1[i][j] * self.centre[j] + i2[i][j] * other.centre[j])
                .sum()
        });
        EdgeFit {
            centre: std::array::from_fn(|i| (0..2).map(|j| p[i][j] * weighted[j]).sum()),
            covariance: p,
        }
    }
}

/// The inverse of a 2×2 matrix; `None` when singular.
fn invert2(m: &[[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    (det.is_finite() && det > 0.0).then(|| {
        [
            [m[1][1] / det, -m[0][1] / det],
            [-m[1][0] / det, m[0][0] / det],
        ]
    })
}

/// Φ(x), the standard normal CDF, from erfc by Abramowitz & Stegun
/// 7.1.26 (absolute error below 1.5·10⁻⁷).
fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() * std::f64::consts::FRAC_1_SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erfc = poly * (-z * z).exp();
    if x >= 0.0 {
        1.0 - 0.5 * erfc
    } else {
        0.5 * erfc
    }
}

/// φ(x), the standard normal density.
fn normal_pdf(x: f64) -> f64 {
    (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

impl CircleFinder<'_> {
    /// Fits the edge of the circle whose last pass ran over `disc` with
    /// `levels`, starting from the centroid `start` (bed, mm) and radius
    /// `radius_mm`; `blur_px` the measured edge blur, `mm_per_px` the
    /// scale at the centre. `None` when the fit is ill-conditioned or
    /// wanders off.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn edge_fit(
        &self,
        colour: PadColour,
        disc: &Disc,
        levels: &Levels,
        start: [f64; 2],
        radius_mm: f64,
        blur_px: f64,
        mm_per_px: f64,
    ) -> Option<EdgeFit> {
        let footprints = self.map.footprints();
        let dir = levels.dir;
        let hue = self.classifier.test(colour).coefficients();
        let opposite_limit = -OPPOSITE_HUE_FRACTION * levels.hue_contrast;
        let (s_out, contrast) = (
            f64::from(levels.s_out),
            f64::from(levels.s_in - levels.s_out),
        );
        let sigma = blur_px.max(MIN_BLUR_PX) * mm_per_px;
        let huber = HUBER_SIGMAS * f64::from(levels.noise);
        let gradient = levels.gradient;
        let glare = levels.glare;
        let (mut c, mut r) = (start, radius_mm);
        let mut last = None;
        for _ in 0..MAX_STEPS {
            // JᵀWJ (upper triangle of 3×3), JᵀWe, Σ w e², Σ w, n.
            let mut a = [0f64; 6];
            let mut b = [0f64; 3];
            let (mut wee, mut wsum, mut n) = (0f64, 0f64, 0usize);
            let (mut prev_k, mut prev_e, mut lag) = (usize::MAX, 0f64, 0f64);
            disc.band.for_each_pixel(|k, du, dv| {
                let (pb, pg, pr) = (self.data[3 * k], self.data[3 * k + 1], self.data[3 * k + 2]);
                if glare && pb.min(pg).min(pr) >= GLARE_RIM_MIN_CHANNEL_LEVEL {
                    return;
                }
                let dot = |w: [f32; 3]| {
                    w[0] * f32::from(pb) + w[1] * f32::from(pg) + w[2] * f32::from(pr)
                };
                if dot(hue) < opposite_limit {
                    return;
                }
                let corr = (1.0 - gradient[1] * dv) - gradient[0] * du;
                let s = f64::from(dot(dir) * corr);
                let (dx, dy) = (
                    f64::from(footprints.x[k]) - c[0],
                    f64::from(footprints.y[k]) - c[1],
                );
                let rho = (dx * dx + dy * dy).sqrt().max(f64::MIN_POSITIVE);
                let t = (r - rho) / sigma;
                let e = s - (s_out + contrast * normal_cdf(t));
                let slope = contrast * normal_pdf(t) / sigma;
                let j = [slope * dx / rho, slope * dy / rho, slope];
                let w = if e.abs() <= huber {
                    1.0
                } else {
                    huber / e.abs()
                };
                a[0] += w * j[0] * j[0];
                a[1] += w * j[0] * j[1];
                a[2] += w * j[0] * j[2];
                a[3] += w * j[1] * j[1];
                a[4] += w * j[1] * j[2];
                a[5] += w * j[2] * j[2];
                for (bi, ji) in b.iter_mut().zip(j) {
                    *bi += w * ji * e;
                }
                wee += w * e * e;
                let we = w.sqrt() * e;
                if k == prev_k.wrapping_add(1) {
                    lag += we * prev_e;
                }
                (prev_k, prev_e) = (k, we);
                wsum += w;
                n += 1;
            });
            if n < MIN_PIXELS {
                return None;
            }
            let m = [[a[0], a[1], a[2]], [a[1], a[3], a[4]], [a[2], a[4], a[5]]];
            let inv = invert3(&m)?;
            let step: [f64; 3] = std::array::from_fn(|i| (0..3).map(|j| inv[i][j] * b[j]).sum());
            c = [c[0] + step[0], c[1] + step[1]];
            r += step[2];
            let shift = ((c[0] - start[0]).powi(2) + (c[1] - start[1]).powi(2)).sqrt();
            if !shift.is_finite() || shift > MAX_SHIFT_MM || r <= 0.0 {
                return None;
            }
            // Var(Σ √w·e) counts the covariance of horizontal neighbours,
            // 2·Σ (√w·e)ₖ(√w·e)ₖ₊₁, beside Σ w·e²: a codec's errors are
            // shared by neighbouring pixels (a chroma sample by 2 × 2 of
            // them, a quantised block by 8 × 8), white noise's are not.
            let inflation = if wee > 0.0 {
                (1.0 + 2.0 * lag / wee).clamp(1.0, MAX_CORRELATION_INFLATION)
            } else {
                1.0
            };
            let residual =
                (wee / (wsum - 3.0).max(1.0)).max(f64::from(levels.noise).powi(2)) * inflation;
            last = Some(EdgeFit {
                centre: c,
                covariance: [
                    [residual * inv[0][0], residual * inv[0][1]],
                    [residual * inv[1][0], residual * inv[1][1]],
                ],
            });
            if (step[0] * step[0] + step[1] * step[1]).sqrt() < CONVERGED_MM {
                break;
            }
        }
        last
    }
}

/// The inverse of a symmetric 3×3 matrix; `None` when it is singular or
/// not positive definite on its diagonal.
fn invert3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let cof = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    let det = m[0][0] * cof(0, 0) + m[0][1] * cof(0, 1) + m[0][2] * cof(0, 2);
    if !det.is_finite() || det <= f64::MIN_POSITIVE || m[0][0] <= 0.0 {
        return None;
    }
    // The adjugate is the transposed cofactor matrix (symmetric here).
    Some(std::array::from_fn(|i| {
        std::array::from_fn(|j| cof(j, i) / det)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_normal_cdf_matches_known_values() {
        for (x, p) in [
            (0.0, 0.5),
            (1.0, 0.841_344_746),
            (-1.96, 0.024_997_895),
            (3.0, 0.998_650_102),
        ] {
            assert!(
                (normal_cdf(x) - p).abs() < 2e-7,
                "Φ({x}) = {}",
                normal_cdf(x)
            );
        }
    }

    #[test]
    fn a_symmetric_matrix_times_its_inverse_is_the_identity() {
        let m = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let inv = invert3(&m).expect("regular");
        for (i, row) in m.iter().enumerate() {
            let product: [f64; 3] =
                std::array::from_fn(|j| (0..3).map(|k| row[k] * inv[k][j]).sum());
            for (j, p) in product.iter().enumerate() {
                assert!((p - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
        assert!(invert3(&[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [3.0, 6.0, 9.0]]).is_none());
    }
}
