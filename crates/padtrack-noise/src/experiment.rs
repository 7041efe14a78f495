//! The paper's noise experiment (section 7) on the simulator: a static
//! robot is tracked and the tracker's latest pose is sampled on an even
//! clock (500 Hz for two minutes in the paper).
//!
//! Everything runs on the simulated clock (time is passed in, never read):
//! the camera films one static robot at `camera_fps`; frame k is available
//! when its exposure ends, and sample j at t_j = t_0 + j/rate (t_0: the end
//! of the first exposure) takes the pose of the newest frame available by
//! then. So the sampler is exactly even and drift-free, like the paper's
//! high-resolution timer, and the same seed gives the same series bit for
//! bit. A frame in which the robot is not found leaves the previous pose in
//! place (sample-and-hold, counted in [`LiveRun::missed_frames`]).
//!
//! Pixels: the tracked bed position mapped back through the camera
//! (`Camera::bed_to_raw`), so the numbers are raw image pixels like the
//! paper's; θ is the tracked heading (equation 22 on the bed).
//!
//! It lives here rather than in padtrack-sim because it needs padtrack's
//! detector and tracker (padtrack-vision, which itself tests against the
//! simulator), and its product is this crate's [`PoseSeries`].

use padtrack_geometry::{Camera, PadGeometry};
use padtrack_sim::{Profile, RenderConfig, SimConfig, Simulation};
use padtrack_types::{BedPose, ImageBgr8, Nanos, RobotId};
use padtrack_vision::{Detector, DetectorConfig, Tracker, TrackerConfig};

use crate::{Error, PoseSeries, Result};

/// The paper's sampling rate, Hz.
pub const DEFAULT_RATE_HZ: f64 = 500.0;
/// The paper's experiment length, s (two minutes).
pub const DEFAULT_DURATION_S: f64 = 120.0;
/// Camera frame rate of the simulated experiment, Hz.
pub const DEFAULT_CAMERA_FPS: f64 = 500.0;
/// Where the static robot stands: the middle of the bed, mm, heading
/// 30° (neither axis-aligned nor diagonal).
pub const SIM_ROBOT_POSE: BedPose = BedPose {
    x_mm: 1240.0,
    y_mm: 900.0,
    theta_rad: std::f64::consts::FRAC_PI_6,
};
/// Id the tracker gives the only robot of a calibration without named robots.
pub const SIM_ROBOT_ID: RobotId = RobotId(1);
/// Longest experiment accepted, s (a day of samples at 500 Hz is 43 M).
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Highest sampling rate accepted, Hz.
pub const MAX_RATE_HZ: f64 = 100_000.0;
/// Most samples one experiment takes (≈ 5.5 hours at 500 Hz; the series
/// is held in memory: 32 bytes per sample).
pub const MAX_SAMPLES: u64 = 10_000_000;
/// Progress is reported every this many seconds of the experiment's clock.
pub const PROGRESS_EVERY_S: f64 = 10.0;
/// Fewest samples an experiment must give (the analysis needs a few
/// Welch segments).
pub const MIN_SAMPLES: u64 = 64;
const NS_PER_S: f64 = 1e9;

/// What the experiment does. Invalid values are reported as
/// [`Error::InvalidOption`] named `rate`, `duration` or `fps`.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// Sampling rate, Hz.
    pub rate_hz: f64,
    /// Length of the experiment on the simulated clock, s.
    pub duration_s: f64,
    /// Camera frame rate, Hz.
    pub camera_fps: f64,
    /// Seed of the simulation (noise, jitter).
    pub seed: u64,
    /// The robot sampled (tracker id); `None`: the lowest id found.
    pub robot: Option<RobotId>,
}

impl Default for Experiment {
    /// The paper's experiment: 500 Hz for 120 s, camera at 500 fps, seed 0.
    fn default() -> Self {
        Self {
            rate_hz: DEFAULT_RATE_HZ,
            duration_s: DEFAULT_DURATION_S,
            camera_fps: DEFAULT_CAMERA_FPS,
            seed: 0,
            robot: None,
        }
    }
}

impl Experiment {
    /// The number of samples taken: duration × rate, rounded; between
    /// [`MIN_SAMPLES`] and [`MAX_SAMPLES`].
    pub fn samples(&self) -> Result<u64> {
        let bad = |name, reason: String| Err(Error::InvalidOption { name, reason });
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= MAX_RATE_HZ) {
            return bad(
                "rate",
                format!("must be in (0, {MAX_RATE_HZ}] Hz, got {}", self.rate_hz),
            );
        }
        if !(self.duration_s.is_finite()
            && self.duration_s > 0.0
            && self.duration_s <= MAX_DURATION_S)
        {
            return bad(
                "duration",
                format!(
                    "must be in (0, {MAX_DURATION_S}] s, got {}",
                    self.duration_s
                ),
            );
        }
        let samples = (self.duration_s * self.rate_hz).round() as u64;
        if samples > MAX_SAMPLES {
            return bad(
                "duration",
                format!(
                    "{} s at {} Hz gives {samples} samples; at most {MAX_SAMPLES} are taken",
                    self.duration_s, self.rate_hz
                ),
            );
        }
        if samples < MIN_SAMPLES {
            return bad(
                "duration",
                format!(
                    "{} s at {} Hz gives {samples} samples; at least {MIN_SAMPLES} are needed",
                    self.duration_s, self.rate_hz
                ),
            );
        }
        Ok(samples)
    }
}

