//! The real-room measurement of issue 16 on padtrack-sim's own frames:
//! per condition (clean, colour cast with a 2:1 gradient, cast drift over
//! minutes, glare over 0.4–15 % of a circle, occlusion of 30–70 %, border
//! cuts leaving 14–85 %, motion blur of 3–8 px, defocus, both) a small
//! seeded set of robots through padtrack-vision's `Detector`, reported as
//! found / false / position RMS / max error / heading flips / partial
//! recall:
//!
//! ```text
//! cargo test -p padtrack-vision --test real_room -- --nocapture
//! PADTRACK_REAL_ROOM_SCALE=30 cargo test -p padtrack-vision --test real_room -- --nocapture --include-ignored
//! ```
//!
//! `real_room_table` asserts what holds today and must hold forever: no
//! false robot and no heading flip under any condition, and the clean
//! accuracy. Issue 16's targets per condition are the `*_target` tests; the
//! cast targets run the frames in order through one `ColourFollower` (the
//! colour model that follows the light, as the daemon's tracker does) and
//! print the fixed model's row beside it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::sync::Arc;

use common::room::{
    HEADING_FLIP_RAD, PARTIAL_MIN_VISIBLE, PARTIAL_WITHIN_MM, RoomStats, border_frames,
    driving_frames, nees_of, scale, still_frames,
};
use common::{SimFrame, realistic_camera};
use padtrack_geometry::PadGeometry;
use padtrack_sim::render::PixelMap;
use padtrack_sim::{
    ColourCast, GlareOptions, LightGradient, OccluderColour, OccluderShape, OcclusionOptions,
    RenderConfig,
};
use padtrack_types::PoseCovariance;
use padtrack_vision::{ColourFollower, Detector, DetectorConfig};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Clean frames: the accuracy regression's bounds (tests/accuracy.rs).
const CLEAN_MAX_POSITION_RMS_MM: f64 = 0.05;
const CLEAN_MAX_POSITION_ERROR_MM: f64 = 0.25;
/// Casts up to ±25 % per channel, a 2:1 gradient, drift over minutes:
/// every robot found (issue 16, "a colour model that follows the light").
const CAST_MIN_RECALL: f64 = 1.0;
/// Glare over up to 15 % of a circle costs no recall and at most 0.2 mm.
const GLARE_MIN_RECALL: f64 = 1.0;
const GLARE_MAX_POSITION_ERROR_MM: f64 = 0.2;
/// Partial circles (occluded or cut by the border): with each circle at
/// least half visible, at least 90 % reported within 2 mm.
const PARTIAL_MIN_HALF_VISIBLE_RECALL: f64 = 0.9;
/// Partial circles: never a reported pose more than 5 mm off.
const PARTIAL_MAX_POSITION_ERROR_MM: f64 = 5.0;
/// Motion blur of 3–8 px and defocus (σ 1.5–2 px): every robot found,
/// within this RMS (issue 16 measured 0.14 mm under blur and 0.24 mm under
/// defocus on frames rendered independently; must not regress).
const BLUR_MIN_RECALL: f64 = 1.0;
const BLUR_MAX_POSITION_RMS_MM: f64 = 0.3;

/// Mean NEES of (x, y, θ) over the realistic profile (issue 16: an honest
/// covariance has mean 3, the χ² with 3 degrees of freedom).
const REALISTIC_NEES_RANGE: [f64; 2] = [2.5, 3.5];
/// Mean NEES on each hard condition.
const HARD_NEES_RANGE: [f64; 2] = [2.0, 4.0];
/// Normal samples of the χ² check of the NEES computation.
const CHI_SQUARE_SAMPLES: usize = 20_000;
/// Kolmogorov–Smirnov critical distance at the 0.1 % level, times √n.
const KS_CRITICAL_SQRT_N: f64 = 1.95;

