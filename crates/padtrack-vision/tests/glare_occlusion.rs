//! Issue 16's glare, occluder and border-cut conditions on padtrack-sim
//! frames: the realistic profile is rendered as usual and then painted over
//! (a near-white highlight inside one circle, a grey, dark or skin-coloured
//! disc or box over part of one circle), or robots are placed across the
//! image border. Painting moves no centre, so the simulator's truth stays
//! exact. Visible fractions are measured on the bed: points spread over the
//! true 65 mm circle are mapped through the camera and tested against the
//! painted shape and the image.
//!
//! `cargo test -p padtrack-vision --test glare_occlusion -- --nocapture`
//! prints found / false / RMS / max per condition; `PADTRACK_ROOM_FRAMES`
//! scales the number of frames (default 30 per condition).

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{SCENE_CLEARANCE_MM, SCENE_MARGIN_PX, found, realistic_camera};
use padtrack_geometry::{Camera, PadGeometry};
use padtrack_sim::render::pad_centres;
use padtrack_sim::world::WorldConfig;
use padtrack_sim::{RenderConfig, Renderer, RobotTruth, random_poses};
use padtrack_types::{BedPoint, BedPose, ImageBgr8, PixelPoint, RobotId};
use padtrack_vision::{Detector, DetectorConfig, RobotDetection};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Frames per condition unless `PADTRACK_ROOM_FRAMES` says otherwise.
const DEFAULT_FRAMES: usize = 30;
/// Robots per frame (glare and occluders).
const ROBOTS: usize = 4;
/// A detection this close to a truth is that robot, mm.
const MATCH_MM: f64 = 30.0;
/// Issue 16's targets.
const GLARE_MAX_ERROR_MM: f64 = 0.2;
const PARTIAL_GOOD_MM: f64 = 2.0;
const PARTIAL_MIN_RECALL: f64 = 0.9;
const NEVER_OFF_BY_MM: f64 = 5.0;
/// Floors of recall where the issue asks only for no wrong pose, so that
/// those tests exercise the partial fit (found 113 of 120 and 19 of 30
/// when written; 0 before it).
const MOSTLY_COVERED_MIN_RECALL: f64 = 0.5;
const MOSTLY_OUTSIDE_MIN_RECALL: f64 = 0.25;
/// Bed sample points per circle (a square grid clipped to the disc).
const COVERAGE_GRID: usize = 48;

