//! Stable zone of the mismatched law (13) and gain design (paper section 4).
//!
//! With (13) the misalignment obeys φ' = −K2 φ − K4 sin 2φ, K4 = (K3 − K1)/2
//! (19). Write κ = K4/K2 and g(φ; κ) = φ + κ sin 2φ, so φ' = −K2 g. By
//! LaSalle (V = φ²/2, V' = −K2 φ g) φ → 0 from every φ0 ∈ [−π, π] exactly
//! when g has no root in (0, π] (K2 > 0). The nonzero roots are the points
//! where κ = h(φ) := −φ / sin 2φ:
//!
//! - on (0, π/2) h is negative and decreasing, from its limit at 0⁺ down to
//!   −∞, so roots appear as κ falls below c2 = lim_{φ→0⁺} h(φ) (the slope
//!   of sin 2φ at 0: a pitchfork at φ = 0);
//! - on (π/2, π) h is positive with a single minimum, where h' = 0, i.e.
//!   tan 2φ = 2φ (tangency of φ and −κ sin 2φ): c1 = h(φ*) there.
//!
//! Both are computed here numerically (Richardson extrapolation of h
//! towards 0 for c2, bisection plus Newton on the tangency condition for
//! c1), to about 1e-14; the paper quotes c1 ≈ 2.30, c2 ≈ −0.50. The stable
//! K3 range (21) for K2 > 0 is K1 + 2 c2 K2 < K3 < K1 + 2 c1 K2.
//!
//! K2 ≤ 0 has no stable K3: at φ = π/2, g = π/2 whatever κ, so
//! φ' = −K2 π/2 ≥ 0 and φ cannot reach 0 from there (with K2 < 0 the
//! origin's linearisation −K2 (1 + 2κ) is even repelling wherever (21)'s
//! mirror image would put K3).
//!
//! Design guidelines: K2 away from zero (the wedge widens with K2);
//! K3 = K1 + (c1 + c2) K2 centres the gains in the wedge;
//! K3 = K1 + c1 K2 keeps a large margin with faster convergence (upper part,
//! Proposition 3: |φ(t)| ≤ |φ0| e^(−K2 t) for φ0 ∈ (0, π/2) when K4 > 0).

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, finite};

/// Bisection/golden-section iterations: enough to reach the resolution of
/// f64 on intervals of length ≤ π (each halves or shrinks by 0.618).
const ROOT_ITERATIONS: usize = 200;
/// Newton polishing steps after bisection on the tangency condition.
const NEWTON_ITERATIONS: usize = 8;
/// First abscissa (rad) of the Richardson sequence h(φ₀ / 2^k) towards 0.
const RICHARDSON_START_RAD: f64 = 0.2;
/// Levels of the Richardson table (h is even in φ: extrapolate in φ²).
const RICHARDSON_LEVELS: usize = 8;

/// c1, c2 and the tangency angle, computed from the definition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StableZoneConstants {
    /// Upper bifurcation value of K4/K2 (tangency on (π/2, π)).
    pub c1: f64,
    /// Lower bifurcation value of K4/K2 (pitchfork at φ = 0).
    pub c2: f64,
    /// The angle φ* in (π/2, π) of the tangency, tan 2φ* = 2φ* (rad).
    pub phi_tangency: f64,
}

/// The constants, computed once per process.
pub fn stable_zone_constants() -> StableZoneConstants {
    static CONSTANTS: OnceLock<StableZoneConstants> = OnceLock::new();
    *CONSTANTS.get_or_init(compute_constants)
}

/// h(φ) = −φ / sin 2φ: the κ for which φ is a root of g(·; κ).
pub fn bifurcation_kappa(phi: f64) -> f64 {
    -phi / (2.0 * phi).sin()
}

/// g(φ; κ) = φ + κ sin 2φ, so that (19) reads φ' = −K2 g(φ; K4/K2).
pub fn equilibrium_function(phi: f64, kappa: f64) -> f64 {
    phi + kappa * (2.0 * phi).sin()
}

