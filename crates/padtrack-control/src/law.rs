//! The point-tracking control laws (paper section 2–3).
//!
//! The family (7), with integers n, p, q, s ≥ 0:
//!
//! ```text
//! v = K1 r^(n+1) φ^(2q) cos(φ)^(2p+1)
//! ω = −K1 rⁿ φ^(2q) sin φ cos(φ)^(2p+1) − K2 φ^(2s+1)                (7)
//! ```
//!
//! its simplest member (11) (n = p = q = s = 0), the second family's law
//! (12) v = K1 r, ω = −K1 sin φ − K2 φ, and the mismatched law (13)
//! v = K1 r cos φ, ω = −K3 sin φ cos φ − K2 φ with an independent K3
//! (K3 = K1 is law (11)).

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::{Result, finite};
use crate::polar::PolarError;

/// A body velocity command: translational v and angular ω.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Velocity {
    /// Translational velocity (mm/s, or r's unit per second).
    pub v: f64,
    /// Angular velocity (rad/s), counter-clockwise positive.
    pub omega: f64,
}

impl Velocity {
    /// No motion.
    pub const ZERO: Velocity = Velocity { v: 0.0, omega: 0.0 };

    /// The command (v, ω).
    pub const fn new(v: f64, omega: f64) -> Self {
        Self { v, omega }
    }
}

/// One law of the paper, with its gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "lowercase")]
pub enum ControlLaw {
    /// The whole family (7).
    Family {
        /// K1 (1/s when n = 0).
        k1: f64,
        /// K2, 1/s.
        k2: f64,
        /// The extra power n of r in v and ω.
        n: u32,
        /// cos(φ) is raised to 2p + 1 in v and ω.
        p: u32,
        /// φ is raised to 2q in v and in ω's K1 term.
        q: u32,
        /// φ is raised to 2s + 1 in ω's K2 term.
        s: u32,
    },
    /// The second family g1 = K1 rⁿ φ^(2q) with n = q = s = 0: law (12).
    Eq12 {
        /// K1, 1/s.
        k1: f64,
        /// K2, 1/s.
        k2: f64,
    },
    /// The mismatched law (13); K3 = K1 gives law (11).
    Mismatched {
        /// K1, 1/s: v = K1·r·cos φ.
        k1: f64,
        /// K2, 1/s: the −K2·φ term of ω.
        k2: f64,
        /// K3, 1/s: the −K3·sin φ·cos φ term of ω.
        k3: f64,
    },
}

/// The law's equation number and gains, as figures and `padtrack control
/// simulate` name it: `law (13), K1 = 20, K2 = 1, K3 = 18.8`.
impl fmt::Display for ControlLaw {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ControlLaw::Mismatched { k1, k2, k3 } => {
                write!(f, "law (13), K1 = {k1}, K2 = {k2}, K3 = {k3}")
            }
            ControlLaw::Family { k1, k2, n, p, q, s } => {
                write!(f, "law (7) n={n} p={p} q={q} s={s}, K1 = {k1}, K2 = {k2}")
            }
            ControlLaw::Eq12 { k1, k2 } => write!(f, "law (12), K1 = {k1}, K2 = {k2}"),
        }
    }
}

impl ControlLaw {
    /// Law (11): the family (7) with n = p = q = s = 0.
    pub const fn eq11(k1: f64, k2: f64) -> Self {
        ControlLaw::Family {
            k1,
            k2,
            n: 0,
            p: 0,
            q: 0,
            s: 0,
        }
    }

    /// Checks that every gain is finite.
    pub fn validated(self) -> Result<Self> {
        match self {
            ControlLaw::Family { k1, k2, .. } | ControlLaw::Eq12 { k1, k2 } => {
                finite("K1", k1)?;
                finite("K2", k2)?;
            }
            ControlLaw::Mismatched { k1, k2, k3 } => {
                finite("K1", k1)?;
                finite("K2", k2)?;
                finite("K3", k3)?;
            }
        }
        Ok(self)
    }

    /// v / r, evaluated without dividing by r (every law has v ∝ r), so
    /// that the closed loop (3) is defined at r = 0.
    pub fn v_per_r(&self, e: PolarError) -> f64 {
        let (r, phi) = (e.r, e.phi);
        match *self {
            ControlLaw::Family { k1, n, p, q, .. } => {
                k1 * powu(r, n) * powu(phi, 2 * q) * powu(phi.cos(), 2 * p + 1)
            }
            ControlLaw::Eq12 { k1, .. } => k1,
            ControlLaw::Mismatched { k1, .. } => k1 * phi.cos(),
        }
    }

