//! The polar error of a robot towards a goal point (paper section 1).
//!
//! With the robot at (x, y) relative to the goal q_g and heading θ:
//!
//! ```text
//! r = sqrt(x² + y²),   ϕ = atan2(y, x),   φ = π + θ − ϕ wrapped to [−π, π]
//! ```
//!
//! so that φ = 0 when the robot faces the goal, and the kinematics (1)
//! become r' = −v cos φ, φ' = (sin φ / r) v + ω (equations 2, 3).

use padtrack_types::{BedPoint, BedPose};
use serde::{Deserialize, Serialize};

/// Below this distance (mm) the polar angle ϕ is meaningless: the robot is
/// on its goal, and the error is taken as (0, 0) so every law commands rest.
pub const ON_GOAL_DISTANCE_MM: f64 = 1e-9;

/// Distance and misalignment of a robot towards its goal.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PolarError {
    /// Distance r to the goal (mm, or the unit of the positions).
    pub r: f64,
    /// Misalignment angle φ in [−π, π] (rad); 0 when facing the goal.
    pub phi: f64,
}

impl PolarError {
    /// The error (r, φ).
    pub const fn new(r: f64, phi: f64) -> Self {
        Self { r, phi }
    }
}

/// Wraps an angle to (−π, π] (the convention of padtrack headings).
pub fn wrap_angle(angle_rad: f64) -> f64 {
    padtrack_geometry::wrap_angle(angle_rad)
}

/// The polar error (r, φ) of `pose` towards `goal` (section 1).
///
/// At r = 0 (below [`ON_GOAL_DISTANCE_MM`]) φ is set to 0: the direction to
/// the goal is undefined there and every law of (7) then commands v = ω = 0.
pub fn polar_error(pose: BedPose, goal: BedPoint) -> PolarError {
    let x = pose.x_mm - goal.x_mm;
    let y = pose.y_mm - goal.y_mm;
    let r = x.hypot(y);
    if r.is_nan() || r < ON_GOAL_DISTANCE_MM {
        return PolarError::new(0.0, 0.0);
    }
    let polar_angle = y.atan2(x);
    let phi = wrap_angle(std::f64::consts::PI + pose.theta_rad - polar_angle);
    PolarError::new(r, phi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    const ANGLE_TOLERANCE_RAD: f64 = 1e-12;

    #[test]
    fn facing_the_goal_has_zero_misalignment() {
        // Robot west of the goal, heading east (towards it).
        let e = polar_error(BedPose::new(0.0, 0.0, 0.0), BedPoint::new(100.0, 0.0));
        assert!((e.r - 100.0).abs() < 1e-12);
        assert!(e.phi.abs() < ANGLE_TOLERANCE_RAD);
        // Robot north of the goal, heading south.
        let e = polar_error(BedPose::new(0.0, 50.0, -PI / 2.0), BedPoint::new(0.0, 0.0));
        assert!((e.r - 50.0).abs() < 1e-12);
        assert!(e.phi.abs() < ANGLE_TOLERANCE_RAD);
    }

    #[test]
    fn facing_away_is_plus_or_minus_pi() {
        let e = polar_error(BedPose::new(0.0, 0.0, PI), BedPoint::new(100.0, 0.0));
        assert!((e.phi.abs() - PI).abs() < ANGLE_TOLERANCE_RAD);
    }

    #[test]
    fn on_goal_is_zero_error() {
        let e = polar_error(BedPose::new(5.0, 5.0, 1.3), BedPoint::new(5.0, 5.0));
        assert_eq!(e, PolarError::new(0.0, 0.0));
    }

    #[test]
    fn nan_pose_is_treated_as_on_goal() {
        let e = polar_error(BedPose::new(f64::NAN, 0.0, 0.0), BedPoint::new(0.0, 0.0));
        assert_eq!(e, PolarError::new(0.0, 0.0));
    }

    proptest! {
        /// φ is in [−π, π] and turning the robot by δ turns φ by δ (mod 2π).
        #[test]
        fn phi_is_wrapped_and_follows_heading(
            x in -2000.0f64..2000.0, y in -2000.0f64..2000.0,
            gx in -2000.0f64..2000.0, gy in -2000.0f64..2000.0,
            theta in -PI..PI, delta in -1.0f64..1.0,
        ) {
            prop_assume!((x - gx).hypot(y - gy) > 1e-3);
            let goal = BedPoint::new(gx, gy);
            let a = polar_error(BedPose::new(x, y, theta), goal);
            let b = polar_error(BedPose::new(x, y, theta + delta), goal);
            prop_assert!(a.phi.abs() <= PI && b.phi.abs() <= PI);
            prop_assert!(wrap_angle(b.phi - a.phi - delta).abs() < 1e-9);
            // cos φ > 0 exactly when moving forward brings the robot closer.
            let step = 1e-3;
            let ahead = BedPose::new(x + step * theta.cos(), y + step * theta.sin(), theta);
            let closer = polar_error(ahead, goal).r < a.r;
            if a.phi.cos().abs() > 1e-3 {
                prop_assert_eq!(closer, a.phi.cos() > 0.0);
            }
        }
    }
}
