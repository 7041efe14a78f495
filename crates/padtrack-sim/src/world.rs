//! The robots on the bed: differential-drive kinematics on stepper wheels.
//!
//! Each robot moves by the paper's equation (1),
//!
//! ```text
//! θ' = ω,   x' = v cos θ,   y' = v sin θ
//! ```
//!
//! with v and ω from its wheel rim speeds by (14, 15):
//! v = (v_L + v_R)/2, ω = (v_R − v_L)/(2 C_d), the wheels at ±C_d from the
//! reference point (left wheel on the robot's left, +y in its own frame).
//!
//! The world advances on a fixed internal step (1 ms by default, never more)
//! independent of the camera rate. Over one step the wheel speeds are
//! constant, so the step is integrated exactly as a circular arc
//! (chord v·Δt·sinc(ωΔt/2) along θ + ωΔt/2); the result does not depend on
//! the step size except through when commands, stops and contacts take
//! effect. Time is passed in (simulated nanoseconds); nothing reads a clock.
//!
//! Safety behaviour, as on the real bed:
//! - a robot whose body (170 mm across by default) would leave the bed stops
//!   ([`WorldEvent::EdgeStop`]); moving back inward is allowed;
//! - two robots whose bodies would touch both stop ([`WorldEvent::Contact`]);
//!   moving apart is allowed;
//! - a robot whose last command is older than the watchdog timeout (250 ms
//!   by default) stops ([`WorldEvent::WatchdogStop`]).
//!
//! The last [`WorldConfig::history_steps`] steps are kept so the camera can
//! ask for poses anywhere inside an exposure ([`World::pose_at`]).

use std::collections::VecDeque;

use padtrack_geometry::wrap_angle;
use padtrack_types::{BedPoint, BedPose, Nanos, RobotId, StepperCommand, WheelCommand};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_range};
use crate::stepper::{
    DEFAULT_PULL_IN_M_S, MAX_SPEED_M_S, MIN_INTERVAL_T, Side, Wheel, WheelTransition,
};

/// Longest internal integration step allowed, ns (1 ms).
pub const MAX_STEP_NS: Nanos = 1_000_000;
/// Default internal integration step, ns.
pub const DEFAULT_STEP_NS: Nanos = 1_000_000;
/// The bed the camera sees, along x (the image's 768-pixel axis), mm.
pub const DEFAULT_BED_WIDTH_MM: f64 = 2480.0;
/// The bed the camera sees, along y (the image's 576-pixel axis), mm.
pub const DEFAULT_BED_HEIGHT_MM: f64 = 1800.0;
/// Default distance C_d from the reference point to each wheel, mm.
pub const DEFAULT_WHEEL_OFFSET_MM: f64 = 45.0;
/// Default robot body diameter, mm.
pub const DEFAULT_BODY_DIAMETER_MM: f64 = 170.0;
/// Default watchdog timeout, ns (250 ms).
pub const DEFAULT_WATCHDOG_NS: Nanos = 250_000_000;
/// Default bound of the per-motor gain error drawn for each wheel (±3 %).
pub const DEFAULT_GAIN_ERROR_BOUND: f64 = 0.03;
/// Largest gain error a wheel may be given (±50 %).
pub const MAX_GAIN_ERROR: f64 = 0.5;
/// Default number of past steps kept for [`World::pose_at`] (256 ms at 1 ms).
pub const DEFAULT_HISTORY_STEPS: usize = 256;
/// Most past steps that may be kept (65 s at 1 ms).
pub const MAX_HISTORY_STEPS: usize = 1 << 16;
/// Most events kept until [`World::drain_events`]; older ones are dropped
/// (and counted) so a caller that never drains cannot exhaust memory.
pub const MAX_PENDING_EVENTS: usize = 4096;
/// Below this |ω·Δt/2| (rad) the arc's sinc uses its Taylor series.
const SINC_SERIES_BELOW_RAD: f64 = 1e-4;
/// Millimetres per metre.
const MM_PER_M: f64 = 1000.0;
/// Nanoseconds per second.
const NS_PER_S: f64 = 1e9;

