//! Plane-to-plane homography fitted by the normalised direct linear
//! transform (Hartley & Zisserman, algorithm 4.2).
//!
//! For correspondences p_i ↔ q_i (homogeneous), each pair gives two rows of
//! A h = 0; h is the right singular vector of the smallest singular value.
//! Both point sets are first translated to their centroid and scaled to a
//! mean distance of √2, which makes the fit well conditioned; the result is
//! denormalised as H = T_q⁻¹ Ĥ T_p.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::error::{Error, Result};

/// Minimum number of correspondences for a homography.
pub const MIN_HOMOGRAPHY_POINTS: usize = 4;
/// Second-smallest over largest singular value below which the points are
/// degenerate (collinear, repeated): the solution is not unique.
const DEGENERACY_RATIO: f64 = 1e-9;
/// Smallest |det H| (after scaling H to unit Frobenius norm) accepted as
/// invertible.
const MIN_NORMALISED_DETERMINANT: f64 = 1e-12;

/// An invertible 3×3 homography and its inverse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography {
    forward: Matrix3<f64>,
    inverse: Matrix3<f64>,
}

impl Homography {
    /// Wraps a matrix, rejecting non-finite or singular ones.
    pub fn new(matrix: Matrix3<f64>) -> Result<Self> {
        if matrix.iter().any(|x| !x.is_finite()) {
            return Err(Error::Homography("matrix has non-finite entries".into()));
        }
        let norm = matrix.norm();
        if norm == 0.0 {
            return Err(Error::Homography("matrix is zero".into()));
        }
        if !norm.is_finite() {
            // Entries near f64::MAX: their norm overflows, scaling would
            // turn them into zeros and NaN.
            return Err(Error::Homography("matrix entries are too large".into()));
        }
        let scaled = matrix / norm;
        if scaled.determinant().abs() < MIN_NORMALISED_DETERMINANT {
            return Err(Error::Homography("matrix is singular".into()));
        }
        let inverse = scaled
            .try_inverse()
            .ok_or_else(|| Error::Homography("matrix is singular".into()))?;
        Ok(Self {
            forward: scaled,
            inverse,
        })
    }

    /// Fits H with `to ≈ H · from` by the normalised DLT (least squares for
    /// more than four points).
    pub fn fit(from: &[[f64; 2]], to: &[[f64; 2]]) -> Result<Self> {
        if from.len() != to.len() {
            return Err(Error::Homography(format!(
                "{} source points but {} target points",
                from.len(),
                to.len()
            )));
        }
        if from.len() < MIN_HOMOGRAPHY_POINTS {
            return Err(Error::Homography(format!(
                "needs at least {MIN_HOMOGRAPHY_POINTS} point pairs, got {}",
                from.len()
            )));
        }
        if from.iter().chain(to).flatten().any(|x| !x.is_finite()) {
            return Err(Error::Homography(
                "a point has non-finite coordinates".into(),
            ));
        }
        let t_from = normalising_transform(from)?;
        let t_to = normalising_transform(to)?;
        let n = from.len();
        let mut a = DMatrix::<f64>::zeros(2 * n, 9);
        for (i, (p, q)) in from.iter().zip(to).enumerate() {
            let p = t_from * Vector3::new(p[0], p[1], 1.0);
            let q = t_to * Vector3::new(q[0], q[1], 1.0);
            let (x, y, w) = (p.x, p.y, p.z);
            let (u, v, s) = (q.x, q.y, q.z);
            let r0 = [0.0, 0.0, 0.0, -s * x, -s * y, -s * w, v * x, v * y, v * w];
            let r1 = [s * x, s * y, s * w, 0.0, 0.0, 0.0, -u * x, -u * y, -u * w];
            for j in 0..9 {
                a[(2 * i, j)] = r0[j];
                a[(2 * i + 1, j)] = r1[j];
            }
        }
        // A has at least 8 rows; pad to 9 so the SVD yields a full V.
        let a = if a.nrows() < 9 {
            a.resize_vertically(9, 0.0)
        } else {
            a
        };
        let svd = a.svd(false, true);
        let v_t = svd
            .v_t
            .ok_or_else(|| Error::Homography("SVD failed".into()))?;
        let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
        order.sort_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]));
        // A one-dimensional null space needs the second-smallest singular
        // value clearly above zero; collinear or repeated points give two.
        let second = svd.singular_values[order[1]];
        if second < DEGENERACY_RATIO * svd.singular_values.max() {
            return Err(Error::Homography(
                "points are degenerate (collinear or repeated)".into(),
            ));
        }
        let h = v_t.row(order[0]);
        let normalised = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
        let t_to_inv = t_to
            .try_inverse()
            .ok_or_else(|| Error::Homography("degenerate target points".into()))?;
        Self::new(t_to_inv * normalised * t_from)
    }

    /// H itself: (x, y, 1)ᵀ ∝ H·(u, v, 1)ᵀ, pixels to millimetres.
    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.forward
    }

    /// Maps a point through H.
    pub fn apply(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        project(&self.forward, p)
    }

    /// Maps a point through H⁻¹.
    pub fn apply_inverse(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        project(&self.inverse, p)
    }
}