fn compute_constants() -> StableZoneConstants {
    // Tangency: h'(φ) = 0 ⇔ F(φ) = sin 2φ − 2φ cos 2φ = 0, bracketed on
    // (π/2, 3π/4) by F(π/2) = π > 0 and F(3π/4) = −1 < 0.
    let tangency = |phi: f64| (2.0 * phi).sin() - 2.0 * phi * (2.0 * phi).cos();
    let tangency_slope = |phi: f64| 4.0 * phi * (2.0 * phi).sin();
    let mut phi = bisect(tangency, FRAC_PI_2, 0.75 * PI);
    for _ in 0..NEWTON_ITERATIONS {
        let slope = tangency_slope(phi);
        if slope == 0.0 {
            break;
        }
        let next = phi - tangency(phi) / slope;
        if !(FRAC_PI_2..0.75 * PI).contains(&next) {
            break;
        }
        phi = next;
    }
    let c1 = bifurcation_kappa(phi);

    // c2 = lim_{φ→0⁺} h(φ); h is even, h(φ) = c2 + a φ² + b φ⁴ + …, so
    // Richardson-extrapolate h(φ₀ 2^−k) with factors 4^j.
    let mut table = [[0.0f64; RICHARDSON_LEVELS]; RICHARDSON_LEVELS];
    for (k, row) in table.iter_mut().enumerate() {
        row[0] = bifurcation_kappa(RICHARDSON_START_RAD / f64::from(1u32 << k));
    }
    for j in 1..RICHARDSON_LEVELS {
        let factor = 4f64.powi(j as i32);
        for k in j..RICHARDSON_LEVELS {
            table[k][j] = (factor * table[k][j - 1] - table[k - 1][j - 1]) / (factor - 1.0);
        }
    }
    let c2 = table[RICHARDSON_LEVELS - 1][RICHARDSON_LEVELS - 1];
    StableZoneConstants {
        c1,
        c2,
        phi_tangency: phi,
    }
}

/// Root of `f` on [lo, hi] with f(lo), f(hi) of opposite signs.
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let f_lo = f(lo);
    for _ in 0..ROOT_ITERATIONS {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let f_mid = f(mid);
        if f_mid == 0.0 {
            return mid;
        }
        if (f_mid > 0.0) == (f_lo > 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Minimiser of a convex `f` on [lo, hi] by golden-section search.
fn golden_minimum(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let mut a = hi - ratio * (hi - lo);
    let mut b = lo + ratio * (hi - lo);
    let (mut fa, mut fb) = (f(a), f(b));
    for _ in 0..ROOT_ITERATIONS {
        if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
            break;
        }
        if fa < fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - ratio * (hi - lo);
            fa = f(a);
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + ratio * (hi - lo);
            fb = f(b);
        }
    }
    0.5 * (lo + hi)
}

/// The roots of g(·; κ) in (0, π], ascending: the nonzero equilibria of (19)
/// with φ ≥ 0 (those with φ < 0 are their negatives).
///
/// On each of (0, π/2) and (π/2, π) g is convex where it can vanish
/// (g'' = −4κ sin 2φ), so its minimum decides whether roots exist.
pub fn nonzero_equilibria(kappa: f64) -> Vec<f64> {
    let g = |phi: f64| equilibrium_function(phi, kappa);
    let mut roots = Vec::new();
    if !kappa.is_finite() || kappa == 0.0 {
        return roots;
    }
    let (lo, hi) = if kappa < 0.0 {
        (0.0, FRAC_PI_2)
    } else {
        (FRAC_PI_2, PI)
    };
    let phi_min = golden_minimum(g, lo, hi);
    let g_min = g(phi_min);
    if g_min < 0.0 && phi_min > 0.0 {
        if kappa > 0.0 {
            roots.push(bisect(g, lo, phi_min));
        }
        roots.push(bisect(g, phi_min, hi));
    } else if g_min == 0.0 && phi_min > 0.0 {
        roots.push(phi_min);
    }
    roots
}

