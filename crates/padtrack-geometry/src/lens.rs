//! Pinhole camera with OpenCV/ROS lens distortion.
//!
//! The distortion model is OpenCV's (the one ROS `camera_info` stores). With
//! normalised coordinates x = (u − c_x)/f_x, y = (v − c_y)/f_y and r² = x² + y²:
//!
//! ```text
//! radial = (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)
//! x_d = x·radial + 2 p1 x y + p2 (r² + 2x²)
//! y_d = y·radial + p1 (r² + 2y²) + 2 p2 x y
//! ```
//!
//! `plumb_bob` has (k1, k2, p1, p2, k3) and k4 = k5 = k6 = 0;
//! `rational_polynomial` has (k1, k2, p1, p2, k3, k4, k5, k6).
//!
//! [`LensModel::undistort`] inverts this map the way OpenCV's
//! `undistortPoints` does with `P = K` (the ideal pinhole pixel of the same
//! camera matrix), but iterates to convergence (fixed-point start, Newton
//! refinement) instead of OpenCV's default five fixed-point steps.

use nalgebra::{Matrix2, Vector2};
use padtrack_types::PixelPoint;

use crate::error::{Error, Result};
use crate::limits::{
    MAX_ABS_DISTORTION_COEFFICIENT, MAX_ABS_PIXEL_COORDINATE_PX, MAX_FOCAL_LENGTH_PX,
    MIN_FOCAL_LENGTH_PX, fmt_number, in_range,
};

/// Fixed-point iterations OpenCV uses by default; we use them as the start.
const FIXED_POINT_ITERATIONS: usize = 5;
/// Newton iterations at most after the fixed-point start.
const NEWTON_MAX_ITERATIONS: usize = 30;
/// Convergence tolerance on the normalised coordinates (dimensionless);
/// times f (≈ 1000 px) it is 1e-10 px.
const NEWTON_TOLERANCE: f64 = 1e-13;
/// Largest final residual, in normalised coordinates, accepted as converged
/// (≈ 1e-6 px at f ≈ 1000 px); beyond it the point has no inverse on this
/// lens (e.g. past the fold of a strong barrel model).
const MAX_ACCEPTED_RESIDUAL: f64 = 1e-9;

/// A lens distortion model with its coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distortion {
    /// No distortion: the ideal pinhole.
    None,
    /// ROS `plumb_bob`: (k1, k2, p1, p2, k3).
    PlumbBob([f64; 5]),
    /// ROS `rational_polynomial`: (k1, k2, p1, p2, k3, k4, k5, k6).
    RationalPolynomial([f64; 8]),
}

impl Distortion {
    /// The eight coefficients (k1, k2, p1, p2, k3, k4, k5, k6), zero-padded.
    pub fn coefficients(&self) -> [f64; 8] {
        match *self {
            Distortion::None => [0.0; 8],
            Distortion::PlumbBob(d) => [d[0], d[1], d[2], d[3], d[4], 0.0, 0.0, 0.0],
            Distortion::RationalPolynomial(d) => d,
        }
    }

    /// The ROS `distortion_model` name.
    pub fn model_name(&self) -> &'static str {
        match self {
            Distortion::None | Distortion::PlumbBob(_) => "plumb_bob",
            Distortion::RationalPolynomial(_) => "rational_polynomial",
        }
    }

    /// The coefficients as ROS stores them (5 for plumb_bob, 8 for rational).
    pub fn ros_coefficients(&self) -> Vec<f64> {
        match *self {
            Distortion::None => vec![0.0; 5],
            Distortion::PlumbBob(d) => d.to_vec(),
            Distortion::RationalPolynomial(d) => d.to_vec(),
        }
    }
}

/// Camera intrinsics: focal lengths and principal point in pixels, plus
/// distortion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LensModel {
    /// Focal length along u, pixels (K[0][0]).
    pub fx: f64,
    /// Focal length along v, pixels (K[1][1]).
    pub fy: f64,
    /// Principal point column, pixels (K[0][2]).
    pub cx: f64,
    /// Principal point row, pixels (K[1][2]).
    pub cy: f64,
    /// Axis skew (K[0][1]); zero for almost every real camera.
    pub skew: f64,
    /// Radial and tangential distortion of the normalised coordinates.
    pub distortion: Distortion,
}

