//! The closed-loop error dynamics of a law (paper equations 2, 3):
//!
//! ```text
//! r' = −v cos φ,    φ' = (sin φ / r) v + ω,    J' = v² + ω²
//! ```
//!
//! with (v, ω) given by a [`ControlLaw`]; J_n = ∫₀ᵗ (v² + ω²) dτ is the
//! control energy of section 5. For law (13) this is r' = −K1 cos²φ r,
//! φ' = −K2 φ − K4 sin 2φ, K4 = (K3 − K1)/2 (equations 18, 19).
//!
//! Integration: an adaptive Dormand–Prince 5(4) scheme (the pair of
//! `ode45`), local error per step kept under
//! [`DEFAULT_ABSOLUTE_TOLERANCE`] + [`DEFAULT_RELATIVE_TOLERANCE`]·|y| on
//! every component. Samples land exactly on their times (the step is
//! clipped), so no interpolation error is added. The tests compare against
//! the closed forms r0·e^(−K1 t) (φ0 = 0), φ0·e^(−K2 t) (K3 = K1) and the
//! energy K1 r0² (1 − e^(−2 K1 t)) / 2 (φ0 = 0): global errors are below
//! 1e-8 relative.
//!
//! v/r is evaluated from the law without a division (every law has v ∝ r),
//! so r = 0 is a regular point. For K2 > 0 the interval [−π, π] is
//! invariant for φ, so φ needs no wrapping.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, finite, non_negative};
use crate::law::{ControlLaw, Velocity};
use crate::polar::PolarError;

/// Default relative tolerance of the integrator (per step, per component).
pub const DEFAULT_RELATIVE_TOLERANCE: f64 = 1e-10;
/// Default absolute tolerance of the integrator (per step, per component).
pub const DEFAULT_ABSOLUTE_TOLERANCE: f64 = 1e-12;
/// Bound on accepted plus rejected steps of one integration (every loop
/// bounded): far above what any well-posed run needs.
pub const MAX_INTEGRATION_STEPS: usize = 20_000_000;
/// Bound on the number of output samples of one run.
pub const MAX_SAMPLES: usize = 10_000_000;

/// One sample of a closed-loop run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Distance to the goal.
    pub r: f64,
    /// Misalignment (rad).
    pub phi: f64,
    /// Translational command.
    pub v: f64,
    /// Angular command (rad/s).
    pub omega: f64,
    /// Control energy J_n = ∫₀ᵗ (v² + ω²) dτ so far.
    pub energy: f64,
}

/// A closed-loop run: samples at evenly spaced times from 0 to the duration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// The samples, evenly spaced from t = 0.
    pub samples: Vec<Sample>,
    /// Accepted integration steps.
    pub steps: usize,
}

impl Trajectory {
    /// The sample at the final time.
    pub fn last(&self) -> Option<&Sample> {
        self.samples.last()
    }

    /// The samples up to and including time `until_s`, with the same step
    /// count (a shorter window of the same run, for drawing).
    pub fn until(&self, until_s: f64) -> Trajectory {
        Trajectory {
            samples: self
                .samples
                .iter()
                .copied()
                .filter(|s| s.t <= until_s)
                .collect(),
            steps: self.steps,
        }
    }
}

/// Closed loop of one law: the right-hand side of (2), (3) and J'.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoop {
    /// The control law closing the loop.
    pub law: ControlLaw,
    /// Relative error tolerance per integration step.
    pub relative_tolerance: f64,
    /// Absolute error tolerance per integration step.
    pub absolute_tolerance: f64,
}

impl ClosedLoop {
    /// The loop of `law` with the default tolerances.
    pub fn new(law: ControlLaw) -> Self {
        Self {
            law,
            relative_tolerance: DEFAULT_RELATIVE_TOLERANCE,
            absolute_tolerance: DEFAULT_ABSOLUTE_TOLERANCE,
        }
    }

    /// Command (v, ω) in state (r, φ).
    pub fn command(&self, r: f64, phi: f64) -> Velocity {
        self.law.command(PolarError::new(r, phi))
    }

    /// d/dt of (r, φ, J).
    pub fn derivative(&self, y: [f64; 3]) -> [f64; 3] {
        let e = PolarError::new(y[0], y[1]);
        let v_per_r = self.law.v_per_r(e);
        let u = self.law.command(e);
        [
            -u.v * y[1].cos(),
            y[1].sin() * v_per_r + u.omega,
            u.v * u.v + u.omega * u.omega,
        ]
    }

