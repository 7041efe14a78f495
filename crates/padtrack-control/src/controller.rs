//! The formation controller: timed poses and the time in, wheel commands
//! for every robot out.
//!
//! Per robot and per command period: the goal (nearest point of its segment
//! during the approach, then its virtual point), the polar error (section
//! 1), the mismatched law (13) with the gain set, then the wheel stage
//! (16, limits, soft start, dead zone, T quantisation).
//!
//! Safety: a robot whose newest pose is older than
//! [`ControllerConfig::pose_timeout_ns`] (default 200 ms), whose tracking was
//! reported lost, or that has never been seen, gets a stop command, and its
//! soft start begins again from rest. Commands go out at most once per
//! [`ControllerConfig::command_interval_ns`] (the camera period), and every
//! period all robots get one, so a robot's watchdog only fires when the
//! controller itself goes silent.
//!
//! Predictions (poses flagged `predicted`: robots the tracker coasts while
//! it cannot see them, issue 16) are ignored unless
//! [`ControllerConfig::use_predictions`] is set, so by default a robot
//! nobody sees is stopped after the pose timeout as before; with it, a
//! prediction counts as a pose like a measurement.

use std::collections::BTreeMap;

use padtrack_geometry::PixelScale;
use padtrack_types::{BedPoint, BedPose, Nanos, RobotId, RobotPose, WheelCommand};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, positive};
use crate::formation::{Formation, TravelSpeed};
use crate::law::{ControlLaw, Velocity};
use crate::polar::{PolarError, polar_error};
use crate::stable_zone;
use crate::wheels::{WheelSpeeds, WheelStage, dead_zone_radius_mm};

const NANOS_PER_SECOND: f64 = 1e9;
/// Default pose timeout: 200 ms.
pub const DEFAULT_POSE_TIMEOUT_NS: Nanos = 200_000_000;
/// Default robot command watchdog: 250 ms.
pub const DEFAULT_ROBOT_WATCHDOG_NS: Nanos = 250_000_000;
/// Default arrival hysteresis, mm: ten times the paper's position noise.
pub const DEFAULT_ARRIVAL_HYSTERESIS_MM: f64 = 5.0;
/// Default camera rate (the paper's PAL camera), frames per second.
pub const DEFAULT_CAMERA_RATE_HZ: f64 = 25.0;
/// Names of the built-in gain sets.
pub const GAIN_SET_NAMES: &str = "default, paper";
/// K1 of the default gain set (1/s): dead zone V_min/K1 = 16.2 mm.
pub const DEFAULT_K1_PER_S: f64 = 1.0;
/// K2 of the default gain set (1/s): away from zero (guideline 1).
pub const DEFAULT_K2_PER_S: f64 = 1.0;
/// Largest K1, K2 or |K3| accepted, 1/s: a gain far above the camera rate
/// (25–500 Hz) only makes the sampled loop unstable.
pub const MAX_GAIN_PER_S: f64 = 1000.0;

/// K1, K2, K3 of the mismatched law (13); r in mm, v in mm/s, so K1 in
/// 1/s; K2 and K3 in 1/s (ω in rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GainSet {
    /// K1, 1/s: v = K1·r·cos φ.
    pub k1: f64,
    /// K2, 1/s: the −K2·φ term of ω.
    pub k2: f64,
    /// K3, 1/s: the −K3·sin φ·cos φ term of ω (K3 = K1 is law (11)).
    pub k3: f64,
}

impl GainSet {
    /// The paper's formation gains (section 8): K1 = 0.1, K2 = 1.0,
    /// K3 = 0.12. Dead zone V_min/K1 = 162 mm.
    pub const fn paper() -> Self {
        Self {
            k1: 0.1,
            k2: 1.0,
            k3: 0.12,
        }
    }

    /// The default set by the design guidelines: K1 = 1/s for a 16 mm dead
    /// zone (the soft start keeps the larger speeds it asks for from
    /// stalling), K2 = 1/s, and K3 centred in the wedge (guideline 2).
    pub fn design_default() -> Self {
        Self {
            k1: DEFAULT_K1_PER_S,
            k2: DEFAULT_K2_PER_S,
            k3: stable_zone::k3_centred(DEFAULT_K1_PER_S, DEFAULT_K2_PER_S),
        }
    }

