//! Unit tests of the whole detector on rendered scenes.

use padtrack_geometry::{Camera, Distortion, LensModel, PadGeometry, wrap_angle};
use padtrack_types::{BedPose, ImageBgr8, PadColour};
use proptest::prelude::*;

use crate::detector::{Detector, DetectorConfig, RobotDetection};
use crate::testimage::{Scene, centres, render};
use crate::tracker::{Tracker, TrackerConfig};

fn paper_detector() -> Detector {
    Detector::new(
        Camera::default(),
        PadGeometry::default(),
        DetectorConfig::default(),
    )
    .unwrap()
}

fn wide_lens_camera() -> Camera {
    Camera {
        lens: Some(
            LensModel::new(
                760.0,
                760.0,
                384.0,
                288.0,
                Distortion::PlumbBob([-0.28, 0.09, 0.0, 0.0, 0.0]),
            )
            .unwrap(),
        ),
        ..Camera::default()
    }
}

fn nearest<'a>(found: &'a [RobotDetection], truth: &BedPose) -> &'a RobotDetection {
    found
        .iter()
        .min_by(|a, b| {
            a.pose
                .position()
                .distance(&truth.position())
                .total_cmp(&b.pose.position().distance(&truth.position()))
        })
        .expect("at least one robot")
}

/// Asserts one detection per truth pose within the given errors.
fn assert_matches(found: &[RobotDetection], truth: &[BedPose], pos_mm: f64, theta_rad: f64) {
    assert_eq!(found.len(), truth.len(), "found {found:#?}");
    let pad = PadGeometry::default();
    for t in truth {
        let d = nearest(found, t);
        let err = d.pose.position().distance(&t.position());
        let dtheta = wrap_angle(d.pose.theta_rad - t.theta_rad).abs();
        assert!(err < pos_mm, "position error {err} mm for {t:?}: {d:?}");
        assert!(dtheta < theta_rad, "heading error {dtheta} rad for {t:?}");
        let (y, b) = centres(t, &pad);
        assert!(
            d.yellow_mm.distance(&y) < 5.0 && d.blue_mm.distance(&b) < 5.0,
            "cross-paired"
        );
    }
}

fn four_robots() -> Vec<BedPose> {
    vec![
        BedPose::new(400.0, 300.0, 0.3),
        BedPose::new(1300.0, 900.0, -2.0),
        BedPose::new(2000.0, 1400.0, 3.1),
        BedPose::new(700.0, 1500.0, 1.57),
    ]
}

#[test]
fn finds_four_robots_precisely() {
    let det = paper_detector();
    let pad = PadGeometry::default();
    let scene = Scene {
        robots: four_robots(),
        ..Scene::default()
    };
    let image = render(det.camera(), &pad, &scene);
    let frame = det.detect(&image).unwrap();
    assert_matches(&frame.robots, &scene.robots, 0.15, 0.004);
    for r in &frame.robots {
        assert!(
            r.position_sigma_mm > 0.0 && r.position_sigma_mm < 0.2,
            "{r:?}"
        );
        assert!(r.quality > 0.5);
        assert_eq!(r.pad.yellow.colour, PadColour::Yellow);
    }
}

#[test]
fn portable_loops_measure_what_the_eight_lane_loops_do() {
    // On a CPU without AVX2 both runs take the portable loops and agree
    // exactly; with it they differ by the fused multiply-adds' rounding.
    const SAME_MM: f64 = 1e-4;
    const SAME_RAD: f64 = 1e-5;
    let camera = wide_lens_camera();
    let pad = PadGeometry::default();
    let det = Detector::new(camera, pad, DetectorConfig::default()).unwrap();
    let scene = Scene {
        robots: four_robots(),
        vignetting: 0.35,
        ..Scene::default()
    };
    let image = render(&camera, &pad, &scene);
    let fast = det.detect(&image).unwrap();
    crate::lanes::PORTABLE_ONLY.with(|p| p.set(true));
    let portable = det.detect(&image);
    crate::lanes::PORTABLE_ONLY.with(|p| p.set(false));
    let portable = portable.unwrap();
    assert_eq!(fast.robots.len(), scene.robots.len());
    assert_eq!(portable.robots.len(), fast.robots.len());
    for (a, b) in fast.robots.iter().zip(&portable.robots) {
        let d = a.pose.position().distance(&b.pose.position());
        assert!(d < SAME_MM, "{d} mm: {a:?} {b:?}");
        assert!(wrap_angle(a.pose.theta_rad - b.pose.theta_rad).abs() < SAME_RAD);
        let ds = (a.position_sigma_mm - b.position_sigma_mm).abs();
        assert!(ds < 1e-3 * a.position_sigma_mm, "sigma {ds}");
    }
}

