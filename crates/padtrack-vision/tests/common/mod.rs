//! Shared by the accuracy tests and the bench: padtrack-sim scenes, the
//! OpenCV reference pipeline, and error statistics against ground truth.

#![allow(dead_code, clippy::expect_used, clippy::unwrap_used)]

pub mod room;

use opencv::core::{self as cv, Mat, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use padtrack_geometry::{Calibration, Camera, PadGeometry, wrap_angle};
use padtrack_sim::render::pad_centres;
use padtrack_sim::world::WorldConfig;
use padtrack_sim::{ClutterItem, Profile, RenderConfig, Renderer, RobotTruth, random_poses};
use padtrack_types::{BedPoint, BedPose, ImageBgr8, PixelPoint, RobotId};

/// Body-to-body clearance of random scenes, mm.
pub const SCENE_CLEARANCE_MM: f64 = 10.0;
/// Margin that keeps both circles inside the image, px.
pub const SCENE_MARGIN_PX: f64 = 4.0;
/// Clutter keeps this far from every robot centre, mm.
pub const CLUTTER_CLEARANCE_MM: f64 = 100.0;
/// A detection within this distance of a truth is that robot, mm.
pub const MATCH_MM: f64 = 30.0;
/// A circle within this distance of its true centre is correctly paired, mm.
pub const CIRCLE_MATCH_MM: f64 = 10.0;

/// One rendered frame and its truth.
pub struct SimFrame {
    pub image: ImageBgr8,
    pub robots: Vec<RobotTruth>,
}

/// The realistic profile's camera as padtrack sees it: the paper's bed
/// mapping and the camera_info the sim writes.
pub fn realistic_camera() -> (RenderConfig, Camera) {
    let config = RenderConfig::profile(Profile::Realistic);
    let info = config
        .camera_info()
        .expect("the realistic profile distorts");
    let camera = Calibration::default()
        .camera(Some((&info, "sim camera_info")))
        .expect("sizes agree");
    (config, camera)
}

/// `frames` frames of `robots` robots at random poses (new poses every
/// frame), with `clutter` clutter items per frame.
pub fn sim_frames(
    config: &RenderConfig,
    frames: usize,
    robots: usize,
    clutter: usize,
    seed: u64,
) -> Vec<SimFrame> {
    let world = WorldConfig::default();
    let mut renderer = Renderer::new(config.clone(), seed).expect("valid profile");
    let mut out = Vec::with_capacity(frames);
    for k in 0..frames as u64 {
        let poses = random_poses(
            robots,
            seed.wrapping_mul(7919).wrapping_add(k),
            &world,
            config,
            SCENE_CLEARANCE_MM,
            SCENE_MARGIN_PX,
        )
        .expect("scene fits");
        if clutter > 0 {
            let avoid: Vec<BedPoint> = poses.iter().map(|p| p.position()).collect();
            let items = ClutterItem::random_set(
                clutter,
                seed ^ (k << 16),
                [world.bed_width_mm, world.bed_height_mm],
                config.pad.circle_diameter_mm,
                &config.palette,
                &avoid,
                0.5 * world.body_diameter_mm + CLUTTER_CLEARANCE_MM,
            );
            renderer.set_clutter(items);
        }
        let ids: Vec<(RobotId, BedPose)> = poses
            .iter()
            .enumerate()
            .map(|(i, p)| (RobotId(i as u32 + 1), *p))
            .collect();
        let mut data = vec![0u8; renderer.frame_len()];
        let truth = renderer
            .render_poses(&ids, k * 20_000_000, k, &mut data)
            .expect("renders");
        let image =
            ImageBgr8::from_bytes(config.camera.width, config.camera.height, data).expect("size");
        out.push(SimFrame {
            image,
            robots: truth.robots,
        });
    }
    out
}

/// A robot as a pipeline reports it: pose and both circle centres on the bed.
#[derive(Debug, Clone, Copy)]
pub struct Found {
    pub pose: BedPose,
    pub yellow: BedPoint,
    pub blue: BedPoint,
}

/// Accuracy over a set of frames.
#[derive(Debug, Clone, Default)]
pub struct Accuracy {
    pub robots: usize,
    pub missed: usize,
    pub false_robots: usize,
    pub cross_paired: usize,
    pub position_sq_sum: f64,
    pub position_max_mm: f64,
    pub heading_sq_sum: f64,
    pub heading_max_rad: f64,
    pub matched: usize,
}

impl Accuracy {
    pub fn add(&mut self, truth: &[RobotTruth], found: &[Found], pad: &PadGeometry) {
        self.robots += truth.len();
        let mut used = vec![false; found.len()];
        for t in truth {
            let best = found
                .iter()
                .enumerate()
                .filter(|(i, _)| !used[*i])
                .map(|(i, f)| (i, f.pose.position().distance(&t.pose.position())))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            match best {
                Some((i, d)) if d < MATCH_MM => {
                    used[i] = true;
                    let f = &found[i];
                    let (y, b) = pad_centres(t.pose, pad);
                    if f.yellow.distance(&y) > CIRCLE_MATCH_MM
                        || f.blue.distance(&b) > CIRCLE_MATCH_MM
                    {
                        self.cross_paired += 1;
                    }
                    let dh = wrap_angle(f.pose.theta_rad - t.pose.theta_rad).abs();
                    self.matched += 1;
                    self.position_sq_sum += d * d;
                    self.position_max_mm = self.position_max_mm.max(d);
                    self.heading_sq_sum += dh * dh;
                    self.heading_max_rad = self.heading_max_rad.max(dh);
                }
                _ => self.missed += 1,
            }
        }
        self.false_robots += used.iter().filter(|u| !**u).count();
    }

    pub fn position_rms_mm(&self) -> f64 {
        (self.position_sq_sum / self.matched.max(1) as f64).sqrt()
    }

    pub fn heading_rms_rad(&self) -> f64 {
        (self.heading_sq_sum / self.matched.max(1) as f64).sqrt()
    }

    pub fn summary(&self) -> String {
        format!(
            "robots {} missed {} false {} cross-paired {} | position RMS {:.4} mm max {:.4} mm | heading RMS {:.5} rad max {:.5} rad",
            self.robots,
            self.missed,
            self.false_robots,
            self.cross_paired,
            self.position_rms_mm(),
            self.position_max_mm,
            self.heading_rms_rad(),
            self.heading_max_rad
        )
    }
}

/// HSV ranges of the reference pipeline (OpenCV's H in 0–180), set for
/// padtrack-sim's pad colours: yellow H ≈ 25, blue H ≈ 109, both S ≈ 215.
pub const BASELINE_YELLOW_HSV: ([f64; 3], [f64; 3]) = ([15.0, 140.0, 50.0], [35.0, 255.0, 255.0]);
pub const BASELINE_BLUE_HSV: ([f64; 3], [f64; 3]) = ([95.0, 140.0, 50.0], [125.0, 255.0, 255.0]);
/// Blob areas accepted by the reference pipeline, relative to the expected.
pub const BASELINE_AREA_RANGE: (f64, f64) = (0.5, 1.6);

/// The plain OpenCV pipeline the issue compares against: cvtColor to HSV,
/// inRange per colour, connectedComponentsWithStats centroids (binary),
/// nearest-neighbour pairing, pose through the same camera model.
pub struct OpenCvBaseline {
    pub camera: Camera,
    pub pad: PadGeometry,
    hsv: Mat,
    mask: Mat,
    labels: Mat,
    stats: Mat,
    centroids: Mat,
}

impl OpenCvBaseline {
    pub fn new(camera: Camera, pad: PadGeometry) -> Self {
        opencv::core::set_num_threads(1).expect("set threads");
        Self {
            camera,
            pad,
            hsv: Mat::default(),
            mask: Mat::default(),
            labels: Mat::default(),
            stats: Mat::default(),
            centroids: Mat::default(),
        }
    }

    fn blobs(&mut self, range: ([f64; 3], [f64; 3])) -> opencv::Result<Vec<PixelPoint>> {
        let lo = Scalar::new(range.0[0], range.0[1], range.0[2], 0.0);
        let hi = Scalar::new(range.1[0], range.1[1], range.1[2], 0.0);
        cv::in_range(&self.hsv, &lo, &hi, &mut self.mask)?;
        let n = imgproc::connected_components_with_stats(
            &self.mask,
            &mut self.labels,
            &mut self.stats,
            &mut self.centroids,
            8,
            cv::CV_32S,
        )?;
        let mut out = Vec::new();
        for label in 1..n {
            let area = f64::from(*self.stats.at_2d::<i32>(label, imgproc::CC_STAT_AREA)?);
            let u = *self.centroids.at_2d::<f64>(label, 0)?;
            let v = *self.centroids.at_2d::<f64>(label, 1)?;
            let p = PixelPoint::new(u, v);
            let mm = self.camera.mm_per_raw_px(p).unwrap_or(3.2);
            let r = 0.5 * self.pad.circle_diameter_mm / mm;
            let expected = std::f64::consts::PI * r * r;
            if area >= BASELINE_AREA_RANGE.0 * expected && area <= BASELINE_AREA_RANGE.1 * expected
            {
                out.push(p);
            }
        }
        Ok(out)
    }

    pub fn detect(&mut self, image: &ImageBgr8) -> opencv::Result<Vec<Found>> {
        let flat = Mat::from_slice(image.data())?;
        let bgr = flat.reshape(3, image.height() as i32)?;
        imgproc::cvt_color(&bgr, &mut self.hsv, imgproc::COLOR_BGR2HSV, 0)?;
        let yellow = self.blobs(BASELINE_YELLOW_HSV)?;
        let mut blue = self.blobs(BASELINE_BLUE_HSV)?;
        let mut out = Vec::new();
        for y in yellow {
            let mm = self.camera.mm_per_raw_px(y).unwrap_or(3.2);
            let limit = 1.5 * self.pad.centre_distance_mm / mm;
            let nearest = blue
                .iter()
                .enumerate()
                .map(|(i, b)| (i, b.distance(&y)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((i, d)) = nearest {
                if d < limit {
                    let b = blue.swap_remove(i);
                    if let (Ok(pose), Ok(yb), Ok(bb)) = (
                        self.camera.pose_from_raw_centres(y, b),
                        self.camera.raw_to_bed(y),
                        self.camera.raw_to_bed(b),
                    ) {
                        out.push(Found {
                            pose,
                            yellow: yb,
                            blue: bb,
                        });
                    }
                }
            }
        }
        Ok(out)
    }
}

/// padtrack's detections as [`Found`].
pub fn found(robots: &[padtrack_vision::RobotDetection]) -> Vec<Found> {
    robots
        .iter()
        .map(|r| Found {
            pose: r.pose,
            yellow: r.yellow_mm,
            blue: r.blue_mm,
        })
        .collect()
}