    /// A built-in set by name: `default` or `paper`.
    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "default" => Ok(Self::design_default()),
            "paper" => Ok(Self::paper()),
            _ => Err(Error::UnknownPreset {
                kind: "gain set",
                name: name.to_owned(),
                known: GAIN_SET_NAMES,
            }),
        }
    }

    /// The law (13) with these gains.
    pub fn law(&self) -> ControlLaw {
        ControlLaw::Mismatched {
            k1: self.k1,
            k2: self.k2,
            k3: self.k3,
        }
    }
}

/// Everything the controller needs besides the formation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControllerConfig {
    /// The gains of law (13).
    pub gains: GainSet,
    /// (v, ω) → stepper commands: equation (16), limits, dead zone, soft start.
    pub wheels: WheelStage,
    /// A pose older than this stops its robot, ns.
    pub pose_timeout_ns: Nanos,
    /// Shortest interval between two command batches (the camera period), ns.
    pub command_interval_ns: Nanos,
    /// The robots' own command watchdog, ns: after that long without
    /// commands the controller takes every wheel to be at rest.
    pub robot_watchdog_ns: Nanos,
    /// Bed mapping scale for formation speeds given in px/s.
    pub pixel_scale: PixelScale,
    /// A robot inside the dead-zone radius of its goal counts as arrived and
    /// is brought to rest; it moves again once farther than the radius plus
    /// this hysteresis, mm. Without it the measurement noise, which makes φ
    /// meaningless as r → 0, keeps the robot creeping and spinning on the
    /// goal.
    pub arrival_hysteresis_mm: f64,
    /// Whether predictions (poses flagged `predicted`) count as poses;
    /// off by default: only measurements keep a robot running.
    #[serde(default)]
    pub use_predictions: bool,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            gains: GainSet::design_default(),
            wheels: WheelStage::default(),
            pose_timeout_ns: DEFAULT_POSE_TIMEOUT_NS,
            command_interval_ns: (NANOS_PER_SECOND / DEFAULT_CAMERA_RATE_HZ) as Nanos,
            robot_watchdog_ns: DEFAULT_ROBOT_WATCHDOG_NS,
            pixel_scale: PixelScale::default(),
            arrival_hysteresis_mm: DEFAULT_ARRIVAL_HYSTERESIS_MM,
            use_predictions: false,
        }
    }
}

impl ControllerConfig {
    /// Radius of the dead zone around each goal, mm.
    pub fn dead_zone_radius_mm(&self) -> f64 {
        dead_zone_radius_mm(self.gains.k1, self.wheels.v_min_mm_s, self.wheels.dead_zone)
    }

    fn validate(&self) -> Result<()> {
        positive("K1", self.gains.k1)?;
        positive("K2", self.gains.k2)?;
        for (name, gain) in [
            ("K1", self.gains.k1),
            ("K2", self.gains.k2),
            ("K3", self.gains.k3),
        ] {
            if gain.abs() > MAX_GAIN_PER_S {
                return Err(Error::InvalidParameter {
                    name,
                    value: gain,
                    reason: "must be at most 1000 /s in magnitude (MAX_GAIN_PER_S)",
                });
            }
        }
        if !stable_zone::is_stable(self.gains.k1, self.gains.k2, self.gains.k3) {
            return Err(Error::InvalidParameter {
                name: "K3",
                value: self.gains.k3,
                reason: "outside the stable range (21) for this K1, K2",
            });
        }
        positive("wheel offset C_d", self.wheels.wheel_offset_mm)?;
        positive("V_min", self.wheels.v_min_mm_s)?;
        positive("V_max", self.wheels.v_max_mm_s)?;
        positive("pull-in speed", self.wheels.soft_start.pull_in_mm_s)?;
        positive(
            "soft-start jump fraction",
            self.wheels.soft_start.jump_fraction,
        )?;
        crate::error::non_negative("arrival hysteresis", self.arrival_hysteresis_mm)?;
        positive("mm per px x", self.pixel_scale.mm_per_px_x)?;
        positive("mm per px y", self.pixel_scale.mm_per_px_y)?;
        if self.pose_timeout_ns == 0 {
            return Err(Error::InvalidParameter {
                name: "pose timeout",
                value: 0.0,
                reason: "must be > 0",
            });
        }
        Ok(())
    }
}

