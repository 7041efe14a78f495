//! Robot identities over a sequence.
//!
//! Each track predicts its robot with constant velocity (position and
//! heading rate, smoothed with gain [`TrackerConfig::velocity_gain`]).
//! Detections are assigned to tracks globally (Kuhn–Munkres on distance to
//! the prediction, gated by `gate_mm + max_speed · time since last seen`).
//! A track that finds no detection keeps its id for `keep_lost_ns` and gets
//! it back when a detection reappears inside its (growing) gate; a detection
//! no track takes starts a new track with a new id. Robots named in the
//! calibration take ids 1…n in file order: a new track near a named robot's
//! start position (or, for names without a start, the next unclaimed name)
//! gets that name and id.
//!
//! Coasting (issue 16): a track seen in at least two frames (so that it
//! has a velocity estimate; a track seen once would be coasted on a guess,
//! as every robot of a sequence of unrelated frames would be) that finds
//! no detection for at most
//! [`TrackerConfig::coast_ns`] (default [`DEFAULT_COAST_NS`], 0.5 s, and
//! never longer than `keep_lost_ns`) is published in
//! [`TrackStep::coasted`] as a prediction: the constant-velocity
//! prediction above, flagged `predicted` in its [`RobotPose`], never a
//! measurement. Its covariance is the last measurement's plus the process
//! noise of a robot whose acceleration is bounded: over `dt` unseen, the
//! position may leave the constant-velocity line by at most
//! `b(dt) = min(½·a_max·dt², v_max·dt)` per axis (`a_max` =
//! [`TrackerConfig::max_acceleration_mm_per_s2`], `v_max` =
//! [`TrackerConfig::max_speed_mm_per_s`], the most a velocity can change),
//! taken as uniform in ±b, so each axis gains the variance `b²/3`; the
//! heading gains `b_θ²/3` with `b_θ(dt) = min(½·α_max·dt², ω_max·dt)`,
//! capped at `π²/3` (a heading uniform on the circle). The uncertainty of
//! the velocity estimate itself (about 2 mm/s at 0.05 mm noise and 25 Hz)
//! is far below these bounds and left out. After the coast limit the track
//! is silent until it is seen again or expires (`keep_lost_ns`).
//!
//! Speed: while every track was seen in the previous frame, only regions of
//! interest around the predictions are searched; the full frame is searched
//! when a track is missing, when an ROI fails, and every
//! `full_frame_every` frames (to see robots that entered).
//!
//! Time is passed in (`capture_ns`), never read.

use padtrack_geometry::{RobotSpec, wrap_angle};
use padtrack_types::{BedPoint, BedPose, Nanos, PixelPoint, PoseCovariance, RobotId, RobotPose};
use pathfinding::prelude::{Matrix, kuhn_munkres};

use crate::colour::adapt::{ColourFollower, ColourState};
use crate::detector::{Detector, MeasureScratch, PadPrediction, RobotDetection};
use crate::error::{Error, Result};

/// Default time a lost robot keeps its id, ns (2 s).
pub const DEFAULT_KEEP_LOST_NS: Nanos = 2_000_000_000;
/// Default full-frame search period, frames.
pub const DEFAULT_FULL_FRAME_EVERY: u32 = 10;
/// Default gate around a prediction, mm.
pub const DEFAULT_GATE_MM: f64 = 60.0;
/// Default speed bound that grows the gate of a lost track, mm/s (twice
/// the robots' 0.3 m/s top speed).
pub const DEFAULT_MAX_SPEED_MM_PER_S: f64 = 600.0;
/// Default smoothing gain of the velocity estimate.
pub const DEFAULT_VELOCITY_GAIN: f64 = 0.5;
/// Default longest time a robot that is not seen is published as a
/// prediction (coasted), ns (0.5 s).
pub const DEFAULT_COAST_NS: Nanos = 500_000_000;
/// Default bound on a robot's acceleration, mm/s²: a stepper wheel may jump
/// by its pull-in speed (about 120 mm/s) within one 40 ms command period.
pub const DEFAULT_MAX_ACCELERATION_MM_PER_S2: f64 = 3000.0;
/// Default bound on a robot's angular acceleration, rad/s²: the linear
/// bound over the 45 mm wheel offset.
pub const DEFAULT_MAX_ANGULAR_ACCELERATION_RAD_PER_S2: f64 = 3000.0 / 45.0;
/// Default bound on a change of a robot's turn rate, rad/s: the wheels
/// going from full speed one way to full speed the other (2 × 300 mm/s over
/// the 45 mm wheel offset).
pub const DEFAULT_MAX_TURN_RATE_CHANGE_RAD_PER_S: f64 = 600.0 / 45.0;
/// Variance of a heading uniform on the circle, rad²: a coasted heading's
/// variance grows no further.
pub const HEADING_UNKNOWN_VARIANCE_RAD2: f64 = std::f64::consts::PI * std::f64::consts::PI / 3.0;
/// Distance within which a new track takes a named robot's start, mm.
pub const DEFAULT_START_GATE_MM: f64 = 150.0;
/// Most tracks kept at once (lost ones included): one frame's worth of
/// robots. Beyond it the longest-lost tracks are dropped first, so a noisy
/// video with a long `keep_lost_ns` cannot grow the tracker without bound.
pub const MAX_TRACKS: usize = padtrack_types::MAX_ROBOTS_PER_FRAME;
/// Two ROI detections closer than this are the same robot, mm.
const SAME_ROBOT_MM: f64 = 20.0;
/// Integer scale of assignment weights.
const WEIGHT_SCALE: f64 = 1000.0;

