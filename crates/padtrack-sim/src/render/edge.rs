//! Analytic anti-aliasing: how much of a pixel a shape covers, from the
//! pixel's signed distance to the shape's edge.
//!
//! A sensor pixel integrates the (optically blurred) scene over its area.
//! Across a straight edge at signed distance d (pixels, negative inside)
//! that integral is the edge step convolved with the pixel's box and the
//! lens blur:
//!
//! - no blur: the box alone, coverage = clamp(½ − d, 0, 1);
//! - Gaussian blur σ_b: box and Gaussian together are approximated by one
//!   Gaussian of σ_e² = σ_b² + 1/12 (the box's variance), coverage =
//!   ½ erfc(d / (√2 σ_e)).
//!
//! Both profiles are odd about d = 0 (coverage(−d) = 1 − coverage(d)), so a
//! symmetric shape's intensity-weighted centre is its true centre: the
//! sub-pixel positions in the frames are real.

/// Variance of a unit box (one pixel wide), px².
const PIXEL_BOX_VARIANCE_PX2: f64 = 1.0 / 12.0;
/// Blurred edges are cut at this many σ_e (coverage error < 3e-7).
const GAUSSIAN_EXTENT_SIGMAS: f64 = 5.0;
/// Half-width of the unblurred edge ramp, px.
const BOX_HALF_WIDTH_PX: f64 = 0.5;

/// The edge profile of one render configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeProfile {
    /// σ_e in pixels, or 0 for the unblurred box ramp.
    sigma_px: f64,
    /// 1 / (√2 σ_e).
    inv_sqrt2_sigma: f64,
    /// Beyond ±extent the coverage is exactly 0 or 1, px.
    extent_px: f64,
}

impl EdgeProfile {
    /// The profile for a Gaussian lens blur of `blur_sigma_px` (0 = none).
    pub fn new(blur_sigma_px: f64) -> Self {
        if blur_sigma_px > 0.0 {
            let sigma_px = (blur_sigma_px * blur_sigma_px + PIXEL_BOX_VARIANCE_PX2).sqrt();
            Self {
                sigma_px,
                inv_sqrt2_sigma: 1.0 / (std::f64::consts::SQRT_2 * sigma_px),
                extent_px: GAUSSIAN_EXTENT_SIGMAS * sigma_px,
            }
        } else {
            Self {
                sigma_px: 0.0,
                inv_sqrt2_sigma: 0.0,
                extent_px: BOX_HALF_WIDTH_PX,
            }
        }
    }

    /// Distance beyond which coverage is exactly 0 (outside) or 1 (inside), px.
    pub fn extent_px(&self) -> f64 {
        self.extent_px
    }

    /// Coverage of a pixel at signed distance `d_px` (negative inside).
    #[inline]
    pub fn coverage(&self, d_px: f64) -> f64 {
        if d_px >= self.extent_px {
            0.0
        } else if d_px <= -self.extent_px {
            1.0
        } else if self.sigma_px == 0.0 {
            BOX_HALF_WIDTH_PX - d_px
        } else {
            0.5 * erfc(d_px * self.inv_sqrt2_sigma)
        }
    }
}

/// erfc by Abramowitz & Stegun 7.1.26 (|error| ≤ 1.5e-7), normalised so
/// erfc(0) = 1 and made odd-symmetric: erfc(−x) = 2 − erfc(x).
#[inline]
fn erfc(x: f64) -> f64 {
    const P: f64 = 0.327_591_1;
    const A: [f64; 5] = [
        0.254_829_592,
        -0.284_496_736,
        1.421_413_741,
        -1.453_152_027,
        1.061_405_429,
    ];
    let z = x.abs();
    let t = 1.0 / (1.0 + P * z);
    let poly = t * (A[0] + t * (A[1] + t * (A[2] + t * (A[3] + t * A[4]))));
    // The coefficients sum to 1 − 1e-9; dividing by the sum makes the
    // profile exactly ½ at the edge.
    let a_sum = A[0] + A[1] + A[2] + A[3] + A[4];
    let tail = poly / a_sum * (-z * z).exp();
    if x >= 0.0 { tail } else { 2.0 - tail }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_are_odd_and_bounded() {
        for blur in [0.0, 0.3, 0.8, 2.0] {
            let p = EdgeProfile::new(blur);
            for i in -100..=100 {
                let d = f64::from(i) * 0.05;
                let c = p.coverage(d);
                assert!((0.0..=1.0).contains(&c), "blur {blur} d {d}: {c}");
                assert!((c + p.coverage(-d) - 1.0).abs() < 1e-12);
            }
            assert_eq!(p.coverage(p.extent_px() + 0.01), 0.0);
            assert_eq!(p.coverage(-p.extent_px() - 0.01), 1.0);
        }
    }

    #[test]
    fn erfc_is_accurate() {
        // Reference values of erfc.
        for (x, want) in [
            (0.0, 1.0),
            (0.5, 0.479_500_122),
            (1.0, 0.157_299_207),
            (2.0, 0.004_677_735),
        ] {
            assert!((erfc(x) - want).abs() < 2e-7, "erfc({x})");
            assert!((erfc(-x) - (2.0 - want)).abs() < 2e-7);
        }
    }
}