/// Where a robot is in the formation sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// Goal: the nearest point of the segment.
    Approach,
    /// Goal: the virtual point moving along the segment.
    Travel,
    /// The virtual point has reached its vertex.
    Hold,
}

/// Why a robot was told to stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// No pose of the robot has arrived yet.
    NeverSeen,
    /// Its last pose is older than [`ControllerConfig::pose_timeout_ns`].
    PoseTimeout,
    /// The tracker reported the robot lost.
    TrackingLost,
}

/// What the controller did for one robot in one period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotStatus {
    /// The robot.
    pub robot: RobotId,
    /// Where it is in its formation run.
    pub phase: Phase,
    /// The goal point tracked (`None` when stopped for safety).
    pub goal: Option<BedPoint>,
    /// Polar error (r, φ) to the goal (`None` when stopped for safety).
    pub error: Option<PolarError>,
    /// (v, ω) from the law before the wheel stage.
    pub velocity: Velocity,
    /// The quantised wheel speeds commanded, mm/s.
    pub wheels: WheelSpeeds,
    /// Why it was stopped for safety, if it was.
    pub stopped: Option<StopReason>,
    /// Inside the dead zone of its goal: brought to rest.
    pub arrived: bool,
    /// The command sent to it.
    pub command: WheelCommand,
}

/// One command period's output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepOutput {
    /// Controller time of the period, ns.
    pub time_ns: Nanos,
    /// The commands to send, one per robot.
    pub commands: Vec<WheelCommand>,
    /// What was done for each robot, in the order of `commands`.
    pub robots: Vec<RobotStatus>,
}

#[derive(Debug, Clone)]
struct RobotState {
    segment: usize,
    pinned_vertex: Option<usize>,
    pose: Option<(BedPose, Nanos)>,
    lost: bool,
    /// Arc length of the virtual point and of its destination.
    virtual_s: Option<(f64, f64)>,
    previous_wheels: WheelSpeeds,
    arrived: bool,
    seq: u32,
}

/// The formation controller.
#[derive(Debug, Clone)]
pub struct Controller {
    formation: Formation,
    config: ControllerConfig,
    start_ns: Nanos,
    robots: BTreeMap<RobotId, RobotState>,
    travel_started: bool,
    last_command_ns: Option<Nanos>,
    last_update_ns: Nanos,
}

impl Controller {
    /// A controller for `formation` whose phase clock starts at `start_ns`.
    pub fn new(formation: Formation, config: ControllerConfig, start_ns: Nanos) -> Result<Self> {
        config.validate()?;
        let robots = formation
            .assignments
            .iter()
            .map(|a| {
                (
                    a.robot,
                    RobotState {
                        segment: a.segment,
                        pinned_vertex: a.vertex,
                        pose: None,
                        lost: false,
                        virtual_s: None,
                        previous_wheels: WheelSpeeds::ZERO,
                        arrived: false,
                        seq: 0,
                    },
                )
            })
            .collect();
        Ok(Self {
            formation,
            config,
            start_ns,
            robots,
            travel_started: false,
            last_command_ns: None,
            last_update_ns: start_ns,
        })
    }

    /// The formation driven.
    pub fn formation(&self) -> &Formation {
        &self.formation
    }

    /// The gains and limits in use.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// Takes the newest poses. Poses without an id, of robots not in the
    /// formation, with non-finite values, older than the one held, or
    /// predictions (unless [`ControllerConfig::use_predictions`]) are
    /// ignored. A new pose clears a "tracking lost" mark.
    pub fn observe(&mut self, poses: &[RobotPose]) {
        for pose in poses {
            if pose.predicted && !self.config.use_predictions {
                continue;
            }
            let Some(id) = pose.id else { continue };
            let Some(state) = self.robots.get_mut(&id) else {
                continue;
            };
            let p = pose.pose;
            if !(p.x_mm.is_finite() && p.y_mm.is_finite() && p.theta_rad.is_finite()) {
                continue;
            }
            if state.pose.is_some_and(|(_, t)| t > pose.capture_ns) {
                continue;
            }
            state.pose = Some((p, pose.capture_ns));
            state.lost = false;
        }
    }

