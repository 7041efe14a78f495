//! The claims of section 4 checked on the integrated closed loop (18, 19):
//! the stable zone (21), Propositions 2 and 3, and the section 5 studies.

// Test helpers: a failed precondition should abort the test loudly.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use padtrack_control::dynamics::ClosedLoop;
use padtrack_control::stable_zone::{self, phi_limit, stable_zone_constants};
use padtrack_control::{ControlLaw, Trajectory};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

/// |φ(T)| under this counts as "reached zero", rad.
const PHI_CONVERGED_RAD: f64 = 1e-4;
/// Distance from a bifurcation value kept by the random gains, so the
/// runs stay short (the flow slows down near a tangency).
const KAPPA_MARGIN: f64 = 0.05;
/// Relative tolerance of the integrator in these tests.
const TEST_RELATIVE_TOLERANCE: f64 = 1e-9;
/// Absolute tolerance small enough that r keeps its relative accuracy
/// while it decays by hundreds of orders of magnitude.
const TEST_ABSOLUTE_TOLERANCE: f64 = 1e-250;

fn run(k1: f64, k2: f64, k3: f64, r0: f64, phi0: f64, duration: f64, samples: usize) -> Trajectory {
    let mut system = ClosedLoop::new(ControlLaw::Mismatched { k1, k2, k3 });
    system.relative_tolerance = TEST_RELATIVE_TOLERANCE;
    system.absolute_tolerance = TEST_ABSOLUTE_TOLERANCE;
    system
        .simulate(r0, phi0, duration, samples)
        .expect("well-posed run")
}

/// Time for φ to settle at `phi_end` for κ = K4/K2, generous: the linear
/// rate at the limit, K2·|1 + 2κ cos 2φ∞| (the derivative of
/// φ̇ = −K2 φ − K4 sin 2φ there), plus the passage near the ghost of the
/// tangency.
fn settle_time(k2: f64, kappa: f64, phi_end: f64) -> f64 {
    let c = stable_zone_constants();
    let rate = k2 * (1.0 + 2.0 * kappa * (2.0 * phi_end).cos()).abs().max(0.1);
    let bottleneck = if kappa > c.c2 && kappa < c.c1 {
        PI / (k2 * (c.c1 - kappa).sqrt())
    } else {
        0.0
    };
    (2.0 * PI / PHI_CONVERGED_RAD).ln() / rate + 2.0 * bottleneck + 5.0 / k2
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    /// Inside (21) φ and r reach zero from every start in [−π, π].
    #[test]
    fn inside_the_wedge_every_start_converges(
        k1 in 0.5f64..20.0, k2 in 0.2f64..3.0, t in 0.0f64..1.0, phi_extra in -PI..PI,
    ) {
        let c = stable_zone_constants();
        let kappa = (c.c2 + KAPPA_MARGIN) + t * (c.c1 - c.c2 - 2.0 * KAPPA_MARGIN);
        let k3 = k1 + 2.0 * kappa * k2;
        prop_assert!(stable_zone::is_stable(k1, k2, k3));
        // r decays at K1 cos²φ ≥ K1/2 once |φ| < π/4: ln(1e3)/(K1/2) more.
        let duration = settle_time(k2, kappa, 0.0) + 14.0 / k1;
        for phi0 in [PI, -PI, 2.5, -1.6, 0.5, phi_extra] {
            let end = *run(k1, k2, k3, 1.0, phi0, duration, 2).last().unwrap();
            prop_assert!(end.phi.abs() < PHI_CONVERGED_RAD, "φ0 {phi0}: φ(T) = {}", end.phi);
            prop_assert!(end.r < 1e-3, "φ0 {phi0}: r(T) = {}", end.r);
        }
    }

    /// Outside (21) some start leaves φ at a nonzero equilibrium.
    #[test]
    fn outside_the_wedge_phi_sticks(
        k1 in 0.5f64..20.0, k2 in 0.2f64..3.0, above in any::<bool>(), t in 0.0f64..1.0,
    ) {
        let c = stable_zone_constants();
        let (kappa, phi0) = if above {
            (c.c1 + KAPPA_MARGIN + 3.0 * t, PI)
        } else {
            (c.c2 - KAPPA_MARGIN - 2.0 * t, 1.0)
        };
        let k3 = k1 + 2.0 * kappa * k2;
        prop_assert!(!stable_zone::is_stable(k1, k2, k3));
        let expected = phi_limit(k2, (k3 - k1) / 2.0, phi0).unwrap();
        prop_assert!(expected.abs() > 0.05);
        let duration = settle_time(k2, kappa, expected);
        let end = *run(k1, k2, k3, 1.0, phi0, duration, 2).last().unwrap();
        prop_assert!((end.phi - expected).abs() < 1e-4, "φ(T) {} vs {expected}", end.phi);
    }

    /// Proposition 2: K4 ≥ 0 ⇒ r → 0 exponentially from any φ0, at the
    /// rate K1 cos²(φ∞) once φ has settled.
    #[test]
    fn proposition_2_r_converges_exponentially(
        k1 in 0.05f64..2.0, k2 in 0.5f64..3.0, kappa in 0.0f64..4.0, phi0 in -PI..PI,
    ) {
        let c = stable_zone_constants();
        prop_assume!((kappa - c.c1).abs() > KAPPA_MARGIN);
        let k4 = kappa * k2;
        let k3 = k1 + 2.0 * k4;
        let phi_end = phi_limit(k2, k4, phi0).unwrap();
        // Away from the unstable equilibria, where the flow lingers.
        for unstable in stable_zone::nonzero_equilibria(kappa).into_iter().take(1) {
            prop_assume!(kappa < c.c1 || (phi0.abs() - unstable).abs() > 0.05);
        }
        let settle = settle_time(k2, kappa, phi_end) + 20.0 / k2;
        let duration = 2.0 * settle;
        let trajectory = run(k1, k2, k3, 1.0, phi0, duration, 201);
        for pair in trajectory.samples.windows(2) {
            prop_assert!(pair[1].r <= pair[0].r * (1.0 + 1e-9));
        }
        let mid = trajectory.samples[100];
        let end = trajectory.samples[200];
        prop_assert!((end.phi - phi_end).abs() < 1e-3);
        let rate = -(end.r / mid.r).ln() / (end.t - mid.t);
        let predicted = k1 * phi_end.cos().powi(2);
        prop_assert!(predicted >= 0.39 * k1, "cos²φ∞ = {}", phi_end.cos().powi(2));
        prop_assert!((rate - predicted).abs() <= 0.02 * predicted, "rate {rate} vs {predicted}");
    }

    /// Proposition 3: K4 > 0 and φ0 ∈ (0, π/2) ⇒ |φ(t)| ≤ |φ0| e^(−K2 t).
    #[test]
    fn proposition_3_upper_gains_speed_up_phi(
        k1 in 0.05f64..30.0, k2 in 0.1f64..5.0, k4 in 0.001f64..20.0, phi0 in 0.001f64..FRAC_PI_2,
        negative in any::<bool>(),
    ) {
        let phi0 = if negative { -phi0 } else { phi0 };
        let k3 = k1 + 2.0 * k4;
        let trajectory = run(k1, k2, k3, 1.0, phi0, 8.0 / k2, 101);
        for s in &trajectory.samples {
            let bound = phi0.abs() * (-k2 * s.t).exp();
            prop_assert!(s.phi.abs() <= bound * (1.0 + 1e-7) + 1e-300, "t {}: |φ| {} > {bound}", s.t, s.phi.abs());
            prop_assert!(s.phi * phi0 >= 0.0, "φ keeps its sign");
        }
    }
}