/// Parameters of the simulated bed and robots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorldConfig {
    /// Bed extent along x, mm (origin at the bed's lower-left corner).
    pub bed_width_mm: f64,
    /// Bed extent along y, mm.
    pub bed_height_mm: f64,
    /// Internal integration step, ns (1 ..= [`MAX_STEP_NS`]).
    pub step_ns: Nanos,
    /// C_d: distance from the reference point to each wheel, mm.
    pub wheel_offset_mm: f64,
    /// Robot body diameter, mm (contact when centres are closer).
    pub body_diameter_mm: f64,
    /// Pull-in speed of the steppers, m/s.
    pub pull_in_m_s: f64,
    /// Watchdog timeout, ns: a robot whose last command is older stops.
    pub watchdog_ns: Nanos,
    /// Bound of the uniformly drawn per-motor gain error (0.03 = ±3 %).
    pub gain_error_bound: f64,
    /// Past steps kept for [`World::pose_at`].
    pub history_steps: usize,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            bed_width_mm: DEFAULT_BED_WIDTH_MM,
            bed_height_mm: DEFAULT_BED_HEIGHT_MM,
            step_ns: DEFAULT_STEP_NS,
            wheel_offset_mm: DEFAULT_WHEEL_OFFSET_MM,
            body_diameter_mm: DEFAULT_BODY_DIAMETER_MM,
            pull_in_m_s: DEFAULT_PULL_IN_M_S,
            watchdog_ns: DEFAULT_WATCHDOG_NS,
            gain_error_bound: DEFAULT_GAIN_ERROR_BOUND,
            history_steps: DEFAULT_HISTORY_STEPS,
        }
    }
}

impl WorldConfig {
    /// Checks every parameter, naming the first one out of range.
    pub fn validate(&self) -> Result<()> {
        check_range("bed_width_mm", self.bed_width_mm, 1.0, 1e6)?;
        check_range("bed_height_mm", self.bed_height_mm, 1.0, 1e6)?;
        if self.step_ns == 0 || self.step_ns > MAX_STEP_NS {
            return Err(Error::Parameter {
                name: "step_ns",
                problem: format!("{} is outside 1..={MAX_STEP_NS} ns", self.step_ns),
            });
        }
        check_range("wheel_offset_mm", self.wheel_offset_mm, 1.0, 1e3)?;
        check_range("body_diameter_mm", self.body_diameter_mm, 1.0, 1e3)?;
        if self.body_diameter_mm >= self.bed_width_mm.min(self.bed_height_mm) {
            return Err(Error::Parameter {
                name: "body_diameter_mm",
                problem: "a robot body does not fit on the bed".into(),
            });
        }
        check_range("pull_in_m_s", self.pull_in_m_s, 0.0, 10.0)?;
        if self.watchdog_ns == 0 {
            return Err(Error::Parameter {
                name: "watchdog_ns",
                problem: "must be positive".into(),
            });
        }
        check_range(
            "gain_error_bound",
            self.gain_error_bound,
            0.0,
            MAX_GAIN_ERROR,
        )?;
        if self.history_steps < 2 || self.history_steps > MAX_HISTORY_STEPS {
            return Err(Error::Parameter {
                name: "history_steps",
                problem: format!("{} is outside 2..={MAX_HISTORY_STEPS}", self.history_steps),
            });
        }
        Ok(())
    }

    /// Body radius, mm.
    pub fn body_radius_mm(&self) -> f64 {
        0.5 * self.body_diameter_mm
    }
}

/// Why a robot was last stopped by the world (not by its controller).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Stopped {
    /// Its body would have left the bed.
    Edge,
    /// Its body would have touched another.
    Contact {
        /// The other robot.
        other: RobotId,
    },
    /// Its last command became older than the watchdog timeout.
    Watchdog,
}