impl LensModel {
    /// Builds a lens, rejecting non-finite or implausible intrinsics (see
    /// [`LensModel::validate`]).
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, distortion: Distortion) -> Result<Self> {
        let lens = Self {
            fx,
            fy,
            cx,
            cy,
            skew: 0.0,
            distortion,
        };
        lens.validate()?;
        Ok(lens)
    }

    /// Checks the intrinsics against [`crate::limits`]: focal lengths in
    /// [`MIN_FOCAL_LENGTH_PX`, `MAX_FOCAL_LENGTH_PX`], |skew| ≤
    /// `MAX_FOCAL_LENGTH_PX`, |principal point| ≤
    /// `MAX_ABS_PIXEL_COORDINATE_PX`, |coefficients| ≤
    /// `MAX_ABS_DISTORTION_COEFFICIENT`, all finite.
    pub fn validate(&self) -> Result<()> {
        let focal_ok = in_range(self.fx, MIN_FOCAL_LENGTH_PX, MAX_FOCAL_LENGTH_PX)
            && in_range(self.fy, MIN_FOCAL_LENGTH_PX, MAX_FOCAL_LENGTH_PX);
        let centre_ok = [self.cx, self.cy]
            .iter()
            .all(|&c| in_range(c, -MAX_ABS_PIXEL_COORDINATE_PX, MAX_ABS_PIXEL_COORDINATE_PX));
        let skew_ok = in_range(self.skew, -MAX_FOCAL_LENGTH_PX, MAX_FOCAL_LENGTH_PX);
        let distortion_ok = self.distortion.coefficients().iter().all(|&k| {
            in_range(
                k,
                -MAX_ABS_DISTORTION_COEFFICIENT,
                MAX_ABS_DISTORTION_COEFFICIENT,
            )
        });
        if focal_ok && centre_ok && skew_ok && distortion_ok {
            return Ok(());
        }
        Err(Error::InvalidLens(format!(
            "intrinsics must be finite, focal lengths {MIN_FOCAL_LENGTH_PX} to \
             {MAX_FOCAL_LENGTH_PX} px, |skew| at most {MAX_FOCAL_LENGTH_PX} px, principal point \
             within ±{MAX_ABS_PIXEL_COORDINATE_PX} px, |distortion coefficients| at most \
             {} (fx = {}, fy = {}, cx = {}, cy = {}, skew = {}, distortion = [{}])",
            fmt_number(MAX_ABS_DISTORTION_COEFFICIENT),
            fmt_number(self.fx),
            fmt_number(self.fy),
            fmt_number(self.cx),
            fmt_number(self.cy),
            fmt_number(self.skew),
            self.distortion
                .coefficients()
                .iter()
                .map(|&k| fmt_number(k))
                .collect::<Vec<_>>()
                .join(", ")
        )))
    }

    /// Whether the lens distorts at all.
    pub fn is_ideal(&self) -> bool {
        self.distortion.coefficients().iter().all(|&c| c == 0.0)
    }

    fn normalise(&self, p: PixelPoint) -> Vector2<f64> {
        let y = (p.v - self.cy) / self.fy;
        let x = (p.u - self.cx - self.skew * y) / self.fx;
        Vector2::new(x, y)
    }

    fn pixel_of(&self, n: Vector2<f64>) -> PixelPoint {
        PixelPoint::new(
            self.fx * n.x + self.skew * n.y + self.cx,
            self.fy * n.y + self.cy,
        )
    }

    /// Applies the distortion to normalised coordinates.
    fn distort_normalised(&self, n: Vector2<f64>) -> Vector2<f64> {
        let [k1, k2, p1, p2, k3, k4, k5, k6] = self.distortion.coefficients();
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
        let radial = num / den;
        Vector2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Jacobian ∂(x_d, y_d)/∂(x, y) of [`Self::distort_normalised`],
    /// differentiated by hand from the model in the module docs.
    fn distort_jacobian(&self, n: Vector2<f64>) -> Matrix2<f64> {
        let [k1, k2, p1, p2, k3, k4, k5, k6] = self.distortion.coefficients();
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
        let d_num = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
        let d_den = k4 + r2 * (2.0 * k5 + 3.0 * k6 * r2);
        let radial = num / den;
        // d radial / d(r²), then d(r²)/dx = 2x, d(r²)/dy = 2y.
        let d_radial = (d_num * den - num * d_den) / (den * den);
        let (drx, dry) = (2.0 * x * d_radial, 2.0 * y * d_radial);
        Matrix2::new(
            radial + x * drx + 2.0 * p1 * y + 6.0 * p2 * x,
            x * dry + 2.0 * p1 * x + 2.0 * p2 * y,
            y * drx + 2.0 * p1 * x + 2.0 * p2 * y,
            radial + y * dry + 6.0 * p1 * y + 2.0 * p2 * x,
        )
    }

    /// Forward model: the raw (distorted) pixel at which an ideal pinhole
    /// pixel is seen.
    pub fn distort(&self, ideal: PixelPoint) -> PixelPoint {
        if self.is_ideal() {
            return ideal;
        }
        self.pixel_of(self.distort_normalised(self.normalise(ideal)))
    }

    /// Inverse model: the ideal pinhole pixel (same camera matrix) of a raw
    /// pixel, as OpenCV's `undistortPoints(src, K, D, R = I, P = K)`.
    pub fn undistort(&self, raw: PixelPoint) -> Result<PixelPoint> {
        if self.is_ideal() {
            return Ok(raw);
        }
        let target = self.normalise(raw);
        let [k1, k2, p1, p2, k3, k4, k5, k6] = self.distortion.coefficients();
        // OpenCV's fixed-point start: x = (x_d − Δ(x)) / radial(x).
        let mut n = target;
        for _ in 0..FIXED_POINT_ITERATIONS {
            let (x, y) = (n.x, n.y);
            let r2 = x * x + y * y;
            let inv_radial =
                (1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))) / (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3)));
            if !(inv_radial.is_finite() && inv_radial > 0.0) {
                n = target;
                break;
            }
            let delta_x = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let delta_y = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            n = Vector2::new(
                (target.x - delta_x) * inv_radial,
                (target.y - delta_y) * inv_radial,
            );
        }
        // Newton refinement on distort(n) = target.
        for _ in 0..NEWTON_MAX_ITERATIONS {
            let residual = self.distort_normalised(n) - target;
            if residual.norm() < NEWTON_TOLERANCE {
                break;
            }
            let Some(inverse) = self.distort_jacobian(n).try_inverse() else {
                break;
            };
            n -= inverse * residual;
        }
        let residual = (self.distort_normalised(n) - target).norm();
        if !n.x.is_finite() || !n.y.is_finite() || residual > MAX_ACCEPTED_RESIDUAL {
            return Err(Error::Unmappable {
                u: raw.u,
                v: raw.v,
                reason: format!("lens undistortion did not converge (residual {residual:e})"),
            });
        }
        Ok(self.pixel_of(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn barrel() -> LensModel {
        LensModel::new(
            700.0,
            700.0,
            384.0,
            288.0,
            Distortion::PlumbBob([-0.3, 0.1, 0.001, -0.0005, 0.0]),
        )
        .unwrap()
    }

    #[test]
    fn undistort_inverts_distort_over_the_image() {
        let lens = barrel();
        for v in (0..576).step_by(16) {
            for u in (0..768).step_by(16) {
                let raw = PixelPoint::new(u as f64, v as f64);
                let ideal = lens.undistort(raw).unwrap();
                let back = lens.distort(ideal);
                assert!(
                    raw.distance(&back) < 1e-8,
                    "{raw:?} -> {ideal:?} -> {back:?}"
                );
            }
        }
    }

    #[test]
    fn analytic_jacobian_matches_central_differences() {
        const STEP: f64 = 1e-6;
        let lenses = [
            barrel(),
            LensModel::new(
                650.0,
                640.0,
                390.0,
                280.0,
                Distortion::RationalPolynomial([0.4, -0.2, 0.002, -0.001, 0.05, 0.6, -0.1, 0.02]),
            )
            .unwrap(),
        ];
        for lens in lenses {
            for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.5, 0.4), (0.6, 0.45)] {
                let n = Vector2::new(x, y);
                let analytic = lens.distort_jacobian(n);
                let dx = Vector2::new(STEP, 0.0);
                let dy = Vector2::new(0.0, STEP);
                let numeric = Matrix2::from_columns(&[
                    (lens.distort_normalised(n + dx) - lens.distort_normalised(n - dx))
                        / (2.0 * STEP),
                    (lens.distort_normalised(n + dy) - lens.distort_normalised(n - dy))
                        / (2.0 * STEP),
                ]);
                assert!(
                    (analytic - numeric).abs().max() < 1e-8,
                    "{analytic} vs {numeric}"
                );
            }
        }
    }

    #[test]
    fn rejects_invalid_intrinsics() {
        assert!(LensModel::new(0.0, 500.0, 1.0, 1.0, Distortion::None).is_err());
        assert!(LensModel::new(500.0, f64::NAN, 1.0, 1.0, Distortion::None).is_err());
        assert!(
            LensModel::new(
                500.0,
                500.0,
                1.0,
                1.0,
                Distortion::PlumbBob([f64::INFINITY, 0.0, 0.0, 0.0, 0.0])
            )
            .is_err()
        );
    }

    #[test]
    fn ideal_lens_is_identity() {
        let lens = LensModel::new(500.0, 500.0, 300.0, 200.0, Distortion::None).unwrap();
        let p = PixelPoint::new(12.5, 700.25);
        assert_eq!(lens.undistort(p).unwrap(), p);
        assert_eq!(lens.distort(p), p);
    }

    #[test]
    fn barrel_pulls_corners_inward() {
        let lens = barrel();
        let ideal = PixelPoint::new(0.0, 0.0);
        let raw = lens.distort(ideal);
        assert!(raw.u > 0.0 && raw.v > 0.0);
    }
}