/// Section 5, mismatch case one: K3 = 18.8 (−6 %), φ0 = 1 sticks near 0.52.
#[test]
fn paper_mismatch_case_one_fails_to_reach_zero() {
    let end = *run(20.0, 1.0, 18.8, 1.0, 1.0, 60.0, 2).last().unwrap();
    let expected = phi_limit(1.0, -0.6, 1.0).unwrap();
    assert!(
        (end.phi - expected).abs() < 1e-6,
        "{} vs {expected}",
        end.phi
    );
    assert!(end.phi > 0.4 && end.phi < 0.6);
}

/// Section 5, mismatch case two: K3 = 24.8 (+24 %), φ0 = π sticks near 2.4.
#[test]
fn paper_mismatch_case_two_fails_to_reach_zero() {
    let end = *run(20.0, 1.0, 24.8, 1.0, PI, 60.0, 2).last().unwrap();
    let expected = phi_limit(1.0, 2.4, PI).unwrap();
    assert!(
        (end.phi - expected).abs() < 1e-6,
        "{} vs {expected}",
        end.phi
    );
    assert!(end.phi > 2.3 && end.phi < 2.5);
}

/// Section 5, effect of K3: upper-wedge gains converge faster and need
/// markedly less energy over 30 s than K3 = K1.
#[test]
fn paper_k3_comparison_upper_gains_are_faster_and_cheaper() {
    let settle = |k3: f64| {
        let t = run(20.0, 1.0, k3, 1.0, 1.0, 30.0, 3001);
        let time = t
            .samples
            .iter()
            .find(|s| s.phi.abs() < 0.01)
            .map_or(f64::INFINITY, |s| s.t);
        (time, t.last().unwrap().energy)
    };
    let (t_low, j_low) = settle(19.2);
    let (t_matched, j_matched) = settle(20.0);
    let (t_centred, j_centred) = settle(21.8);
    let (t_fast, j_fast) = settle(22.3);
    assert!(t_low > t_matched && t_matched > t_centred && t_centred > t_fast);
    assert!(j_low > j_matched);
    assert!(j_centred < 0.7 * j_matched, "{j_centred} vs {j_matched}");
    assert!(j_fast < 0.7 * j_matched, "{j_fast} vs {j_matched}");
}