/// One robot: pose, wheels and command bookkeeping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    /// The robot's id.
    pub id: RobotId,
    /// True pose of the reference point (wheel-axle midpoint = pad centre).
    pub pose: BedPose,
    /// The left wheel.
    pub left: Wheel,
    /// The right wheel.
    pub right: Wheel,
    /// World time of the last applied command.
    pub last_command_ns: Option<Nanos>,
    /// Sequence number of the last applied command.
    pub last_seq: Option<u32>,
    /// Set when the world stopped the robot; cleared by the next command.
    pub stopped: Option<Stopped>,
}

impl RobotState {
    /// (v in mm/s, ω in rad/s) from the actual wheel speeds, eq. (14, 15).
    pub fn velocity(&self, wheel_offset_mm: f64) -> (f64, f64) {
        let left = self.left.speed_m_s() * MM_PER_M;
        let right = self.right.speed_m_s() * MM_PER_M;
        (
            0.5 * (left + right),
            (right - left) / (2.0 * wheel_offset_mm),
        )
    }

    /// One side's wheel.
    pub fn wheel(&self, side: Side) -> &Wheel {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    fn wheel_mut(&mut self, side: Side) -> &mut Wheel {
        match side {
            Side::Left => &mut self.left,
            Side::Right => &mut self.right,
        }
    }

    fn stop_wheels(&mut self) {
        self.left.stop();
        self.right.stop();
    }

    /// Whether either wheel is commanded to run.
    pub fn is_commanded_to_run(&self) -> bool {
        self.left.is_commanded_to_run() || self.right.is_commanded_to_run()
    }
}

/// Something the world did on its own.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum WorldEvent {
    /// Two bodies would have touched: both robots stopped.
    Contact {
        /// World time, ns.
        time_ns: Nanos,
        /// The two robots.
        robots: (RobotId, RobotId),
    },
    /// A body would have left the bed: the robot stopped.
    EdgeStop {
        /// World time, ns.
        time_ns: Nanos,
        /// The robot.
        robot: RobotId,
    },
    /// The last command was older than the watchdog timeout: stopped.
    WatchdogStop {
        /// World time, ns.
        time_ns: Nanos,
        /// The robot.
        robot: RobotId,
    },
    /// A wheel lost synchronism (missed steps) and stalled.
    Stall {
        /// World time, ns.
        time_ns: Nanos,
        /// The robot.
        robot: RobotId,
        /// The wheel.
        side: Side,
    },
    /// A stalled wheel follows its command again.
    StallRecovered {
        /// World time, ns.
        time_ns: Nanos,
        /// The robot.
        robot: RobotId,
        /// The wheel.
        side: Side,
    },
}

/// What [`World::apply`] did with a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ApplyOutcome {
    /// Applied; how each wheel took it.
    Applied {
        /// How the left wheel took it.
        left: WheelTransition,
        /// How the right wheel took it.
        right: WheelTransition,
    },
    /// Ignored: its sequence number is not newer than the last applied one.
    Stale {
        /// The last applied sequence number.
        last_seq: u32,
    },
}

/// Pose and motion of one robot over one past step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct StepSample {
    x_mm: f64,
    y_mm: f64,
    theta_rad: f64,
    v_mm_s: f64,
    omega_rad_s: f64,
}

/// The simulated bed with its robots.
#[derive(Debug, Clone)]
pub struct World {
    config: WorldConfig,
    seed: u64,
    time_ns: Nanos,
    robots: Vec<RobotState>,
    events: VecDeque<WorldEvent>,
    dropped_events: u64,
    /// Ring of `history_steps × robots.len()` samples, one row per step.
    history: Vec<StepSample>,
    /// Slot the next step writes.
    history_head: usize,
    /// Valid steps in the ring.
    history_filled: usize,
    /// Scratch for one step: proposed poses.
    proposed: Vec<BedPose>,
}