fn project(m: &Matrix3<f64>, p: [f64; 2]) -> Option<[f64; 2]> {
    let q = m * Vector3::new(p[0], p[1], 1.0);
    if q.z.abs() < f64::EPSILON * q.xy().norm().max(1.0) {
        return None; // on the line at infinity
    }
    Some([q.x / q.z, q.y / q.z])
}

/// Similarity that moves the centroid to the origin and the mean distance
/// to √2.
fn normalising_transform(points: &[[f64; 2]]) -> Result<Matrix3<f64>> {
    let n = points.len() as f64;
    let cx = points.iter().map(|p| p[0]).sum::<f64>() / n;
    let cy = points.iter().map(|p| p[1]).sum::<f64>() / n;
    let mean_distance = points
        .iter()
        .map(|p| (p[0] - cx).hypot(p[1] - cy))
        .sum::<f64>()
        / n;
    if mean_distance <= 0.0 || !mean_distance.is_finite() {
        return Err(Error::Homography(
            "points are degenerate (all at one place)".into(),
        ));
    }
    let s = std::f64::consts::SQRT_2 / mean_distance;
    Ok(Matrix3::new(
        s,
        0.0,
        -s * cx,
        0.0,
        s,
        -s * cy,
        0.0,
        0.0,
        1.0,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_homography() {
        let truth = Homography::new(Matrix3::new(
            3.1, 0.05, -20.0, -0.02, -3.2, 1850.0, 1e-5, -2e-5, 1.0,
        ))
        .unwrap();
        let from: Vec<[f64; 2]> = [
            [10.0, 20.0],
            [700.0, 15.0],
            [750.0, 560.0],
            [20.0, 550.0],
            [400.0, 300.0],
        ]
        .to_vec();
        let to: Vec<[f64; 2]> = from.iter().map(|&p| truth.apply(p).unwrap()).collect();
        let fitted = Homography::fit(&from, &to).unwrap();
        for u in (0..768).step_by(50) {
            for v in (0..576).step_by(50) {
                let p = [u as f64, v as f64];
                let a = truth.apply(p).unwrap();
                let b = fitted.apply(p).unwrap();
                assert!((a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6);
                let back = fitted.apply_inverse(b).unwrap();
                assert!((back[0] - p[0]).abs() < 1e-6 && (back[1] - p[1]).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn rejects_collinear_and_too_few_points() {
        let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, 4.0]];
        assert!(Homography::fit(&line, &line).is_err());
        let three = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        assert!(Homography::fit(&three, &three).is_err());
        assert!(Homography::new(Matrix3::zeros()).is_err());
        let huge = Homography::new(Matrix3::from_element(1e308)).unwrap_err();
        assert!(huge.to_string().contains("too large"), "{huge}");
    }
}
