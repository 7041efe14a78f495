//! The real-room conditions of issue 16: casts, drift, gradients, glare,
//! occluders and border cuts, their truth, and the frames staying
//! byte-identical when every condition is off.

#![allow(clippy::unwrap_used)] // test helpers: a failure is the test failing

use padtrack_sim::render::room::{MAX_CAST_DEVIATION, MAX_GRADIENT_RATIO};
use padtrack_sim::render::{PixelMap, pad_centres};
use padtrack_sim::stepper::Side;
use padtrack_sim::{
    ColourCast, FrameTruth, GlareOptions, LightGradient, Motion, OccluderColour, OccluderShape,
    OcclusionOptions, Placement, Profile, RenderConfig, Renderer, RoomConditions, SceneChange,
    SceneSettings, Scenes, World, WorldConfig, border_cut_poses, quantise_speed, random_poses,
};
use padtrack_types::{BedPose, PadColour, PixelPoint, RobotId, WheelCommand};

const W: usize = 768;
const H: usize = 576;
/// Resolution of the truth's fractions (one grid cell of about 1 800).
const FRACTION_RESOLUTION: f64 = 0.002;

/// FNV-1a, 64 bit: a fingerprint of a frame's bytes.
fn fnv1a(bytes: &[u8]) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    bytes
        .iter()
        .fold(OFFSET, |h, &b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}

fn ideal_flat() -> RenderConfig {
    let mut config = RenderConfig::profile(Profile::Ideal);
    config.floor.contrast = 0.0;
    config
}

fn px(frame: &[u8], u: usize, v: usize, c: usize) -> f64 {
    f64::from(frame[3 * (v * W + u) + c])
}

fn render(
    config: &RenderConfig,
    robots: &[(RobotId, BedPose)],
    t_ns: u64,
    seq: u64,
) -> (Vec<u8>, FrameTruth) {
    let mut renderer = Renderer::new(config.clone(), 5).unwrap();
    let mut frame = vec![0u8; renderer.frame_len()];
    let truth = renderer
        .render_poses(robots, t_ns, seq, &mut frame)
        .unwrap();
    (frame, truth)
}

/// Intensity-weighted centre of channel `c` above `floor_level` within
/// `radius` px of `around`.
fn weighted_centre(
    frame: &[u8],
    c: usize,
    floor_level: f64,
    around: PixelPoint,
    radius: f64,
) -> PixelPoint {
    let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
    let (u0, u1) = (
        (around.u - radius).floor() as usize,
        (around.u + radius).ceil() as usize,
    );
    let (v0, v1) = (
        (around.v - radius).floor() as usize,
        (around.v + radius).ceil() as usize,
    );
    for v in v0..=v1 {
        for u in u0..=u1 {
            if (u as f64 - around.u).hypot(v as f64 - around.v) > radius {
                continue;
            }
            let w = (px(frame, u, v, c) - floor_level).max(0.0);
            sw += w;
            su += w * u as f64;
            sv += w * v as f64;
        }
    }
    PixelPoint::new(su / sw, sv / sw)
}

/// Fingerprints of three frames per profile of a driving scene with clutter.
fn profile_fingerprints() -> Vec<(Profile, u64)> {
    let mut out = Vec::new();
    for profile in Profile::ALL {
        let settings = SceneSettings {
            change: SceneChange::Scripted(Motion::RandomDrive { seed: 4 }),
            robots: 3,
            clutter: 4,
            seed: 9,
            frame_rate_hz: 50.0,
            placement: Placement {
                clearance_mm: 30.0,
                margin_px: 3.0,
            },
            clutter_clearance_mm: 150.0,
        };
        let mut scenes = Scenes::new(
            WorldConfig::default(),
            RenderConfig::profile(profile),
            settings,
        )
        .unwrap();
        let mut frame = vec![0; scenes.frame_len()];
        let mut hash = 0u64;
        for _ in 0..3 {
            scenes.next_frame(&mut frame).unwrap();
            hash = hash.rotate_left(1) ^ fnv1a(&frame);
        }
        out.push((profile, hash));
    }
    out
}

/// Regression for issue 16's options: with every room condition off, each
/// profile renders the frames it rendered before the options existed
/// (fingerprints taken from the renderer at commit 8ec892c).
#[test]
fn frames_are_byte_identical_with_every_condition_off() {
    let before = [
        (Profile::Ideal, 0x3553_fab4_6e89_ee87u64),
        (Profile::Realistic, 0x93fe_907e_3d26_e1e6),
        (Profile::Paper, 0x1c58_7753_ae39_5694),
    ];
    assert!(RenderConfig::profile(Profile::Paper).room.is_off());
    assert_eq!(profile_fingerprints(), before.to_vec());
}

