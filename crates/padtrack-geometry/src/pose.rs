//! Pad → pose: the robot's centre is the midpoint of the yellow and blue
//! circle centres and its heading is the paper's equation (22),
//!
//! ```text
//! θ = acos((x_a − x_b) / ρ),   ρ = sqrt((x_a − x_b)² + (y_a − y_b)²)
//! ```
//!
//! with (x_a, y_a) the yellow centre and (x_b, y_b) the blue centre, both in
//! bed millimetres (so unequal x and y scales are honoured). acos gives
//! [0, π]; the sign comes from y_a − y_b, giving θ in (−π, π].
//!
//! Conditioning: near θ = 0 or ±π, acos is ill-conditioned (its argument
//! rounds to ±1), so θ agrees with atan2 only to about √(2ε) ≈ 2e-8 rad.

use padtrack_types::{BedPoint, BedPose};

use crate::error::{Error, Result};

/// Smallest centre distance, in mm, for which a heading is defined; real pads
/// have 75 mm.
pub const MIN_CENTRE_DISTANCE_MM: f64 = 1e-9;

/// Heading by equation (22) from the yellow-minus-blue offset in bed mm.
pub fn heading_eq22(dx_mm: f64, dy_mm: f64) -> Result<f64> {
    let rho = dx_mm.hypot(dy_mm);
    if !rho.is_finite() {
        // NaN, or an offset beyond f64 (two far-apart points): not a pad.
        return Err(Error::CentresOutOfRange { dx_mm, dy_mm });
    }
    if rho < MIN_CENTRE_DISTANCE_MM {
        return Err(Error::CoincidentCentres { distance_mm: rho });
    }
    let theta = (dx_mm / rho).clamp(-1.0, 1.0).acos();
    // Within ~1e-8 rad of π, Δx/ρ rounds to −1 and acos gives exactly π
    // whatever the sign of Δy: keep +π, the interval is (−π, π].
    Ok(if dy_mm < 0.0 && theta < std::f64::consts::PI {
        -theta
    } else {
        theta
    })
}

/// The robot's pose from its yellow and blue circle centres on the bed.
pub fn pose_from_centres(yellow: BedPoint, blue: BedPoint) -> Result<BedPose> {
    let theta = heading_eq22(yellow.x_mm - blue.x_mm, yellow.y_mm - blue.y_mm)?;
    Ok(BedPose::new(
        0.5 * (yellow.x_mm + blue.x_mm),
        0.5 * (yellow.y_mm + blue.y_mm),
        theta,
    ))
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(angle: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let wrapped = angle - TAU * ((angle + PI) / TAU).floor();
    // The floor maps π to −π; the convention keeps +π.
    if wrapped <= -PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    /// acos is ill-conditioned at ±1: agreement with atan2 is ~√(2ε).
    const EQ22_TOLERANCE_RAD: f64 = 5e-8;

    fn angle_diff(a: f64, b: f64) -> f64 {
        wrap_angle(a - b).abs()
    }

    proptest! {
        #[test]
        fn eq22_equals_atan2(theta in -PI..=PI, log10_rho in -8.0f64..4.0) {
            // ρ from 1e-8 mm (far below any real pad) to 10 m, log-uniform.
            let rho = 10f64.powf(log10_rho);
            let (dx, dy) = (rho * theta.cos(), rho * theta.sin());
            let h = heading_eq22(dx, dy).unwrap();
            prop_assert!(h > -PI && h <= PI);
            prop_assert!(angle_diff(h, dy.atan2(dx)) < EQ22_TOLERANCE_RAD);
        }

        #[test]
        fn eq22_near_pi(eps in -1e-6f64..1e-6, rho in 1e-7f64..1e3) {
            let theta = PI + eps;
            let (dx, dy) = (rho * theta.cos(), rho * theta.sin());
            let h = heading_eq22(dx, dy).unwrap();
            prop_assert!(h > -PI && h <= PI);
            prop_assert!(angle_diff(h, dy.atan2(dx)) < EQ22_TOLERANCE_RAD);
        }

        #[test]
        fn eq22_with_unequal_scales(u in -100.0f64..100.0, v in -100.0f64..100.0,
                                    sx in 0.5f64..5.0, sy in 0.5f64..5.0) {
            prop_assume!(u.hypot(v) > 1e-3);
            // A pixel offset (u, v) mapped with unequal scales, y up.
            let (dx, dy) = (sx * u, -sy * v);
            let h = heading_eq22(dx, dy).unwrap();
            prop_assert!(angle_diff(h, dy.atan2(dx)) < EQ22_TOLERANCE_RAD);
        }

        #[test]
        fn wrap_stays_in_half_open_interval(a in -1e3f64..1e3) {
            let w = wrap_angle(a);
            prop_assert!(w > -PI && w <= PI);
            prop_assert!(((a - w) / (2.0 * PI)).fract().abs() < 1e-9
                || (1.0 - ((a - w) / (2.0 * PI)).fract().abs()) < 1e-9);
        }
    }

    #[test]
    fn exact_directions() {
        assert_eq!(heading_eq22(1.0, 0.0).unwrap(), 0.0);
        assert_eq!(heading_eq22(-1.0, 0.0).unwrap(), PI);
        assert_eq!(heading_eq22(-1.0, -0.0).unwrap(), PI);
        assert!((heading_eq22(0.0, 2.0).unwrap() - PI / 2.0).abs() < 1e-15);
        assert!((heading_eq22(0.0, -2.0).unwrap() + PI / 2.0).abs() < 1e-15);
        assert!(heading_eq22(0.0, 0.0).is_err());
        assert!(heading_eq22(f64::NAN, 1.0).is_err());
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
    }

    #[test]
    fn centres_at_the_ends_of_f64_are_out_of_range_not_coincident() {
        // Regression: `pose --yellow 1e308,1e308 --blue -1e308,-1e308` said
        // "pad centres coincide (distance inf mm)".
        let e = heading_eq22(f64::MAX, f64::MAX).unwrap_err();
        assert!(matches!(e, Error::CentresOutOfRange { .. }), "{e}");
        let e = pose_from_centres(BedPoint::new(f64::MAX, 0.0), BedPoint::new(-f64::MAX, 0.0))
            .unwrap_err();
        assert!(e.to_string().contains("not a finite distance apart"), "{e}");
        assert!(matches!(
            heading_eq22(f64::NAN, 1.0),
            Err(Error::CentresOutOfRange { .. })
        ));
    }

    #[test]
    fn just_below_minus_pi_side_stays_plus_pi() {
        // Δy a hair negative, Δx/ρ rounding to −1: acos returns exactly π.
        let h = heading_eq22(-1e-7, -4.6e-16).unwrap();
        assert_eq!(h, PI);
    }

    #[test]
    fn tiny_rho_still_gives_a_heading() {
        let h = heading_eq22(-1e-7, -1e-7).unwrap();
        assert!(angle_diff(h, -3.0 * PI / 4.0) < 1e-12);
    }

    #[test]
    fn pose_is_midpoint_and_points_blue_to_yellow() {
        let pose =
            pose_from_centres(BedPoint::new(110.0, 50.0), BedPoint::new(100.0, 50.0)).unwrap();
        assert_eq!((pose.x_mm, pose.y_mm, pose.theta_rad), (105.0, 50.0, 0.0));
        let pose =
            pose_from_centres(BedPoint::new(100.0, 40.0), BedPoint::new(100.0, 50.0)).unwrap();
        assert!((pose.theta_rad + PI / 2.0).abs() < 1e-15);
    }
}