/// Robots per frame of the still scenes.
const ROBOTS_PER_FRAME: usize = 6;
/// Casts of the cast + gradient condition (B, G, R): warm, cool, green,
/// magenta, all at the ±25 % limit.
const CASTS_BGR: [[f64; 3]; 4] = [
    [0.8, 1.0, 1.25],
    [1.25, 1.0, 0.8],
    [0.8, 1.25, 0.8],
    [1.25, 0.75, 1.25],
];
/// Drift period of the cast drift condition, s (minutes).
const DRIFT_PERIOD_S: f64 = 240.0;
/// Frames of the cast drift condition per scale unit (8 frames over the
/// period: the cast moves by up to 0.16 per channel between frames).
const DRIFT_FRAMES: usize = 8;
/// Capture interval given to the colour model between the still scenes,
/// ns (their renders carry no time).
const STILL_INTERVAL_NS: u64 = 1_000_000_000;
/// Clean-frame accuracy through the colour model that follows the light
/// (must match the fixed model's, tests/accuracy.rs).
const CAST_MAX_POSITION_RMS_MM: f64 = 0.06;
/// Largest position error under casts and gradients, mm.
const CAST_MAX_POSITION_ERROR_MM: f64 = 0.3;
/// Exposures of the motion-blur condition, ns: 3.1, 5 and 7.8 px of smear
/// at 0.1 m/s.
const BLUR_EXPOSURES_NS: [u64; 3] = [100_000_000, 160_000_000, 250_000_000];
/// Lens blur σ of the defocus condition, px (the realistic profile's is
/// 0.8 px; at 3 px the two circles, 3 px apart, blur into each other).
const DEFOCUS_SIGMAS_PX: [f64; 2] = [1.5, 2.0];
/// Lens blur σ of the motion blur + defocus condition, px.
const BLUR_AND_DEFOCUS_SIGMA_PX: f64 = 2.0;

/// The conditions, in the table's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Condition {
    Clean,
    Cast,
    Gradient,
    CastGradient,
    CastDrift,
    Glare,
    Occlusion,
    BorderCut,
    MotionBlur,
    Defocus,
    BlurAndDefocus,
}

impl Condition {
    const ALL: [Condition; 11] = [
        Condition::Clean,
        Condition::Cast,
        Condition::Gradient,
        Condition::CastGradient,
        Condition::CastDrift,
        Condition::Glare,
        Condition::Occlusion,
        Condition::BorderCut,
        Condition::MotionBlur,
        Condition::Defocus,
        Condition::BlurAndDefocus,
    ];

