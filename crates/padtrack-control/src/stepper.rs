//! Wheel speed ↔ stepper command (paper section 6).
//!
//! The robot's micro-controller steps each motor every P = T·10⁻⁶ / 2.5 s,
//! T a 16-bit integer; with D = 54 mm wheels and N = 400 steps per turn the
//! wheel speed is V = Dπ / (N P) = 1060.288 / T m/s. Speeds are limited to
//! [V_min, V_max] = [0.0162, 0.3] m/s; T outside [`T_MIN`, `T_MAX`] is
//! never produced here.

use padtrack_types::{StepperCommand, WheelDirection};

/// V·T for the paper's robots, in m·T/s: V = STEP_CONSTANT_M / T m/s.
pub const STEP_CONSTANT_M: f64 = 1060.288;
/// Lowest running speed (m/s): the largest usable T.
pub const V_MIN_MPS: f64 = 0.0162;
/// Highest speed (m/s).
pub const V_MAX_MPS: f64 = 0.3;
/// Default pull-in speed (m/s): a wheel at rest, or slower, told to run
/// faster than this misses steps and stalls.
pub const DEFAULT_PULL_IN_MPS: f64 = 0.12;
/// Smallest interval T produced: the T whose speed is just ≤ V_max.
pub const T_MIN: u16 = 3535;
/// Largest interval T produced: the T whose speed is just ≥ V_min.
pub const T_MAX: u16 = 65449;

/// Speed (m/s, ≥ 0) of a step interval T; T = 0 is not a valid interval
/// and reads as standstill.
pub fn interval_speed_mps(interval_t: u16) -> f64 {
    if interval_t == 0 {
        0.0
    } else {
        STEP_CONSTANT_M / f64::from(interval_t)
    }
}

/// The signed wheel speed (m/s, forward positive) a command runs at.
pub fn command_to_speed(command: StepperCommand) -> f64 {
    match command {
        StepperCommand::Stop => 0.0,
        StepperCommand::Run {
            direction,
            interval_t,
        } => {
            let speed = interval_speed_mps(interval_t);
            match direction {
                WheelDirection::Forward => speed,
                WheelDirection::Backward => -speed,
            }
        }
    }
}

/// The command whose speed is nearest to `speed_mps` (signed, forward
/// positive). |speed| below V_min gives `Stop` (the dead-zone policy of
/// [`crate::wheels`] decides beforehand whether to raise it to V_min);
/// above V_max it is clamped to V_max; NaN gives `Stop`.
pub fn speed_to_command(speed_mps: f64) -> StepperCommand {
    let magnitude = speed_mps.abs();
    if magnitude.is_nan() || magnitude < V_MIN_MPS {
        return StepperCommand::Stop;
    }
    let direction = if speed_mps > 0.0 {
        WheelDirection::Forward
    } else {
        WheelDirection::Backward
    };
    let exact = STEP_CONSTANT_M / magnitude.min(V_MAX_MPS);
    let lower = exact.floor().clamp(f64::from(T_MIN), f64::from(T_MAX));
    let upper = exact.ceil().clamp(f64::from(T_MIN), f64::from(T_MAX));
    // Nearest in speed, not in T.
    let pick = if (STEP_CONSTANT_M / lower - magnitude).abs()
        <= (STEP_CONSTANT_M / upper - magnitude).abs()
    {
        lower
    } else {
        upper
    };
    // `pick` is an integer in [T_MIN, T_MAX] ⊂ u16 by the clamps.
    let interval_t = pick as u16;
    StepperCommand::Run {
        direction,
        interval_t,
    }
}

/// The speed actually commanded for a wanted speed: the round trip
/// through [`speed_to_command`] (quantisation and limits included).
pub fn quantise_speed(speed_mps: f64) -> f64 {
    command_to_speed(speed_to_command(speed_mps))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn interval_limits_give_the_speed_limits() {
        assert!(interval_speed_mps(T_MIN) <= V_MAX_MPS);
        assert!(interval_speed_mps(T_MIN - 1) > V_MAX_MPS);
        assert!(interval_speed_mps(T_MAX) >= V_MIN_MPS);
        assert!(interval_speed_mps(T_MAX + 1) < V_MIN_MPS);
    }

    #[test]
    fn extremes_are_clamped_or_stopped() {
        assert_eq!(speed_to_command(0.0), StepperCommand::Stop);
        assert_eq!(speed_to_command(0.01), StepperCommand::Stop);
        assert_eq!(speed_to_command(f64::NAN), StepperCommand::Stop);
        assert_eq!(
            speed_to_command(5.0),
            StepperCommand::Run {
                direction: WheelDirection::Forward,
                interval_t: T_MIN
            }
        );
        assert_eq!(
            speed_to_command(-f64::INFINITY),
            StepperCommand::Run {
                direction: WheelDirection::Backward,
                interval_t: T_MIN
            }
        );
        assert_eq!(command_to_speed(StepperCommand::Stop), 0.0);
        assert_eq!(
            command_to_speed(StepperCommand::Run {
                direction: WheelDirection::Forward,
                interval_t: 0
            }),
            0.0
        );
    }

    #[test]
    fn paper_formula() {
        // V = 1060.288 / T m/s.
        let s = command_to_speed(StepperCommand::Run {
            direction: WheelDirection::Backward,
            interval_t: 10_000,
        });
        assert!((s + 0.1060288).abs() < 1e-12);
    }

    proptest! {
        /// The chosen T is the nearest in speed and keeps the sign.
        #[test]
        fn nearest_interval(speed in -V_MAX_MPS..V_MAX_MPS) {
            prop_assume!(speed.abs() >= V_MIN_MPS);
            let cmd = speed_to_command(speed);
            let got = command_to_speed(cmd);
            prop_assert_eq!(got.signum(), speed.signum());
            let StepperCommand::Run { interval_t, .. } = cmd else {
                return Err(TestCaseError::fail("expected Run"));
            };
            for neighbour in [interval_t.saturating_sub(1), interval_t.saturating_add(1)] {
                if (T_MIN..=T_MAX).contains(&neighbour) {
                    let other = interval_speed_mps(neighbour);
                    prop_assert!((got.abs() - speed.abs()).abs() <= (other - speed.abs()).abs() + 1e-15);
                }
            }
            // Relative quantisation error is at most about T/2 / T².
            prop_assert!((got - speed).abs() <= speed.abs() * 0.5 / f64::from(interval_t) * 1.01 + 1e-15);
        }
    }
}