fn frames() -> usize {
    std::env::var("PADTRACK_ROOM_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_FRAMES)
}

fn detector() -> (RenderConfig, Camera, Detector) {
    let (config, camera) = realistic_camera();
    let detector =
        Detector::new(camera, PadGeometry::default(), DetectorConfig::default()).unwrap();
    (config, camera, detector)
}

/// A painted shape in raw pixels.
#[derive(Debug, Clone, Copy)]
enum Shape {
    Disc {
        centre: PixelPoint,
        radius: f64,
    },
    /// A box of half-sizes (a, b) along (cos φ, sin φ) and its normal.
    Box {
        centre: PixelPoint,
        half: [f64; 2],
        angle: f64,
    },
}

impl Shape {
    fn contains(&self, u: f64, v: f64) -> bool {
        match *self {
            Shape::Disc { centre, radius } => {
                (u - centre.u).powi(2) + (v - centre.v).powi(2) <= radius * radius
            }
            Shape::Box {
                centre,
                half,
                angle,
            } => {
                let (du, dv) = (u - centre.u, v - centre.v);
                let (c, s) = (angle.cos(), angle.sin());
                (du * c + dv * s).abs() <= half[0] && (-du * s + dv * c).abs() <= half[1]
            }
        }
    }

    fn reach(&self) -> f64 {
        match *self {
            Shape::Disc { radius, .. } => radius,
            Shape::Box { half, .. } => half[0].hypot(half[1]),
        }
    }

    fn centre(&self) -> PixelPoint {
        match *self {
            Shape::Disc { centre, .. } | Shape::Box { centre, .. } => centre,
        }
    }

    /// Paints `bgr` over the shape, anti-aliased (4×4 samples per pixel).
    fn paint(&self, image: &mut ImageBgr8, bgr: [u8; 3]) {
        let (w, h) = (image.width() as i64, image.height() as i64);
        let c = self.centre();
        let reach = self.reach() + 2.0;
        let data = image.data_mut();
        for v in ((c.v - reach).floor() as i64).max(0)..=((c.v + reach).ceil() as i64).min(h - 1) {
            for u in
                ((c.u - reach).floor() as i64).max(0)..=((c.u + reach).ceil() as i64).min(w - 1)
            {
                let mut cover = 0;
                for j in 0..4 {
                    for i in 0..4 {
                        let su = u as f64 - 0.375 + 0.25 * f64::from(i);
                        let sv = v as f64 - 0.375 + 0.25 * f64::from(j);
                        cover += usize::from(self.contains(su, sv));
                    }
                }
                if cover == 0 {
                    continue;
                }
                let a = cover as f64 / 16.0;
                let k = 3 * (v * w + u) as usize;
                for ch in 0..3 {
                    let old = f64::from(data[k + ch]);
                    data[k + ch] = (old + a * (f64::from(bgr[ch]) - old)).round() as u8;
                }
            }
        }
    }
}

/// Fraction of the true circle (bed centre, radius) for which `visible`
/// holds at the point's raw pixel.
fn visible_fraction(
    camera: &Camera,
    centre: BedPoint,
    radius_mm: f64,
    visible: impl Fn(PixelPoint) -> bool,
) -> f64 {
    let (mut n, mut seen) = (0usize, 0usize);
    for j in 0..COVERAGE_GRID {
        for i in 0..COVERAGE_GRID {
            let x = (i as f64 + 0.5) / COVERAGE_GRID as f64 * 2.0 - 1.0;
            let y = (j as f64 + 0.5) / COVERAGE_GRID as f64 * 2.0 - 1.0;
            if x * x + y * y > 1.0 {
                continue;
            }
            n += 1;
            let p = BedPoint::new(centre.x_mm + radius_mm * x, centre.y_mm + radius_mm * y);
            if camera.bed_to_raw(p).is_ok_and(&visible) {
                seen += 1;
            }
        }
    }
    seen as f64 / n as f64
}

/// Rendered robots and the image.
struct Frame {
    image: ImageBgr8,
    robots: Vec<RobotTruth>,
}

fn render(renderer: &mut Renderer, config: &RenderConfig, poses: &[BedPose], k: u64) -> Frame {
    let ids: Vec<(RobotId, BedPose)> = poses
        .iter()
        .enumerate()
        .map(|(i, p)| (RobotId(i as u32 + 1), *p))
        .collect();
    let mut data = vec![0u8; renderer.frame_len()];
    let truth = renderer
        .render_poses(&ids, k * 20_000_000, k, &mut data)
        .expect("renders");
    Frame {
        image: ImageBgr8::from_bytes(config.camera.width, config.camera.height, data).unwrap(),
        robots: truth.robots,
    }
}

/// Per-robot outcome of one condition.
#[derive(Debug, Default)]
struct Tally {
    robots: usize,
    found: usize,
    false_robots: usize,
    within_good: usize,
    sq_sum: f64,
    max_mm: f64,
    partial_flagged: usize,
}

impl Tally {
    /// Matches detections to truths (nearest within [`MATCH_MM`]); a
    /// detection matching no truth is false.
    fn add(&mut self, truth: &[RobotTruth], robots: &[RobotDetection], counted: &[bool]) {
        let found = found(robots);
        let mut used = vec![false; found.len()];
        for (t, &count) in truth.iter().zip(counted) {
            let best = found
                .iter()
                .enumerate()
                .filter(|(i, _)| !used[*i])
                .map(|(i, f)| (i, f.pose.position().distance(&t.pose.position())))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let Some((i, d)) = best.filter(|b| b.1 < MATCH_MM) else {
                if count {
                    self.robots += 1;
                }
                continue;
            };
            used[i] = true;
            if !count {
                continue;
            }
            self.robots += 1;
            self.found += 1;
            self.sq_sum += d * d;
            self.max_mm = self.max_mm.max(d);
            if d <= PARTIAL_GOOD_MM {
                self.within_good += 1;
            }
            if robots[i].visible_fraction < 1.0 {
                self.partial_flagged += 1;
            }
        }
        self.false_robots += used.iter().filter(|u| !**u).count();
    }

    fn rms(&self) -> f64 {
        (self.sq_sum / self.found.max(1) as f64).sqrt()
    }

    fn summary(&self, name: &str) -> String {
        format!(
            "{name}: robots {} found {} false {} within {PARTIAL_GOOD_MM} mm {} partial-flagged {} | RMS {:.3} mm max {:.3} mm",
            self.robots,
            self.found,
            self.false_robots,
            self.within_good,
            self.partial_flagged,
            self.rms(),
            self.max_mm
        )
    }
}

/// Random scenes of [`ROBOTS`] robots with one circle of each (yellow and
/// blue in turn) painted over by `paint`, which gets the circle's raw
/// centre, its raw radius and the robot's other circle's raw centre, and
/// returns the shape and its colour.
fn painted_condition(
    seed: u64,
    mut paint: impl FnMut(&mut ChaCha8Rng, PixelPoint, f64, PixelPoint) -> (Shape, [u8; 3]),
) -> Tally {
    let (config, camera, detector) = detector();
    let pad = PadGeometry::default();
    let world = WorldConfig::default();
    let mut renderer = Renderer::new(config.clone(), seed).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tally = Tally::default();
    for k in 0..frames() as u64 {
        let poses = random_poses(
            ROBOTS,
            seed.wrapping_mul(7919).wrapping_add(k),
            &world,
            &config,
            SCENE_CLEARANCE_MM,
            SCENE_MARGIN_PX,
        )
        .unwrap();
        let mut frame = render(&mut renderer, &config, &poses, k);
        for (i, t) in frame.robots.iter().enumerate() {
            let (centre_px, other_px) = if i % 2 == 0 {
                (t.yellow_px, t.blue_px)
            } else {
                (t.blue_px, t.yellow_px)
            };
            let mm = camera.mm_per_raw_px(centre_px).unwrap();
            let radius_px = 0.5 * pad.circle_diameter_mm / mm;
            let (shape, bgr) = paint(&mut rng, centre_px, radius_px, other_px);
            shape.paint(&mut frame.image, bgr);
        }
        let robots = detector.detect(&frame.image).unwrap().robots;
        tally.add(&frame.robots, &robots, &vec![true; frame.robots.len()]);
    }
    tally
}

/// A near-white highlight over `area_fraction` of a circle of radius r,
/// inside the circle (it may just touch the edge).
fn highlight(rng: &mut ChaCha8Rng, centre: PixelPoint, r: f64, area_fraction: f64) -> Shape {
    let radius = r * area_fraction.sqrt();
    let rho = (r - radius).max(0.0) * rng.random::<f64>().sqrt();
    let phi = rng.random_range(0.0..std::f64::consts::TAU);
    Shape::Disc {
        centre: PixelPoint::new(centre.u + rho * phi.cos(), centre.v + rho * phi.sin()),
        radius,
    }
}

#[test]
fn glare_over_up_to_15_percent_of_a_circle_costs_neither_recall_nor_accuracy() {
    let tally = painted_condition(161, |rng, centre, r, _| {
        let fraction = rng.random_range(0.004..0.15);
        let level = rng.random_range(235..=255u8);
        (highlight(rng, centre, r, fraction), [level; 3])
    });
    println!("{}", tally.summary("glare 0.4–15 %"));
    assert_eq!(tally.found, tally.robots, "{}", tally.summary("glare"));
    assert_eq!(tally.false_robots, 0, "{}", tally.summary("glare"));
    assert!(
        tally.max_mm <= GLARE_MAX_ERROR_MM,
        "{}",
        tally.summary("glare")
    );
}

/// Occluder colours: grey, dark (cable), skin.
const OCCLUDER_BGR: [[u8; 3]; 3] = [[128, 128, 128], [30, 30, 34], [150, 175, 225]];

/// An occluder over about `cover` of the circle of radius r at `centre`,
/// coming from a side away from the robot's other circle.
fn occluder(
    rng: &mut ChaCha8Rng,
    centre: PixelPoint,
    r: f64,
    other: PixelPoint,
    cover: f64,
) -> Shape {
    let away = (centre.v - other.v).atan2(centre.u - other.u);
    let phi = away + rng.random_range(-1.0..1.0);
    let (c, s) = (phi.cos(), phi.sin());
    if rng.random::<bool>() {
        // A disc of the circle's size: the lens of two equal circles at
        // distance d covers (2 acos(d/2r) − (d/2r)√(4 − (d/r)²))/π.
        let lens = |d: f64| {
            let x = d / (2.0 * r);
            (2.0 * x.acos() - 2.0 * x * (1.0 - x * x).sqrt()) / std::f64::consts::PI
        };
        let (mut lo, mut hi) = (0.0, 2.0 * r);
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if lens(mid) > cover {
                lo = mid
            } else {
                hi = mid
            }
        }
        let d = 0.5 * (lo + hi);
        Shape::Disc {
            centre: PixelPoint::new(centre.u + d * c, centre.v + d * s),
            radius: r,
        }
    } else {
        // A box (a finger, a cable end) whose edge is a chord at distance
        // e from the centre: a segment covers (acos(e) − e√(1 − e²))/π.
        let segment = |e: f64| (e.acos() - e * (1.0 - e * e).sqrt()) / std::f64::consts::PI;
        let (mut lo, mut hi) = (-1.0, 1.0);
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            if segment(mid) > cover {
                lo = mid
            } else {
                hi = mid
            }
        }
        let e = 0.5 * (lo + hi) * r;
        let depth = 0.6 * r;
        Shape::Box {
            centre: PixelPoint::new(centre.u + (e + depth) * c, centre.v + (e + depth) * s),
            half: [depth, 1.1 * r],
            angle: phi,
        }
    }
}