/// Where φ settles under (19) from φ0 ∈ [−π, π], for K2 > 0: φ' = −K2 g is
/// a scalar autonomous flow, so φ moves monotonically to the nearest
/// equilibrium in the direction of −g(φ0).
pub fn phi_limit(k2: f64, k4: f64, phi0: f64) -> Result<f64> {
    if !(k2.is_finite() && k2 > 0.0) {
        return Err(Error::InvalidParameter {
            name: "K2",
            value: k2,
            reason: "the limit of φ is only defined for K2 > 0",
        });
    }
    finite("K4", k4)?;
    finite("phi0", phi0)?;
    let kappa = k4 / k2;
    let sign = if phi0 < 0.0 { -1.0 } else { 1.0 };
    let start = phi0.abs();
    let mut equilibria = vec![0.0];
    equilibria.extend(nonzero_equilibria(kappa));
    let g0 = equilibrium_function(start, kappa);
    let settled = if g0 > 0.0 {
        equilibria
            .iter()
            .copied()
            .filter(|e| *e < start)
            .fold(0.0, f64::max)
    } else if g0 < 0.0 {
        equilibria
            .iter()
            .copied()
            .filter(|e| *e > start)
            .fold(PI, f64::min)
    } else {
        start
    };
    Ok(sign * settled)
}

/// An open interval of K3 values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct K3Range {
    /// Lower end (excluded), 1/s.
    pub min: f64,
    /// Upper end (excluded), 1/s.
    pub max: f64,
}

impl K3Range {
    /// Whether `k3` lies strictly inside.
    pub fn contains(&self, k3: f64) -> bool {
        self.min < k3 && k3 < self.max
    }
}

/// The K3 for which g(·; (K3 − K1)/(2 K2)) has no nonzero root, for any
/// K2 ≠ 0: K4/K2 ∈ (c2, c1). For K2 > 0 it is the stable range (21); for
/// K2 < 0 it is its mirror image, where the origin is repelling.
pub fn no_equilibrium_k3_interval(k1: f64, k2: f64) -> Result<K3Range> {
    finite("K1", k1)?;
    finite("K2", k2)?;
    if k2 == 0.0 {
        return Err(Error::NoStableRange {
            k2,
            reason: "with K2 = 0 the interval is empty",
        });
    }
    let c = stable_zone_constants();
    let (a, b) = (k1 + 2.0 * c.c2 * k2, k1 + 2.0 * c.c1 * k2);
    Ok(K3Range {
        min: a.min(b),
        max: a.max(b),
    })
}

/// The stable K3 range (21): K1 + 2 c2 K2 < K3 < K1 + 2 c1 K2 (K2 > 0).
pub fn stable_k3_range(k1: f64, k2: f64) -> Result<K3Range> {
    finite("K1", k1)?;
    finite("K2", k2)?;
    if k2 <= 0.0 {
        return Err(Error::NoStableRange {
            k2,
            reason: "φ' = −K2·π/2 ≥ 0 at φ = π/2 whatever K3, so φ cannot \
                     converge to 0 from every start; choose K2 > 0",
        });
    }
    no_equilibrium_k3_interval(k1, k2)
}

/// Whether (K1, K2, K3) makes r and φ converge to 0 from every start:
/// K1 > 0, K2 > 0 and K3 strictly inside (21).
pub fn is_stable(k1: f64, k2: f64, k3: f64) -> bool {
    k1.is_finite()
        && k1 > 0.0
        && k3.is_finite()
        && stable_k3_range(k1, k2).is_ok_and(|range| range.contains(k3))
}

/// Guideline (2): K3 = K1 + (c1 + c2) K2, the centre of the wedge.
pub fn k3_centred(k1: f64, k2: f64) -> f64 {
    let c = stable_zone_constants();
    k1 + (c.c1 + c.c2) * k2
}

