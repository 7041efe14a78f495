//! From a body velocity (v, ω) to wheel speeds the steppers can run
//! (paper equations 14–16 and section 6).
//!
//! 1. Wheel speeds by (16): v_L = v − C_d ω, v_R = v + C_d ω.
//! 2. Soft start and limits: a stepper can only follow an instantaneous
//!    change of its step rate up to its pull-in speed; a wheel at rest told
//!    to run faster than that (the paper's missed-step problem with high
//!    gains or far goals), or a larger jump while running (a reversal at
//!    speed), loses synchronism and stalls. So each wheel's next command is
//!    kept within [`SoftStart::max_jump_mm_s`] (a margin under the pull-in
//!    speed that covers quantisation) of its previous command, and within
//!    ±V_max. Both wheels are scaled by the largest common factor s ∈ [0, 1]
//!    that meets every bound, which scales v and ω together and so keeps
//!    the curvature ω/v; only when no such factor exists (a wanted reversal
//!    out of reach) is each wheel clamped on its own. Whatever the gains
//!    ask, a wheel at rest is never told more than the jump, so robots do
//!    not stall at start, and they reach V_max in a few command periods.
//! 3. Dead zone: a wheel can run no slower than V_min. [`DeadZonePolicy`]
//!    says what a command under V_min becomes: `Stop` (0, the default) or
//!    `Nearest` (0 under V_min/2, else V_min); if that would break the jump
//!    bound, the other of 0 and V_min is taken. Near the goal, with φ ≈ 0,
//!    both wheels run at v = K1 r, so the robot stops at
//!    r = V_min / K1 (`Stop`) or V_min / (2 K1) (`Nearest`):
//!    [`dead_zone_radius_mm`].
//! 4. T quantisation ([`crate::stepper`]).

use serde::{Deserialize, Serialize};

use crate::law::Velocity;
use crate::stepper;

/// The paper's C_d default: reference point to each wheel, in mm.
pub const DEFAULT_WHEEL_OFFSET_MM: f64 = 45.0;
/// V_min in mm/s.
pub const V_MIN_MM_S: f64 = stepper::V_MIN_MPS * 1000.0;
/// V_max in mm/s.
pub const V_MAX_MM_S: f64 = stepper::V_MAX_MPS * 1000.0;
/// Default pull-in speed in mm/s.
pub const DEFAULT_PULL_IN_MM_S: f64 = stepper::DEFAULT_PULL_IN_MPS * 1000.0;
/// Default largest change of a wheel command per command, as a fraction of
/// the pull-in speed: 10 % margin for the T quantisation.
pub const DEFAULT_JUMP_FRACTION: f64 = 0.9;

/// Left and right wheel speeds, mm/s, forward positive.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WheelSpeeds {
    /// Left wheel, mm/s.
    pub left_mm_s: f64,
    /// Right wheel, mm/s.
    pub right_mm_s: f64,
}

impl WheelSpeeds {
    /// Both wheels at rest.
    pub const ZERO: WheelSpeeds = WheelSpeeds {
        left_mm_s: 0.0,
        right_mm_s: 0.0,
    };

    /// The speeds (left, right), mm/s.
    pub const fn new(left_mm_s: f64, right_mm_s: f64) -> Self {
        Self {
            left_mm_s,
            right_mm_s,
        }
    }
}

/// Equation (16): wheel speeds of a body velocity.
pub fn wheel_speeds(velocity: Velocity, wheel_offset_mm: f64) -> WheelSpeeds {
    WheelSpeeds::new(
        velocity.v - wheel_offset_mm * velocity.omega,
        velocity.v + wheel_offset_mm * velocity.omega,
    )
}

/// Equations (14), (15): body velocity of wheel speeds.
pub fn body_velocity(wheels: WheelSpeeds, wheel_offset_mm: f64) -> Velocity {
    Velocity::new(
        0.5 * (wheels.left_mm_s + wheels.right_mm_s),
        (wheels.right_mm_s - wheels.left_mm_s) / (2.0 * wheel_offset_mm),
    )
}

