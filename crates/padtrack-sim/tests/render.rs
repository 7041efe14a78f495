//! The synthetic camera: sub-pixel accuracy, effects, truth and determinism.

#![allow(clippy::unwrap_used)] // test helpers: a failure is the test failing

use std::sync::Arc;

use padtrack_geometry::CameraInfo;
use padtrack_sim::render::{PixelMap, pad_centres};
use padtrack_sim::{
    ClutterItem, ClutterKind, Error, FrameTruth, Profile, RenderConfig, Renderer, SimConfig,
    Simulation, World, WorldConfig, quantise_speed, random_poses,
};
use padtrack_types::{BedPoint, BedPose, PixelPoint, RobotId, WheelCommand};

const W: usize = 768;
const H: usize = 576;

fn ideal_flat() -> RenderConfig {
    let mut config = RenderConfig::profile(Profile::Ideal);
    config.floor.contrast = 0.0;
    config
}

fn px(frame: &[u8], u: usize, v: usize, c: usize) -> f64 {
    f64::from(frame[3 * (v * W + u) + c])
}

/// Intensity-weighted centre of channel `c` above `floor_level`, over the
/// pixels within `radius` of `around`.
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

#[test]
fn circle_centres_are_sub_pixel_exact() {
    let config = ideal_flat();
    let body = config.palette.body_bgr;
    let mut renderer = Renderer::new(config, 1).unwrap();
    let mut frame = vec![0u8; renderer.frame_len()];
    let mut worst: f64 = 0.0;
    for k in 0..12 {
        let f = f64::from(k);
        // Sub-pixel positions and headings spread over the image.
        let pose = BedPose::new(300.0 + 157.3 * f, 250.0 + 111.7 * f, -3.0 + 0.53 * f);
        let truth = renderer
            .render_poses(&[(RobotId(0), pose)], 0, k as u64, &mut frame)
            .unwrap();
        let r = truth.robots[0];
        // Yellow from the red channel, blue from the blue channel; the
        // window (12 px) holds the circle (≈ 10.2 px) and body only.
        let yellow = weighted_centre(&frame, 2, body[2], r.yellow_px, 12.0);
        let blue = weighted_centre(&frame, 0, body[0], r.blue_px, 12.0);
        worst = worst
            .max(yellow.distance(&r.yellow_px))
            .max(blue.distance(&r.blue_px));
    }
    assert!(worst < 0.01, "worst centre error {worst} px");
}

#[test]
fn blurred_circle_centres_stay_exact() {
    // The blurred yellow circle overlaps the blurred edges of the body and
    // the blue circle; give them the body's red so that the red channel
    // shows the yellow circle alone.
    let mut config = ideal_flat();
    config.blur_sigma_px = 0.8;
    let body = config.palette.body_bgr;
    config.floor.light_bgr = body;
    config.palette.blue_bgr[2] = body[2];
    let mut renderer = Renderer::new(config, 1).unwrap();
    let mut frame = vec![0u8; renderer.frame_len()];
    for (k, pose) in [
        BedPose::new(1234.56, 876.54, 0.777),
        BedPose::new(431.17, 1311.9, -2.1),
        BedPose::new(2011.3, 402.71, 1.9),
    ]
    .into_iter()
    .enumerate()
    {
        let truth = renderer
            .render_poses(&[(RobotId(0), pose)], 0, k as u64, &mut frame)
            .unwrap();
        let r = truth.robots[0];
        let yellow = weighted_centre(&frame, 2, body[2], r.yellow_px, 16.0);
        assert!(
            yellow.distance(&r.yellow_px) < 0.01,
            "{yellow:?} vs {:?}",
            r.yellow_px
        );
    }
}

