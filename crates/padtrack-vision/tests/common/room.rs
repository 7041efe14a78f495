//! The real-room measurement of issue 16 (tests/real_room.rs): seeded sets
//! of padtrack-sim frames per condition, and the figures the issue judges
//! the detector by (found, false, position RMS and maximum, heading flips,
//! partial-circle recall).

use std::sync::Arc;

use padtrack_geometry::wrap_angle;
use padtrack_sim::render::PixelMap;
use padtrack_sim::stepper::quantise_speed;
use padtrack_sim::world::{World, WorldConfig};
use padtrack_sim::{RenderConfig, Renderer, RobotTruth, border_cut_poses, random_poses};
use padtrack_types::{BedPose, ImageBgr8, Nanos, PoseCovariance, RobotId, WheelCommand};
use padtrack_vision::RobotDetection;

use super::{MATCH_MM, SCENE_CLEARANCE_MM, SCENE_MARGIN_PX, SimFrame};

/// Environment variable multiplying every condition's set (1 by default,
/// at most [`MAX_SCALE`]): `PADTRACK_REAL_ROOM_SCALE=30` gives the closing
/// note's figures (about a thousand robots per condition).
pub const SCALE_ENV: &str = "PADTRACK_REAL_ROOM_SCALE";
/// Largest scale accepted.
pub const MAX_SCALE: usize = 1000;
/// A reported heading this far from the truth is a flip (the pad read
/// back to front), rad.
pub const HEADING_FLIP_RAD: f64 = std::f64::consts::FRAC_PI_2;
/// Partial circles: robots whose circles are each at least this visible
/// are the ones the recall target counts.
pub const PARTIAL_MIN_VISIBLE: f64 = 0.5;
/// Partial circles: a robot reported within this distance counts as found
/// for the recall target, mm.
pub const PARTIAL_WITHIN_MM: f64 = 2.0;

/// The set's scale from [`SCALE_ENV`]; a bad value is a failed test,
/// not a silent default.
pub fn scale() -> usize {
    match std::env::var(SCALE_ENV) {
        Err(_) => 1,
        Ok(text) => match text.parse::<usize>() {
            Ok(n) if (1..=MAX_SCALE).contains(&n) => n,
            _ => panic!("{SCALE_ENV}={text}: expected a whole number in 1..={MAX_SCALE}"),
        },
    }
}

/// The figures of one condition.
#[derive(Debug, Clone, Default)]
pub struct RoomStats {
    /// Robots rendered.
    pub robots: usize,
    /// Robots with a detection within [`MATCH_MM`].
    pub found: usize,
    /// Detections with no robot within [`MATCH_MM`].
    pub false_robots: usize,
    /// Matched detections whose heading is off by more than
    /// [`HEADING_FLIP_RAD`].
    pub heading_flips: usize,
    /// Σ of squared position errors of matched detections, mm².
    pub position_sq_sum: f64,
    /// Largest position error of a matched detection, mm.
    pub position_max_mm: f64,
    /// Robots with each circle at least [`PARTIAL_MIN_VISIBLE`] visible.
    pub half_visible: usize,
    /// Of those, found within [`PARTIAL_WITHIN_MM`].
    pub half_visible_within: usize,
    /// Σ of the matched detections' normalised estimation errors squared
    /// (see [`nees`]).
    pub nees_sum: f64,
    /// Σ of each coordinate's squared error over its own variance
    /// (x, y, θ): which coordinate's uncertainty is off.
    pub marginal_nees_sum: [f64; 3],
    /// Matched detections whose covariance could not be inverted (never
    /// expected: counted so that a test can assert it is 0).
    pub singular_covariances: usize,
}

/// The normalised estimation error squared of a pose: with e = (x − x*,
/// y − y*, wrap(θ − θ*)) against the truth and P the reported covariance,
/// NEES = eᵀ·P⁻¹·e (χ² with 3 degrees of freedom, mean 3, when the errors
/// are Gaussian with covariance P). Solved by nalgebra's Cholesky
/// decomposition, not by padtrack's code; `None` when P is not positive
/// definite.
pub fn nees(truth: &BedPose, detection: &RobotDetection) -> Option<f64> {
    let error = [
        detection.pose.x_mm - truth.x_mm,
        detection.pose.y_mm - truth.y_mm,
        wrap_angle(detection.pose.theta_rad - truth.theta_rad),
    ];
    nees_of(error, &detection.covariance)
}