    /// The tracker lost `robot`: it is stopped until a new pose arrives.
    pub fn tracking_lost(&mut self, robot: RobotId) {
        if let Some(state) = self.robots.get_mut(&robot) {
            state.lost = true;
            state.pose = None;
        }
    }

    /// [`Controller::observe`] then [`Controller::update`].
    pub fn step(&mut self, now_ns: Nanos, poses: &[RobotPose]) -> Option<StepOutput> {
        self.observe(poses);
        self.update(now_ns)
    }

    /// The current goal of every robot that has one.
    pub fn goals(&self) -> Vec<(RobotId, BedPoint)> {
        self.robots
            .iter()
            .filter_map(|(id, state)| self.goal_of(state).map(|g| (*id, g)))
            .collect()
    }

    /// Where `robot`'s virtual point ends (its vertex), once the travel
    /// phase has started.
    pub fn destination(&self, robot: RobotId) -> Option<BedPoint> {
        let state = self.robots.get(&robot)?;
        let (_, target) = state.virtual_s?;
        let segment = self.formation.segments.get(state.segment)?;
        Some(segment.shape.point_at(target))
    }

    /// Commands for all robots, or `None` when less than one command
    /// interval has passed since the last batch (or time went backwards).
    pub fn update(&mut self, now_ns: Nanos) -> Option<StepOutput> {
        if now_ns < self.last_update_ns {
            return None;
        }
        if let Some(last) = self.last_command_ns
            && now_ns.saturating_sub(last) < self.config.command_interval_ns
        {
            return None;
        }
        let dt_s = (now_ns - self.last_update_ns) as f64 / NANOS_PER_SECOND;
        // Silent for longer than the robots' watchdog: they stand still,
        // so the soft start begins from rest.
        let robots_stopped = self
            .last_command_ns
            .is_some_and(|last| now_ns - last >= self.config.robot_watchdog_ns);
        if robots_stopped {
            for state in self.robots.values_mut() {
                state.previous_wheels = WheelSpeeds::ZERO;
            }
        }
        self.last_update_ns = now_ns;
        self.last_command_ns = Some(now_ns);

        let elapsed_s = now_ns.saturating_sub(self.start_ns) as f64 / NANOS_PER_SECOND;
        if !self.travel_started && elapsed_s >= self.formation.approach_s {
            self.start_travel();
        } else if self.travel_started {
            self.advance_virtual_points(dt_s);
        }

        let law = self.config.gains.law();
        let stage = self.config.wheels;
        let arrive_mm = self.config.dead_zone_radius_mm();
        let leave_mm = arrive_mm + self.config.arrival_hysteresis_mm;
        let timeout = self.config.pose_timeout_ns;
        let phase_of = |state: &RobotState| match state.virtual_s {
            None => Phase::Approach,
            Some((s, target)) if s == target => Phase::Hold,
            Some(_) => Phase::Travel,
        };
        let ids: Vec<RobotId> = self.robots.keys().copied().collect();
        let mut output = StepOutput {
            time_ns: now_ns,
            commands: Vec::with_capacity(ids.len()),
            robots: Vec::with_capacity(ids.len()),
        };
        for id in ids {
            let goal = self.robots.get(&id).and_then(|s| self.goal_of(s));
            let Some(state) = self.robots.get_mut(&id) else {
                continue;
            };
            state.seq = state.seq.wrapping_add(1);
            let stopped = if state.lost {
                Some(StopReason::TrackingLost)
            } else {
                match state.pose {
                    None => Some(StopReason::NeverSeen),
                    Some((_, t)) if now_ns.saturating_sub(t) > timeout => {
                        Some(StopReason::PoseTimeout)
                    }
                    Some(_) => None,
                }
            };
            let phase = phase_of(state);
            let status = match (stopped, state.pose, goal) {
                (None, Some((pose, _)), Some(goal)) => {
                    let error = polar_error(pose, goal);
                    if state.arrived && error.r > leave_mm {
                        state.arrived = false;
                    } else if !state.arrived && error.r < arrive_mm {
                        state.arrived = true;
                    }
                    let velocity = if state.arrived {
                        Velocity::ZERO
                    } else {
                        law.command(error)
                    };
                    // Arrived robots too go through the stage, which brings
                    // fast wheels to rest without a stalling jump.
                    let out = stage.command(velocity, state.previous_wheels);
                    state.previous_wheels = out.commanded;
                    let command = WheelCommand {
                        robot: id,
                        seq: state.seq,
                        left: out.left,
                        right: out.right,
                    };
                    RobotStatus {
                        robot: id,
                        phase,
                        goal: Some(goal),
                        error: Some(error),
                        velocity,
                        wheels: out.commanded,
                        stopped: None,
                        arrived: state.arrived,
                        command,
                    }
                }
                (reason, _, _) => {
                    state.previous_wheels = WheelSpeeds::ZERO;
                    state.arrived = false;
                    RobotStatus {
                        robot: id,
                        phase,
                        goal: None,
                        error: None,
                        velocity: Velocity::ZERO,
                        wheels: WheelSpeeds::ZERO,
                        stopped: Some(reason.unwrap_or(StopReason::NeverSeen)),
                        arrived: false,
                        command: WheelCommand::stop(id, state.seq),
                    }
                }
            };
            output.commands.push(status.command);
            output.robots.push(status);
        }
        Some(output)
    }