#[test]
fn cast_scales_each_channel_and_drifts_with_capture_time() {
    let gain = [0.8, 1.0, 1.2];
    let to = [1.2, 1.0, 0.8];
    let mut config = ideal_flat();
    config.room.cast = Some(ColourCast {
        gain_bgr: gain,
        drift_to_bgr: Some(to),
        drift_period_s: 120.0,
    });
    let floor = config.floor.light_bgr;
    let mut renderer = Renderer::new(config, 5).unwrap();
    let mut frame = vec![0u8; renderer.frame_len()];
    // t = 0: the first cast; t = T/2: the second; t = T/4: half way.
    for (t_s, want) in [
        (0.0, gain),
        (60.0, to),
        (30.0, [1.0, 1.0, 1.0]),
        (120.0, gain),
    ] {
        renderer
            .render_poses(&[], (t_s * 1e9) as u64, 0, &mut frame)
            .unwrap();
        for c in 0..3 {
            let expected = (floor[c] * want[c]).round().min(255.0);
            assert_eq!(px(&frame, 100, 100, c), expected, "t {t_s} s channel {c}");
        }
    }
}

#[test]
fn gradient_darkens_along_its_direction_by_its_ratio() {
    let mut config = ideal_flat();
    config.floor.light_bgr = [200.0; 3];
    config.room.gradient = Some(LightGradient {
        ratio: MAX_GRADIENT_RATIO,
        direction_rad: 0.0,
    });
    let (frame, _) = render(&config, &[], 0, 0);
    // Bright at u = 0, 1/ratio at u = W − 1, linear between.
    assert_eq!(px(&frame, 0, 300, 1), 200.0);
    assert_eq!(px(&frame, W - 1, 300, 1), 100.0);
    assert_eq!(px(&frame, W - 1, 0, 1), px(&frame, W - 1, H - 1, 1));
    let middle = px(&frame, (W - 1) / 2, 300, 1);
    assert!((middle - 150.0).abs() <= 1.0, "{middle}");
}

#[test]
fn glare_covers_its_fraction_saturates_and_leaves_the_truth_exact() {
    let mut config = ideal_flat();
    config.room.glare = Some(GlareOptions {
        fraction: [0.004, 0.15],
        level: 400.0,
        robot_share: 1.0,
    });
    let poses: Vec<(RobotId, BedPose)> = (0..6)
        .map(|k| {
            let f = f64::from(k);
            (
                RobotId(k),
                BedPose::new(300.0 + 330.0 * f, 500.0 + 150.0 * f, -2.0 + 0.7 * f),
            )
        })
        .collect();
    let (frame, truth) = render(&config, &poses, 0, 3);
    let (_, plain) = render(&ideal_flat(), &poses, 0, 3);
    assert_eq!(truth.highlights.len(), poses.len());
    let r_mm = 0.5 * config.pad.circle_diameter_mm;
    let map = PixelMap::new(&config.camera);
    let mut saturated_px = 0usize;
    for (k, (robot, before)) in truth.robots.iter().zip(&plain.robots).enumerate() {
        // The circle centres do not move.
        assert_eq!(
            (robot.yellow_px, robot.blue_px),
            (before.yellow_px, before.blue_px)
        );
        let glare = truth.highlights.iter().find(|g| g.robot == k).unwrap();
        let [a, b] = glare.semi_axes_mm;
        let fraction = a * b / (r_mm * r_mm);
        assert!((0.004..=0.15).contains(&fraction), "{fraction}");
        let circle = robot.circle(glare.colour);
        assert!(
            (circle.glare - fraction).abs() < FRACTION_RESOLUTION + 0.01 * fraction,
            "{} vs {fraction}",
            circle.glare
        );
        assert_eq!(
            (circle.visible, circle.in_image, circle.occluded),
            (1.0, 1.0, 0.0)
        );
        let other = PadColour::ALL[1 - glare.colour.index()];
        assert!(!robot.circle(other).glared());
        let ppm = map.px_per_mm_at(glare.centre);
        let area_px = std::f64::consts::PI * a * b * ppm * ppm;
        saturated_px += area_px as usize;
    }
    // Saturated pixels (255 in every channel): about the highlights' area.
    let found = (0..W * H)
        .filter(|&i| frame[3 * i..3 * i + 3] == [255, 255, 255])
        .count();
    let wanted = saturated_px as f64;
    assert!(
        (found as f64 - wanted).abs() < 0.25 * wanted + 10.0,
        "{found} vs {wanted}"
    );
}