fn occluded(cover: (f64, f64), seed: u64) -> Tally {
    painted_condition(seed, |rng, centre, r, other| {
        let fraction = rng.random_range(cover.0..cover.1);
        let bgr = OCCLUDER_BGR[rng.random_range(0..OCCLUDER_BGR.len())];
        (occluder(rng, centre, r, other, fraction), bgr)
    })
}

#[test]
fn occluder_over_30_to_50_percent_of_a_circle_is_measured_from_the_rest() {
    let tally = occluded((0.3, 0.5), 162);
    println!("{}", tally.summary("occluder 30–50 %"));
    let name = "occluder";
    assert_eq!(tally.false_robots, 0, "{}", tally.summary(name));
    assert!(tally.max_mm <= NEVER_OFF_BY_MM, "{}", tally.summary(name));
    assert!(
        tally.within_good as f64 >= PARTIAL_MIN_RECALL * tally.robots as f64,
        "{}",
        tally.summary(name)
    );
}

#[test]
fn occluder_over_50_to_70_percent_is_never_a_wrong_or_false_robot() {
    let tally = occluded((0.5, 0.7), 163);
    println!("{}", tally.summary("occluder 50–70 %"));
    let name = "occluder 50–70 %";
    assert_eq!(tally.false_robots, 0, "{}", tally.summary(name));
    assert!(tally.max_mm <= NEVER_OFF_BY_MM, "{}", tally.summary(name));
    assert!(
        tally.found as f64 >= MOSTLY_COVERED_MIN_RECALL * tally.robots as f64,
        "{}",
        tally.summary(name)
    );
}