/// Guideline (3): K3 = K1 + c1 K2, the middle of the upper part.
pub fn k3_fast(k1: f64, k2: f64) -> f64 {
    k1 + stable_zone_constants().c1 * k2
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Agreement required between the two independent constructions.
    const CROSS_CHECK_TOLERANCE: f64 = 1e-9;

    #[test]
    fn constants_match_the_paper_to_its_digits() {
        let c = stable_zone_constants();
        assert!((c.c1 - 2.30).abs() < 0.005, "c1 = {}", c.c1);
        assert!((c.c2 + 0.50).abs() < 0.005, "c2 = {}", c.c2);
        // The tangency really is one: F(φ*) = 0 and h(φ*) minimal nearby.
        let f = (2.0 * c.phi_tangency).sin() - 2.0 * c.phi_tangency * (2.0 * c.phi_tangency).cos();
        assert!(f.abs() < 1e-13);
        for d in [1e-3, -1e-3, 1e-2, -1e-2] {
            assert!(bifurcation_kappa(c.phi_tangency + d) > c.c1);
        }
    }

    /// Independent of the tangency/limit construction: bisect κ on the
    /// predicate "g(·; κ) has a nonzero root in (0, π]" found by a dense
    /// sign scan refined with the convex-minimum test.
    #[test]
    fn constants_agree_with_root_existence_bisection() {
        let has_root = |kappa: f64| !nonzero_equilibria(kappa).is_empty();
        let scan_has_root = |kappa: f64| {
            let n = 20_000;
            (1..=n).any(|i| equilibrium_function(PI * i as f64 / n as f64, kappa) <= 0.0)
        };
        let bisect_predicate = |mut inside: f64, mut outside: f64| {
            for _ in 0..100 {
                let mid = 0.5 * (inside + outside);
                if has_root(mid) {
                    outside = mid;
                } else {
                    inside = mid;
                }
            }
            0.5 * (inside + outside)
        };
        let c = stable_zone_constants();
        let c1 = bisect_predicate(1.0, 4.0);
        let c2 = bisect_predicate(0.0, -2.0);
        assert!(
            (c1 - c.c1).abs() < CROSS_CHECK_TOLERANCE,
            "{c1} vs {}",
            c.c1
        );
        assert!(
            (c2 - c.c2).abs() < CROSS_CHECK_TOLERANCE,
            "{c2} vs {}",
            c.c2
        );
        // And the brute-force scan agrees away from the thresholds.
        for kappa in [c.c1 - 1e-3, c.c2 + 1e-3, 0.0, 1.0, -0.3] {
            assert!(!scan_has_root(kappa), "κ = {kappa}");
        }
        for kappa in [c.c1 + 1e-3, c.c2 - 1e-2, 5.0, -3.0] {
            assert!(scan_has_root(kappa), "κ = {kappa}");
        }
    }

    #[test]
    fn paper_mismatch_cases_break_21_and_paper_k3_values_do_not() {
        assert!(!is_stable(20.0, 1.0, 18.8));
        assert!(!is_stable(20.0, 1.0, 24.8));
        for k3 in [19.2, 20.0, 21.8, 22.3] {
            assert!(is_stable(20.0, 1.0, k3), "K3 = {k3}");
        }
        assert!(is_stable(0.1, 1.0, 0.12));
        assert!((k3_centred(20.0, 1.0) - 21.8).abs() < 0.01);
        assert!((k3_fast(20.0, 1.0) - 22.3).abs() < 0.01);
    }

    #[test]
    fn non_positive_k2_has_no_stable_range() {
        assert!(stable_k3_range(1.0, 0.0).is_err());
        assert!(stable_k3_range(1.0, -1.0).is_err());
        assert!(!is_stable(1.0, -1.0, 1.0));
        let mirror = no_equilibrium_k3_interval(1.0, -1.0).unwrap();
        let c = stable_zone_constants();
        assert!((mirror.min - (1.0 - 2.0 * c.c1)).abs() < 1e-12);
        assert!((mirror.max - (1.0 - 2.0 * c.c2)).abs() < 1e-12);
        assert!(stable_k3_range(f64::NAN, 1.0).is_err());
    }

    proptest! {
        /// Every reported equilibrium is a root, and the equilibria exist
        /// exactly outside (c2, c1).
        #[test]
        fn equilibria_are_roots_outside_the_zone(kappa in -4.0f64..6.0) {
            let c = stable_zone_constants();
            let roots = nonzero_equilibria(kappa);
            for &phi in &roots {
                prop_assert!(phi > 0.0 && phi <= PI);
                prop_assert!(equilibrium_function(phi, kappa).abs() < 1e-9);
            }
            let inside = c.c2 < kappa && kappa < c.c1;
            prop_assert_eq!(roots.is_empty(), inside);
        }

        #[test]
        fn stability_matches_the_range(
            k1 in 0.01f64..30.0, k2 in 0.01f64..5.0, k3 in -20.0f64..60.0,
        ) {
            let range = stable_k3_range(k1, k2).unwrap();
            prop_assert_eq!(is_stable(k1, k2, k3), range.contains(k3));
            let kappa = (k3 - k1) / 2.0 / k2;
            prop_assert_eq!(nonzero_equilibria(kappa).is_empty(), range.contains(k3));
            prop_assert!(range.contains(k3_centred(k1, k2)));
            prop_assert!(range.contains(k3_fast(k1, k2)));
        }
    }
}