/// Scales both wheels by one factor so each stays within its cap (mm/s,
/// ≥ 0); keeps the ratio of the wheels, hence of v to ω.
pub fn scale_to_caps(wheels: WheelSpeeds, left_cap_mm_s: f64, right_cap_mm_s: f64) -> WheelSpeeds {
    let ratio = |speed: f64, cap: f64| {
        if speed.abs() > cap {
            cap.max(0.0) / speed.abs()
        } else {
            1.0
        }
    };
    let factor =
        ratio(wheels.left_mm_s, left_cap_mm_s).min(ratio(wheels.right_mm_s, right_cap_mm_s));
    WheelSpeeds::new(wheels.left_mm_s * factor, wheels.right_mm_s * factor)
}

/// What a wheel command slower than V_min becomes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeadZonePolicy {
    /// Under V_min: stop the wheel. Dead-zone radius V_min / K1.
    #[default]
    Stop,
    /// Under V_min / 2: stop; from V_min / 2 to V_min: run at V_min.
    /// Dead-zone radius V_min / (2 K1).
    Nearest,
}

impl DeadZonePolicy {
    /// The speed a wanted wheel speed (mm/s) becomes under this policy.
    pub fn apply(self, speed_mm_s: f64, v_min_mm_s: f64) -> f64 {
        let magnitude = speed_mm_s.abs();
        if magnitude.is_nan() {
            return 0.0;
        }
        if magnitude >= v_min_mm_s {
            return speed_mm_s;
        }
        match self {
            DeadZonePolicy::Stop => 0.0,
            DeadZonePolicy::Nearest if magnitude >= 0.5 * v_min_mm_s => {
                v_min_mm_s.copysign(speed_mm_s)
            }
            DeadZonePolicy::Nearest => 0.0,
        }
    }

    /// Fraction of V_min under which a wheel stops.
    pub fn stop_fraction(self) -> f64 {
        match self {
            DeadZonePolicy::Stop => 1.0,
            DeadZonePolicy::Nearest => 0.5,
        }
    }
}

/// Radius (mm) around the goal inside which a robot aligned with it (φ = 0,
/// v = K1 r on both wheels) is stopped by the dead zone.
pub fn dead_zone_radius_mm(k1: f64, v_min_mm_s: f64, policy: DeadZonePolicy) -> f64 {
    policy.stop_fraction() * v_min_mm_s / k1
}

/// The pull-in soft start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SoftStart {
    /// Pull-in speed of the motors, mm/s.
    pub pull_in_mm_s: f64,
    /// Largest change of a wheel command as a fraction of the pull-in
    /// speed (< 1).
    pub jump_fraction: f64,
}

impl Default for SoftStart {
    fn default() -> Self {
        Self {
            pull_in_mm_s: DEFAULT_PULL_IN_MM_S,
            jump_fraction: DEFAULT_JUMP_FRACTION,
        }
    }
}

impl SoftStart {
    /// The largest change of a wheel's command from one command to the
    /// next, mm/s; from rest this is the highest speed a wheel is told.
    pub fn max_jump_mm_s(&self) -> f64 {
        self.pull_in_mm_s * self.jump_fraction
    }
}

/// Both wheels scaled by the largest s ∈ [0, 1] such that each lies in its
/// interval `[lo, hi]`; `None` when no common factor exists.
fn common_scale(wanted: [f64; 2], bounds: [(f64, f64); 2]) -> Option<f64> {
    let (mut s_lo, mut s_hi) = (0.0f64, 1.0f64);
    for (w, (lo, hi)) in wanted.into_iter().zip(bounds) {
        if w == 0.0 {
            if lo > 0.0 || hi < 0.0 {
                return None;
            }
        } else {
            let (a, b) = if w > 0.0 {
                (lo / w, hi / w)
            } else {
                (hi / w, lo / w)
            };
            s_lo = s_lo.max(a);
            s_hi = s_hi.min(b);
        }
    }
    (s_lo <= s_hi).then_some(s_hi)
}