impl World {
    /// An empty bed at time 0. `seed` draws the per-motor gain errors.
    pub fn new(config: WorldConfig, seed: u64) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            seed,
            time_ns: 0,
            robots: Vec::new(),
            events: VecDeque::new(),
            dropped_events: 0,
            history: Vec::new(),
            history_head: 0,
            history_filled: 0,
            proposed: Vec::new(),
        })
    }

    /// The world's parameters.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// Current simulated time, ns (a multiple of the internal step).
    pub fn time_ns(&self) -> Nanos {
        self.time_ns
    }

    /// Every robot, in the order they were added.
    pub fn robots(&self) -> &[RobotState] {
        &self.robots
    }

    /// One robot by id.
    pub fn robot(&self, id: RobotId) -> Result<&RobotState> {
        self.robots
            .iter()
            .find(|r| r.id == id)
            .ok_or(Error::UnknownRobot(id))
    }

    fn index_of(&self, id: RobotId) -> Result<usize> {
        self.robots
            .iter()
            .position(|r| r.id == id)
            .ok_or(Error::UnknownRobot(id))
    }

    /// Places a stopped robot. Its two motors get gain errors drawn
    /// uniformly within ±`gain_error_bound` from (seed, id), so they do not
    /// depend on the order robots are added. The body must lie on the bed
    /// and clear of every other body. Clears the pose history.
    pub fn add_robot(&mut self, id: RobotId, pose: BedPose) -> Result<()> {
        if self.robots.iter().any(|r| r.id == id) {
            return Err(Error::DuplicateRobot(id));
        }
        if ![pose.x_mm, pose.y_mm, pose.theta_rad]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(Error::Placement {
                robot: id,
                reason: format!("pose {pose:?} is not finite"),
            });
        }
        if self.edge_violation_mm(pose.position()) > 0.0 {
            return Err(Error::Placement {
                robot: id,
                reason: format!(
                    "body at ({:.1}, {:.1}) mm does not lie on the {}×{} mm bed",
                    pose.x_mm, pose.y_mm, self.config.bed_width_mm, self.config.bed_height_mm
                ),
            });
        }
        if let Some(other) = self
            .robots
            .iter()
            .find(|r| r.pose.position().distance(&pose.position()) < self.config.body_diameter_mm)
        {
            return Err(Error::Placement {
                robot: id,
                reason: format!("body overlaps robot {}", other.id),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(self.seed, u64::from(id.0)));
        let bound = self.config.gain_error_bound;
        let mut draw = || {
            if bound > 0.0 {
                rng.random_range(-bound..=bound)
            } else {
                0.0
            }
        };
        let left = Wheel::new(draw());
        let right = Wheel::new(draw());
        self.robots.push(RobotState {
            id,
            pose: BedPose::new(pose.x_mm, pose.y_mm, wrap_angle(pose.theta_rad)),
            left,
            right,
            last_command_ns: None,
            last_seq: None,
            stopped: None,
        });
        self.reset_history();
        Ok(())
    }

    /// Sets one motor's gain error (e.g. −0.03 for 3 % slow).
    pub fn set_gain_error(&mut self, id: RobotId, side: Side, gain_error: f64) -> Result<()> {
        check_range("gain_error", gain_error, -MAX_GAIN_ERROR, MAX_GAIN_ERROR)?;
        let index = self.index_of(id)?;
        self.robots[index].wheel_mut(side).gain_error = gain_error;
        Ok(())
    }

    /// Starts a new command session for a robot: its controller restarted
    /// and numbers its commands afresh, so the last applied sequence number
    /// is forgotten. Which session is genuine and newer is the robot
    /// link's decision (padtrack-server checks the frame's tag and session
    /// number before calling this); the watchdog keeps running.
    pub fn begin_session(&mut self, id: RobotId) -> Result<()> {
        let index = self.index_of(id)?;
        self.robots[index].last_seq = None;
        Ok(())
    }

    /// Applies a wheel command at the current world time. Commands whose
    /// `seq` is not newer than the last applied one (serial-number
    /// arithmetic, so it wraps) are ignored. A step interval below
    /// [`MIN_INTERVAL_T`] is an error and nothing is applied.
    pub fn apply(&mut self, command: &WheelCommand) -> Result<ApplyOutcome> {
        let index = self.index_of(command.robot)?;
        let robot = &self.robots[index];
        if let Some(last) = robot.last_seq {
            // Newer when the wrapping difference is positive as i32.
            if (command.seq.wrapping_sub(last) as i32) <= 0 {
                return Ok(ApplyOutcome::Stale { last_seq: last });
            }
        }
        for (side, wheel) in [(Side::Left, command.left), (Side::Right, command.right)] {
            if let StepperCommand::Run { interval_t, .. } = wheel
                && interval_t < MIN_INTERVAL_T
            {
                return Err(Error::IntervalTooShort {
                    robot: command.robot,
                    side: side.name(),
                    interval_t,
                    min_interval_t: MIN_INTERVAL_T,
                    max_speed_m_s: MAX_SPEED_M_S,
                });
            }
        }
        let pull_in = self.config.pull_in_m_s;
        let time_ns = self.time_ns;
        let robot = &mut self.robots[index];
        let left = robot.left.command(command.left, pull_in);
        let right = robot.right.command(command.right, pull_in);
        robot.last_command_ns = Some(time_ns);
        robot.last_seq = Some(command.seq);
        robot.stopped = None;
        let id = robot.id;
        for (side, transition) in [(Side::Left, left), (Side::Right, right)] {
            match transition {
                WheelTransition::Stalled => self.push_event(WorldEvent::Stall {
                    time_ns,
                    robot: id,
                    side,
                }),
                WheelTransition::Recovered => self.push_event(WorldEvent::StallRecovered {
                    time_ns,
                    robot: id,
                    side,
                }),
                WheelTransition::Follows | WheelTransition::StaysStalled => {}
            }
        }
        Ok(ApplyOutcome::Applied { left, right })
    }

    /// Events since the last call, oldest first.
    pub fn drain_events(&mut self) -> impl Iterator<Item = WorldEvent> + '_ {
        self.events.drain(..)
    }

    /// Events dropped because more than [`MAX_PENDING_EVENTS`] were pending.
    pub fn dropped_events(&self) -> u64 {
        self.dropped_events
    }

    fn push_event(&mut self, event: WorldEvent) {
        if self.events.len() >= MAX_PENDING_EVENTS {
            self.events.pop_front();
            self.dropped_events += 1;
        }
        self.events.push_back(event);
    }

    /// Advances by internal steps until the world time is at or past
    /// `time_ns` (at most one step past it).
    pub fn advance_to(&mut self, time_ns: Nanos) {
        while self.time_ns < time_ns {
            self.step();
        }
    }

    /// How far the body at `p` sticks out of the bed, mm (0 when inside).
    fn edge_violation_mm(&self, p: BedPoint) -> f64 {
        let r = self.config.body_radius_mm();
        let (w, h) = (self.config.bed_width_mm, self.config.bed_height_mm);
        (r - p.x_mm)
            .max(p.x_mm - (w - r))
            .max(r - p.y_mm)
            .max(p.y_mm - (h - r))
            .max(0.0)
    }

    /// One internal step: watchdog, motion, edge and contact stops.
    pub fn step(&mut self) {
        let dt_ns = self.config.step_ns;
        let dt_s = dt_ns as f64 / NS_PER_S;
        let now = self.time_ns;
        let n = self.robots.len();

        // Watchdog first: a silent controller must not move the robot.
        for i in 0..n {
            let robot = &self.robots[i];
            let silent = match robot.last_command_ns {
                Some(t) => now.saturating_sub(t) >= self.config.watchdog_ns,
                None => true,
            };
            if silent && robot.is_commanded_to_run() {
                let id = robot.id;
                let robot = &mut self.robots[i];
                robot.stop_wheels();
                robot.stopped = Some(Stopped::Watchdog);
                self.push_event(WorldEvent::WatchdogStop {
                    time_ns: now,
                    robot: id,
                });
            }
        }

        self.proposed.clear();
        let wheel_offset = self.config.wheel_offset_mm;
        for robot in &self.robots {
            let (v, omega) = robot.velocity(wheel_offset);
            self.proposed.push(advance_pose(robot.pose, v, omega, dt_s));
        }

        // Edges: block motion that takes a body further off the bed.
        for i in 0..n {
            let old = self.robots[i].pose;
            let new = self.proposed[i];
            if new != old
                && self.edge_violation_mm(new.position()) > self.edge_violation_mm(old.position())
            {
                self.proposed[i] = old;
                let id = self.robots[i].id;
                let robot = &mut self.robots[i];
                robot.stop_wheels();
                robot.stopped = Some(Stopped::Edge);
                self.push_event(WorldEvent::EdgeStop {
                    time_ns: now,
                    robot: id,
                });
            }
        }

        // Contacts: block pairs whose bodies would touch while closing in.
        // Reverting one robot can create a new conflict, so repeat (a
        // reverted robot never moves again this step: at most n rounds).
        let touch = self.config.body_diameter_mm;
        for _ in 0..n.max(1) {
            let mut changed = false;
            for i in 0..n {
                for j in (i + 1)..n {
                    let new_distance = self.proposed[i]
                        .position()
                        .distance(&self.proposed[j].position());
                    if new_distance >= touch {
                        continue;
                    }
                    let old_distance = self.robots[i]
                        .pose
                        .position()
                        .distance(&self.robots[j].pose.position());
                    if new_distance >= old_distance {
                        continue;
                    }
                    let (a, b) = (self.robots[i].id, self.robots[j].id);
                    for (k, other) in [(i, b), (j, a)] {
                        self.proposed[k] = self.robots[k].pose;
                        let robot = &mut self.robots[k];
                        robot.stop_wheels();
                        robot.stopped = Some(Stopped::Contact { other });
                    }
                    self.push_event(WorldEvent::Contact {
                        time_ns: now,
                        robots: (a, b),
                    });
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }

        // Record the step as it happened, then commit it.
        self.ensure_history();
        let row = self.history_head * n;
        for i in 0..n {
            let old = self.robots[i].pose;
            let new = self.proposed[i];
            let (v, omega) = if new == old {
                (0.0, 0.0)
            } else {
                self.robots[i].velocity(wheel_offset)
            };
            self.history[row + i] = StepSample {
                x_mm: old.x_mm,
                y_mm: old.y_mm,
                theta_rad: old.theta_rad,
                v_mm_s: v,
                omega_rad_s: omega,
            };
            self.robots[i].pose = new;
        }
        self.history_head = (self.history_head + 1) % self.config.history_steps;
        self.history_filled = (self.history_filled + 1).min(self.config.history_steps);
        self.time_ns = now + dt_ns;
    }

    fn reset_history(&mut self) {
        self.history.clear();
        self.history_head = 0;
        self.history_filled = 0;
    }

    fn ensure_history(&mut self) {
        let len = self.config.history_steps * self.robots.len();
        if self.history.len() != len {
            self.history.clear();
            self.history.resize(len, StepSample::default());
            self.history_head = 0;
            self.history_filled = 0;
        }
    }

    /// Oldest time [`Self::pose_at`] can answer, ns.
    pub fn oldest_history_ns(&self) -> Nanos {
        self.time_ns - self.history_filled as Nanos * self.config.step_ns
    }

    /// The true pose of a robot at a past time within the kept history
    /// (`oldest_history_ns() ..= time_ns()`), exact along the arc it drove.
    pub fn pose_at(&self, id: RobotId, time_ns: Nanos) -> Result<BedPose> {
        let index = self.index_of(id)?;
        if time_ns == self.time_ns {
            return Ok(self.robots[index].pose);
        }
        let oldest = self.oldest_history_ns();
        if time_ns > self.time_ns || time_ns < oldest {
            return Err(Error::TimeOutOfHistory {
                robot: id,
                time_ns,
                oldest_ns: oldest,
                newest_ns: self.time_ns,
            });
        }
        let dt = self.config.step_ns;
        let steps_back = (self.time_ns - time_ns).div_ceil(dt) as usize;
        let cap = self.config.history_steps;
        let slot = (self.history_head + cap - steps_back) % cap;
        let sample = self.history[slot * self.robots.len() + index];
        let step_start = self.time_ns - steps_back as Nanos * dt;
        let tau_s = (time_ns - step_start) as f64 / NS_PER_S;
        Ok(advance_pose(
            BedPose::new(sample.x_mm, sample.y_mm, sample.theta_rad),
            sample.v_mm_s,
            sample.omega_rad_s,
            tau_s,
        ))
    }
}

/// Exact solution of eq. (1) over `dt_s` seconds at constant v (mm/s) and
/// ω (rad/s): a circular arc (a straight line when ω = 0). Heading wrapped
/// to (−π, π].
pub fn advance_pose(pose: BedPose, v_mm_s: f64, omega_rad_s: f64, dt_s: f64) -> BedPose {
    if v_mm_s == 0.0 && omega_rad_s == 0.0 {
        return pose;
    }
    let half_turn = 0.5 * omega_rad_s * dt_s;
    let sinc = if half_turn.abs() < SINC_SERIES_BELOW_RAD {
        1.0 - half_turn * half_turn / 6.0
    } else {
        half_turn.sin() / half_turn
    };
    let chord = v_mm_s * dt_s * sinc;
    let (sin, cos) = (pose.theta_rad + half_turn).sin_cos();
    BedPose::new(
        pose.x_mm + chord * cos,
        pose.y_mm + chord * sin,
        wrap_angle(pose.theta_rad + 2.0 * half_turn),
    )
}

/// Mixes a seed with a stream number (SplitMix64 finaliser), so distinct
/// streams of one seed are unrelated.
pub(crate) fn mix_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed
        ^ stream
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The arc step is exact: two half steps equal one whole step, and
        /// a fine Euler integration of eq. (1) converges to it.
        #[test]
        fn arc_step_solves_eq1(
            theta in -3.1f64..3.1,
            v in -300.0f64..300.0,
            omega in -13.0f64..13.0,
            dt in 1e-4f64..0.05,
        ) {
            let start = BedPose::new(100.0, 200.0, theta);
            let whole = advance_pose(start, v, omega, dt);
            let halves = advance_pose(advance_pose(start, v, omega, 0.5 * dt), v, omega, 0.5 * dt);
            prop_assert!((whole.x_mm - halves.x_mm).abs() < 1e-9);
            prop_assert!((whole.y_mm - halves.y_mm).abs() < 1e-9);
            prop_assert!(wrap_angle(whole.theta_rad - halves.theta_rad).abs() < 1e-12);
            const EULER_STEPS: usize = 2000;
            let h = dt / EULER_STEPS as f64;
            let (mut x, mut y, mut th) = (start.x_mm, start.y_mm, theta);
            for _ in 0..EULER_STEPS {
                // Midpoint rule: second order, error ≈ (v ω² h²) dt.
                let mid = th + 0.5 * omega * h;
                x += v * mid.cos() * h;
                y += v * mid.sin() * h;
                th += omega * h;
            }
            prop_assert!((whole.x_mm - x).abs() < 1e-6, "{} vs {}", whole.x_mm, x);
            prop_assert!((whole.y_mm - y).abs() < 1e-6);
            prop_assert!(wrap_angle(whole.theta_rad - th).abs() < 1e-9);
        }
    }
}