/// eᵀ·P⁻¹·e for an error e and a covariance P (see [`nees`]).
pub fn nees_of(error: [f64; 3], covariance: &PoseCovariance) -> Option<f64> {
    let e = nalgebra::Vector3::from(error);
    let p = nalgebra::Matrix3::from_fn(|i, j| covariance.0[i][j]);
    let cholesky = p.cholesky()?;
    Some(e.dot(&cholesky.solve(&e)))
}

impl RoomStats {
    /// Adds one frame: truth against detections, greedy nearest match.
    pub fn add(&mut self, truth: &[RobotTruth], detections: &[RobotDetection]) {
        self.robots += truth.len();
        let mut used = vec![false; detections.len()];
        for t in truth {
            let half = t.min_visible() >= PARTIAL_MIN_VISIBLE;
            self.half_visible += usize::from(half);
            let best = detections
                .iter()
                .enumerate()
                .filter(|(i, _)| !used[*i])
                .map(|(i, d)| (i, d.pose.position().distance(&t.pose.position())))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((i, error_mm)) = best.filter(|(_, d)| *d < MATCH_MM) {
                used[i] = true;
                self.found += 1;
                self.position_sq_sum += error_mm * error_mm;
                self.position_max_mm = self.position_max_mm.max(error_mm);
                let dh = wrap_angle(detections[i].pose.theta_rad - t.pose.theta_rad).abs();
                self.heading_flips += usize::from(dh > HEADING_FLIP_RAD);
                self.half_visible_within += usize::from(half && error_mm <= PARTIAL_WITHIN_MM);
                let d = &detections[i];
                match nees(&t.pose, d) {
                    Some(n) => self.nees_sum += n,
                    None => self.singular_covariances += 1,
                }
                let e = [
                    d.pose.x_mm - t.pose.x_mm,
                    d.pose.y_mm - t.pose.y_mm,
                    wrap_angle(d.pose.theta_rad - t.pose.theta_rad),
                ];
                for (k, sum) in self.marginal_nees_sum.iter_mut().enumerate() {
                    *sum += e[k] * e[k] / d.covariance.0[k][k];
                }
            }
        }
        self.false_robots += used.iter().filter(|u| !**u).count();
    }

    /// Found / rendered.
    pub fn recall(&self) -> f64 {
        self.found as f64 / self.robots.max(1) as f64
    }

    /// Of the robots at least half visible, the share found within
    /// [`PARTIAL_WITHIN_MM`] (1 when there is none).
    pub fn half_visible_recall(&self) -> f64 {
        if self.half_visible == 0 {
            1.0
        } else {
            self.half_visible_within as f64 / self.half_visible as f64
        }
    }

    /// RMS position error of the matched detections, mm.
    pub fn position_rms_mm(&self) -> f64 {
        (self.position_sq_sum / self.found.max(1) as f64).sqrt()
    }

    /// Mean NEES of the matched detections (3 for an honest covariance).
    pub fn mean_nees(&self) -> f64 {
        self.nees_sum / self.found.max(1) as f64
    }

    /// Mean squared error over the reported variance of x, y and θ each
    /// (1 for an honest one).
    pub fn mean_marginal_nees(&self) -> [f64; 3] {
        self.marginal_nees_sum.map(|s| s / self.found.max(1) as f64)
    }

    /// The table's header.
    pub fn header() -> String {
        format!(
            "{:<22} {:>6} {:>6} {:>6} {:>9} {:>9} {:>6} {:>14} {:>6} {:>17}",
            "condition",
            "robots",
            "found",
            "false",
            "RMS mm",
            "max mm",
            "flips",
            "≥½ vis ≤2 mm",
            "NEES",
            "x / y / θ"
        )
    }

    /// One row of the table.
    pub fn row(&self, name: &str) -> String {
        let [mx, my, mt] = self.mean_marginal_nees();
        format!(
            "{:<22} {:>6} {:>6} {:>6} {:>9.4} {:>9.4} {:>6} {:>14} {:>6.2} {:>17}",
            name,
            self.robots,
            self.found,
            self.false_robots,
            self.position_rms_mm(),
            self.position_max_mm,
            self.heading_flips,
            format!("{}/{}", self.half_visible_within, self.half_visible),
            self.mean_nees(),
            format!("{mx:.2}/{my:.2}/{mt:.2}")
        )
    }
}