/// The whole wheel stage: (16), caps, soft start, dead zone and T
/// quantisation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WheelStage {
    /// C_d, mm.
    pub wheel_offset_mm: f64,
    /// V_min, mm/s.
    pub v_min_mm_s: f64,
    /// V_max, mm/s.
    pub v_max_mm_s: f64,
    /// What happens to commands below V_min.
    pub dead_zone: DeadZonePolicy,
    /// Largest change of a wheel command from one command to the next.
    pub soft_start: SoftStart,
}

impl Default for WheelStage {
    fn default() -> Self {
        Self {
            wheel_offset_mm: DEFAULT_WHEEL_OFFSET_MM,
            v_min_mm_s: V_MIN_MM_S,
            v_max_mm_s: V_MAX_MM_S,
            dead_zone: DeadZonePolicy::default(),
            soft_start: SoftStart::default(),
        }
    }
}

/// What the wheel stage produced for one robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WheelOutput {
    /// (16) before any limit.
    pub wanted: WheelSpeeds,
    /// The quantised speeds commanded.
    pub commanded: WheelSpeeds,
    /// The left motor's command.
    pub left: padtrack_types::StepperCommand,
    /// The right motor's command.
    pub right: padtrack_types::StepperCommand,
}

impl WheelStage {
    /// Wheel commands for `velocity`, given the previous commanded speeds.
    pub fn command(&self, velocity: Velocity, previous: WheelSpeeds) -> WheelOutput {
        let wanted = wheel_speeds(velocity, self.wheel_offset_mm);
        let jump = self.soft_start.max_jump_mm_s();
        let bounds = |prev: f64| {
            let lo = (prev - jump).max(-self.v_max_mm_s);
            let hi = (prev + jump).min(self.v_max_mm_s);
            if lo <= hi { (lo, hi) } else { (hi, hi) }
        };
        let prev = [previous.left_mm_s, previous.right_mm_s];
        let want = [wanted.left_mm_s, wanted.right_mm_s];
        let b = [bounds(prev[0]), bounds(prev[1])];
        let limited = match common_scale(want, b) {
            Some(s) => [s * want[0], s * want[1]],
            None => [want[0].clamp(b[0].0, b[0].1), want[1].clamp(b[1].0, b[1].1)],
        };
        // The dead-zone policy, unless its choice breaks the jump bound:
        // then the other of 0 and ±V_min (one of them always meets it).
        let dead = |speed: f64, prev: f64| {
            let first = self.dead_zone.apply(speed, self.v_min_mm_s);
            if (first - prev).abs() <= jump || speed.abs() >= self.v_min_mm_s {
                return first;
            }
            [0.0, self.v_min_mm_s.copysign(speed)]
                .into_iter()
                .find(|c| (c - prev).abs() <= jump)
                .unwrap_or(first)
        };
        let left = stepper::speed_to_command(dead(limited[0], prev[0]) / 1000.0);
        let right = stepper::speed_to_command(dead(limited[1], prev[1]) / 1000.0);
        WheelOutput {
            wanted,
            commanded: WheelSpeeds::new(
                stepper::command_to_speed(left) * 1000.0,
                stepper::command_to_speed(right) * 1000.0,
            ),
            left,
            right,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn equation_16_and_its_inverse() {
        let w = wheel_speeds(Velocity::new(100.0, 0.5), 45.0);
        assert_eq!(w, WheelSpeeds::new(77.5, 122.5));
        let back = body_velocity(w, 45.0);
        assert!((back.v - 100.0).abs() < 1e-12 && (back.omega - 0.5).abs() < 1e-12);
    }

    #[test]
    fn dead_zone_policies() {
        assert_eq!(DeadZonePolicy::Stop.apply(10.0, 16.2), 0.0);
        assert_eq!(DeadZonePolicy::Stop.apply(-20.0, 16.2), -20.0);
        assert_eq!(DeadZonePolicy::Nearest.apply(-10.0, 16.2), -16.2);
        assert_eq!(DeadZonePolicy::Nearest.apply(8.0, 16.2), 0.0);
        assert_eq!(DeadZonePolicy::Nearest.apply(f64::NAN, 16.2), 0.0);
        assert!((dead_zone_radius_mm(0.1, V_MIN_MM_S, DeadZonePolicy::Stop) - 162.0).abs() < 1e-9);
        assert!((dead_zone_radius_mm(1.0, V_MIN_MM_S, DeadZonePolicy::Nearest) - 8.1).abs() < 1e-9);
    }

    #[test]
    fn soft_start_caps_a_wheel_at_rest_below_pull_in() {
        let stage = WheelStage::default();
        let out = stage.command(Velocity::new(1000.0, 0.0), WheelSpeeds::ZERO);
        assert!(out.commanded.left_mm_s < DEFAULT_PULL_IN_MM_S * 0.95);
        assert!(out.commanded.left_mm_s > 0.8 * DEFAULT_PULL_IN_MM_S);
        // A reversal at speed goes through small steps, never a big jump.
        let out = stage.command(Velocity::new(-1000.0, 0.0), WheelSpeeds::new(250.0, 250.0));
        assert!((out.commanded.right_mm_s - 250.0).abs() <= stage.soft_start.max_jump_mm_s() + 0.1);
        assert!(out.commanded.right_mm_s < 250.0);
    }

    #[test]
    fn wheels_reach_v_max_and_reverse_without_a_stalling_jump() {
        let stage = WheelStage::default();
        let jump = stage.soft_start.max_jump_mm_s();
        let mut previous = WheelSpeeds::ZERO;
        let mut peak: f64 = 0.0;
        for k in 0..40 {
            let v = if k < 20 { 1000.0 } else { -1000.0 };
            let out = stage.command(Velocity::new(v, 0.3), previous);
            for (now, before) in [
                (out.commanded.left_mm_s, previous.left_mm_s),
                (out.commanded.right_mm_s, previous.right_mm_s),
            ] {
                assert!((now - before).abs() <= jump + 0.1, "{before} → {now}");
            }
            previous = out.commanded;
            peak = peak.max(previous.left_mm_s.abs());
        }
        assert!(peak <= V_MAX_MM_S && peak > 0.99 * V_MAX_MM_S);
        assert!(previous.left_mm_s < -0.9 * V_MAX_MM_S);
    }

    proptest! {
        /// Saturation keeps the curvature and every limit.
        #[test]
        fn limits_keep_curvature(
            v in -3000.0f64..3000.0, omega in -20.0f64..20.0,
            prev_l in -300.0f64..300.0, prev_r in -300.0f64..300.0,
        ) {
            let stage = WheelStage { dead_zone: DeadZonePolicy::Stop, ..WheelStage::default() };
            let previous = WheelSpeeds::new(prev_l, prev_r);
            let out = stage.command(Velocity::new(v, omega), previous);
            let wanted = out.wanted;
            let c = out.commanded;
            for (speed, prev) in [(c.left_mm_s, prev_l), (c.right_mm_s, prev_r)] {
                prop_assert!(speed.abs() <= V_MAX_MM_S + 1e-9);
                prop_assert!(speed == 0.0 || speed.abs() >= V_MIN_MM_S);
                // Never a jump the stepper cannot follow.
                prop_assert!((speed - prev).abs() <= stage.soft_start.max_jump_mm_s() * 1.001);
            }
            // Both wheels running and a common scale possible: the ratio of
            // the wheels (so ω/v) is kept up to the T quantisation.
            let jump = stage.soft_start.max_jump_mm_s();
            let scalable = prev_l.abs() <= jump && prev_r.abs() <= jump;
            if scalable && c.left_mm_s != 0.0 && c.right_mm_s != 0.0 {
                let cross = c.left_mm_s * wanted.right_mm_s - c.right_mm_s * wanted.left_mm_s;
                let scale = c.left_mm_s.abs().max(c.right_mm_s.abs())
                    * wanted.left_mm_s.abs().max(wanted.right_mm_s.abs());
                prop_assert!(cross.abs() <= 2e-3 * scale, "cross {cross} scale {scale}");
            }
        }
    }
}