    /// The command (v, ω) for a polar error.
    pub fn command(&self, e: PolarError) -> Velocity {
        let (r, phi) = (e.r, e.phi);
        let v = self.v_per_r(e) * r;
        let omega = match *self {
            ControlLaw::Family {
                k1, k2, n, p, q, s, ..
            } => {
                -k1 * powu(r, n) * powu(phi, 2 * q) * phi.sin() * powu(phi.cos(), 2 * p + 1)
                    - k2 * powu(phi, 2 * s + 1)
            }
            ControlLaw::Eq12 { k1, k2 } => -k1 * phi.sin() - k2 * phi,
            ControlLaw::Mismatched { k2, k3, .. } => -k3 * phi.sin() * phi.cos() - k2 * phi,
        };
        Velocity::new(v, omega)
    }

    /// K1 of the law.
    pub fn k1(&self) -> f64 {
        match *self {
            ControlLaw::Family { k1, .. }
            | ControlLaw::Eq12 { k1, .. }
            | ControlLaw::Mismatched { k1, .. } => k1,
        }
    }
}

/// x^k for a small non-negative integer power (0⁰ = 1).
fn powu(x: f64, k: u32) -> f64 {
    match i32::try_from(k) {
        Ok(k) => x.powi(k),
        Err(_) => x.powf(f64::from(k)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    const TOLERANCE: f64 = 1e-12;

    proptest! {
        /// (11) is (13) with K3 = K1, and both are (7) with n = p = q = s = 0.
        #[test]
        fn eq11_is_mismatched_with_k3_equal_k1(
            k1 in 0.01f64..30.0, k2 in 0.01f64..5.0,
            r in 0.0f64..2000.0, phi in -PI..PI,
        ) {
            let e = PolarError::new(r, phi);
            let a = ControlLaw::eq11(k1, k2).command(e);
            let b = ControlLaw::Mismatched { k1, k2, k3: k1 }.command(e);
            prop_assert!((a.v - b.v).abs() <= TOLERANCE * (1.0 + a.v.abs()));
            prop_assert!((a.omega - b.omega).abs() <= TOLERANCE * (1.0 + a.omega.abs()));
            prop_assert!((a.v - k1 * r * phi.cos()).abs() <= TOLERANCE * (1.0 + a.v.abs()));
        }

        /// Every member of (7) diagonalises (3): φ' = −K2 φ^(2s+1).
        #[test]
        fn family_diagonalises_phi_dynamics(
            k1 in 0.01f64..10.0, k2 in 0.01f64..5.0,
            n in 0u32..3, p in 0u32..3, q in 0u32..3, s in 0u32..3,
            r in 0.01f64..3.0, phi in -PI..PI,
        ) {
            let law = ControlLaw::Family { k1, k2, n, p, q, s };
            let e = PolarError::new(r, phi);
            let u = law.command(e);
            let phi_dot = phi.sin() / r * u.v + u.omega;
            let expected = -k2 * phi.powi(2 * s as i32 + 1);
            prop_assert!((phi_dot - expected).abs() <= 1e-9 * (1.0 + expected.abs()));
            // and the Lyapunov derivative V' = r r' + φ φ' is ≤ 0.
            let v_dot = r * (-u.v * phi.cos()) + phi * phi_dot;
            prop_assert!(v_dot <= 1e-9);
        }
    }

    #[test]
    fn eq12_commands_as_written() {
        let law = ControlLaw::Eq12 { k1: 2.0, k2: 0.5 };
        let u = law.command(PolarError::new(3.0, 0.4));
        assert!((u.v - 6.0).abs() < TOLERANCE);
        assert!((u.omega - (-2.0 * 0.4f64.sin() - 0.2)).abs() < TOLERANCE);
    }

    #[test]
    fn validation_rejects_non_finite_gains() {
        assert!(
            ControlLaw::Mismatched {
                k1: 1.0,
                k2: f64::NAN,
                k3: 1.0
            }
            .validated()
            .is_err()
        );
        assert!(ControlLaw::eq11(f64::INFINITY, 1.0).validated().is_err());
        assert!(ControlLaw::Eq12 { k1: 1.0, k2: 1.0 }.validated().is_ok());
    }
}