#[test]
fn occluders_cover_their_fraction_in_every_shape_and_colour() {
    for shape in OccluderShape::ALL {
        for colour in OccluderColour::ALL {
            let mut config = ideal_flat();
            config.room.occlusion = Some(OcclusionOptions {
                fraction: [0.3, 0.7],
                shapes: vec![shape],
                colours: vec![colour],
                robot_share: 1.0,
            });
            let poses = [
                (RobotId(1), BedPose::new(700.0, 600.0, 0.4)),
                (RobotId(2), BedPose::new(1600.0, 1100.0, -2.5)),
            ];
            let (frame, truth) = render(&config, &poses, 0, 7);
            assert_eq!(truth.occluders.len(), 2, "{shape:?}");
            for occluder in &truth.occluders {
                let circle = truth.robots[occluder.robot].circle(occluder.colour);
                assert!(
                    (0.3 - FRACTION_RESOLUTION..=0.7 + FRACTION_RESOLUTION)
                        .contains(&circle.occluded),
                    "{shape:?} {colour:?}: {circle:?}"
                );
                assert!((circle.visible + circle.occluded - 1.0).abs() < 1e-12);
                // A pixel deep inside the occluder and the circle shows the
                // occluder's colour.
                let (yellow, blue) = pad_centres(truth.robots[occluder.robot].pose, &config.pad);
                let centre = if occluder.colour == PadColour::Yellow {
                    yellow
                } else {
                    blue
                };
                let r = 0.5 * config.pad.circle_diameter_mm;
                let deep = (0..400)
                    .map(|k| {
                        let a = f64::from(k) * 0.137;
                        let d = r * f64::from(k % 20) / 20.0;
                        padtrack_types::BedPoint::new(
                            centre.x_mm + d * a.cos(),
                            centre.y_mm + d * a.sin(),
                        )
                    })
                    .find(|p| occluder.item.signed_distance_mm(p.x_mm, p.y_mm) < -8.0)
                    .unwrap();
                let raw = config.camera.bed_to_raw(deep).unwrap();
                let (u, v) = (raw.u.round() as usize, raw.v.round() as usize);
                for c in 0..3 {
                    assert!(
                        (px(&frame, u, v, c) - colour.bgr()[c].round()).abs() <= 1.0,
                        "{shape:?} {colour:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn border_cut_robots_show_the_drawn_fraction_of_one_circle() {
    let config = RenderConfig::profile(Profile::Realistic);
    let mut cut = Vec::new();
    for seed in 0..6 {
        let poses = border_cut_poses(4, seed, &config, [0.14, 0.85]).unwrap();
        let robots: Vec<(RobotId, BedPose)> = poses
            .iter()
            .enumerate()
            .map(|(i, p)| (RobotId(i as u32), *p))
            .collect();
        let (_, truth) = render(&config, &robots, 0, seed);
        for robot in &truth.robots {
            let [y, b] = robot.circles;
            let (outer, inner) = if y.in_image < b.in_image {
                (y, b)
            } else {
                (b, y)
            };
            assert_eq!(inner.in_image, 1.0, "{robot:?}");
            assert!(
                (0.14 - FRACTION_RESOLUTION..=0.85 + FRACTION_RESOLUTION).contains(&outer.in_image),
                "{robot:?}"
            );
            assert!(outer.cut_by_border() && outer.visible == outer.in_image);
            cut.push(outer.in_image);
        }
    }
    // The fractions spread over the range.
    let lo = cut.iter().copied().fold(1.0, f64::min);
    let hi = cut.iter().copied().fold(0.0, f64::max);
    assert!(lo < 0.3 && hi > 0.7, "{lo}..{hi}");
    // A robot seen whole is not cut.
    let poses = random_poses(3, 1, &WorldConfig::default(), &config, 10.0, 4.0).unwrap();
    let robots: Vec<(RobotId, BedPose)> = poses.iter().map(|p| (RobotId(0), *p)).collect();
    let (_, truth) = render(&config, &robots, 0, 0);
    assert!(truth.robots.iter().all(|r| r.min_visible() == 1.0));
}

#[test]
fn motion_blur_and_defocus_combine_and_the_centre_stays_exact() {
    // The red channel shows the yellow circle alone (as in render.rs).
    let mut config = ideal_flat();
    let body = config.palette.body_bgr;
    config.floor.light_bgr = body;
    config.palette.blue_bgr[2] = body[2];
    config.exposure_ns = 100_000_000;
    config.blur_sigma_px = 2.5;
    let mut world = World::new(WorldConfig::default(), 3).unwrap();
    world
        .add_robot(RobotId(1), BedPose::new(1000.0, 900.0, 0.3))
        .unwrap();
    for side in [Side::Left, Side::Right] {
        world.set_gain_error(RobotId(1), side, 0.0).unwrap();
    }
    let speed = quantise_speed(0.1).command;
    world
        .apply(&WheelCommand {
            robot: RobotId(1),
            seq: 0,
            left: speed,
            right: speed,
        })
        .unwrap();
    world.advance_to(200_000_000);
    let capture = 120_000_000;
    let mut frames = Vec::new();
    for (exposure_ns, blur) in [(100_000_000, 2.5), (0, 2.5), (100_000_000, 0.0)] {
        let mut c = config.clone();
        c.exposure_ns = exposure_ns;
        c.blur_sigma_px = blur;
        let mut renderer = Renderer::new(c, 1).unwrap();
        let mut frame = vec![0u8; renderer.frame_len()];
        let truth = renderer.render(&world, capture, 0, &mut frame).unwrap();
        frames.push((frame, truth));
    }
    let (both, truth) = &frames[0];
    let robot = truth.robots[0];
    // 10 mm (3 px) of travel in the exposure.
    assert!(robot.motion_samples > 8, "{}", robot.motion_samples);
    assert_ne!(both, &frames[1].0);
    assert_ne!(both, &frames[2].0);
    // Straight and steady: the blurred circle's centre is the centre at
    // mid-exposure.
    let centre = weighted_centre(both, 2, body[2], robot.yellow_px, 22.0);
    assert!(
        centre.distance(&robot.yellow_px) < 0.02,
        "{centre:?} vs {:?}",
        robot.yellow_px
    );
}

#[test]
fn room_options_out_of_range_are_refused_by_name() {
    let cases: Vec<(&str, RoomConditions)> = vec![
        (
            "room.cast.gain_bgr",
            RoomConditions {
                cast: Some(ColourCast {
                    gain_bgr: [1.0, 1.0, 1.0 + MAX_CAST_DEVIATION + 0.01],
                    drift_to_bgr: None,
                    drift_period_s: 60.0,
                }),
                ..RoomConditions::default()
            },
        ),
        (
            "room.cast.drift_period_s",
            RoomConditions {
                cast: Some(ColourCast {
                    gain_bgr: [1.0; 3],
                    drift_to_bgr: Some([0.9; 3]),
                    drift_period_s: 0.0,
                }),
                ..RoomConditions::default()
            },
        ),
        (
            "room.gradient.ratio",
            RoomConditions {
                gradient: Some(LightGradient {
                    ratio: 3.0,
                    direction_rad: 0.0,
                }),
                ..RoomConditions::default()
            },
        ),
        (
            "room.glare.fraction",
            RoomConditions {
                glare: Some(GlareOptions {
                    fraction: [0.15, 0.004],
                    level: 300.0,
                    robot_share: 1.0,
                }),
                ..RoomConditions::default()
            },
        ),
        (
            "room.occlusion.shapes",
            RoomConditions {
                occlusion: Some(OcclusionOptions {
                    fraction: [0.3, 0.7],
                    shapes: Vec::new(),
                    colours: OccluderColour::ALL.to_vec(),
                    robot_share: 1.0,
                }),
                ..RoomConditions::default()
            },
        ),
        (
            "room.occlusion.fraction",
            RoomConditions {
                occlusion: Some(OcclusionOptions {
                    fraction: [0.3, f64::NAN],
                    shapes: OccluderShape::ALL.to_vec(),
                    colours: OccluderColour::ALL.to_vec(),
                    robot_share: 1.0,
                }),
                ..RoomConditions::default()
            },
        ),
    ];
    for (name, room) in cases {
        let config = RenderConfig {
            room,
            ..RenderConfig::profile(Profile::Ideal)
        };
        let err = Renderer::new(config, 0).unwrap_err().to_string();
        assert!(err.contains(&format!("`{name}`")), "{name}: {err}");
    }
    assert!(border_cut_poses(5, 0, &RenderConfig::default(), [0.1, 0.2]).is_err());
    assert!(border_cut_poses(1, 0, &RenderConfig::default(), [0.5, 0.2]).is_err());
}