#[test]
fn truth_follows_the_paper_conventions() {
    let mut renderer = Renderer::new(ideal_flat(), 1).unwrap();
    let mut frame = vec![0u8; renderer.frame_len()];
    let pose = BedPose::new(1000.0, 800.0, std::f64::consts::FRAC_PI_2);
    let truth = renderer
        .render_poses(&[(RobotId(3), pose)], 5, 9, &mut frame)
        .unwrap();
    let r = truth.robots[0];
    assert_eq!((truth.meta.seq, truth.meta.capture_ns), (9, 5));
    // Heading +y on the bed is up the image: yellow above blue.
    assert!(r.yellow_px.v < r.blue_px.v);
    let mid = r.yellow_px.midpoint(&r.blue_px);
    assert!(
        (mid.u - 1000.0 / 3.229).abs() < 1e-9 && (mid.v - (575.0 - 800.0 / 3.177)).abs() < 1e-9
    );
    // Yellow at the yellow centre, blue at the blue centre, dark body.
    let at = |p: PixelPoint, c: usize| px(&frame, p.u.round() as usize, p.v.round() as usize, c);
    assert!(at(r.yellow_px, 2) > 220.0 && at(r.yellow_px, 0) < 60.0);
    assert!(at(r.blue_px, 0) > 190.0 && at(r.blue_px, 2) < 50.0);
    let body_px = PixelPoint::new(mid.u + 20.0, mid.v);
    assert!(at(body_px, 1) < 50.0);
}

#[test]
fn noise_has_the_configured_sigma_and_changes_per_frame() {
    let mut config = ideal_flat();
    config.noise_sigma = 3.0;
    let level = config.floor.light_bgr;
    let mut renderer = Renderer::new(config, 7).unwrap();
    let mut a = vec![0u8; renderer.frame_len()];
    let mut b = a.clone();
    renderer.render_poses(&[], 0, 0, &mut a).unwrap();
    renderer.render_poses(&[], 0, 1, &mut b).unwrap();
    for c in 0..3 {
        let values: Vec<f64> = (0..W * H).map(|i| f64::from(a[3 * i + c])).collect();
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let var = values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / values.len() as f64;
        // Rounding adds 1/12 of a grey level squared.
        let sigma = (var - 1.0 / 12.0).sqrt();
        assert!((sigma - 3.0).abs() < 0.03, "channel {c}: σ = {sigma}");
        assert!((mean - level[c]).abs() < 0.05, "channel {c}: mean {mean}");
    }
    let same = a.iter().zip(&b).filter(|(x, y)| x == y).count();
    assert!(same < a.len() / 3, "consecutive frames share their noise");
}

#[test]
fn vignetting_brightness_and_white_balance() {
    let mut config = ideal_flat();
    config.vignetting = 0.3;
    config.brightness = 0.9;
    config.white_balance_bgr = [1.0, 1.0, 0.5];
    let level = config.floor.light_bgr;
    let mut renderer = Renderer::new(config, 7).unwrap();
    let mut frame = vec![0u8; renderer.frame_len()];
    renderer.render_poses(&[], 0, 0, &mut frame).unwrap();
    let centre = px(&frame, 384, 288, 1);
    assert!((centre - 0.9 * level[1]).abs() <= 1.0);
    let corner = px(&frame, 0, 0, 1);
    assert!(
        (corner - 0.7 * 0.9 * level[1]).abs() <= 1.0,
        "corner {corner}"
    );
    assert!((px(&frame, 384, 288, 2) - 0.45 * level[2]).abs() <= 1.0);
}