    fn name(self) -> &'static str {
        match self {
            Condition::Clean => "clean",
            Condition::Cast => "cast ±25 %",
            Condition::Gradient => "gradient 2:1",
            Condition::CastGradient => "cast ±25% + 2:1 grad",
            Condition::CastDrift => "cast drift 240 s",
            Condition::Glare => "glare 0.4–15 %",
            Condition::Occlusion => "occlusion 30–70 %",
            Condition::BorderCut => "border cut 14–85 %",
            Condition::MotionBlur => "motion blur 3–8 px",
            Condition::Defocus => "defocus σ 1.5–2 px",
            Condition::BlurAndDefocus => "blur 5 px + σ 2 px",
        }
    }

    /// The condition's frames: a few dozen robots × [`scale`].
    fn frames(self, base: &RenderConfig, map: &Arc<PixelMap>) -> Vec<SimFrame> {
        let n = scale();
        let seed = 1600 + self as u64;
        let with = |edit: &dyn Fn(&mut RenderConfig)| {
            let mut config = base.clone();
            edit(&mut config);
            config
        };
        match self {
            Condition::Clean => still_frames(base, map, 6 * n, ROBOTS_PER_FRAME, seed, 0, 0),
            Condition::Cast | Condition::Gradient | Condition::CastGradient => CASTS_BGR
                .iter()
                .enumerate()
                .flat_map(|(i, cast)| {
                    let config = with(&|c| {
                        if self != Condition::Gradient {
                            c.room.cast = Some(ColourCast {
                                gain_bgr: *cast,
                                drift_to_bgr: None,
                                drift_period_s: DRIFT_PERIOD_S,
                            });
                        }
                        if self != Condition::Cast {
                            c.room.gradient = Some(LightGradient {
                                ratio: 2.0,
                                direction_rad: 0.4 + i as f64 * std::f64::consts::FRAC_PI_2,
                            });
                        }
                    });
                    still_frames(&config, map, 2 * n, 5, seed + i as u64, 0, 0)
                })
                .collect(),
            Condition::CastDrift => {
                let config = with(&|c| {
                    c.room.cast = Some(ColourCast {
                        gain_bgr: CASTS_BGR[0],
                        drift_to_bgr: Some(CASTS_BGR[1]),
                        drift_period_s: DRIFT_PERIOD_S,
                    });
                });
                let frames = DRIFT_FRAMES * n;
                let step_ns = (DRIFT_PERIOD_S * 1e9) as u64 / frames as u64;
                still_frames(&config, map, frames, 5, seed, 0, step_ns)
            }
            Condition::Glare => {
                let config = with(&|c| {
                    c.room.glare = Some(GlareOptions {
                        fraction: [0.004, 0.15],
                        level: 300.0,
                        robot_share: 1.0,
                    });
                });
                still_frames(&config, map, 6 * n, ROBOTS_PER_FRAME, seed, 0, 0)
            }
            Condition::Occlusion => {
                let config = with(&|c| {
                    c.room.occlusion = Some(OcclusionOptions {
                        fraction: [0.3, 0.7],
                        shapes: OccluderShape::ALL.to_vec(),
                        colours: OccluderColour::ALL.to_vec(),
                        robot_share: 1.0,
                    });
                });
                still_frames(&config, map, 6 * n, ROBOTS_PER_FRAME, seed, 0, 0)
            }
            Condition::BorderCut => border_frames(base, map, 9 * n, seed, [0.14, 0.85]),
            Condition::MotionBlur => BLUR_EXPOSURES_NS
                .iter()
                .flat_map(|&exposure_ns| {
                    let config = with(&|c| c.exposure_ns = exposure_ns);
                    driving_frames(&config, map, 2 * n, ROBOTS_PER_FRAME, seed + exposure_ns)
                })
                .collect(),
            Condition::Defocus => DEFOCUS_SIGMAS_PX
                .iter()
                .flat_map(|&sigma| {
                    let config = with(&|c| c.blur_sigma_px = sigma);
                    still_frames(&config, map, 3 * n, ROBOTS_PER_FRAME, seed, 0, 0)
                })
                .collect(),
            Condition::BlurAndDefocus => {
                let config = with(&|c| {
                    c.exposure_ns = BLUR_EXPOSURES_NS[1];
                    c.blur_sigma_px = BLUR_AND_DEFOCUS_SIGMA_PX;
                });
                driving_frames(&config, map, 6 * n, ROBOTS_PER_FRAME, seed)
            }
        }
    }
}

/// Renders a condition's frames and runs the detector on them.
fn measure(condition: Condition) -> RoomStats {
    measure_with(condition, false)
}

/// Renders a condition's frames and runs the detector on them, in order,
/// through one colour model that follows the light when `follow` (as the
/// daemon's tracker does on full frames).
fn measure_with(condition: Condition, follow: bool) -> RoomStats {
    let (base, camera) = realistic_camera();
    let map = Arc::new(PixelMap::new(&base.camera));
    let detector = Detector::new(camera, PadGeometry::default(), DetectorConfig::default())
        .expect("valid detector");
    let interval_ns = match condition {
        Condition::CastDrift => (DRIFT_PERIOD_S * 1e9) as u64 / (DRIFT_FRAMES * scale()) as u64,
        _ => STILL_INTERVAL_NS,
    };
    let mut follower = ColourFollower::new();
    let mut stats = RoomStats::default();
    for (k, frame) in condition.frames(&base, &map).into_iter().enumerate() {
        let detections = if follow {
            follower.detect(&detector, &frame.image, k as u64 * interval_ns, 0)
        } else {
            detector.detect(&frame.image)
        }
        .expect("detects");
        stats.add(&frame.robots, &detections.robots);
    }
    stats
}

/// Issue 16's cast target through the colour model that follows the
/// light: every robot found, none false, within the accuracy bounds.
fn assert_cast_target(condition: Condition) {
    let fixed = measure(condition);
    let stats = measure_with(condition, true);
    println!("{}", RoomStats::header());
    println!("{}", fixed.row(&format!("{} (fixed)", condition.name())));
    println!(
        "{}",
        stats.row(&format!("{} (following)", condition.name()))
    );
    assert_never_wrong(condition, &fixed);
    assert_recall(condition, &stats, CAST_MIN_RECALL);
    assert!(
        stats.position_rms_mm() <= CAST_MAX_POSITION_RMS_MM
            && stats.position_max_mm <= CAST_MAX_POSITION_ERROR_MM,
        "{}",
        stats.row(condition.name())
    );
}

