//! The wheel stepper motors as the robots' micro-controller drives them
//! (paper section 6).
//!
//! Wheel diameter D = 54 mm, N = 400 steps per revolution, step period
//! P = T·10⁻⁶ / 2.5 s with T a 16-bit interval, so the wheel rim speed is
//!
//! ```text
//! V = D π / (N P) = 1060.288 / T  m/s
//! ```
//!
//! within [V_min, V_max] = [0.0162, 0.3] m/s. V_min is simply the largest
//! 16-bit T (1060.288 / 65535 = 0.01618 m/s); V_max bounds T from below
//! (T ≥ 3535). Only the speeds 1060.288 / T are reachable: the quantisation
//! error of [`quantise_speed`] is part of the model.
//!
//! A stepper follows its step rate exactly (no slip) while synchronised.
//! Its rotor can only follow an instantaneous change of step rate up to the
//! pull-in speed: a wheel at rest told to run faster than the pull-in speed
//! (0.12 m/s by default) misses steps and stalls at zero speed until the
//! command falls back to the pull-in speed or below. The same holds for any
//! jump of the commanded speed larger than the pull-in speed (from a slow
//! speed to a fast one, or a reversal at speed); the gradual changes a
//! controller makes while running ramp fine (see [`Wheel::command`]).

use padtrack_types::{StepperCommand, WheelDirection};
use serde::{Deserialize, Serialize};

/// V·T: the wheel speed is this over T, in m/s (paper section 6).
pub const SPEED_TIMES_INTERVAL_M_S: f64 = 1060.288;
/// Fastest wheel speed the paper's steppers reach, m/s.
pub const MAX_SPEED_M_S: f64 = 0.3;
/// Slowest wheel speed the paper quotes, m/s (the largest 16-bit T).
pub const MIN_SPEED_M_S: f64 = 0.0162;
/// Smallest step interval T that stays within [`MAX_SPEED_M_S`]:
/// ⌈1060.288 / 0.3⌉ = 3535.
pub const MIN_INTERVAL_T: u16 = 3535;
/// Largest step interval T (slowest speed, 0.01618 m/s).
pub const MAX_INTERVAL_T: u16 = u16::MAX;
/// Default pull-in speed: the fastest a stepper can start from rest
/// without missing steps, m/s.
pub const DEFAULT_PULL_IN_M_S: f64 = 0.12;

/// Which wheel of a robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The left wheel (looking along the heading).
    Left,
    /// The right wheel.
    Right,
}

impl Side {
    /// `left` or `right`.
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// Signed nominal speed (m/s, forward positive) of a stepper command, as the
/// step rate prescribes (no gain error). Intervals below [`MIN_INTERVAL_T`]
/// are outside the model; [`crate::World::apply`] rejects them and this
/// function saturates them at [`MAX_SPEED_M_S`]'s interval.
pub fn command_speed_m_s(command: StepperCommand) -> f64 {
    match command {
        StepperCommand::Stop => 0.0,
        StepperCommand::Run {
            direction,
            interval_t,
        } => {
            let speed = SPEED_TIMES_INTERVAL_M_S / f64::from(interval_t.max(MIN_INTERVAL_T));
            match direction {
                WheelDirection::Forward => speed,
                WheelDirection::Backward => -speed,
            }
        }
    }
}

/// A wanted wheel speed turned into the nearest command the
/// micro-controller can execute.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuantisedSpeed {
    /// The command to send.
    pub command: StepperCommand,
    /// Signed speed the command gives, m/s.
    pub speed_m_s: f64,
    /// `speed_m_s − wanted`, m/s: the quantisation (and saturation) error.
    pub error_m_s: f64,
}

/// The nearest executable command to a wanted signed wheel speed (m/s):
/// stop, or a direction with the T whose speed 1060.288 / T is closest.
///
/// Speeds beyond [`MAX_SPEED_M_S`] saturate at T = [`MIN_INTERVAL_T`].
/// Below the slowest speed (T = 65535) the nearest of "stop" and the slowest
/// speed is taken, so wanted speeds under half the slowest speed stop the
/// wheel: the dead zone the paper observes around the goal. Non-finite
/// wanted speeds give "stop".
pub fn quantise_speed(wanted_m_s: f64) -> QuantisedSpeed {
    if !wanted_m_s.is_finite() {
        return QuantisedSpeed {
            command: StepperCommand::Stop,
            speed_m_s: 0.0,
            error_m_s: 0.0,
        };
    }
    let magnitude = wanted_m_s.abs();
    let slowest = SPEED_TIMES_INTERVAL_M_S / f64::from(MAX_INTERVAL_T);
    if magnitude < 0.5 * slowest {
        return QuantisedSpeed {
            command: StepperCommand::Stop,
            speed_m_s: 0.0,
            error_m_s: -wanted_m_s,
        };
    }
    let direction = if wanted_m_s >= 0.0 {
        WheelDirection::Forward
    } else {
        WheelDirection::Backward
    };
    let exact_t = (SPEED_TIMES_INTERVAL_M_S / magnitude)
        .clamp(f64::from(MIN_INTERVAL_T), f64::from(MAX_INTERVAL_T));
    // Speed is 1/T: the nearest speed is one of the two neighbouring
    // integers, not necessarily the rounded T.
    let lower = exact_t.floor();
    let upper = exact_t.ceil();
    let error_of = |t: f64| (SPEED_TIMES_INTERVAL_M_S / t - magnitude).abs();
    let t = if error_of(lower) <= error_of(upper) {
        lower
    } else {
        upper
    };
    // `t` is within [MIN_INTERVAL_T, MAX_INTERVAL_T] by the clamp above.
    let interval_t = t as u16;
    let command = StepperCommand::Run {
        direction,
        interval_t,
    };
    let speed_m_s = command_speed_m_s(command);
    QuantisedSpeed {
        command,
        speed_m_s,
        error_m_s: speed_m_s - wanted_m_s,
    }
}