#[test]
fn distortion_moves_the_pads_as_the_camera_info_says() {
    let mut config = RenderConfig::profile(Profile::Realistic);
    config.noise_sigma = 0.0;
    config.floor.contrast = 0.0;
    let info = config.camera_info().expect("realistic distorts");
    let parsed = CameraInfo::from_yaml(&info.to_yaml(), "camera_info.yaml").unwrap();
    assert_eq!(parsed.lens, config.camera.lens.unwrap());
    assert!(
        RenderConfig::profile(Profile::Ideal)
            .camera_info()
            .is_none()
    );
    let camera = config.camera;
    let body = config.palette.body_bgr;
    let mut renderer = Renderer::new(config, 2).unwrap();
    let mut frame = vec![0u8; renderer.frame_len()];
    // Near the image centre the blob centroid is the distorted centre.
    let pose = BedPose::new(1240.3, 910.2, 0.4);
    let truth = renderer
        .render_poses(&[(RobotId(0), pose)], 0, 0, &mut frame)
        .unwrap();
    let r = truth.robots[0];
    let (yellow, _) = pad_centres(pose, &renderer.config().pad);
    let expected = camera.bed_to_raw(yellow).unwrap();
    assert!(expected.distance(&r.yellow_px) < 1e-9);
    let centroid = weighted_centre(&frame, 2, body[2] * 0.97, r.yellow_px, 14.0);
    assert!(
        centroid.distance(&r.yellow_px) < 0.03,
        "{centroid:?} vs {:?}",
        r.yellow_px
    );
    // Near a corner barrel distortion pulls the pad inward, well away
    // from where an ideal lens would put it.
    let corner = BedPose::new(150.0, 150.0, 0.0);
    let t = renderer
        .render_poses(&[(RobotId(0), corner)], 0, 1, &mut frame)
        .unwrap();
    let ideal = padtrack_geometry::Camera::default()
        .bed_to_raw(corner.position())
        .unwrap();
    let seen = t.robots[0].yellow_px.midpoint(&t.robots[0].blue_px);
    assert!(
        seen.u > ideal.u + 3.0 && seen.v < ideal.v - 3.0,
        "{seen:?} vs {ideal:?}"
    );
}

#[test]
fn moving_robots_are_blurred_and_truth_is_mid_exposure() {
    let mut config = RenderConfig::profile(Profile::Realistic);
    config.exposure_ns = 20_000_000;
    let mut world = World::new(WorldConfig::default(), 3).unwrap();
    world
        .add_robot(RobotId(1), BedPose::new(1000.0, 900.0, 0.0))
        .unwrap();
    world
        .add_robot(RobotId(2), BedPose::new(1500.0, 900.0, 0.0))
        .unwrap();
    let fast = quantise_speed(0.1).command;
    world
        .apply(&WheelCommand {
            robot: RobotId(1),
            seq: 0,
            left: fast,
            right: fast,
        })
        .unwrap();
    world.advance_to(120_000_000);
    let mut renderer = Renderer::new(config, 4).unwrap();
    let mut frame = vec![0u8; renderer.frame_len()];
    let capture = 100_000_000;
    let truth = renderer.render(&world, capture, 5, &mut frame).unwrap();
    let moving = truth.robots.iter().find(|r| r.id == RobotId(1)).unwrap();
    let still = truth.robots.iter().find(|r| r.id == RobotId(2)).unwrap();
    assert_eq!(moving.pose, world.pose_at(RobotId(1), capture).unwrap());
    assert!(moving.motion_samples > 1 && still.motion_samples == 1);
    // The world must reach the end of the exposure.
    let err = renderer
        .render(&world, 115_000_000, 6, &mut frame)
        .unwrap_err();
    assert!(matches!(err, Error::TimeOutOfHistory { .. }), "{err}");
}

#[test]
fn frames_are_deterministic_per_seed_and_seq() {
    let render = |seed: u64, seq: u64| {
        let mut config = RenderConfig::profile(Profile::Paper);
        config.frame_jitter_sigma_px = [0.1, 0.1];
        let mut renderer = Renderer::new(config, seed).unwrap();
        let poses = random_poses(
            3,
            seed,
            &WorldConfig::default(),
            renderer.config(),
            30.0,
            3.0,
        )
        .unwrap();
        let robots: Vec<_> = poses
            .iter()
            .enumerate()
            .map(|(i, p)| (RobotId(i as u32), *p))
            .collect();
        let mut frame = vec![0u8; renderer.frame_len()];
        let truth = renderer.render_poses(&robots, 0, seq, &mut frame).unwrap();
        (frame, truth)
    };
    let (a, ta) = render(11, 0);
    let (b, tb) = render(11, 0);
    assert!(a == b && ta == tb);
    let (c, tc) = render(11, 1);
    assert!(a != c && ta.jitter_px != tc.jitter_px);
    let (d, _) = render(12, 0);
    assert!(a != d);
}