/// What must hold under every condition today and forever: no false
/// robot, no heading flip.
fn assert_never_wrong(condition: Condition, stats: &RoomStats) {
    assert_eq!(
        stats.singular_covariances,
        0,
        "a covariance that is not positive definite: {}",
        stats.row(condition.name())
    );
    assert_eq!(stats.false_robots, 0, "{}", stats.row(condition.name()));
    assert_eq!(
        stats.heading_flips,
        0,
        "{} (flip: off by more than {HEADING_FLIP_RAD} rad)",
        stats.row(condition.name())
    );
}

/// Every robot found (the share `min_recall`), none false.
fn assert_recall(condition: Condition, stats: &RoomStats, min_recall: f64) {
    assert_never_wrong(condition, stats);
    assert!(
        stats.recall() >= min_recall,
        "recall {:.3} < {min_recall}: {}",
        stats.recall(),
        stats.row(condition.name())
    );
}

/// Issue 16's covariance target: the mean NEES within `range`.
fn assert_nees(condition: Condition, stats: &RoomStats, range: [f64; 2]) {
    let nees = stats.mean_nees();
    assert!(
        (range[0]..=range[1]).contains(&nees),
        "mean NEES {nees:.2} outside {range:?}: {}",
        stats.row(condition.name())
    );
}

/// Issue 16's partial-circle target: of the robots with each circle at
/// least half visible, `PARTIAL_MIN_HALF_VISIBLE_RECALL` within 2 mm; no
/// reported pose more than 5 mm off.
fn assert_partial_target(condition: Condition, stats: &RoomStats) {
    assert_never_wrong(condition, stats);
    assert!(stats.half_visible > 0, "{}", stats.row(condition.name()));
    assert!(
        stats.half_visible_recall() >= PARTIAL_MIN_HALF_VISIBLE_RECALL,
        "of the robots at least {PARTIAL_MIN_VISIBLE} visible, {:.3} within {PARTIAL_WITHIN_MM} mm: {}",
        stats.half_visible_recall(),
        stats.row(condition.name())
    );
    assert!(
        stats.position_max_mm <= PARTIAL_MAX_POSITION_ERROR_MM,
        "{}",
        stats.row(condition.name())
    );
}

#[test]
fn real_room_table() {
    println!("{}", RoomStats::header());
    let mut all = Vec::new();
    for condition in Condition::ALL {
        let stats = measure(condition);
        println!("{}", stats.row(condition.name()));
        all.push((condition, stats));
    }
    for (condition, stats) in &all {
        assert!(stats.robots > 0, "{condition:?} rendered no robot");
        assert_never_wrong(*condition, stats);
    }
    let clean = &all[0].1;
    assert_recall(Condition::Clean, clean, 1.0);
    assert!(
        clean.position_rms_mm() <= CLEAN_MAX_POSITION_RMS_MM
            && clean.position_max_mm <= CLEAN_MAX_POSITION_ERROR_MM,
        "{}",
        clean.row("clean")
    );
    assert_nees(Condition::Clean, clean, REALISTIC_NEES_RANGE);
}

#[test]
fn cast_and_gradient_target() {
    assert_cast_target(Condition::CastGradient);
}

#[test]
fn cast_target() {
    assert_cast_target(Condition::Cast);
}

#[test]
fn gradient_target() {
    let stats = measure(Condition::Gradient);
    assert_recall(Condition::Gradient, &stats, CAST_MIN_RECALL);
    assert_nees(Condition::Gradient, &stats, HARD_NEES_RANGE);
}

#[test]
fn cast_drift_target() {
    assert_cast_target(Condition::CastDrift);
}

/// The colour model that follows the light changes nothing on clean
/// frames: every robot, the clean accuracy.
#[test]
fn following_the_light_keeps_clean_accuracy() {
    let stats = measure_with(Condition::Clean, true);
    println!("{}", stats.row("clean (following)"));
    assert_recall(Condition::Clean, &stats, 1.0);
    assert!(
        stats.position_rms_mm() <= CLEAN_MAX_POSITION_RMS_MM
            && stats.position_max_mm <= CLEAN_MAX_POSITION_ERROR_MM,
        "{}",
        stats.row("clean (following)")
    );
}