    /// Integrates from (r0, φ0) over `duration_s`, returning `samples`
    /// evenly spaced samples including t = 0 and t = duration (`samples` ≥ 2).
    pub fn simulate(
        &self,
        r0: f64,
        phi0: f64,
        duration_s: f64,
        samples: usize,
    ) -> Result<Trajectory> {
        self.law.validated()?;
        non_negative("r0", r0)?;
        finite("phi0", phi0)?;
        non_negative("duration", duration_s)?;
        if !(2..=MAX_SAMPLES).contains(&samples) {
            return Err(Error::InvalidParameter {
                name: "samples",
                value: samples as f64,
                reason: "must be between 2 and 10 000 000",
            });
        }
        let mut y = [r0, phi0, 0.0];
        let mut out = Vec::with_capacity(samples);
        out.push(self.sample(0.0, y));
        let mut stepper = DormandPrince::new(*self, duration_s);
        let last = samples - 1;
        for k in 1..samples {
            let t_next = if k == last {
                duration_s
            } else {
                duration_s * k as f64 / last as f64
            };
            y = stepper.advance_to(y, t_next)?;
            out.push(self.sample(t_next, y));
        }
        Ok(Trajectory {
            samples: out,
            steps: stepper.accepted,
        })
    }

    fn sample(&self, t: f64, y: [f64; 3]) -> Sample {
        let u = self.command(y[0], y[1]);
        Sample {
            t,
            r: y[0],
            phi: y[1],
            v: u.v,
            omega: u.omega,
            energy: y[2],
        }
    }
}

/// Runs law `law` from (r0, φ0) for `duration_s` with default tolerances.
pub fn simulate_error_dynamics(
    law: ControlLaw,
    r0: f64,
    phi0: f64,
    duration_s: f64,
    samples: usize,
) -> Result<Trajectory> {
    ClosedLoop::new(law).simulate(r0, phi0, duration_s, samples)
}

// Dormand–Prince 5(4) tableau (the system is autonomous, so the nodes
// c_i are not needed).
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// Error weights: fifth-order minus embedded fourth-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// Step-size controller safety factor and growth limits.
const STEP_SAFETY: f64 = 0.9;
const STEP_MAX_GROWTH: f64 = 5.0;
const STEP_MIN_SHRINK: f64 = 0.2;
/// Smallest step, relative to max(1, |t|): below it the tolerance is
/// unreachable (a discontinuity or blow-up) and the run fails.
const MIN_RELATIVE_STEP: f64 = 1e-13;

struct DormandPrince {
    system: ClosedLoop,
    t: f64,
    h: f64,
    accepted: usize,
    attempted: usize,
}

impl DormandPrince {
    fn new(system: ClosedLoop, duration_s: f64) -> Self {
        Self {
            system,
            t: 0.0,
            h: (duration_s * 1e-3).clamp(1e-6, 1e-2),
            accepted: 0,
            attempted: 0,
        }
    }

    fn advance_to(&mut self, mut y: [f64; 3], t_end: f64) -> Result<[f64; 3]> {
        while self.t < t_end {
            if self.attempted >= MAX_INTEGRATION_STEPS {
                return Err(Error::Integration {
                    t_s: self.t,
                    reason: "too many steps",
                });
            }
            let remaining = t_end - self.t;
            let clipped = self.h >= remaining;
            let h = if clipped { remaining } else { self.h };
            self.attempted += 1;
            let (y_new, err) = self.try_step(y, h);
            let err_ok = err.is_finite() && y_new.iter().all(|c| c.is_finite());
            let factor = if err > 0.0 {
                (STEP_SAFETY * err.powf(-0.2)).clamp(STEP_MIN_SHRINK, STEP_MAX_GROWTH)
            } else {
                STEP_MAX_GROWTH
            };
            if err_ok && err <= 1.0 {
                y = y_new;
                self.t = if clipped { t_end } else { self.t + h };
                self.accepted += 1;
                // A clipped step says nothing about the natural step size.
                if !clipped || factor < 1.0 {
                    self.h = h * factor;
                }
            } else {
                self.h = h * if err_ok {
                    factor.min(1.0)
                } else {
                    STEP_MIN_SHRINK
                };
                if self.h < MIN_RELATIVE_STEP * self.t.abs().max(1.0) {
                    return Err(Error::Integration {
                        t_s: self.t,
                        reason: "step size underflow (discontinuous or unbounded dynamics)",
                    });
                }
            }
        }
        Ok(y)
    }