/// One robot across a random image border with the smaller visible share
/// of its two circles in `visible`, plus up to three fully visible robots
/// away from it; the cut robot comes first.
fn border_condition(visible: (f64, f64), seed: u64) -> (Tally, Tally) {
    let (config, camera, detector) = detector();
    let pad = PadGeometry::default();
    let world = WorldConfig::default();
    let mut renderer = Renderer::new(config.clone(), seed).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (w, h) = (f64::from(camera.width), f64::from(camera.height));
    let in_image = |p: PixelPoint| p.u >= -0.5 && p.v >= -0.5 && p.u < w - 0.5 && p.v < h - 0.5;
    let radius_mm = 0.5 * pad.circle_diameter_mm;
    let (mut cut_tally, mut full_tally) = (Tally::default(), Tally::default());
    for k in 0..frames() as u64 {
        let cut = loop {
            let edge = rng.random_range(0..4);
            let depth = rng.random_range(-20.0..40.0);
            let along = rng.random_range(0.1..0.9);
            let raw = match edge {
                0 => PixelPoint::new(depth, along * h),
                1 => PixelPoint::new(w - 1.0 - depth, along * h),
                2 => PixelPoint::new(along * w, depth),
                _ => PixelPoint::new(along * w, h - 1.0 - depth),
            };
            let Ok(centre) = camera.raw_to_bed(raw) else {
                continue;
            };
            let pose = BedPose::new(
                centre.x_mm,
                centre.y_mm,
                rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
            );
            let (y, b) = pad_centres(pose, &pad);
            let fy = visible_fraction(&camera, y, radius_mm, in_image);
            let fb = visible_fraction(&camera, b, radius_mm, in_image);
            let least = fy.min(fb);
            if least >= visible.0 && least < visible.1 {
                break pose;
            }
        };
        let mut poses = vec![cut];
        for p in random_poses(
            3,
            seed.wrapping_mul(7919).wrapping_add(k),
            &world,
            &config,
            SCENE_CLEARANCE_MM,
            SCENE_MARGIN_PX,
        )
        .unwrap()
        {
            if p.position().distance(&cut.position())
                > world.body_diameter_mm + 2.0 * SCENE_CLEARANCE_MM
            {
                poses.push(p);
            }
        }
        let frame = render(&mut renderer, &config, &poses, k);
        let robots = detector.detect(&frame.image).unwrap().robots;
        let only_cut: Vec<bool> = (0..poses.len()).map(|i| i == 0).collect();
        let only_full: Vec<bool> = (0..poses.len()).map(|i| i != 0).collect();
        cut_tally.add(&frame.robots, &robots, &only_cut);
        full_tally.add(&frame.robots, &robots, &only_full);
        // False robots are counted once, in the cut tally.
        full_tally.false_robots = 0;
    }
    (cut_tally, full_tally)
}