    fn goal_of(&self, state: &RobotState) -> Option<BedPoint> {
        let segment = self.formation.segments.get(state.segment)?;
        match state.virtual_s {
            Some((s, _)) => Some(segment.shape.point_at(s)),
            None => {
                let (pose, _) = state.pose?;
                Some(
                    segment
                        .shape
                        .point_at(segment.shape.project(pose.position())),
                )
            }
        }
    }

    /// End of the approach: each virtual point starts at its robot's
    /// nearest segment point and is given its vertex.
    fn start_travel(&mut self) {
        self.travel_started = true;
        for (index, segment) in self.formation.segments.iter().enumerate() {
            let shape = segment.shape;
            let mut free: Vec<(usize, f64)> = segment
                .vertices
                .iter()
                .copied()
                .zip(segment.vertex_s.iter().copied())
                .collect();
            let members: Vec<RobotId> = self
                .robots
                .iter()
                .filter(|(_, s)| s.segment == index)
                .map(|(id, _)| *id)
                .collect();
            // Pinned vertices first.
            for id in &members {
                if let Some(state) = self.robots.get(id)
                    && let Some(v) = state.pinned_vertex
                {
                    free.retain(|(w, _)| *w != v);
                }
            }
            free.sort_by(|a, b| a.1.total_cmp(&b.1));
            let mut unpinned: Vec<(RobotId, Option<f64>)> = members
                .iter()
                .filter_map(|id| {
                    let state = self.robots.get(id)?;
                    if state.pinned_vertex.is_some() {
                        return None;
                    }
                    Some((*id, state.pose.map(|(p, _)| shape.project(p.position()))))
                })
                .collect();
            // Seen robots take the free vertices in their order along the
            // segment; unseen ones take what is left.
            let seen: Vec<(RobotId, f64)> = {
                let mut seen: Vec<(RobotId, f64)> = unpinned
                    .iter()
                    .filter_map(|(id, s)| s.map(|s| (*id, s)))
                    .collect();
                seen.sort_by(|a, b| a.1.total_cmp(&b.1));
                seen
            };
            unpinned.retain(|(_, s)| s.is_none());
            let seen_s: Vec<f64> = seen.iter().map(|(_, s)| *s).collect();
            let chosen = choose_ordered(&free, &seen_s);
            for ((id, s0), target) in seen.into_iter().zip(chosen.iter()) {
                if let Some(state) = self.robots.get_mut(&id) {
                    state.virtual_s = Some((s0, target.1));
                }
            }
            let rest: Vec<(usize, f64)> = free
                .iter()
                .copied()
                .filter(|v| !chosen.contains(v))
                .collect();
            for ((id, _), target) in unpinned.into_iter().zip(rest) {
                if let Some(state) = self.robots.get_mut(&id) {
                    state.virtual_s = Some((target.1, target.1));
                }
            }
            for id in &members {
                if let Some(state) = self.robots.get_mut(id)
                    && let Some(v) = state.pinned_vertex
                {
                    let target = segment
                        .vertices
                        .iter()
                        .position(|w| *w == v)
                        .map_or(0.0, |i| segment.vertex_s[i]);
                    let s0 = state
                        .pose
                        .map_or(target, |(p, _)| shape.project(p.position()));
                    state.virtual_s = Some((s0, target));
                }
            }
        }
    }

