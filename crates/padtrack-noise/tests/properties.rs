//! Property tests of the building blocks.
#![allow(clippy::expect_used)] // test code: a failed expectation is a failed test

use padtrack_noise::allan::overlapping_adev;
use padtrack_noise::stats::Moments;
use padtrack_noise::unwrap_angle;
use padtrack_noise::welch::welch;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn unwrapping_only_adds_whole_turns_and_leaves_no_jump(
        steps in prop::collection::vec(-3.0f64..3.0, 2..200), start in -3.1f64..3.1
    ) {
        let mut acc = start;
        let raw: Vec<f64> = std::iter::once(start)
            .chain(steps.iter().map(|s| { acc += s; (acc + core::f64::consts::PI).rem_euclid(core::f64::consts::TAU) - core::f64::consts::PI }))
            .collect();
        let out = unwrap_angle(&raw);
        for (a, b) in raw.iter().zip(&out) {
            let turns = (b - a) / core::f64::consts::TAU;
            prop_assert!((turns - turns.round()).abs() < 1e-9);
        }
        for w in out.windows(2) {
            prop_assert!((w[1] - w[0]).abs() <= core::f64::consts::PI + 1e-9);
        }
    }

    #[test]
    fn welch_scales_with_the_square_and_ignores_offsets(
        x in prop::collection::vec(-1.0f64..1.0, 64..400), gain in 0.1f64..10.0, offset in -500.0f64..500.0
    ) {
        let base = welch(&x, 500.0, 64).expect("welch");
        let y: Vec<f64> = x.iter().map(|v| gain * v + offset).collect();
        let scaled = welch(&y, 500.0, 64).expect("welch");
        let peak = base.density.iter().copied().fold(0.0, f64::max);
        for (a, b) in base.density.iter().zip(&scaled.density) {
            prop_assert!((b - gain * gain * a).abs() <= 1e-7 * gain * gain * peak.max(1e-12));
        }
    }

    #[test]
    fn moments_follow_affine_maps(
        x in prop::collection::vec(-1.0f64..1.0, 10..300), gain in 0.1f64..10.0, offset in -100.0f64..100.0
    ) {
        let a = Moments::of(&x);
        prop_assume!(a.std > 1e-3);
        let y: Vec<f64> = x.iter().map(|v| gain * v + offset).collect();
        let b = Moments::of(&y);
        prop_assert!((b.std - gain * a.std).abs() < 1e-9 * gain * a.std.max(1.0));
        prop_assert!((b.mean - (gain * a.mean + offset)).abs() < 1e-9 * (1.0 + offset.abs()));
        prop_assert!((b.skewness - a.skewness).abs() < 1e-6);
        prop_assert!((b.excess_kurtosis - a.excess_kurtosis).abs() < 1e-6);
    }

    #[test]
    fn allan_deviation_scales_linearly_and_ignores_offsets(
        x in prop::collection::vec(-1.0f64..1.0, 16..300), gain in 0.1f64..10.0, offset in -100.0f64..100.0
    ) {
        let a = overlapping_adev(&x, 0.002);
        let y: Vec<f64> = x.iter().map(|v| gain * v + offset).collect();
        let b = overlapping_adev(&y, 0.002);
        prop_assert_eq!(a.tau_s.len(), b.tau_s.len());
        for (p, q) in a.adev.iter().zip(&b.adev) {
            prop_assert!((q - gain * p).abs() <= 1e-8 * (1.0 + gain * p));
        }
    }
}