/// Squared distance of two bed points, mm²: comparisons need no square
/// root (nor libm's overflow-safe `hypot`, which costs more than the rest of
/// a comparison).
fn distance_sq(a: BedPoint, b: BedPoint) -> f64 {
    let (dx, dy) = (a.x_mm - b.x_mm, a.y_mm - b.y_mm);
    dx * dx + dy * dy
}

/// Settings of a [`Tracker`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerConfig {
    /// How long a track without detections keeps its id, ns.
    pub keep_lost_ns: Nanos,
    /// A full-frame search every this many frames (newcomers).
    pub full_frame_every: u32,
    /// Assignment gate around a prediction, mm.
    pub gate_mm: f64,
    /// Fastest robot: the gate grows by this per second unseen, mm/s.
    pub max_speed_mm_per_s: f64,
    /// Smoothing gain of the velocity estimate, in (0, 1].
    pub velocity_gain: f64,
    /// A new track this close to a named robot's start takes its name, mm.
    pub start_gate_mm: f64,
    /// A track unseen for at most this long is published as a prediction
    /// ([`TrackStep::coasted`]), ns; 0 publishes none. Capped by
    /// `keep_lost_ns`.
    pub coast_ns: Nanos,
    /// Bound on a robot's acceleration, mm/s²: grows a coasted position's
    /// covariance (module docs).
    pub max_acceleration_mm_per_s2: f64,
    /// Bound on a robot's angular acceleration, rad/s²: grows a coasted
    /// heading's variance.
    pub max_angular_acceleration_rad_per_s2: f64,
    /// Bound on a change of a robot's turn rate, rad/s.
    pub max_turn_rate_change_rad_per_s: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            keep_lost_ns: DEFAULT_KEEP_LOST_NS,
            full_frame_every: DEFAULT_FULL_FRAME_EVERY,
            gate_mm: DEFAULT_GATE_MM,
            max_speed_mm_per_s: DEFAULT_MAX_SPEED_MM_PER_S,
            velocity_gain: DEFAULT_VELOCITY_GAIN,
            start_gate_mm: DEFAULT_START_GATE_MM,
            coast_ns: DEFAULT_COAST_NS,
            max_acceleration_mm_per_s2: DEFAULT_MAX_ACCELERATION_MM_PER_S2,
            max_angular_acceleration_rad_per_s2: DEFAULT_MAX_ANGULAR_ACCELERATION_RAD_PER_S2,
            max_turn_rate_change_rad_per_s: DEFAULT_MAX_TURN_RATE_CHANGE_RAD_PER_S,
        }
    }
}

/// A robot seen in the current frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedRobot {
    /// Stable identity.
    pub id: RobotId,
    /// Configured name, if the calibration names it.
    pub name: Option<String>,
    /// This frame's measurement.
    pub detection: RobotDetection,
    /// Estimated velocity, mm/s.
    pub velocity_mm_per_s: [f64; 2],
}