    fn advance_virtual_points(&mut self, dt_s: f64) {
        let speed = self.formation.speed;
        let scale = self.config.pixel_scale;
        for state in self.robots.values_mut() {
            let Some(segment) = self.formation.segments.get(state.segment) else {
                continue;
            };
            if let Some((s, target)) = state.virtual_s {
                let mm_per_s = match speed {
                    TravelSpeed::MillimetresPerSecond(mm) => mm,
                    TravelSpeed::PixelsPerSecond(_) => {
                        speed.mm_per_s(&scale, segment.shape.tangent_at(s))
                    }
                };
                let step = mm_per_s * dt_s;
                let next = if (target - s).abs() <= step {
                    target
                } else {
                    s + step.copysign(target - s)
                };
                state.virtual_s = Some((next, target));
            }
        }
    }
}

/// The order-preserving choice of `robot_s.len()` vertices out of the
/// sorted `free` ones that minimises the total distance along the segment
/// to the (sorted) robots; a segment has at most two vertices, so all
/// subsets are tried.
fn choose_ordered(free: &[(usize, f64)], robot_s: &[f64]) -> Vec<(usize, f64)> {
    let n = free.len().min(MAX_VERTICES_PER_SEGMENT);
    let mut best: Option<(f64, Vec<(usize, f64)>)> = None;
    for mask in 0u32..(1u32 << n) {
        if mask.count_ones() as usize != robot_s.len() {
            continue;
        }
        let chosen: Vec<(usize, f64)> = (0..n)
            .filter(|i| mask & (1 << i) != 0)
            .map(|i| free[i])
            .collect();
        let cost: f64 = chosen
            .iter()
            .zip(robot_s)
            .map(|(v, s)| (v.1 - s).abs())
            .sum();
        if best.as_ref().is_none_or(|(c, _)| cost < *c) {
            best = Some((cost, chosen));
        }
    }
    best.map(|(_, chosen)| chosen).unwrap_or_default()
}