    /// One Dormand–Prince step: the fifth-order solution and the scaled
    /// error norm (≤ 1 means the step meets the tolerance).
    fn try_step(&self, y: [f64; 3], h: f64) -> ([f64; 3], f64) {
        let f = |y: [f64; 3]| self.system.derivative(y);
        let comb = |terms: &[(f64, &[f64; 3])]| {
            let mut out = y;
            for (a, k) in terms {
                for i in 0..3 {
                    out[i] += h * a * k[i];
                }
            }
            out
        };
        let k1 = f(y);
        let k2 = f(comb(&[(A21, &k1)]));
        let k3 = f(comb(&[(A31, &k1), (A32, &k2)]));
        let k4 = f(comb(&[(A41, &k1), (A42, &k2), (A43, &k3)]));
        let k5 = f(comb(&[(A51, &k1), (A52, &k2), (A53, &k3), (A54, &k4)]));
        let k6 = f(comb(&[
            (A61, &k1),
            (A62, &k2),
            (A63, &k3),
            (A64, &k4),
            (A65, &k5),
        ]));
        let y_new = comb(&[(B1, &k1), (B3, &k3), (B4, &k4), (B5, &k5), (B6, &k6)]);
        let k7 = f(y_new);
        let mut err: f64 = 0.0;
        for i in 0..3 {
            let e =
                h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let scale = self.system.absolute_tolerance
                + self.system.relative_tolerance * y[i].abs().max(y_new[i].abs());
            err = err.max(e.abs() / scale);
        }
        (y_new, err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CLOSED_FORM_TOLERANCE: f64 = 1e-8;

    #[test]
    fn aligned_start_decays_exponentially_with_closed_form_energy() {
        let (k1, k2, r0, t) = (2.0, 1.0, 3.0, 4.0);
        let run =
            simulate_error_dynamics(ControlLaw::Mismatched { k1, k2, k3: 2.7 }, r0, 0.0, t, 41)
                .unwrap();
        for s in &run.samples {
            let r = r0 * (-k1 * s.t).exp();
            assert!((s.r - r).abs() <= CLOSED_FORM_TOLERANCE * r0, "{s:?}");
            assert!(s.phi.abs() < 1e-15);
            let energy = k1 * r0 * r0 * (1.0 - (-2.0 * k1 * s.t).exp()) / 2.0;
            assert!((s.energy - energy).abs() <= CLOSED_FORM_TOLERANCE * energy.max(1.0));
        }
    }

    #[test]
    fn matched_gains_give_exponential_phi() {
        let (k1, k2, phi0) = (20.0, 1.0, 1.0);
        let run = simulate_error_dynamics(ControlLaw::eq11(k1, k2), 1.0, phi0, 5.0, 51).unwrap();
        for s in &run.samples {
            let phi = phi0 * (-k2 * s.t).exp();
            assert!((s.phi - phi).abs() <= CLOSED_FORM_TOLERANCE, "{s:?}");
        }
        assert_eq!(run.samples.len(), 51);
        assert_eq!(run.samples[50].t, 5.0);
    }

    #[test]
    fn mismatched_law_matches_equations_18_19() {
        // The generic (2)-(3) right-hand side equals the paper's reduced form.
        let (k1, k2, k3) = (20.0, 1.0, 24.8);
        let sys = ClosedLoop::new(ControlLaw::Mismatched { k1, k2, k3 });
        let k4 = (k3 - k1) / 2.0;
        for &(r, phi) in &[(1.0, 1.0), (0.3, -2.5), (0.0, 3.0), (2.0, 0.0)] {
            let d = sys.derivative([r, phi, 0.0]);
            let r_dot = -k1 * phi.cos().powi(2) * r;
            let phi_dot = -k2 * phi - k4 * (2.0 * phi).sin();
            assert!((d[0] - r_dot).abs() < 1e-12);
            assert!((d[1] - phi_dot).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_parameters_are_rejected() {
        let law = ControlLaw::eq11(1.0, 1.0);
        assert!(simulate_error_dynamics(law, -1.0, 0.0, 1.0, 10).is_err());
        assert!(simulate_error_dynamics(law, 1.0, f64::NAN, 1.0, 10).is_err());
        assert!(simulate_error_dynamics(law, 1.0, 0.0, f64::INFINITY, 10).is_err());
        assert!(simulate_error_dynamics(law, 1.0, 0.0, 1.0, 1).is_err());
        let bad = ControlLaw::Mismatched {
            k1: 1.0,
            k2: 1.0,
            k3: f64::NAN,
        };
        assert!(simulate_error_dynamics(bad, 1.0, 0.0, 1.0, 10).is_err());
    }

    #[test]
    fn zero_duration_returns_the_initial_state() {
        let run = simulate_error_dynamics(ControlLaw::eq11(1.0, 1.0), 2.0, 0.5, 0.0, 2).unwrap();
        assert_eq!(run.samples.len(), 2);
        assert_eq!(run.samples[1].r, 2.0);
        assert_eq!(run.samples[1].phi, 0.5);
    }
}