/// One wheel's motor: its command, synchronism and gain error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wheel {
    /// The command being executed.
    pub command: StepperCommand,
    /// Whether the motor has lost synchronism and stands still.
    pub stalled: bool,
    /// Relative gain error: the wheel moves (1 + gain_error) times the
    /// nominal speed (wheel diameter tolerance, tyre compression, …).
    pub gain_error: f64,
}

/// What [`Wheel::command`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WheelTransition {
    /// The wheel follows the new command.
    Follows,
    /// The wheel lost synchronism on this command.
    Stalled,
    /// The wheel was stalled and still is.
    StaysStalled,
    /// The wheel was stalled and now follows the command again.
    Recovered,
}

impl Wheel {
    /// A stopped wheel whose motor runs `1 + gain_error` times its
    /// nominal speed.
    pub fn new(gain_error: f64) -> Self {
        Self {
            command: StepperCommand::Stop,
            stalled: false,
            gain_error,
        }
    }

    /// Nominal signed speed of the executed step rate, m/s (zero while
    /// stalled).
    pub fn nominal_speed_m_s(&self) -> f64 {
        if self.stalled {
            0.0
        } else {
            command_speed_m_s(self.command)
        }
    }

    /// Actual signed rim speed, m/s: nominal × (1 + gain error).
    pub fn speed_m_s(&self) -> f64 {
        self.nominal_speed_m_s() * (1.0 + self.gain_error)
    }

    /// Takes a new command, with the pull-in model: the motor loses
    /// synchronism (stalls) when the new signed speed differs from the
    /// speed it is turning at (zero when at rest or stalled) by more than
    /// `pull_in_m_s`. So from rest any speed above the pull-in speed
    /// stalls; a stalled motor recovers on a command at or below the
    /// pull-in speed (or stop); a running motor follows changes of up to
    /// the pull-in speed, above it too.
    pub fn command(&mut self, command: StepperCommand, pull_in_m_s: f64) -> WheelTransition {
        let new = command_speed_m_s(command);
        let current = self.nominal_speed_m_s();
        let was_stalled = self.stalled;
        self.command = command;
        self.stalled = (new - current).abs() > pull_in_m_s;
        match (was_stalled, self.stalled) {
            (false, false) => WheelTransition::Follows,
            (false, true) => WheelTransition::Stalled,
            (true, true) => WheelTransition::StaysStalled,
            (true, false) => WheelTransition::Recovered,
        }
    }

    /// Stops the motor (and clears any stall).
    pub fn stop(&mut self) {
        self.command = StepperCommand::Stop;
        self.stalled = false;
    }

