//! Random scenes: robot poses that the camera sees whole and that keep the
//! robots apart, for `padtrack sim render` and for tests.

use padtrack_types::{BedPoint, BedPose, PixelPoint};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};
use crate::render::{RenderConfig, pad_centres_by_colour};
use crate::world::{WorldConfig, mix_seed};

/// Attempts per robot before giving up on a crowded scene.
const ATTEMPTS_PER_ROBOT: usize = 5000;
/// Points checked on each circle's outline.
const OUTLINE_POINTS: usize = 16;
/// Random stream of the scene generator.
const STREAM_SCENE: u64 = 0x5CE4E;

/// `count` random poses, uniform in position and heading, such that every
/// body lies on the bed, bodies are at least `clearance_mm` apart (edge to
/// edge), and both pad circles lie inside the image with `margin_px` to
/// spare (checked on their outlines through the lens).
pub fn random_poses(
    count: usize,
    seed: u64,
    world: &WorldConfig,
    render: &RenderConfig,
    clearance_mm: f64,
    margin_px: f64,
) -> Result<Vec<BedPose>> {
    world.validate()?;
    render.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, STREAM_SCENE));
    let r = world.body_radius_mm();
    let camera = &render.camera;
    let inside_image = |p: PixelPoint| {
        p.u >= margin_px
            && p.v >= margin_px
            && p.u <= f64::from(camera.width) - 1.0 - margin_px
            && p.v <= f64::from(camera.height) - 1.0 - margin_px
    };
    let circle_r = 0.5 * render.pad.circle_diameter_mm;
    let pad_visible = |pose: BedPose| {
        pad_centres_by_colour(pose, &render.pad).iter().all(|c| {
            (0..OUTLINE_POINTS).all(|k| {
                let a = std::f64::consts::TAU * k as f64 / OUTLINE_POINTS as f64;
                let p = BedPoint::new(c.x_mm + circle_r * a.cos(), c.y_mm + circle_r * a.sin());
                camera.bed_to_raw(p).is_ok_and(inside_image)
            })
        })
    };
    if count > padtrack_types::MAX_ROBOTS_PER_FRAME {
        return Err(Error::SceneTooCrowded {
            wanted: count,
            placed: 0,
        });
    }
    let mut poses: Vec<BedPose> = Vec::with_capacity(count);
    for _ in 0..count {
        let mut placed = false;
        for _ in 0..ATTEMPTS_PER_ROBOT {
            let pose = BedPose::new(
                rng.random_range(r..world.bed_width_mm - r),
                rng.random_range(r..world.bed_height_mm - r),
                rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
            );
            let apart = poses.iter().all(|p| {
                p.position().distance(&pose.position()) >= world.body_diameter_mm + clearance_mm
            });
            if apart && pad_visible(pose) {
                poses.push(pose);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(Error::SceneTooCrowded {
                wanted: count,
                placed: poses.len(),
            });
        }
    }
    Ok(poses)
}