#[test]
fn robot_across_the_border_with_half_or_more_visible_is_reported() {
    let (cut, full) = border_condition((0.5, 0.97), 164);
    println!("{}", cut.summary("border cut, ≥ 50 % visible"));
    println!("{}", full.summary("  the others"));
    let name = "border";
    assert_eq!(cut.false_robots, 0, "{}", cut.summary(name));
    assert_eq!(full.found, full.robots, "{}", full.summary(name));
    assert!(cut.max_mm <= NEVER_OFF_BY_MM, "{}", cut.summary(name));
    assert!(
        cut.within_good as f64 >= PARTIAL_MIN_RECALL * cut.robots as f64,
        "{}",
        cut.summary(name)
    );
}

#[test]
fn robot_mostly_outside_the_image_is_never_a_wrong_or_false_robot() {
    let (cut, _) = border_condition((0.14, 0.5), 165);
    println!("{}", cut.summary("border cut, 14–50 % visible"));
    let name = "border 14–50 %";
    assert_eq!(cut.false_robots, 0, "{}", cut.summary(name));
    assert!(cut.max_mm <= NEVER_OFF_BY_MM, "{}", cut.summary(name));
    assert!(
        cut.found as f64 >= MOSTLY_OUTSIDE_MIN_RECALL * cut.robots as f64,
        "{}",
        cut.summary(name)
    );
}

/// χ²(3) at 99.9 %: a pose's NEES beyond it is an error its covariance
/// does not admit.
const NEES_999: f64 = 16.27;
/// Scenes of the strip regression test.
const STRIP_SCENES: u64 = 24;
/// Distance of the strip's edge from the clipped circle's centre, radii: a
/// segment of 0.7 % of the circle, far too little for its area test, but
/// the strip also darkens the outer part of its soft band there.
const STRIP_CLIP_RADII: f64 = 0.95;
/// Largest mean NEES of the strip scenes (issue 16's range on the hard
/// conditions: 2–4).
const STRIP_MAX_MEAN_NEES: f64 = 4.0;