/// How far an experiment has come (reported every [`PROGRESS_EVERY_S`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Seconds sampled so far, of the simulated clock.
    pub elapsed_s: f64,
    /// The experiment's length, s.
    pub duration_s: f64,
    /// Frames tracked so far.
    pub frames: u64,
}

/// A finished experiment.
#[derive(Debug, Clone)]
pub struct LiveRun {
    /// The sampled poses (s, raw px, raw px, rad).
    pub series: PoseSeries,
    /// Source, rate, duration and robot, for the table and the report.
    pub label: String,
    /// Frames tracked.
    pub frames: u64,
    /// Frames in which the analysed robot was not found.
    pub missed_frames: u64,
}

/// The simulated experiment: one static robot at [`SIM_ROBOT_POSE`], the
/// profile's camera at `camera_fps`, the detector and tracker padtrack runs
/// live. `progress` is called every [`PROGRESS_EVERY_S`] of simulated time.
pub fn run_sim(
    profile: Profile,
    experiment: &Experiment,
    progress: &mut dyn FnMut(Progress),
) -> Result<LiveRun> {
    let samples = experiment.samples()?;
    let render = RenderConfig::profile(profile);
    let camera: Camera = render.camera;
    let config = SimConfig {
        render,
        frame_rate_hz: experiment.camera_fps,
        seed: experiment.seed,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(config).map_err(|e| Error::InvalidOption {
        name: "fps",
        reason: format!("{}: {e}", experiment.camera_fps),
    })?;
    sim.add_robot(SIM_ROBOT_ID, SIM_ROBOT_POSE)?;
    let detector = Detector::new(camera, PadGeometry::default(), DetectorConfig::default())?;
    let tracker = Tracker::new(TrackerConfig::default(), &[])?;
    let mut run = sample_simulation(&mut sim, &detector, tracker, experiment, samples, progress)?;
    run.label = format!(
        "sim:{profile}, robot {} static at ({}, {}) mm, camera {} fps, sampled at {} Hz for {} s, seed {}",
        experiment.robot.unwrap_or(SIM_ROBOT_ID),
        SIM_ROBOT_POSE.x_mm,
        SIM_ROBOT_POSE.y_mm,
        experiment.camera_fps,
        experiment.rate_hz,
        experiment.duration_s,
        experiment.seed
    );
    Ok(run)
}

/// The sampling loop on the simulation's clock (see the module docs).
fn sample_simulation(
    sim: &mut Simulation,
    detector: &Detector,
    mut tracker: Tracker,
    experiment: &Experiment,
    samples: u64,
    progress: &mut dyn FnMut(Progress),
) -> Result<LiveRun> {
    let mut image = ImageBgr8::new(detector.camera().width, detector.camera().height);
    let exposure = sim.renderer().config().exposure_ns;
    let available = |sim: &Simulation, seq: u64| -> Nanos { sim.exposure_start_ns(seq) + exposure };
    let start_ns = available(sim, 0);
    let sample_ns = |j: u64| -> Nanos {
        start_ns + (j as f64 * NS_PER_S / experiment.rate_hz).round() as Nanos
    };
    // `samples` ≤ MAX_SAMPLES (checked), so this fits and is affordable.
    let capacity = usize::try_from(samples).unwrap_or(0);
    let (mut t, mut x, mut y, mut theta) = (
        Vec::with_capacity(capacity),
        Vec::with_capacity(capacity),
        Vec::with_capacity(capacity),
        Vec::with_capacity(capacity),
    );
    let mut latest: Option<BedPose> = None;
    let mut frames = 0u64;
    let mut missed = 0u64;
    let mut next_progress_s = PROGRESS_EVERY_S;
    for j in 0..samples {
        let now = sample_ns(j);
        // Every frame whose exposure has ended by `now` is tracked first.
        while available(sim, sim.next_seq()) <= now {
            let truth = sim.next_frame(image.data_mut())?;
            frames += 1;
            let step = tracker.process(detector, &image, truth.meta.capture_ns)?;
            let chosen = match experiment.robot {
                Some(id) => step.robots.iter().find(|r| r.id == id),
                None => step.robots.iter().min_by_key(|r| r.id),
            };
            match chosen {
                Some(r) => latest = Some(r.detection.pose),
                None => missed += 1,
            }
        }
        let Some(pose) = latest else {
            return Err(Error::RobotNotFound {
                robot: experiment.robot,
            });
        };
        let pixel = detector
            .camera()
            .bed_to_raw(pose.position())
            .map_err(Error::OutsideView)?;
        let elapsed_s = (now - start_ns) as f64 / NS_PER_S;
        t.push(elapsed_s);
        x.push(pixel.u);
        y.push(pixel.v);
        theta.push(pose.theta_rad);
        if elapsed_s >= next_progress_s {
            progress(Progress {
                elapsed_s,
                duration_s: experiment.duration_s,
                frames,
            });
            next_progress_s += PROGRESS_EVERY_S;
        }
    }
    Ok(LiveRun {
        series: PoseSeries::new(t, x, y, theta)?,
        label: String::new(),
        frames,
        missed_frames: missed,
    })
}