#[test]
fn simulation_runs_at_500_fps_and_is_reproducible() {
    let run = || {
        let mut sim = Simulation::new(SimConfig {
            frame_rate_hz: 500.0,
            seed: 9,
            ..SimConfig::default()
        })
        .unwrap();
        sim.add_robot(RobotId(0), BedPose::new(1000.0, 900.0, 0.2))
            .unwrap();
        let mut frame = vec![0u8; sim.frame_len()];
        let mut truths: Vec<FrameTruth> = Vec::new();
        for k in 0..10u32 {
            let q = quantise_speed(0.08).command;
            sim.apply(&WheelCommand {
                robot: RobotId(0),
                seq: k,
                left: q,
                right: q,
            })
            .unwrap();
            truths.push(sim.next_frame(&mut frame).unwrap());
        }
        (frame, truths)
    };
    let (frame, truths) = run();
    // The 4 ms exposure is cut to the 2 ms frame period.
    assert_eq!(truths[0].exposure_ns, 2_000_000);
    for pair in truths.windows(2) {
        assert_eq!(pair[1].meta.capture_ns - pair[0].meta.capture_ns, 2_000_000);
        assert!(pair[1].robots[0].pose.x_mm > pair[0].robots[0].pose.x_mm);
    }
    assert_eq!(truths[0].meta.capture_ns, 1_000_000);
    let (frame2, truths2) = run();
    assert!(frame == frame2 && truths == truths2);
}

#[test]
fn clutter_is_drawn_and_shared_maps_match() {
    let config = ideal_flat();
    let map = Arc::new(PixelMap::new(&config.camera));
    let mut renderer = Renderer::with_map(config.clone(), map.clone(), 1).unwrap();
    let mut frame = vec![0u8; renderer.frame_len()];
    let centre = BedPoint::new(1291.6, 635.4); // pixel (400, 375)
    renderer.set_clutter(vec![ClutterItem {
        kind: ClutterKind::Disc {
            centre,
            diameter_mm: 65.0,
        },
        colour_bgr: config.palette.blue_bgr,
    }]);
    renderer.render_poses(&[], 0, 0, &mut frame).unwrap();
    assert!(px(&frame, 400, 375, 0) > 190.0);
    assert!((px(&frame, 430, 375, 0) - config.floor.light_bgr[0]).abs() < 1.0);
    let mut other = RenderConfig::profile(Profile::Realistic);
    other.noise_sigma = 0.0;
    assert!(Renderer::with_map(other, map, 1).is_err());
    // Bad buffers and parameters are named.
    let err = renderer
        .render_poses(&[], 0, 0, &mut frame[..100])
        .unwrap_err();
    assert!(err.to_string().contains("100 bytes"), "{err}");
    let mut bad = ideal_flat();
    bad.noise_sigma = -1.0;
    assert!(
        Renderer::new(bad, 0)
            .unwrap_err()
            .to_string()
            .contains("noise_sigma")
    );
    assert!(
        "fisheye"
            .parse::<Profile>()
            .unwrap_err()
            .to_string()
            .contains("fisheye")
    );
}