/// `frames` frames of `robots` still robots at random poses seen whole,
/// frame k captured at `start_ns + k·step_ns`.
pub fn still_frames(
    config: &RenderConfig,
    map: &Arc<PixelMap>,
    frames: usize,
    robots: usize,
    seed: u64,
    start_ns: Nanos,
    step_ns: Nanos,
) -> Vec<SimFrame> {
    let world = WorldConfig::default();
    let mut renderer = Renderer::with_map(config.clone(), Arc::clone(map), seed).expect("valid");
    (0..frames as u64)
        .map(|k| {
            let poses = random_poses(
                robots,
                seed.wrapping_mul(7919).wrapping_add(k),
                &world,
                config,
                SCENE_CLEARANCE_MM,
                SCENE_MARGIN_PX,
            )
            .expect("scene fits");
            render(&mut renderer, &ids(&poses), start_ns + k * step_ns, k)
        })
        .collect()
}

/// `frames` frames of four robots cut by the image border (one per side),
/// the cut circle `in_image_fraction` inside the image.
pub fn border_frames(
    config: &RenderConfig,
    map: &Arc<PixelMap>,
    frames: usize,
    seed: u64,
    in_image_fraction: [f64; 2],
) -> Vec<SimFrame> {
    let mut renderer = Renderer::with_map(config.clone(), Arc::clone(map), seed).expect("valid");
    (0..frames as u64)
        .map(|k| {
            let poses = border_cut_poses(4, seed ^ (k << 8), config, in_image_fraction)
                .expect("valid range");
            render(&mut renderer, &ids(&poses), 0, k)
        })
        .collect()
}

/// Wheel speed of the motion-blur scenes, m/s (below the pull-in speed).
const DRIVE_SPEED_M_S: f64 = 0.1;
/// The robots drive this long before the exposure opens, ns.
const DRIVE_LEAD_NS: Nanos = 10_000_000;
/// Margin keeping the driving robots' pads inside the image, px.
const DRIVE_MARGIN_PX: f64 = 40.0;

/// `frames` frames of `robots` robots driving straight ahead at
/// 0.1 m/s, each frame a fresh scene, exposed for `exposure_ns` (0.1 m/s
/// over 100–250 ms smears the pads by 3–8 px).
pub fn driving_frames(
    config: &RenderConfig,
    map: &Arc<PixelMap>,
    frames: usize,
    robots: usize,
    seed: u64,
) -> Vec<SimFrame> {
    let exposure = config.exposure_ns;
    let world_config = WorldConfig {
        watchdog_ns: 10 * (exposure + DRIVE_LEAD_NS),
        ..WorldConfig::default()
    };
    let mut renderer = Renderer::with_map(config.clone(), Arc::clone(map), seed).expect("valid");
    let speed = quantise_speed(DRIVE_SPEED_M_S).command;
    (0..frames as u64)
        .map(|k| {
            let scene_seed = seed.wrapping_mul(7919).wrapping_add(k);
            let poses = random_poses(
                robots,
                scene_seed,
                &world_config,
                config,
                SCENE_CLEARANCE_MM + 60.0,
                DRIVE_MARGIN_PX,
            )
            .expect("scene fits");
            let mut world = World::new(world_config, scene_seed).expect("valid world");
            for (id, pose) in ids(&poses) {
                world.add_robot(id, pose).expect("placed apart");
                world
                    .apply(&WheelCommand {
                        robot: id,
                        seq: 0,
                        left: speed,
                        right: speed,
                    })
                    .expect("valid command");
            }
            let capture = DRIVE_LEAD_NS + exposure / 2;
            world.advance_to(capture + exposure / 2 + 1_000_000);
            let mut data = vec![0u8; renderer.frame_len()];
            let truth = renderer
                .render(&world, capture, k, &mut data)
                .expect("renders");
            frame(config, data, truth.robots)
        })
        .collect()
}

fn ids(poses: &[BedPose]) -> Vec<(RobotId, BedPose)> {
    poses
        .iter()
        .enumerate()
        .map(|(i, p)| (RobotId(i as u32 + 1), *p))
        .collect()
}

fn render(
    renderer: &mut Renderer,
    robots: &[(RobotId, BedPose)],
    capture_ns: Nanos,
    seq: u64,
) -> SimFrame {
    let mut data = vec![0u8; renderer.frame_len()];
    let truth = renderer
        .render_poses(robots, capture_ns, seq, &mut data)
        .expect("renders");
    frame(renderer.config(), data, truth.robots)
}

fn frame(config: &RenderConfig, data: Vec<u8>, robots: Vec<RobotTruth>) -> SimFrame {
    let image =
        ImageBgr8::from_bytes(config.camera.width, config.camera.height, data).expect("size");
    SimFrame { image, robots }
}