/// Regression (issue 16, a pose NEES of 315 under occlusion): a dark strip
/// whose edge runs through one circle's centre and clips the other one's
/// rim. The half-covered circle is fitted from its visible boundary; the
/// clipped one passes its area test and was measured whole, its centroid
/// tenths of a mm off with a covariance of a few hundredths (mean NEES 35,
/// worst 240 over these scenes). It is now checked against its own visible
/// boundary: every robot is found within 2 mm and within what its
/// covariance admits.
#[test]
fn a_strip_that_clips_the_other_circle_is_seen_in_the_covariance() {
    let (config, camera, detector) = detector();
    let pad = PadGeometry::default();
    let world = WorldConfig::default();
    let mut renderer = Renderer::new(config.clone(), 164).unwrap();
    let (mut found, mut worst_nees, mut worst_mm, mut nees_sum) = (0, 0.0f64, 0.0f64, 0.0);
    for k in 0..STRIP_SCENES {
        let poses = random_poses(1, 1640 + k, &world, &config, SCENE_CLEARANCE_MM, 40.0).unwrap();
        let mut frame = render(&mut renderer, &config, &poses, k);
        let t = &frame.robots[0];
        // The half-covered circle alternates between blue and yellow.
        let (half, clipped) = if k % 2 == 0 {
            (t.blue_px, t.yellow_px)
        } else {
            (t.yellow_px, t.blue_px)
        };
        let r = 0.5 * pad.circle_diameter_mm / camera.mm_per_raw_px(half).unwrap();
        let (du, dv) = (clipped.u - half.u, clipped.v - half.v);
        let spacing = du.hypot(dv);
        // The edge line through `half` at angle α to the pad's axis, with
        // `clipped` at STRIP_CLIP_RADII·r from it; the strip lies on the
        // far side of the line from `clipped`'s centre, turned either way.
        let side = if k % 4 < 2 { 1.0 } else { -1.0 };
        let alpha = side * (STRIP_CLIP_RADII * r / spacing).asin();
        let axis = dv.atan2(du);
        let phi = axis + alpha;
        let (c, s) = (phi.cos(), phi.sin());
        // Unit normal of the line pointing away from `clipped`.
        let mut m = [-s, c];
        if m[0] * du + m[1] * dv > 0.0 {
            m = [s, -c];
        }
        let depth = 1.5 * r;
        let along = 0.5 * spacing;
        let strip = Shape::Box {
            centre: PixelPoint::new(
                half.u + along * c + depth * m[0],
                half.v + along * s + depth * m[1],
            ),
            half: [along + 2.0 * r, depth],
            angle: phi,
        };
        strip.paint(&mut frame.image, OCCLUDER_BGR[1]);
        let robots = detector.detect(&frame.image).unwrap().robots;
        let Some(d) = robots
            .iter()
            .find(|d| d.pose.position().distance(&t.pose.position()) < MATCH_MM)
        else {
            continue;
        };
        found += 1;
        let e = [
            d.pose.x_mm - t.pose.x_mm,
            d.pose.y_mm - t.pose.y_mm,
            padtrack_geometry::wrap_angle(d.pose.theta_rad - t.pose.theta_rad),
        ];
        let nees = common::room::nees_of(e, &d.covariance).expect("positive definite");
        worst_nees = worst_nees.max(nees);
        nees_sum += nees;
        worst_mm = worst_mm.max(e[0].hypot(e[1]));
    }
    let mean_nees = nees_sum / f64::from(found.max(1));
    println!(
        "strip: found {found}/{STRIP_SCENES}, worst error {worst_mm:.3} mm, mean NEES {mean_nees:.2}, worst {worst_nees:.2}"
    );
    assert!(
        found as f64 >= PARTIAL_MIN_RECALL * STRIP_SCENES as f64,
        "found {found} of {STRIP_SCENES}"
    );
    assert!(worst_mm <= PARTIAL_GOOD_MM, "worst error {worst_mm} mm");
    assert!(worst_nees <= NEES_999, "worst NEES {worst_nees}");
    assert!(mean_nees <= STRIP_MAX_MEAN_NEES, "mean NEES {mean_nees}");
}