/// Formations allow one or two vertices per segment.
const MAX_VERTICES_PER_SEGMENT: usize = 2;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wheels::DeadZonePolicy;
    use padtrack_types::{PixelPoint, StepperCommand};

    const MS: Nanos = 1_000_000;

    fn pose(id: u32, x: f64, y: f64, theta: f64, t: Nanos) -> RobotPose {
        RobotPose {
            id: Some(RobotId(id)),
            name: None,
            pose: BedPose::new(x, y, theta),
            pixel: PixelPoint::new(0.0, 0.0),
            quality: 1.0,
            capture_ns: t,
            covariance: None,
            predicted: false,
        }
    }

    fn square() -> Controller {
        Controller::new(
            Formation::preset("square").unwrap(),
            ControllerConfig::default(),
            0,
        )
        .unwrap()
    }

    #[test]
    fn unseen_stale_and_lost_robots_are_stopped() {
        let mut c = square();
        let out = c.step(0, &[pose(1, 900.0, 300.0, 0.0, 0)]).unwrap();
        assert_eq!(out.commands.len(), 4);
        let status = |out: &StepOutput, id: u32| {
            *out.robots.iter().find(|r| r.robot == RobotId(id)).unwrap()
        };
        assert_eq!(status(&out, 1).stopped, None);
        assert_ne!(status(&out, 1).command.left, StepperCommand::Stop);
        assert_eq!(status(&out, 2).stopped, Some(StopReason::NeverSeen));
        assert_eq!(status(&out, 2).command, WheelCommand::stop(RobotId(2), 1));
        // Pose older than 200 ms: stop.
        let out = c.update(201 * MS).unwrap();
        assert_eq!(status(&out, 1).stopped, Some(StopReason::PoseTimeout));
        assert_eq!(status(&out, 1).command.left, StepperCommand::Stop);
        // Fresh pose: runs again; tracking lost: stop at once.
        let out = c
            .step(250 * MS, &[pose(1, 900.0, 300.0, 0.0, 245 * MS)])
            .unwrap();
        assert_eq!(status(&out, 1).stopped, None);
        c.tracking_lost(RobotId(1));
        let out = c.update(300 * MS).unwrap();
        assert_eq!(status(&out, 1).stopped, Some(StopReason::TrackingLost));
    }

    /// Issue 16: a robot the tracker only predicts (coasts) is not fresh
    /// tracking: by default it stops after the pose timeout as if nobody
    /// published it; a controller that opts in keeps driving it.
    #[test]
    fn a_coasted_robot_is_not_fresh_tracking_unless_predictions_are_used() {
        let predicted = |t: Nanos| RobotPose {
            predicted: true,
            ..pose(1, 900.0, 300.0, 0.0, t)
        };
        let status = |out: &StepOutput| *out.robots.iter().find(|r| r.robot == RobotId(1)).unwrap();
        for use_predictions in [false, true] {
            let mut c = Controller::new(
                Formation::preset("square").unwrap(),
                ControllerConfig {
                    use_predictions,
                    ..ControllerConfig::default()
                },
                0,
            )
            .unwrap();
            let out = c.step(0, &[pose(1, 900.0, 300.0, 0.0, 0)]).unwrap();
            assert_eq!(status(&out).stopped, None);
            // Unseen from then on: predictions every camera period.
            let mut last = out;
            for k in 1..=6u64 {
                let t = k * 40 * MS;
                last = c.step(t, &[predicted(t)]).unwrap();
            }
            if use_predictions {
                assert_eq!(status(&last).stopped, None, "predictions used");
                assert_ne!(status(&last).command.left, StepperCommand::Stop);
            } else {
                assert_eq!(status(&last).stopped, Some(StopReason::PoseTimeout));
                assert_eq!(status(&last).command.left, StepperCommand::Stop);
            }
        }
        // A prediction never revives a robot whose tracking was lost.
        let mut c = square();
        c.step(0, &[pose(1, 900.0, 300.0, 0.0, 0)]).unwrap();
        c.tracking_lost(RobotId(1));
        let out = c.step(40 * MS, &[predicted(40 * MS)]).unwrap();
        assert_eq!(status(&out).stopped, Some(StopReason::TrackingLost));
    }

    #[test]
    fn commands_are_rate_limited_to_the_camera_period() {
        let mut c = square();
        assert!(c.update(0).is_some());
        assert!(c.update(10 * MS).is_none());
        assert!(c.update(39 * MS).is_none());
        let out = c.update(40 * MS).unwrap();
        // Sequence numbers grow per robot.
        assert!(out.commands.iter().all(|cmd| cmd.seq == 2));
        assert!(c.update(30 * MS).is_none(), "time going backwards");
    }

    #[test]
    fn ignores_poses_it_cannot_use() {
        let mut c = square();
        let mut anonymous = pose(1, 900.0, 300.0, 0.0, 0);
        anonymous.id = None;
        let stranger = pose(99, 900.0, 300.0, 0.0, 0);
        let nan = pose(2, f64::NAN, 300.0, 0.0, 0);
        let out = c.step(0, &[anonymous, stranger, nan]).unwrap();
        assert!(
            out.robots
                .iter()
                .all(|r| r.stopped == Some(StopReason::NeverSeen))
        );
        assert_eq!(out.commands.len(), 4);
    }

    #[test]
    fn approach_then_virtual_points_travel_to_ordered_vertices() {
        let mut c = square();
        let poses = [
            pose(1, 1800.0, 400.0, 0.0, 0),
            pose(2, 700.0, 350.0, 0.0, 0),
            pose(3, 1000.0, 1500.0, 0.0, 0),
            pose(4, 1300.0, 1450.0, 0.0, 0),
        ];
        let out = c.step(0, &poses).unwrap();
        // Approach: goal is the foot of the perpendicular on the segment.
        let r1 = out.robots.iter().find(|r| r.robot == RobotId(1)).unwrap();
        assert_eq!(r1.phase, Phase::Approach);
        assert_eq!(r1.goal, Some(BedPoint::new(1800.0, 600.0)));
        // Hold the poses fresh past the 3 s approach.
        let mut t = 0;
        for k in 1..=200u64 {
            t = k * 40 * MS;
            let fresh: Vec<RobotPose> = poses
                .iter()
                .cloned()
                .map(|mut p| {
                    p.capture_ns = t;
                    p
                })
                .collect();
            c.step(t, &fresh);
        }
        let goals: BTreeMap<RobotId, BedPoint> = c.goals().into_iter().collect();
        // Robot 2 is left of robot 1 on the bottom: it takes bl, 1 takes br.
        assert_eq!(goals[&RobotId(2)], BedPoint::new(940.0, 600.0));
        assert_eq!(goals[&RobotId(1)], BedPoint::new(1540.0, 600.0));
        assert_eq!(goals[&RobotId(3)], BedPoint::new(940.0, 1200.0));
        assert_eq!(goals[&RobotId(4)], BedPoint::new(1540.0, 1200.0));
        let out = c.update(t + 40 * MS).unwrap();
        assert!(out.robots.iter().all(|r| r.phase == Phase::Hold));
    }

    #[test]
    fn virtual_point_speed_is_20_px_per_s() {
        let mut c = square();
        let p = [pose(1, 1800.0, 600.0, 0.0, 0)];
        c.step(0, &p);
        // Start travel at 3 s, then 1 s more in 40 ms periods.
        let mut t = 3000 * MS;
        let mut fresh = p.to_vec();
        fresh[0].capture_ns = t;
        c.step(t, &fresh);
        let start = c.goals()[0].1;
        for _ in 0..25 {
            t += 40 * MS;
            fresh[0].capture_ns = t;
            c.step(t, &fresh);
        }
        let moved = start.distance(&c.goals()[0].1);
        assert!((moved - 20.0 * 3.229).abs() < 1e-6, "moved {moved} mm");
    }

    #[test]
    fn invalid_configs_are_rejected() {
        let f = Formation::preset("triangle").unwrap();
        let mut config = ControllerConfig::default();
        config.gains.k3 = 100.0;
        assert!(Controller::new(f.clone(), config, 0).is_err());
        let mut config = ControllerConfig::default();
        config.gains.k2 = -1.0;
        assert!(Controller::new(f.clone(), config, 0).is_err());
        let mut config = ControllerConfig::default();
        config.wheels.wheel_offset_mm = 0.0;
        assert!(Controller::new(f, config, 0).is_err());
        assert!(GainSet::preset("fast").is_err());
    }

    #[test]
    fn absurd_gains_are_refused_by_name() {
        let f = Formation::preset("triangle").unwrap();
        for (k1, k2, name) in [(1e308, 1.0, "K1"), (1.0, 1e4, "K2")] {
            let mut config = ControllerConfig::default();
            config.gains.k1 = k1;
            config.gains.k2 = k2;
            let msg = Controller::new(f.clone(), config, 0)
                .unwrap_err()
                .to_string();
            assert!(msg.contains(name) && msg.contains("1000"), "{msg}");
        }
    }

    #[test]
    fn gain_sets_are_stable_and_report_their_dead_zone() {
        for set in [GainSet::paper(), GainSet::design_default()] {
            assert!(stable_zone::is_stable(set.k1, set.k2, set.k3));
        }
        let paper = ControllerConfig {
            gains: GainSet::paper(),
            ..ControllerConfig::default()
        };
        assert!((paper.dead_zone_radius_mm() - 162.0).abs() < 1e-9);
        assert!((ControllerConfig::default().dead_zone_radius_mm() - 16.2).abs() < 1e-9);
        let nearest = ControllerConfig {
            wheels: WheelStage {
                dead_zone: DeadZonePolicy::Nearest,
                ..WheelStage::default()
            },
            ..ControllerConfig::default()
        };
        assert!((nearest.dead_zone_radius_mm() - 8.1).abs() < 1e-9);
    }
}
