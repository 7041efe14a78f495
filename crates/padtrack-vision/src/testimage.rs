//! A small anti-aliased scene renderer for unit tests (the accuracy
//! regression uses padtrack-sim): flat floor, a grey robot body, the pad's
//! yellow and blue discs, supersampled edges, vignetting, brightness and
//! Gaussian noise, through the camera's lens.

use padtrack_geometry::{Camera, PadGeometry};
use padtrack_types::{BedPoint, BedPose, ImageBgr8, PixelPoint};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

pub const YELLOW_BGR: [f64; 3] = [40.0, 190.0, 215.0];
pub const BLUE_BGR: [f64; 3] = [180.0, 90.0, 35.0];
pub const FLOOR_BGR: [f64; 3] = [120.0, 160.0, 190.0];
pub const BODY_BGR: [f64; 3] = [60.0, 60.0, 62.0];
pub const BODY_RADIUS_MM: f64 = 85.0;
/// Supersampling per axis for edge pixels.
const SUPERSAMPLE: usize = 8;

#[derive(Debug, Clone)]
pub struct Scene {
    pub robots: Vec<BedPose>,
    /// Extra discs (centre, radius mm, BGR) drawn over the floor.
    pub discs: Vec<(BedPoint, f64, [f64; 3])>,
    pub brightness: f64,
    /// Fractional light loss at the image corners.
    pub vignetting: f64,
    pub noise_sigma: f64,
    pub seed: u64,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            robots: Vec::new(),
            discs: Vec::new(),
            brightness: 1.0,
            vignetting: 0.0,
            noise_sigma: 2.0,
            seed: 1,
        }
    }
}

/// Yellow and blue circle centres of a pose (heading points blue → yellow).
pub fn centres(pose: &BedPose, pad: &PadGeometry) -> (BedPoint, BedPoint) {
    let h = 0.5 * pad.centre_distance_mm;
    let (s, c) = pose.theta_rad.sin_cos();
    (
        BedPoint::new(pose.x_mm + h * c, pose.y_mm + h * s),
        BedPoint::new(pose.x_mm - h * c, pose.y_mm - h * s),
    )
}

fn colour_at(scene: &Scene, pad: &PadGeometry, p: BedPoint) -> [f64; 3] {
    let r = 0.5 * pad.circle_diameter_mm;
    let mut c = FLOOR_BGR;
    for (centre, radius, bgr) in &scene.discs {
        if centre.distance(&p) <= *radius {
            c = *bgr;
        }
    }
    for pose in &scene.robots {
        if pose.position().distance(&p) <= BODY_RADIUS_MM {
            c = BODY_BGR;
            let (y, b) = centres(pose, pad);
            if y.distance(&p) <= r {
                c = YELLOW_BGR;
            } else if b.distance(&p) <= r {
                c = BLUE_BGR;
            }
        }
    }
    c
}

/// Renders a scene.
pub fn render(camera: &Camera, pad: &PadGeometry, scene: &Scene) -> ImageBgr8 {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut image = ImageBgr8::new(camera.width, camera.height);
    let mut rng = ChaCha8Rng::seed_from_u64(scene.seed);
    let noise = Normal::new(0.0, scene.noise_sigma.max(1e-12)).expect("valid sigma");
    let edges: Vec<(BedPoint, f64)> = scene
        .robots
        .iter()
        .flat_map(|pose| {
            let (y, b) = centres(pose, pad);
            let r = 0.5 * pad.circle_diameter_mm;
            [(y, r), (b, r), (pose.position(), BODY_RADIUS_MM)]
        })
        .chain(scene.discs.iter().map(|(c, r, _)| (*c, *r)))
        .collect();
    let (cu, cv) = (0.5 * (w as f64 - 1.0), 0.5 * (h as f64 - 1.0));
    let corner2 = cu * cu + cv * cv;
    for v in 0..h {
        for u in 0..w {
            let raw = PixelPoint::new(u as f64, v as f64);
            let Ok(p) = camera.raw_to_bed(raw) else {
                continue;
            };
            let mm = 4.0;
            let near_edge = edges
                .iter()
                .any(|(c, r)| (c.distance(&p) - r).abs() < 2.0 * mm);
            let mut bgr = [0.0; 3];
            if near_edge {
                let n = SUPERSAMPLE;
                for j in 0..n {
                    for i in 0..n {
                        let sub = PixelPoint::new(
                            u as f64 - 0.5 + (i as f64 + 0.5) / n as f64,
                            v as f64 - 0.5 + (j as f64 + 0.5) / n as f64,
                        );
                        let q = camera.raw_to_bed(sub).unwrap_or(p);
                        let c = colour_at(scene, pad, q);
                        for k in 0..3 {
                            bgr[k] += c[k] / (n * n) as f64;
                        }
                    }
                }
            } else {
                bgr = colour_at(scene, pad, p);
            }
            let d2 = (u as f64 - cu).powi(2) + (v as f64 - cv).powi(2);
            let gain = scene.brightness * (1.0 - scene.vignetting * d2 / corner2);
            let i = 3 * (v * w + u);
            for (k, value) in bgr.iter().enumerate() {
                let x = value * gain + noise.sample(&mut rng);
                image.data_mut()[i + k] = x.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    image
}
