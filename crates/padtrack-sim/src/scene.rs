//! Random scenes: robot poses that the camera sees whole and that keep the
//! robots apart, for `padtrack sim render` and for tests; and robots cut
//! by the image border ([`border_cut_poses`]).

use padtrack_types::{BedPoint, BedPose, PadColour, PixelPoint};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};
use crate::render::room::circle_samples;
use crate::render::{RenderConfig, heading_offset, pad_centres_by_colour};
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

/// Bisection steps placing a border-cut circle.
const BORDER_BISECTIONS: usize = 30;
/// Border-cut robots sit in the middle half of their image side.
const BORDER_SIDE_SPAN: f64 = 0.5;
/// Largest angle between a border-cut robot's heading and the border's
/// normal, rad: keeps the other circle inside the image.
const BORDER_HEADING_SPREAD_RAD: f64 = std::f64::consts::PI / 6.0;
/// Random stream of the border-cut scenes.
const STREAM_BORDER: u64 = 0xB0DE4;

/// One robot placed across the image border per side, for `sides` sides
/// (1–4; left, top, right, bottom in turn): the circle nearer the border
/// (yellow or blue at random) has a fraction of its area inside the image
/// drawn uniformly in `in_image_fraction`, hit by bisection on the robot's
/// distance to the border (to the coverage grid's resolution); the
/// heading is within ±30° of the border's normal, so the other circle lies
/// inside. Each robot sits in the middle half of its side, so they stay
/// well apart. The bodies reach off the bed: render these with
/// [`Renderer::render_poses`](crate::Renderer::render_poses) (a
/// [`World`](crate::World) refuses bodies off the bed).
pub fn border_cut_poses(
    sides: usize,
    seed: u64,
    render: &RenderConfig,
    in_image_fraction: [f64; 2],
) -> Result<Vec<BedPose>> {
    render.validate()?;
    crate::error::check_range("sides", sides as f64, 1.0, 4.0)?;
    let [lo, hi] = in_image_fraction;
    crate::error::check_range("in_image_fraction", lo, 0.0, 1.0)?;
    crate::error::check_range("in_image_fraction", hi, lo, 1.0)?;
    let camera = &render.camera;
    let (w, h) = (
        f64::from(camera.width) - 1.0,
        f64::from(camera.height) - 1.0,
    );
    let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, STREAM_BORDER));
    let radius_mm = 0.5 * render.pad.circle_diameter_mm;
    let mut poses = Vec::with_capacity(sides);
    for side in 0..sides {
        let along = 0.5 + BORDER_SIDE_SPAN * (rng.random_range(0.0..1.0) - 0.5);
        // A point on the border (pixel edge) and one a pixel inward.
        let (edge, inward) = match side {
            0 => ((-0.5, along * h), (0.5, along * h)),
            1 => ((along * w, -0.5), (along * w, 0.5)),
            2 => ((w + 0.5, along * h), (w - 0.5, along * h)),
            _ => ((along * w, h + 0.5), (along * w, h - 0.5)),
        };
        let edge = camera.raw_to_bed(PixelPoint::new(edge.0, edge.1))?;
        let inward = camera.raw_to_bed(PixelPoint::new(inward.0, inward.1))?;
        let (nx, ny) = (inward.x_mm - edge.x_mm, inward.y_mm - edge.y_mm);
        let norm = nx.hypot(ny);
        let n = (nx / norm, ny / norm);
        let fraction = rng.random_range(lo..=hi);
        let outer = PadColour::ALL[rng.random_range(0..PadColour::ALL.len())];
        let spread = rng.random_range(-BORDER_HEADING_SPREAD_RAD..=BORDER_HEADING_SPREAD_RAD);
        // The heading points from blue to yellow: outward when yellow is
        // the outer circle.
        let normal_angle = n.1.atan2(n.0);
        let theta = match outer {
            PadColour::Yellow => normal_angle + std::f64::consts::PI + spread,
            PadColour::Blue => normal_angle + spread,
        };
        let theta = padtrack_geometry::wrap_angle(theta);
        let centre_at = |s: f64| BedPoint::new(edge.x_mm + s * n.0, edge.y_mm + s * n.1);
        let in_image = |s: f64| {
            let c = centre_at(s);
            let (mut seen, mut total) = (0usize, 0usize);
            for (x, y) in circle_samples(c, radius_mm) {
                total += 1;
                let inside = camera.bed_to_raw(BedPoint::new(x, y)).is_ok_and(|raw| {
                    raw.u >= -0.5 && raw.v >= -0.5 && raw.u <= w + 0.5 && raw.v <= h + 0.5
                });
                seen += usize::from(inside);
            }
            seen as f64 / total.max(1) as f64
        };
        // s = −R: outside; s = +R: inside (the fraction grows with s).
        let (mut out_s, mut in_s) = (-1.5 * radius_mm, 1.5 * radius_mm);
        for _ in 0..BORDER_BISECTIONS {
            let mid = 0.5 * (out_s + in_s);
            if in_image(mid) >= fraction {
                in_s = mid;
            } else {
                out_s = mid;
            }
        }
        let c = centre_at(in_s);
        let k = heading_offset(outer) * render.pad.centre_distance_mm;
        poses.push(BedPose::new(
            c.x_mm - k * theta.cos(),
            c.y_mm - k * theta.sin(),
            theta,
        ));
    }
    Ok(poses)
}