impl TrackedRobot {
    /// As the shared pose type.
    pub fn to_robot_pose(&self, capture_ns: Nanos) -> RobotPose {
        RobotPose {
            id: Some(self.id),
            name: self.name.clone(),
            pose: self.detection.pose,
            pixel: self.detection.pixel(),
            quality: self.detection.quality,
            capture_ns,
            covariance: Some(self.detection.covariance),
            predicted: false,
        }
    }
}

/// A robot not seen in the current frame but coasted: where the tracker
/// predicts it, never a measurement (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct CoastedRobot {
    /// Its identity, kept while it is unseen.
    pub id: RobotId,
    /// Configured name, if the calibration names it.
    pub name: Option<String>,
    /// The constant-velocity prediction on the bed.
    pub pose: BedPose,
    /// The prediction's pad midpoint in raw pixels ([`Tracker::process`]
    /// maps it through the camera; where it cannot, and from
    /// [`Tracker::coasting`], the pixel it was last seen at).
    pub pixel: PixelPoint,
    /// The last measurement's covariance grown by the process noise.
    pub covariance: PoseCovariance,
    /// The last measurement's quality.
    pub quality: f64,
    /// Capture time of the frame it was last seen in, ns.
    pub last_seen_ns: Nanos,
    /// The velocity the prediction uses, mm/s.
    pub velocity_mm_per_s: [f64; 2],
}

impl CoastedRobot {
    /// As the shared pose type, flagged `predicted`.
    pub fn to_robot_pose(&self, capture_ns: Nanos) -> RobotPose {
        RobotPose {
            id: Some(self.id),
            name: self.name.clone(),
            pose: self.pose,
            pixel: self.pixel,
            quality: self.quality,
            capture_ns,
            covariance: Some(self.covariance),
            predicted: true,
        }
    }
}

/// The result of one tracked frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrackStep {
    /// Robots seen in this frame, by id.
    pub robots: Vec<TrackedRobot>,
    /// Robots unseen for at most the coast time: predictions, by id.
    pub coasted: Vec<CoastedRobot>,
    /// Whether the full frame was searched (else only regions of interest).
    pub full_frame: bool,
}

impl TrackStep {
    /// Every robot of the frame as shared poses: the measured ones, then
    /// the predictions (flagged `predicted`).
    pub fn poses(&self, capture_ns: Nanos) -> Vec<RobotPose> {
        self.robots
            .iter()
            .map(|r| r.to_robot_pose(capture_ns))
            .chain(self.coasted.iter().map(|c| c.to_robot_pose(capture_ns)))
            .collect()
    }
}

#[derive(Debug, Clone)]
struct Track {
    id: RobotId,
    name: Option<String>,
    last: RobotDetection,
    last_seen_ns: Nanos,
    velocity: [f64; 2],
    omega: f64,
    /// Seen in the most recent frame.
    fresh: bool,
    /// Its velocity was estimated from two sightings: only then is it
    /// coasted.
    velocity_known: bool,
}

impl Track {
    fn dt_s(&self, now: Nanos) -> f64 {
        now.saturating_sub(self.last_seen_ns) as f64 * 1e-9
    }

    fn predict(&self, now: Nanos) -> (BedPoint, f64) {
        let dt = self.dt_s(now);
        let p = self.last.pose;
        (
            BedPoint::new(
                p.x_mm + self.velocity[0] * dt,
                p.y_mm + self.velocity[1] * dt,
            ),
            wrap_angle(p.theta_rad + self.omega * dt),
        )
    }

    /// The last measurement's covariance grown by the process noise of
    /// `dt` seconds unseen (module docs).
    fn coasted_covariance(&self, dt: f64, config: &TrackerConfig) -> PoseCovariance {
        let bound = |acceleration: f64, rate: f64| (0.5 * acceleration * dt * dt).min(rate * dt);
        let position = bound(config.max_acceleration_mm_per_s2, config.max_speed_mm_per_s);
        let heading = bound(
            config.max_angular_acceleration_rad_per_s2,
            config.max_turn_rate_change_rad_per_s,
        );
        let mut m = self.last.covariance.0;
        m[0][0] += position * position / 3.0;
        m[1][1] += position * position / 3.0;
        m[2][2] = (m[2][2] + heading * heading / 3.0).min(HEADING_UNKNOWN_VARIANCE_RAD2);
        PoseCovariance(m)
    }
}