#[test]
fn glare_target() {
    let stats = measure(Condition::Glare);
    assert_recall(Condition::Glare, &stats, GLARE_MIN_RECALL);
    assert!(
        stats.position_max_mm <= GLARE_MAX_POSITION_ERROR_MM,
        "{}",
        stats.row(Condition::Glare.name())
    );
    assert_nees(Condition::Glare, &stats, HARD_NEES_RANGE);
}

#[test]
fn occlusion_target() {
    let stats = measure(Condition::Occlusion);
    assert_partial_target(Condition::Occlusion, &stats);
}

#[test]
fn occlusion_nees_target() {
    let stats = measure(Condition::Occlusion);
    assert_nees(Condition::Occlusion, &stats, HARD_NEES_RANGE);
}

#[test]
fn border_cut_nees_target() {
    let stats = measure(Condition::BorderCut);
    assert_nees(Condition::BorderCut, &stats, HARD_NEES_RANGE);
}

/// The NEES computation (nalgebra's Cholesky solve in `nees_of`) against
/// the χ² distribution of statrs: errors drawn from a known correlated
/// Gaussian (scaled like a pose's: mm and rad) give a mean of 3 and pass
/// a Kolmogorov–Smirnov test against χ²(3); the same errors against a
/// covariance twice too small give a mean of 6.
#[test]
fn nees_of_known_gaussian_errors_is_chi_square_with_three_degrees() {
    // P = L·Lᵀ with cross terms between x, y and θ.
    let l = [[0.2, 0.0, 0.0], [0.05, 0.15, 0.0], [0.001, -0.0005, 0.002]];
    let p = PoseCovariance(std::array::from_fn(|i| {
        std::array::from_fn(|j| (0..3).map(|k| l[i][k] * l[j][k]).sum())
    }));
    let half = PoseCovariance(p.0.map(|row| row.map(|v| 0.5 * v)));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1616);
    let mut values = Vec::with_capacity(CHI_SQUARE_SAMPLES);
    let mut too_small_sum = 0.0;
    for _ in 0..CHI_SQUARE_SAMPLES {
        let z: [f64; 3] = std::array::from_fn(|_| StandardNormal.sample(&mut rng));
        let e: [f64; 3] = std::array::from_fn(|i| (0..3).map(|k| l[i][k] * z[k]).sum());
        values.push(nees_of(e, &p).expect("positive definite"));
        too_small_sum += nees_of(e, &half).expect("positive definite");
    }
    let n = CHI_SQUARE_SAMPLES as f64;
    let mean = values.iter().sum::<f64>() / n;
    // σ of the mean of χ²(3): √(6/n) ≈ 0.017.
    assert!((mean - 3.0).abs() < 0.07, "mean NEES {mean}");
    assert!(
        (too_small_sum / n - 6.0).abs() < 0.14,
        "{}",
        too_small_sum / n
    );
    values.sort_by(f64::total_cmp);
    let chi2 = ChiSquared::new(3.0).expect("valid");
    let ks = values
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let f = chi2.cdf(*v);
            (f - i as f64 / n).abs().max((f - (i + 1) as f64 / n).abs())
        })
        .fold(0.0, f64::max);
    assert!(ks < KS_CRITICAL_SQRT_N / n.sqrt(), "KS distance {ks}");
    // A matrix that is not positive definite has no NEES.
    let singular = PoseCovariance([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
    assert_eq!(nees_of([0.1, 0.1, 0.1], &singular), None);
}

#[test]
fn border_cut_target() {
    let stats = measure(Condition::BorderCut);
    assert_partial_target(Condition::BorderCut, &stats);
}

#[test]
fn motion_blur_target() {
    let stats = measure(Condition::MotionBlur);
    assert_recall(Condition::MotionBlur, &stats, BLUR_MIN_RECALL);
    assert!(
        stats.position_rms_mm() <= BLUR_MAX_POSITION_RMS_MM,
        "{}",
        stats.row(Condition::MotionBlur.name())
    );
    assert_nees(Condition::MotionBlur, &stats, HARD_NEES_RANGE);
}

#[test]
fn defocus_target() {
    let stats = measure(Condition::Defocus);
    assert_recall(Condition::Defocus, &stats, BLUR_MIN_RECALL);
    assert!(
        stats.position_rms_mm() <= BLUR_MAX_POSITION_RMS_MM,
        "{}",
        stats.row(Condition::Defocus.name())
    );
    assert_nees(Condition::Defocus, &stats, HARD_NEES_RANGE);
}

/// Motion blur and defocus together (not one of issue 16's figures): every
/// robot found; the error, about 0.5 mm RMS today, is printed.
#[test]
fn blur_and_defocus_together_lose_no_robot() {
    let stats = measure(Condition::BlurAndDefocus);
    println!("{}", stats.row(Condition::BlurAndDefocus.name()));
    assert_recall(Condition::BlurAndDefocus, &stats, BLUR_MIN_RECALL);
}

/// Highlights of the large end only (10–15 % of a circle), where a
/// highlight's rim, the pad blended with white, once failed the interior
/// test (the circle fell to the partial fit, 1.4 mm off) or, left in the
/// illumination plane's fit, tilted it (a blue circle 0.3–0.5 mm off):
/// every robot found within the glare target. At
/// `PADTRACK_REAL_ROOM_SCALE=4` one robot of 192 was 1.06 mm off (the next
/// test); one is still 0.237 mm off there, its blue circle under a
/// highlight inside the pad, measured whole.
#[test]
fn large_highlights_cost_neither_recall_nor_accuracy() {
    let (base, camera) = realistic_camera();
    let map = Arc::new(PixelMap::new(&base.camera));
    let detector = Detector::new(camera, PadGeometry::default(), DetectorConfig::default())
        .expect("valid detector");
    let config = large_highlights(&base);
    let mut stats = RoomStats::default();
    for frame in still_frames(&config, &map, 8 * scale(), ROBOTS_PER_FRAME, 1690, 0, 0) {
        let detections = detector.detect(&frame.image).expect("detects");
        stats.add(&frame.robots, &detections.robots);
    }
    let row = stats.row("glare 10–15 %");
    println!("{row}");
    assert_recall(Condition::Glare, &stats, GLARE_MIN_RECALL);
    assert!(
        stats.position_max_mm <= GLARE_MAX_POSITION_ERROR_MM,
        "{row}"
    );
}

/// The large-highlight condition: 10–15 % of one circle of every robot.
fn large_highlights(base: &RenderConfig) -> RenderConfig {
    let mut config = base.clone();
    config.room.glare = Some(GlareOptions {
        fraction: [0.10, 0.15],
        level: 300.0,
        robot_share: 1.0,
    });
    config
}

/// Frame of the large-highlight scenes whose blue circle of one robot has a
/// highlight reaching the pad's edge, and along the circle's vertical
/// chord four whitened pixels none of which is near-white (the highlight's
/// edge): the chord's walk stopped there (the pad's colour resumes after
/// them), the coarse stage rejected the circle (Shape) and the partial fit
/// it fell to put the robot 1.06 mm off (at `PADTRACK_REAL_ROOM_SCALE=4`,
/// the 29th frame). Rendered on its own at any scale: the renderer draws
/// its noise and highlights in sequence, so the frames before it are drawn
/// too (rendering is ≈ 1 ms a frame).
const HIGHLIGHT_AT_EDGE_FRAME: usize = 28;

#[test]
fn a_highlight_at_the_pad_edge_keeps_the_circle_whole_and_accurate() {
    let (base, camera) = realistic_camera();
    let map = Arc::new(PixelMap::new(&base.camera));
    let detector = Detector::new(camera, PadGeometry::default(), DetectorConfig::default())
        .expect("valid detector");
    let config = large_highlights(&base);
    let frames = still_frames(
        &config,
        &map,
        HIGHLIGHT_AT_EDGE_FRAME + 1,
        ROBOTS_PER_FRAME,
        1690,
        0,
        0,
    );
    let frame = &frames[HIGHLIGHT_AT_EDGE_FRAME];
    let detections = detector.detect(&frame.image).expect("detects");
    let mut stats = RoomStats::default();
    stats.add(&frame.robots, &detections.robots);
    let row = stats.row("highlight at the pad's edge");
    println!("{row}");
    assert_recall(Condition::Glare, &stats, GLARE_MIN_RECALL);
    assert!(
        stats.position_max_mm <= GLARE_MAX_POSITION_ERROR_MM,
        "{row}"
    );
}