#[test]
fn lens_margins_are_unbiased() {
    let camera = wide_lens_camera();
    let pad = PadGeometry::default();
    let det = Detector::new(camera, pad, DetectorConfig::default()).unwrap();
    // Robots near the corners, where barrel distortion is strongest.
    let corner = |u: f64, v: f64, theta: f64| {
        let p = camera
            .raw_to_bed(padtrack_types::PixelPoint::new(u, v))
            .unwrap();
        BedPose::new(p.x_mm, p.y_mm, theta)
    };
    let robots = vec![
        corner(60.0, 60.0, 0.4),
        corner(700.0, 520.0, 2.5),
        corner(60.0, 500.0, -1.0),
    ];
    let scene = Scene {
        robots: robots.clone(),
        noise_sigma: 0.0,
        ..Scene::default()
    };
    let image = render(&camera, &pad, &scene);
    let frame = det.detect(&image).unwrap();
    assert_matches(&frame.robots, &robots, 0.1, 0.003);
}

#[test]
fn brightness_and_vignetting_change_nothing() {
    let det = paper_detector();
    let pad = PadGeometry::default();
    for (brightness, vignetting) in [(0.7, 0.0), (1.3, 0.0), (1.0, 0.35), (0.7, 0.35)] {
        let scene = Scene {
            robots: four_robots(),
            brightness,
            vignetting,
            ..Scene::default()
        };
        let image = render(det.camera(), &pad, &scene);
        let frame = det.detect(&image).unwrap();
        assert_matches(&frame.robots, &scene.robots, 0.2, 0.005);
    }
}

#[test]
fn side_by_side_robots_never_cross_pair() {
    let det = paper_detector();
    let pad = PadGeometry::default();
    // Bodies 170 mm wide, 10 mm apart, pads parallel.
    let robots = vec![
        BedPose::new(1000.0, 800.0, 0.0),
        BedPose::new(1000.0, 980.0, 0.0),
    ];
    let scene = Scene {
        robots: robots.clone(),
        ..Scene::default()
    };
    let image = render(det.camera(), &pad, &scene);
    assert_matches(&det.detect(&image).unwrap().robots, &robots, 0.2, 0.005);
}

#[test]
fn clutter_and_lone_circles_make_no_robot() {
    let det = paper_detector();
    let pad = PadGeometry::default();
    let scene = Scene {
        robots: vec![BedPose::new(1200.0, 900.0, 1.0)],
        discs: vec![
            // A lone yellow disc of the right size, a big blue disc, a small one.
            (
                padtrack_types::BedPoint::new(300.0, 300.0),
                32.5,
                crate::testimage::YELLOW_BGR,
            ),
            (
                padtrack_types::BedPoint::new(2000.0, 400.0),
                60.0,
                crate::testimage::BLUE_BGR,
            ),
            (
                padtrack_types::BedPoint::new(1800.0, 1400.0),
                15.0,
                crate::testimage::BLUE_BGR,
            ),
        ],
        ..Scene::default()
    };
    let image = render(det.camera(), &pad, &scene);
    let frame = det.detect(&image).unwrap();
    assert_matches(&frame.robots, &scene.robots, 0.2, 0.005);
}

#[test]
fn pad_cut_by_the_border_is_not_reported() {
    let det = paper_detector();
    let pad = PadGeometry::default();
    // Yellow circle half outside the left edge.
    let robots = vec![
        BedPose::new(10.0, 900.0, std::f64::consts::PI),
        BedPose::new(1200.0, 900.0, 0.0),
    ];
    let scene = Scene {
        robots,
        ..Scene::default()
    };
    let image = render(det.camera(), &pad, &scene);
    let frame = det.detect(&image).unwrap();
    assert_eq!(frame.robots.len(), 1);
    assert!((frame.robots[0].pose.x_mm - 1200.0).abs() < 1.0);
}