/// Keeps robot identities over a sequence of frames.
#[derive(Debug, Clone)]
pub struct Tracker {
    config: TrackerConfig,
    specs: Vec<RobotSpec>,
    claimed: Vec<bool>,
    tracks: Vec<Track>,
    next_id: u32,
    frames_since_full: u32,
    last_ns: Option<Nanos>,
    /// The ROI frame's detections (reused: no allocation per frame).
    roi_detections: Vec<RobotDetection>,
    /// Assignment buffers (reused likewise).
    scratch: Scratch,
    /// The sub-pixel measurement's buffers.
    measure: MeasureScratch,
    /// The colour model learnt from the tracked pads, when following
    /// ([`Tracker::follow_colours`]).
    colour: Option<Box<ColourFollower>>,
}

/// Buffers of one assignment, kept between frames.
#[derive(Debug, Clone, Default)]
struct Scratch {
    taken: Vec<bool>,
    seen: Vec<usize>,
    gates: Vec<(BedPoint, f64)>,
    nearest: Vec<usize>,
}

impl Tracker {
    /// A tracker; `robots` are the calibration's named robots.
    pub fn new(config: TrackerConfig, robots: &[RobotSpec]) -> Result<Self> {
        if robots.len() > padtrack_types::MAX_ROBOTS_PER_FRAME {
            return Err(Error::Config {
                key: "robots".into(),
                problem: format!(
                    "{} named robots; at most {} can be tracked",
                    robots.len(),
                    padtrack_types::MAX_ROBOTS_PER_FRAME
                ),
            });
        }
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::Config {
                    key: key.to_owned(),
                    problem: format!("{v} is not a positive number"),
                })
            }
        };
        positive("gate_mm", config.gate_mm)?;
        positive("max_speed_mm_per_s", config.max_speed_mm_per_s)?;
        positive("start_gate_mm", config.start_gate_mm)?;
        positive(
            "max_acceleration_mm_per_s2",
            config.max_acceleration_mm_per_s2,
        )?;
        positive(
            "max_angular_acceleration_rad_per_s2",
            config.max_angular_acceleration_rad_per_s2,
        )?;
        positive(
            "max_turn_rate_change_rad_per_s",
            config.max_turn_rate_change_rad_per_s,
        )?;
        if !(config.velocity_gain > 0.0 && config.velocity_gain <= 1.0) {
            return Err(Error::Config {
                key: "velocity_gain".into(),
                problem: format!("{} is not in (0, 1]", config.velocity_gain),
            });
        }
        if config.full_frame_every == 0 {
            return Err(Error::Config {
                key: "full_frame_every".into(),
                problem: "must be at least 1".into(),
            });
        }
        Ok(Self {
            config,
            specs: robots.to_vec(),
            claimed: vec![false; robots.len()],
            tracks: Vec::new(),
            // ≤ MAX_ROBOTS_PER_FRAME names (checked above): fits a u32.
            next_id: robots.len() as u32 + 1,
            frames_since_full: 0,
            last_ns: None,
            roi_detections: Vec::new(),
            scratch: Scratch::default(),
            measure: MeasureScratch::default(),
            colour: None,
        })
    }

    /// From now on, learn the white balance from the tracked pads and
    /// search for pads under other casts when robots are missing
    /// ([`crate::colour::adapt`]): full frames only, so tracking mode costs
    /// the same.
    pub fn follow_colours(&mut self) {
        self.colour.get_or_insert_with(Box::default);
    }

    /// The colour model, when following.
    pub fn colour_state(&self) -> Option<ColourState> {
        self.colour.as_ref().map(|c| c.state())
    }

    /// The colour follower, when following.
    pub fn colour_follower(&self) -> Option<&ColourFollower> {
        self.colour.as_deref()
    }

    /// The tracker's settings.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// Ids of the tracks alive (seen within `keep_lost_ns`).
    pub fn track_ids(&self) -> Vec<RobotId> {
        self.tracks.iter().map(|t| t.id).collect()
    }

    /// Detects and tracks in one frame: regions of interest when every
    /// track is fresh, the full frame otherwise (see the module docs).
    pub fn process(
        &mut self,
        detector: &Detector,
        image: &padtrack_types::ImageBgr8,
        capture_ns: Nanos,
    ) -> Result<TrackStep> {
        let mut colour = self.colour.take();
        let step = self.process_with(colour.as_deref_mut(), detector, image, capture_ns);
        self.colour = colour;
        step
    }

    /// [`Tracker::process`] with the colour follower taken out of `self`.
    fn process_with(
        &mut self,
        mut colour: Option<&mut ColourFollower>,
        base: &Detector,
        image: &padtrack_types::ImageBgr8,
        capture_ns: Nanos,
    ) -> Result<TrackStep> {
        let detector = match colour.as_deref_mut() {
            Some(follower) => follower.detector(base),
            None => base,
        };
        self.expire(capture_ns);
        let periodic = self.frames_since_full + 1 >= self.config.full_frame_every;
        let all_fresh = !self.tracks.is_empty() && self.tracks.iter().all(|t| t.fresh);
        if all_fresh && !periodic {
            let mut detections = std::mem::take(&mut self.roi_detections);
            let found = detector.detect_near(
                image,
                self.tracks
                    .iter()
                    .map(|t| Self::target(t, detector, capture_ns)),
                &mut detections,
                &mut self.measure,
            );
            let step = (matches!(found, Ok(true)) && Self::distinct(&detections)).then(|| {
                self.frames_since_full += 1;
                let robots = self.update(&detections, capture_ns);
                TrackStep {
                    robots,
                    // Empty unless a track was left without its detection.
                    coasted: self.coasting(capture_ns),
                    full_frame: false,
                }
            });
            // The buffer goes back before an error is passed on.
            self.roi_detections = detections;
            found?;
            if let Some(step) = step {
                return Ok(step);
            }
        }
        let frame = match colour {
            // Robots seen in the previous frame are expected in this one; a
            // track kept after its robot left is no sign of a wrong model
            // (and would search every frame while it is kept).
            Some(follower) => {
                let expected = self.tracks.iter().filter(|t| t.fresh).count();
                follower.detect(base, image, capture_ns, expected)?
            }
            None => base.detect(image)?,
        };
        self.frames_since_full = 0;
        let robots = self.update(&frame.robots, capture_ns);
        let mut coasted = self.coasting(capture_ns);
        // The white-balanced detector shares the base one's camera.
        let camera = base.camera();
        for c in &mut coasted {
            if let Ok(pixel) = camera.bed_to_raw(c.pose.position()) {
                c.pixel = pixel;
            }
        }
        Ok(TrackStep {
            robots,
            coasted,
            full_frame: true,
        })
    }

    /// The predictions of the tracks not seen at `now` but seen within the
    /// coast time (`coast_ns`, at most `keep_lost_ns`), by id: call after
    /// [`Tracker::update`] for the same frame. Their pixel is the one they
    /// were last seen at.
    pub fn coasting(&self, now: Nanos) -> Vec<CoastedRobot> {
        let limit = self.config.coast_ns.min(self.config.keep_lost_ns);
        let mut coasted: Vec<CoastedRobot> = self
            .tracks
            .iter()
            .filter(|t| {
                t.velocity_known
                    && !t.fresh
                    && now > t.last_seen_ns
                    && now - t.last_seen_ns <= limit
            })
            .map(|t| {
                let (position, theta_rad) = t.predict(now);
                CoastedRobot {
                    id: t.id,
                    name: t.name.clone(),
                    pose: BedPose::new(position.x_mm, position.y_mm, theta_rad),
                    pixel: t.last.pixel(),
                    covariance: t.coasted_covariance(t.dt_s(now), &self.config),
                    quality: t.last.quality,
                    last_seen_ns: t.last_seen_ns,
                    velocity_mm_per_s: t.velocity,
                }
            })
            .collect();
        coasted.sort_by_key(|c| c.id);
        coasted
    }

    /// No two ROI detections are the same robot.
    fn distinct(detections: &[RobotDetection]) -> bool {
        detections.iter().enumerate().all(|(i, a)| {
            detections[i + 1..].iter().all(|b| {
                distance_sq(a.pose.position(), b.pose.position()) > SAME_ROBOT_MM * SAME_ROBOT_MM
            })
        })
    }

    /// Where a track's circles are expected in raw pixels (`None` if not
    /// mappable), with its last levels.
    fn target<'t>(t: &'t Track, detector: &Detector, now: Nanos) -> Option<PadPrediction<'t>> {
        let camera = detector.camera();
        let (centre, theta) = t.predict(now);
        let p = t.last.pose;
        // Rotate the last circle offsets by the predicted turn.
        let turn = wrap_angle(theta - p.theta_rad);
        let (s, c) = turn.sin_cos();
        let offset = |b: BedPoint| {
            let (dx, dy) = (b.x_mm - p.x_mm, b.y_mm - p.y_mm);
            BedPoint::new(centre.x_mm + c * dx - s * dy, centre.y_mm + s * dx + c * dy)
        };
        Some(PadPrediction {
            yellow: camera.bed_to_raw(offset(t.last.yellow_mm)).ok()?,
            blue: camera.bed_to_raw(offset(t.last.blue_mm)).ok()?,
            yellow_radius_px: t.last.pad.yellow.radius_px,
            blue_radius_px: t.last.pad.blue.radius_px,
            levels: Some(&t.last.levels),
        })
    }

    fn expire(&mut self, now: Nanos) {
        let keep = self.config.keep_lost_ns;
        self.tracks
            .retain(|t| now.saturating_sub(t.last_seen_ns) <= keep);
    }

    /// Assigns one frame's detections to the tracks (globally) and returns
    /// the robots seen, by id. Detection-only callers can use this directly.
    pub fn update(
        &mut self,
        detections: &[RobotDetection],
        capture_ns: Nanos,
    ) -> Vec<TrackedRobot> {
        let mut scratch = std::mem::take(&mut self.scratch);
        let robots = self.assign_with(detections, capture_ns, &mut scratch);
        self.scratch = scratch;
        robots
    }

    fn assign_with(
        &mut self,
        detections: &[RobotDetection],
        capture_ns: Nanos,
        scratch: &mut Scratch,
    ) -> Vec<TrackedRobot> {
        if let Some(last) = self.last_ns {
            if capture_ns < last {
                // Time went backwards (a new sequence): start afresh.
                self.tracks.clear();
            }
        }
        self.last_ns = Some(capture_ns);
        self.expire(capture_ns);
        for t in &mut self.tracks {
            t.fresh = false;
        }
        let Scratch {
            taken,
            seen,
            gates,
            nearest,
        } = scratch;
        taken.clear();
        taken.resize(detections.len(), false);
        seen.clear();
        if !self.tracks.is_empty() && !detections.is_empty() {
            gates.clear();
            gates.extend(self.tracks.iter().map(|t| {
                let gate =
                    self.config.gate_mm + self.config.max_speed_mm_per_s * t.dt_s(capture_ns);
                (t.predict(capture_ns).0, gate)
            }));
            // Shortcut: when every track's nearest detection lies in its
            // gate and no two tracks share one, giving each track its
            // nearest is an assignment of every track at each track's own
            // minimum cost, hence optimal: no Kuhn–Munkres needed.
            nearest.clear();
            let all_near = gates.iter().all(|&(p, gate)| {
                let best = detections
                    .iter()
                    .enumerate()
                    .map(|(di, det)| (di, distance_sq(p, det.pose.position())))
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                match best {
                    Some((di, d2)) if d2 <= gate * gate => {
                        nearest.push(di);
                        true
                    }
                    _ => false,
                }
            });
            let distinct = all_near
                && nearest
                    .iter()
                    .enumerate()
                    .all(|(i, a)| nearest[i + 1..].iter().all(|b| a != b));
            if distinct {
                for (ti, &di) in nearest.iter().enumerate() {
                    taken[di] = true;
                    self.refresh(ti, &detections[di], capture_ns);
                    seen.push(ti);
                }
            } else {
                self.assign_globally(gates, detections, capture_ns, taken, seen);
            }
        }
        for (di, detection) in detections.iter().enumerate() {
            if !taken[di] {
                let id_name = self.new_identity(detection.pose.position());
                self.tracks.push(Track {
                    id: id_name.0,
                    name: id_name.1,
                    last: *detection,
                    last_seen_ns: capture_ns,
                    velocity: [0.0; 2],
                    omega: 0.0,
                    fresh: true,
                    velocity_known: false,
                });
                seen.push(self.tracks.len() - 1);
            }
        }
        let mut robots: Vec<TrackedRobot> = seen
            .iter()
            .map(|&ti| {
                let t = &self.tracks[ti];
                TrackedRobot {
                    id: t.id,
                    name: t.name.clone(),
                    detection: t.last,
                    velocity_mm_per_s: t.velocity,
                }
            })
            .collect();
        robots.sort_by_key(|r| r.id);
        if self.tracks.len() > MAX_TRACKS {
            // Lost tracks first, the longest-lost first; the fresh ones (at
            // most one frame's detections, hence ≤ MAX_TRACKS) stay.
            self.tracks.sort_by_key(|t| (t.fresh, t.last_seen_ns));
            let excess = self.tracks.len() - MAX_TRACKS;
            self.tracks.drain(..excess);
        }
        robots
    }

    /// Kuhn–Munkres assignment of detections to tracks within their gates.
    fn assign_globally(
        &mut self,
        gates: &[(BedPoint, f64)],
        detections: &[RobotDetection],
        capture_ns: Nanos,
        taken: &mut [bool],
        seen: &mut Vec<usize>,
    ) {
        let max_gate = gates.iter().map(|g| g.1).fold(0.0, f64::max);
        let base = max_gate * (gates.len().min(detections.len()) as f64 + 1.0);
        let weight = |ti: usize, di: usize| -> i64 {
            let (p, gate) = gates[ti];
            let d = p.distance(&detections[di].pose.position());
            if d <= gate {
                ((base - d) * WEIGHT_SCALE).round() as i64
            } else {
                0
            }
        };
        let transpose = self.tracks.len() > detections.len();
        let matrix = if transpose {
            Matrix::from_fn(detections.len(), self.tracks.len(), |(i, j)| weight(j, i))
        } else {
            Matrix::from_fn(self.tracks.len(), detections.len(), |(i, j)| weight(i, j))
        };
        let (_, assignment) = kuhn_munkres(&matrix);
        for (i, &j) in assignment.iter().enumerate() {
            if matrix[(i, j)] <= 0 {
                continue;
            }
            let (ti, di) = if transpose { (j, i) } else { (i, j) };
            taken[di] = true;
            self.refresh(ti, &detections[di], capture_ns);
            seen.push(ti);
        }
    }

    fn refresh(&mut self, ti: usize, detection: &RobotDetection, now: Nanos) {
        let gain = self.config.velocity_gain;
        let t = &mut self.tracks[ti];
        let dt = t.dt_s(now);
        if dt > 0.0 {
            let p = t.last.pose;
            let q = detection.pose;
            let v = [(q.x_mm - p.x_mm) / dt, (q.y_mm - p.y_mm) / dt];
            let w = wrap_angle(q.theta_rad - p.theta_rad) / dt;
            for (velocity, measured) in t.velocity.iter_mut().zip(v) {
                *velocity += gain * (measured - *velocity);
            }
            t.omega += gain * (w - t.omega);
            t.velocity_known = true;
        }
        t.last = *detection;
        t.last_seen_ns = now;
        t.fresh = true;
    }

    /// Id and name for a new track at a bed position.
    fn new_identity(&mut self, at: BedPoint) -> (RobotId, Option<String>) {
        // A named robot whose start is near, nearest first.
        let mut best: Option<(usize, f64)> = None;
        for (i, spec) in self.specs.iter().enumerate() {
            if self.claimed[i] {
                continue;
            }
            if let Some(start) = spec.start {
                let d = start.distance(&at);
                if d <= self.config.start_gate_mm && best.is_none_or(|(_, bd)| d < bd) {
                    best = Some((i, d));
                }
            }
        }
        let chosen = best.map(|(i, _)| i).or_else(|| {
            (0..self.specs.len()).find(|&i| !self.claimed[i] && self.specs[i].start.is_none())
        });
        if let Some(i) = chosen {
            self.claimed[i] = true;
            return (RobotId(i as u32 + 1), Some(self.specs[i].name.clone()));
        }
        let id = RobotId(self.next_id);
        // After 2³² − n new tracks the ids start again above the named
        // ones (at most MAX_TRACKS are alive, so none is reused in sight).
        let first_unnamed = u32::try_from(self.specs.len()).unwrap_or(u32::MAX - 1) + 1;
        self.next_id = self.next_id.checked_add(1).unwrap_or(first_unnamed);
        (id, None)
    }
}