    /// Whether the wheel is commanded to run (stalled or not).
    pub fn is_commanded_to_run(&self) -> bool {
        matches!(self.command, StepperCommand::Run { .. })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn run(direction: WheelDirection, interval_t: u16) -> StepperCommand {
        StepperCommand::Run {
            direction,
            interval_t,
        }
    }

    #[test]
    fn speed_law_and_limits() {
        assert_eq!(command_speed_m_s(StepperCommand::Stop), 0.0);
        let v = command_speed_m_s(run(WheelDirection::Forward, 10_000));
        assert!((v - 0.1060288).abs() < 1e-12);
        let v = command_speed_m_s(run(WheelDirection::Backward, MIN_INTERVAL_T));
        assert!(v < 0.0 && -v <= MAX_SPEED_M_S && -v > 0.2999);
        // The slowest 16-bit interval is the paper's V_min to 3 digits.
        let slowest = command_speed_m_s(run(WheelDirection::Forward, MAX_INTERVAL_T));
        assert!((slowest - MIN_SPEED_M_S).abs() < 5e-5);
        // T = 3534 would exceed V_max: that is why MIN_INTERVAL_T is 3535.
        assert!(SPEED_TIMES_INTERVAL_M_S / f64::from(MIN_INTERVAL_T - 1) > MAX_SPEED_M_S);
    }

    #[test]
    fn quantisation_saturates_and_dead_zone_stops() {
        let q = quantise_speed(1.0);
        assert_eq!(q.command, run(WheelDirection::Forward, MIN_INTERVAL_T));
        assert!((q.error_m_s - (q.speed_m_s - 1.0)).abs() < 1e-15);
        let q = quantise_speed(-0.005);
        assert_eq!(q.command, StepperCommand::Stop);
        assert_eq!(q.error_m_s, 0.005);
        let q = quantise_speed(0.0125);
        assert_eq!(q.command, run(WheelDirection::Forward, MAX_INTERVAL_T));
        assert_eq!(quantise_speed(f64::NAN).command, StepperCommand::Stop);
        let q = quantise_speed(-0.2);
        assert!(q.speed_m_s < 0.0);
    }

    proptest! {
        /// Within the limits the chosen T is the best one: neither
        /// neighbour gives a smaller error, and the error is below half a
        /// quantisation step (V²/1060.288 · ½ per unit of T).
        #[test]
        fn quantisation_is_nearest(wanted in 0.0165f64..0.2999, negative in any::<bool>()) {
            let wanted = if negative { -wanted } else { wanted };
            let q = quantise_speed(wanted);
            let StepperCommand::Run { interval_t, .. } = q.command else {
                panic!("stopped at {wanted}");
            };
            prop_assert!(q.speed_m_s.signum() == wanted.signum());
            let err = |t: u16| (SPEED_TIMES_INTERVAL_M_S / f64::from(t) - wanted.abs()).abs();
            prop_assert!(err(interval_t) <= err(interval_t.saturating_add(1)) + 1e-15);
            prop_assert!(err(interval_t) <= err(interval_t.saturating_sub(1).max(1)) + 1e-15);
            let half_step = 0.5 * wanted * wanted / SPEED_TIMES_INTERVAL_M_S * 1.01;
            prop_assert!(q.error_m_s.abs() <= half_step);
            prop_assert!((command_speed_m_s(q.command) - q.speed_m_s).abs() < 1e-15);
        }
    }

    #[test]
    fn pull_in_stall_and_recovery() {
        let pull_in = DEFAULT_PULL_IN_M_S;
        let mut w = Wheel::new(0.0);
        let fast = quantise_speed(0.2).command;
        let slow = quantise_speed(0.1).command;
        // From rest straight to 0.2 m/s: stall.
        assert_eq!(w.command(fast, pull_in), WheelTransition::Stalled);
        assert_eq!(w.speed_m_s(), 0.0);
        assert_eq!(w.command(fast, pull_in), WheelTransition::StaysStalled);
        // Falling under the pull-in speed recovers.
        assert_eq!(w.command(slow, pull_in), WheelTransition::Recovered);
        assert!((w.speed_m_s() - 0.1).abs() < 1e-3);
        // At the pull-in speed from rest is fine, just above it stalls.
        let at_or_below = StepperCommand::Run {
            direction: WheelDirection::Forward,
            interval_t: (SPEED_TIMES_INTERVAL_M_S / pull_in).ceil() as u16,
        };
        let just_above = StepperCommand::Run {
            direction: WheelDirection::Forward,
            interval_t: (SPEED_TIMES_INTERVAL_M_S / pull_in).floor() as u16,
        };
        assert!(command_speed_m_s(just_above) > pull_in);
        assert!(command_speed_m_s(at_or_below) <= pull_in);
        let mut w = Wheel::new(0.0);
        assert_eq!(w.command(just_above, pull_in), WheelTransition::Stalled);
        let mut w = Wheel::new(0.0);
        assert_eq!(w.command(at_or_below, pull_in), WheelTransition::Follows);
        // Running, the controller's ramp above the pull-in speed follows.
        for wanted in [0.15, 0.2, 0.26, 0.3, 0.2] {
            assert_eq!(
                w.command(quantise_speed(wanted).command, pull_in),
                WheelTransition::Follows
            );
            assert!((w.speed_m_s() - wanted).abs() < 1e-3);
        }
        // Reversing at speed is a jump: stall.
        assert_eq!(
            w.command(quantise_speed(-0.2).command, pull_in),
            WheelTransition::Stalled
        );
        assert_eq!(w.speed_m_s(), 0.0);
        // A slow reverse recovers.
        assert_eq!(
            w.command(quantise_speed(-0.05).command, pull_in),
            WheelTransition::Recovered
        );
        assert!((w.speed_m_s() + 0.05).abs() < 1e-3);
    }

    #[test]
    fn gain_error_scales_speed() {
        let mut w = Wheel::new(0.03);
        w.command(quantise_speed(0.1).command, DEFAULT_PULL_IN_M_S);
        let nominal = w.nominal_speed_m_s();
        assert!((w.speed_m_s() - 1.03 * nominal).abs() < 1e-15);
    }
}