#[test]
fn blank_and_noise_frames_have_no_robot() {
    let det = paper_detector();
    let black = ImageBgr8::new(768, 576);
    let white = ImageBgr8::from_bytes(768, 576, vec![255; 768 * 576 * 3]).unwrap();
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let noise = ImageBgr8::from_bytes(
        768,
        576,
        (0..768 * 576 * 3).map(|_| rng.random::<u8>()).collect(),
    )
    .unwrap();
    for image in [black, white, noise] {
        assert!(det.detect(&image).unwrap().robots.is_empty());
    }
}

#[test]
fn wrong_image_size_is_an_error() {
    let det = paper_detector();
    let msg = det
        .detect(&ImageBgr8::new(640, 480))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("640x480") && msg.contains("768x576"), "{msg}");
    // An image whose bytes do not match its size cannot reach the detector:
    // it cannot be built.
    assert!(ImageBgr8::from_bytes(768, 576, vec![0; 10]).is_err());
}

#[test]
fn tracker_keeps_ids_through_a_gap_and_gives_new_ids_to_new_robots() {
    let det = paper_detector();
    let pad = PadGeometry::default();
    let config = TrackerConfig {
        full_frame_every: 3,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(config, &[]).unwrap();
    let frame_ns = 40_000_000u64;
    let mut first_ids = Vec::new();
    let mut newcomer = None;
    for k in 0..14u64 {
        let t = k as f64 * 0.04;
        let mut robots = vec![
            BedPose::new(500.0 + 200.0 * t, 500.0, 0.0),
            BedPose::new(1500.0, 800.0 + 150.0 * t, 1.5),
        ];
        // Robot 2 vanishes for frames 4..8 (0.16 s); a third enters at 9.
        if (4..8).contains(&k) {
            robots.pop();
        }
        if k >= 9 {
            robots.push(BedPose::new(2000.0, 300.0, -1.0));
        }
        let scene = Scene {
            robots: robots.clone(),
            seed: k,
            ..Scene::default()
        };
        let image = render(det.camera(), &pad, &scene);
        let step = tracker.process(&det, &image, k * frame_ns).unwrap();
        let id_of = |truth: &BedPose| {
            step.robots
                .iter()
                .find(|r| r.detection.pose.position().distance(&truth.position()) < 1.0)
                .map(|r| r.id)
        };
        let ids: Vec<_> = robots.iter().map(id_of).collect();
        assert!(ids[0].is_some(), "robot 1 tracked in frame {k}");
        if k == 0 {
            first_ids = vec![ids[0].unwrap(), ids[1].unwrap()];
        }
        assert_eq!(ids[0], Some(first_ids[0]), "frame {k}");
        if !(4..8).contains(&k) {
            assert_eq!(
                ids[1],
                Some(first_ids[1]),
                "robot 2 keeps its id, frame {k}"
            );
        }
        if k >= 9 {
            // A newcomer is seen at the latest at the next periodic full frame.
            if let Some(id) = ids[2] {
                assert!(!first_ids.contains(&id));
                assert!(newcomer.is_none_or(|n| n == id), "newcomer keeps its id");
                newcomer = Some(id);
            } else {
                assert!(
                    k < 9 + u64::from(config.full_frame_every),
                    "newcomer unseen in frame {k}"
                );
            }
        }
        assert!(step.robots.len() <= robots.len());
    }
    assert!(newcomer.is_some());
}

#[test]
fn tracker_drops_ids_after_keep_time() {
    let det = paper_detector();
    let pad = PadGeometry::default();
    let config = TrackerConfig {
        keep_lost_ns: 100_000_000,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(config, &[]).unwrap();
    let scene = Scene {
        robots: vec![BedPose::new(800.0, 800.0, 0.0)],
        ..Scene::default()
    };
    let image = render(det.camera(), &pad, &scene);
    let empty = render(det.camera(), &pad, &Scene::default());
    let a = tracker.process(&det, &image, 0).unwrap().robots[0].id;
    assert!(
        tracker
            .process(&det, &empty, 50_000_000)
            .unwrap()
            .robots
            .is_empty()
    );
    let b = tracker.process(&det, &image, 90_000_000).unwrap().robots[0].id;
    assert_eq!(a, b, "back within the keep time");
    assert!(
        tracker
            .process(&det, &empty, 100_000_000)
            .unwrap()
            .robots
            .is_empty()
    );
    let c = tracker.process(&det, &image, 300_000_000).unwrap().robots[0].id;
    assert_ne!(a, c, "gone longer than the keep time: a new id");
}

/// Renders one robot driving along +x at 200 mm/s, hidden in the frames
/// whose time is in `hidden_s`, and tracks it at 25 Hz for `frames` frames.
fn track_with_occlusion(
    hidden_s: std::ops::Range<f64>,
    frames: u64,
) -> Vec<(f64, crate::tracker::TrackStep)> {
    let det = paper_detector();
    let pad = PadGeometry::default();
    let mut tracker = Tracker::new(TrackerConfig::default(), &[]).unwrap();
    let frame_ns = 40_000_000u64;
    (0..frames)
        .map(|k| {
            let t = k as f64 * 0.04;
            let robots = if hidden_s.contains(&t) {
                Vec::new()
            } else {
                vec![BedPose::new(600.0 + 200.0 * t, 700.0, 0.0)]
            };
            let scene = Scene {
                robots,
                seed: k,
                ..Scene::default()
            };
            let image = render(det.camera(), &pad, &scene);
            (t, tracker.process(&det, &image, k * frame_ns).unwrap())
        })
        .collect()
}

/// Issue 16: a robot hidden for 0.3 s keeps its id, and in between it is
/// published as a prediction (never as a measurement) whose covariance
/// grows frame by frame and still covers where the robot really is.
#[test]
fn a_robot_occluded_for_0_3_s_is_coasted_with_a_growing_covariance() {
    let steps = track_with_occlusion(0.39..0.69, 26);
    let id = steps[0].1.robots[0].id;
    let mut last_variance = 0.0;
    let mut coasted_frames = 0;
    for (t, step) in &steps {
        let hidden = (0.39..0.69).contains(t);
        if hidden {
            assert!(step.robots.is_empty(), "no measurement at {t} s");
            assert_eq!(step.coasted.len(), 1, "coasted at {t} s");
            let c = &step.coasted[0];
            assert_eq!(c.id, id);
            let pose = c.to_robot_pose(0);
            assert!(pose.predicted && pose.covariance.is_some_and(|m| m.is_valid()));
            let variance = c.covariance.0[0][0];
            assert!(variance > last_variance, "variance grows at {t} s");
            last_variance = variance;
            // The robot really drives on at constant velocity: the
            // prediction is within three of its σ (and a few mm).
            let truth_x = 600.0 + 200.0 * t;
            let error = (c.pose.x_mm - truth_x).hypot(c.pose.y_mm - 700.0);
            assert!(error < 5.0, "prediction {error} mm off at {t} s");
            assert!(
                error < 3.0 * variance.sqrt() + 0.5,
                "σ covers the error at {t} s"
            );
            coasted_frames += 1;
        } else {
            assert_eq!(step.robots.len(), 1, "seen at {t} s");
            assert_eq!(step.robots[0].id, id, "keeps its id at {t} s");
            assert!(step.coasted.is_empty(), "a seen robot is not coasted");
            assert!(!step.robots[0].to_robot_pose(0).predicted);
        }
    }
    assert_eq!(coasted_frames, 8, "hidden from 0.40 s to 0.68 s");
    let measured = steps[0].1.robots[0].detection.covariance.0[0][0];
    assert!(
        last_variance > 100.0 * measured,
        "the covariance grew well beyond a measurement's"
    );
}

/// Issue 16: past the coast time (0.5 s) a hidden robot is no longer
/// published, yet keeps its id within `keep_lost_ns` as before.
#[test]
fn a_robot_gone_for_0_6_s_stops_being_published_after_the_coast_time() {
    let steps = track_with_occlusion(0.19..0.81, 24);
    let id = steps[0].1.robots[0].id;
    let last_seen = 0.16;
    for (t, step) in &steps {
        if (0.19..0.81).contains(t) {
            let unseen_s = t - last_seen;
            let published = !step.coasted.is_empty();
            assert_eq!(
                published,
                unseen_s <= 0.5 + 1e-9,
                "unseen for {unseen_s} s: published {published}"
            );
            assert!(step.robots.is_empty());
        } else {
            assert_eq!(step.robots[0].id, id, "keeps its id at {t} s");
        }
    }
}

/// A robot seen in one frame only has no velocity estimate: it is not
/// coasted (else every robot of a sequence of unrelated frames would leave
/// predictions behind); seen twice, it is.
#[test]
fn only_robots_seen_twice_are_coasted() {
    let det = paper_detector();
    let pad = PadGeometry::default();
    let image = render(
        det.camera(),
        &pad,
        &Scene {
            robots: vec![BedPose::new(800.0, 800.0, 0.0)],
            ..Scene::default()
        },
    );
    let empty = render(det.camera(), &pad, &Scene::default());
    let frame_ns = 40_000_000;
    let mut once = Tracker::new(TrackerConfig::default(), &[]).unwrap();
    once.process(&det, &image, 0).unwrap();
    assert!(
        once.process(&det, &empty, frame_ns)
            .unwrap()
            .coasted
            .is_empty()
    );
    let mut twice = Tracker::new(TrackerConfig::default(), &[]).unwrap();
    twice.process(&det, &image, 0).unwrap();
    twice.process(&det, &image, frame_ns).unwrap();
    assert_eq!(
        twice
            .process(&det, &empty, 2 * frame_ns)
            .unwrap()
            .coasted
            .len(),
        1
    );
}

#[test]
fn coasting_can_be_switched_off() {
    let det = paper_detector();
    let pad = PadGeometry::default();
    let config = TrackerConfig {
        coast_ns: 0,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(config, &[]).unwrap();
    let scene = Scene {
        robots: vec![BedPose::new(800.0, 800.0, 0.0)],
        ..Scene::default()
    };
    let image = render(det.camera(), &pad, &scene);
    let empty = render(det.camera(), &pad, &Scene::default());
    assert_eq!(tracker.process(&det, &image, 0).unwrap().robots.len(), 1);
    let step = tracker.process(&det, &empty, 40_000_000).unwrap();
    assert!(step.robots.is_empty() && step.coasted.is_empty());
    let bad = TrackerConfig {
        max_acceleration_mm_per_s2: f64::NAN,
        ..TrackerConfig::default()
    };
    let message = Tracker::new(bad, &[]).unwrap_err().to_string();
    assert!(message.contains("max_acceleration_mm_per_s2"), "{message}");
}

#[test]
fn named_robots_take_their_names_by_start_position() {
    use padtrack_geometry::RobotSpec;
    use padtrack_types::BedPoint;
    let det = paper_detector();
    let pad = PadGeometry::default();
    let specs = [
        RobotSpec {
            name: "alpha".into(),
            start: Some(BedPoint::new(1500.0, 800.0)),
        },
        RobotSpec {
            name: "beta".into(),
            start: Some(BedPoint::new(500.0, 500.0)),
        },
    ];
    let mut tracker = Tracker::new(TrackerConfig::default(), &specs).unwrap();
    let scene = Scene {
        robots: vec![
            BedPose::new(510.0, 490.0, 0.0),
            BedPose::new(1490.0, 810.0, 1.0),
        ],
        ..Scene::default()
    };
    let image = render(det.camera(), &pad, &scene);
    let step = tracker.process(&det, &image, 0).unwrap();
    assert_eq!(step.robots.len(), 2);
    let by_x = |x: f64| {
        step.robots
            .iter()
            .find(|r| (r.detection.pose.x_mm - x).abs() < 20.0)
            .unwrap()
    };
    assert_eq!(by_x(510.0).name.as_deref(), Some("beta"));
    assert_eq!(by_x(510.0).id.0, 2);
    assert_eq!(by_x(1490.0).name.as_deref(), Some("alpha"));
}

#[test]
fn roi_tracking_matches_full_frame() {
    let det = paper_detector();
    let pad = PadGeometry::default();
    let mut tracker = Tracker::new(TrackerConfig::default(), &[]).unwrap();
    let mut roi_frames = 0;
    for k in 0..6u64 {
        let t = k as f64 * 0.04;
        let robots: Vec<BedPose> = four_robots()
            .into_iter()
            .map(|p| {
                BedPose::new(
                    p.x_mm + 250.0 * t * p.theta_rad.cos(),
                    p.y_mm + 250.0 * t * p.theta_rad.sin(),
                    p.theta_rad,
                )
            })
            .collect();
        let scene = Scene {
            robots: robots.clone(),
            seed: 100 + k,
            ..Scene::default()
        };
        let image = render(det.camera(), &pad, &scene);
        let step = tracker.process(&det, &image, k * 40_000_000).unwrap();
        roi_frames += usize::from(!step.full_frame);
        let full = det.detect(&image).unwrap();
        assert_eq!(step.robots.len(), 4);
        for r in &step.robots {
            let f = nearest(&full.robots, &r.detection.pose);
            assert!(
                f.pose.position().distance(&r.detection.pose.position()) < 0.02,
                "frame {k}"
            );
        }
    }
    assert!(roi_frames >= 4, "ROI mode used in {roi_frames} of 6 frames");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn random_images_never_panic(seed in any::<u64>(), blocky in any::<bool>()) {
        use rand::{RngExt, SeedableRng};
        let det = paper_detector();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut image = ImageBgr8::new(768, 576);
        if blocky {
            // Random coloured rectangles: runs, edges and plateaus.
            for _ in 0..40 {
                let (u0, v0) = (rng.random_range(0..768usize), rng.random_range(0..576usize));
                let (du, dv) = (rng.random_range(1..120usize), rng.random_range(1..120usize));
                let c: [u8; 3] = rng.random();
                for v in v0..(v0 + dv).min(576) {
                    for u in u0..(u0 + du).min(768) {
                        image.data_mut()[3 * (v * 768 + u)..3 * (v * 768 + u) + 3].copy_from_slice(&c);
                    }
                }
            }
        } else {
            rng.fill(image.data_mut());
        }
        let frame = det.detect(&image).unwrap();
        prop_assert!(frame.seeds <= det.config().max_seeds);
        let mut tracker = Tracker::new(TrackerConfig::default(), &[]).unwrap();
        tracker.process(&det, &image, 0).unwrap();
    }
}

#[test]
fn roi_tracking_of_still_robots_reuses_levels_and_matches_full_frame() {
    let det = paper_detector();
    let pad = PadGeometry::default();
    let mut tracker = Tracker::new(TrackerConfig::default(), &[]).unwrap();
    let mut reused = 0;
    let mut previous: Vec<[padtrack_types::PixelPoint; 2]> = Vec::new();
    for k in 0..6u64 {
        // 0.1 mm per frame: well inside the reuse radius.
        let robots: Vec<BedPose> = four_robots()
            .into_iter()
            .map(|p| BedPose::new(p.x_mm + 0.1 * k as f64, p.y_mm, p.theta_rad))
            .collect();
        let scene = Scene {
            robots,
            seed: 300 + k,
            ..Scene::default()
        };
        let image = render(det.camera(), &pad, &scene);
        let step = tracker.process(&det, &image, k * 2_000_000).unwrap();
        let full = det.detect(&image).unwrap();
        assert_eq!(step.robots.len(), 4);
        let levels: Vec<_> = step
            .robots
            .iter()
            .map(|r| r.detection.levels.map(|l| l.measured_at()))
            .collect();
        if !step.full_frame {
            reused += levels.iter().filter(|l| previous.contains(l)).count();
        }
        previous = levels;
        for r in &step.robots {
            let f = nearest(&full.robots, &r.detection.pose);
            assert!(
                f.pose.position().distance(&r.detection.pose.position()) < 0.02,
                "frame {k}"
            );
            assert!((f.pose.theta_rad - r.detection.pose.theta_rad).abs() < 1e-3);
        }
    }
    assert!(reused >= 16, "levels reused for {reused} robot-frames");
}

#[test]
fn a_frame_full_of_pads_reports_at_most_max_robots_per_frame() {
    use crate::detector::{MAX_CIRCLES_PER_FRAME, MAX_SEEDS_PER_FRAME};
    use crate::testimage::{BLUE_BGR, YELLOW_BGR};
    use padtrack_types::{BedPoint, MAX_ROBOTS_PER_FRAME};
    let det = Detector::new(
        Camera::default(),
        PadGeometry::default(),
        DetectorConfig {
            max_seeds: MAX_SEEDS_PER_FRAME,
            ..DetectorConfig::default()
        },
    )
    .unwrap();
    let pad = PadGeometry::default();
    let camera = *det.camera();
    // 16 × 19 = 304 bare pads (no robot bodies), more than a frame may
    // hold, painted with hard edges (the test renderer is too slow for
    // six hundred discs).
    let radius = 0.5 * pad.circle_diameter_mm;
    let mut image = ImageBgr8::new(camera.width, camera.height);
    for px in image.data_mut().chunks_exact_mut(3) {
        px.copy_from_slice(&[120, 160, 190]);
    }
    let mut discs = 0;
    let mut paint = |centre: BedPoint, bgr: [f64; 3]| {
        let c = camera.bed_to_raw(centre).unwrap();
        let reach = (radius / 3.0).ceil() as i64 + 2;
        for v in (c.v.round() as i64 - reach)..=(c.v.round() as i64 + reach) {
            for u in (c.u.round() as i64 - reach)..=(c.u.round() as i64 + reach) {
                let bed = camera
                    .raw_to_bed(padtrack_types::PixelPoint::new(u as f64, v as f64))
                    .unwrap();
                if (0..768).contains(&u) && (0..576).contains(&v) && bed.distance(&centre) <= radius
                {
                    let i = 3 * (v as usize * 768 + u as usize);
                    for (k, &x) in bgr.iter().enumerate() {
                        image.data_mut()[i + k] = x as u8;
                    }
                }
            }
        }
        discs += 1;
    };
    for i in 0..16 {
        for j in 0..19 {
            let (x, y) = (100.0 + 150.0 * f64::from(i), 60.0 + 95.0 * f64::from(j));
            let half = 0.5 * pad.centre_distance_mm;
            paint(BedPoint::new(x + half, y), YELLOW_BGR);
            paint(BedPoint::new(x - half, y), BLUE_BGR);
        }
    }
    assert!(discs > MAX_CIRCLES_PER_FRAME);
    let frame = det.detect(&image).unwrap();
    assert!(frame.truncated, "{} circles", frame.circles.len());
    assert_eq!(frame.circles.len(), MAX_CIRCLES_PER_FRAME);
    assert!(frame.robots.len() <= MAX_ROBOTS_PER_FRAME);
    // Most of what was kept is paired: the cap, not the detector, limited it.
    assert!(
        frame.robots.len() > MAX_ROBOTS_PER_FRAME / 2,
        "{}",
        frame.robots.len()
    );
    // A seed budget beyond the limit is refused by name.
    let msg = det
        .with_config(DetectorConfig {
            max_seeds: MAX_SEEDS_PER_FRAME + 1,
            ..DetectorConfig::default()
        })
        .unwrap_err()
        .to_string();
    assert!(msg.contains("max_seeds"), "{msg}");
}

#[test]
fn tracks_stay_bounded_however_many_robots_come_and_go() {
    use crate::tracker::MAX_TRACKS;
    let det = paper_detector();
    let pad = PadGeometry::default();
    let scene = Scene {
        robots: vec![BedPose::new(800.0, 800.0, 0.0)],
        ..Scene::default()
    };
    let one = det
        .detect(&render(det.camera(), &pad, &scene))
        .unwrap()
        .robots[0];
    // Keep lost tracks (almost) forever; every frame 200 robots appear far
    // from all earlier ones.
    let mut tracker = Tracker::new(
        TrackerConfig {
            keep_lost_ns: u64::MAX,
            ..TrackerConfig::default()
        },
        &[],
    )
    .unwrap();
    for frame in 0..5u32 {
        let detections: Vec<RobotDetection> = (0..200u32)
            .map(|i| {
                let mut d = one;
                d.pose.x_mm = 1e5 * f64::from(frame) + 1000.0 * f64::from(i);
                d
            })
            .collect();
        let robots = tracker.update(&detections, u64::from(frame) * 1_000_000);
        assert_eq!(
            robots.len(),
            200,
            "every detection of the frame is reported"
        );
        assert!(tracker.track_ids().len() <= MAX_TRACKS);
    }
    assert_eq!(tracker.track_ids().len(), MAX_TRACKS);
}