#[test]
fn line_jitter_moves_circles_along_u_and_field_jitter_along_v() {
    // Pad across the lines (heading 90°): the circles share no scan line.
    let pose = BedPose::new(1240.0, 900.0, std::f64::consts::FRAC_PI_2);
    let centres = |config: RenderConfig, frames: u64| {
        let body = config.palette.body_bgr;
        let mut renderer = Renderer::new(config, 3).unwrap();
        let mut frame = vec![0u8; renderer.frame_len()];
        (0..frames)
            .map(|k| {
                let truth = renderer
                    .render_poses(&[(RobotId(0), pose)], 0, k, &mut frame)
                    .unwrap();
                let r = truth.robots[0];
                let c = weighted_centre(&frame, 2, body[2], r.yellow_px, 12.0);
                (c.u - r.yellow_px.u, c.v - r.yellow_px.v)
            })
            .collect::<Vec<_>>()
    };
    let rms = |d: &[(f64, f64)], f: fn(&(f64, f64)) -> f64| {
        (d.iter().map(|p| f(p).powi(2)).sum::<f64>() / d.len() as f64).sqrt()
    };
    let mut line = ideal_flat();
    line.line_jitter_sigma_px = 0.5;
    let d = centres(line.clone(), 40);
    // A disc of radius R ≈ 10 px moves by σ_l·√(16/(3π²R)) ≈ 0.23 σ_l.
    let (su, sv) = (rms(&d, |p| p.0), rms(&d, |p| p.1));
    assert!(su > 0.06 && su < 0.2, "σ_u {su}");
    assert!(sv < 0.01, "σ_v {sv}");
    // Same seed and frame: the same frame.
    assert_eq!(centres(line, 3), d[..3].to_vec());

    let mut field = ideal_flat();
    field.field_jitter_sigma_px = 0.4;
    let d = centres(field, 40);
    let (su, sv) = (rms(&d, |p| p.0), rms(&d, |p| p.1));
    // Half the lines move by δ: the circle by about δ/2.
    assert!(sv > 0.1 && sv < 0.3, "σ_v {sv}");
    assert!(su < 0.01, "σ_u {su}");
}

#[test]
fn flicker_modulates_the_light_over_the_exposure() {
    let mut config = ideal_flat();
    config.flicker_depth = 0.1;
    config.flicker_hz = 100.0;
    let level = config.floor.light_bgr[1];
    let mut renderer = Renderer::new(config.clone(), 1).unwrap();
    // Instantaneous exposure at the crest (2.5 ms) and trough (7.5 ms).
    assert!((renderer.flicker_gain(2_500_000) - 1.1).abs() < 1e-12);
    assert!((renderer.flicker_gain(7_500_000) - 0.9).abs() < 1e-12);
    let mut frame = vec![0u8; renderer.frame_len()];
    renderer
        .render_poses(&[], 2_500_000, 0, &mut frame)
        .unwrap();
    assert!((px(&frame, 384, 288, 1) - 1.1 * level).abs() <= 1.0);
    renderer
        .render_poses(&[], 7_500_000, 1, &mut frame)
        .unwrap();
    assert!((px(&frame, 384, 288, 1) - 0.9 * level).abs() <= 1.0);
    // A whole flicker period of exposure averages it away.
    config.exposure_ns = 10_000_000;
    let renderer = Renderer::new(config, 1).unwrap();
    assert!((renderer.flicker_gain(2_500_000) - 1.0).abs() < 1e-9);
}

#[test]
fn paper_profile_effects_are_valid_and_bad_values_are_named() {
    let paper = RenderConfig::profile(Profile::Paper);
    paper.validate().unwrap();
    assert!(paper.line_jitter_sigma_px > 0.0 && paper.field_jitter_sigma_px > 0.0);
    for (name, mutate) in [
        (
            "line_jitter_sigma_px",
            (|c: &mut RenderConfig| c.line_jitter_sigma_px = -1.0) as fn(&mut RenderConfig),
        ),
        ("field_jitter_sigma_px", |c| {
            c.field_jitter_sigma_px = f64::NAN
        }),
        ("flicker_depth", |c| c.flicker_depth = 0.9),
        ("flicker_hz", |c| c.flicker_hz = -100.0),
    ] {
        let mut c = paper.clone();
        mutate(&mut c);
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains(name), "{name}: {e}");
    }
}

#[test]
fn a_scene_of_absurdly_many_robots_is_refused_before_allocating() {
    let config = RenderConfig::profile(Profile::Paper);
    let err = random_poses(usize::MAX, 1, &WorldConfig::default(), &config, 30.0, 3.0).unwrap_err();
    assert!(
        matches!(err, Error::SceneTooCrowded { placed: 0, .. }),
        "{err}"
    );
}
