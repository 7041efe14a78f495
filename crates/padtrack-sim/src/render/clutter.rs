//! Things on the floor that are not pads: lone yellow or blue discs, tape
//! strips and a cable. Each is a shape in bed millimetres with a signed
//! distance function (negative inside), drawn with the same analytic edge
//! as the robots and baked into the floor once.

use padtrack_types::{BedPoint, PadColour};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::Palette;
use crate::world::mix_seed;

/// Attempts to place one clutter item clear of the given points.
const PLACEMENT_ATTEMPTS: usize = 200;
/// Points per cable polyline.
const CABLE_POINTS: usize = 12;

/// The shape of a clutter item.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ClutterKind {
    /// A disc (a lone pad circle, a sticker, a lid).
    Disc {
        /// Centre, bed mm.
        centre: BedPoint,
        /// Diameter, mm.
        diameter_mm: f64,
    },
    /// A strip of tape: a rectangle.
    Tape {
        /// Centre, bed mm.
        centre: BedPoint,
        /// Length along `angle_rad`, mm.
        length_mm: f64,
        /// Width across it, mm.
        width_mm: f64,
        /// Direction of the length, rad.
        angle_rad: f64,
    },
    /// A cable: a polyline of constant width (two points: a capsule).
    Cable {
        /// The polyline's points, bed mm.
        points: Vec<BedPoint>,
        /// Width, mm.
        width_mm: f64,
    },
    /// A simple polygon (an occluding object), vertices in order.
    Polygon {
        /// Vertices, bed mm.
        vertices: Vec<BedPoint>,
    },
}

/// One clutter item: shape and BGR colour (grey levels at full light).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClutterItem {
    /// Its shape.
    pub kind: ClutterKind,
    /// Its colour, BGR grey levels at full light.
    pub colour_bgr: [f64; 3],
}

impl ClutterItem {
    /// Signed distance from a bed point to the item's edge, mm.
    pub fn signed_distance_mm(&self, x: f64, y: f64) -> f64 {
        match &self.kind {
            ClutterKind::Disc {
                centre,
                diameter_mm,
            } => (x - centre.x_mm).hypot(y - centre.y_mm) - 0.5 * diameter_mm,
            ClutterKind::Tape {
                centre,
                length_mm,
                width_mm,
                angle_rad,
            } => {
                let (s, c) = angle_rad.sin_cos();
                let (dx, dy) = (x - centre.x_mm, y - centre.y_mm);
                let qx = (c * dx + s * dy).abs() - 0.5 * length_mm;
                let qy = (-s * dx + c * dy).abs() - 0.5 * width_mm;
                qx.max(0.0).hypot(qy.max(0.0)) + qx.max(qy).min(0.0)
            }
            ClutterKind::Cable { points, width_mm } => {
                let mut best = f64::INFINITY;
                for pair in points.windows(2) {
                    best = best.min(segment_distance(x, y, pair[0], pair[1]));
                }
                best - 0.5 * width_mm
            }
            ClutterKind::Polygon { vertices } => polygon_signed_distance(x, y, vertices),
        }
    }

    /// Bed bounding box (min, max) of the item, mm.
    pub fn bounds_mm(&self) -> (BedPoint, BedPoint) {
        let grow = |c: BedPoint, r: f64| {
            (
                BedPoint::new(c.x_mm - r, c.y_mm - r),
                BedPoint::new(c.x_mm + r, c.y_mm + r),
            )
        };
        match &self.kind {
            ClutterKind::Disc {
                centre,
                diameter_mm,
            } => grow(*centre, 0.5 * diameter_mm),
            ClutterKind::Tape {
                centre,
                length_mm,
                width_mm,
                ..
            } => grow(*centre, 0.5 * length_mm.hypot(*width_mm)),
            ClutterKind::Polygon { vertices } => {
                let mut lo = BedPoint::new(f64::INFINITY, f64::INFINITY);
                let mut hi = BedPoint::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
                for p in vertices {
                    lo = BedPoint::new(lo.x_mm.min(p.x_mm), lo.y_mm.min(p.y_mm));
                    hi = BedPoint::new(hi.x_mm.max(p.x_mm), hi.y_mm.max(p.y_mm));
                }
                (lo, hi)
            }
            ClutterKind::Cable { points, width_mm } => {
                let mut lo = BedPoint::new(f64::INFINITY, f64::INFINITY);
                let mut hi = BedPoint::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
                for p in points {
                    lo = BedPoint::new(lo.x_mm.min(p.x_mm), lo.y_mm.min(p.y_mm));
                    hi = BedPoint::new(hi.x_mm.max(p.x_mm), hi.y_mm.max(p.y_mm));
                }
                let r = 0.5 * width_mm;
                (
                    BedPoint::new(lo.x_mm - r, lo.y_mm - r),
                    BedPoint::new(hi.x_mm + r, hi.y_mm + r),
                )
            }
        }
    }

    /// `count` random items on a `width_mm × height_mm` bed, clear of the
    /// `avoid` points by `clearance_mm` where possible: discs in pad yellow
    /// and blue (some of exactly the pad's size), tape strips (masking
    /// tape, white, yellow, blue) and, one in four, a black cable.
    pub fn random_set(
        count: usize,
        seed: u64,
        bed_mm: [f64; 2],
        pad_circle_diameter_mm: f64,
        palette: &Palette,
        avoid: &[BedPoint],
        clearance_mm: f64,
    ) -> Vec<ClutterItem> {
        let [width_mm, height_mm] = bed_mm;
        let valid = |x: f64| x.is_finite() && x > 0.0;
        if !(valid(width_mm) && valid(height_mm) && valid(pad_circle_diameter_mm)) {
            return Vec::new();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(mix_seed(seed, 0xC1u64 << 32));
        let mut items = Vec::with_capacity(count);
        for index in 0..count {
            let mut best: Option<(f64, ClutterItem)> = None;
            for _ in 0..PLACEMENT_ATTEMPTS {
                let item = random_item(&mut rng, index, bed_mm, pad_circle_diameter_mm, palette);
                let gap = avoid
                    .iter()
                    .map(|p| item.signed_distance_mm(p.x_mm, p.y_mm))
                    .fold(f64::INFINITY, f64::min);
                if gap >= clearance_mm {
                    best = Some((gap, item));
                    break;
                }
                if best.as_ref().is_none_or(|(g, _)| gap > *g) {
                    best = Some((gap, item));
                }
            }
            if let Some((_, item)) = best {
                items.push(item);
            }
        }
        items
    }
}

fn random_item(
    rng: &mut ChaCha8Rng,
    index: usize,
    [width_mm, height_mm]: [f64; 2],
    pad_circle_diameter_mm: f64,
    palette: &Palette,
) -> ClutterItem {
    const MASKING_TAPE_BGR: [f64; 3] = [150.0, 196.0, 214.0];
    const WHITE_TAPE_BGR: [f64; 3] = [228.0, 232.0, 232.0];
    const CABLE_BGR: [f64; 3] = [28.0, 28.0, 30.0];
    let centre = BedPoint::new(
        rng.random_range(0.0..width_mm),
        rng.random_range(0.0..height_mm),
    );
    match index % 4 {
        0 | 1 => {
            let diameter_mm = if rng.random_bool(0.5) {
                pad_circle_diameter_mm
            } else {
                rng.random_range(0.6..1.4) * pad_circle_diameter_mm
            };
            // The pad colours in turn.
            let colour = PadColour::ALL[(index / 4 + index) % PadColour::ALL.len()];
            let colour_bgr = palette.pad_bgr(colour);
            ClutterItem {
                kind: ClutterKind::Disc {
                    centre,
                    diameter_mm,
                },
                colour_bgr,
            }
        }
        2 => {
            // Masking tape, white tape, or one of the pad colours (an i32
            // draw as ever, so a seed keeps giving the same clutter).
            let choices = 2 + PadColour::ALL.len() as i32;
            let colour_bgr = match rng.random_range(0..choices) {
                0 => MASKING_TAPE_BGR,
                1 => WHITE_TAPE_BGR,
                k => palette.pad_bgr(PadColour::ALL[(k - 2) as usize]),
            };
            ClutterItem {
                kind: ClutterKind::Tape {
                    centre,
                    length_mm: rng.random_range(120.0..500.0),
                    width_mm: rng.random_range(19.0..50.0),
                    angle_rad: rng.random_range(0.0..std::f64::consts::PI),
                },
                colour_bgr,
            }
        }
        _ => {
            // A gently winding cable from a random start.
            let mut points = Vec::with_capacity(CABLE_POINTS);
            let mut p = centre;
            let mut heading = rng.random_range(0.0..std::f64::consts::TAU);
            for _ in 0..CABLE_POINTS {
                points.push(p);
                heading += rng.random_range(-0.5..0.5);
                let step = rng.random_range(60.0..120.0);
                p = BedPoint::new(p.x_mm + step * heading.cos(), p.y_mm + step * heading.sin());
            }
            ClutterItem {
                kind: ClutterKind::Cable {
                    points,
                    width_mm: rng.random_range(6.0..10.0),
                },
                colour_bgr: CABLE_BGR,
            }
        }
    }
}

/// Signed distance to a simple polygon's edge, mm: the distance to the
/// nearest edge, negative inside (an odd number of edges crossed by the
/// ray towards +x). An empty polygon is everywhere outside.
fn polygon_signed_distance(x: f64, y: f64, vertices: &[BedPoint]) -> f64 {
    let n = vertices.len();
    let mut best = f64::INFINITY;
    let mut inside = false;
    for k in 0..n {
        let (a, b) = (vertices[k], vertices[(k + 1) % n]);
        best = best.min(segment_distance(x, y, a, b));
        if (a.y_mm > y) != (b.y_mm > y) {
            let cross_x = a.x_mm + (y - a.y_mm) / (b.y_mm - a.y_mm) * (b.x_mm - a.x_mm);
            if x < cross_x {
                inside = !inside;
            }
        }
    }
    if inside { -best } else { best }
}

/// Distance from (x, y) to the segment a–b, mm.
fn segment_distance(x: f64, y: f64, a: BedPoint, b: BedPoint) -> f64 {
    let (abx, aby) = (b.x_mm - a.x_mm, b.y_mm - a.y_mm);
    let (apx, apy) = (x - a.x_mm, y - a.y_mm);
    let len2 = abx * abx + aby * aby;
    let t = if len2 > 0.0 {
        ((apx * abx + apy * aby) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (apx - t * abx).hypot(apy - t * aby)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signed_distances() {
        let disc = ClutterItem {
            kind: ClutterKind::Disc {
                centre: BedPoint::new(100.0, 100.0),
                diameter_mm: 60.0,
            },
            colour_bgr: [0.0; 3],
        };
        assert!((disc.signed_distance_mm(100.0, 100.0) + 30.0).abs() < 1e-12);
        assert!((disc.signed_distance_mm(140.0, 100.0) - 10.0).abs() < 1e-12);
        let tape = ClutterItem {
            kind: ClutterKind::Tape {
                centre: BedPoint::new(0.0, 0.0),
                length_mm: 100.0,
                width_mm: 20.0,
                angle_rad: std::f64::consts::FRAC_PI_2,
            },
            colour_bgr: [0.0; 3],
        };
        assert!((tape.signed_distance_mm(0.0, 45.0) + 5.0).abs() < 1e-9);
        assert!((tape.signed_distance_mm(15.0, 0.0) - 5.0).abs() < 1e-9);
        let cable = ClutterItem {
            kind: ClutterKind::Cable {
                points: vec![BedPoint::new(0.0, 0.0), BedPoint::new(100.0, 0.0)],
                width_mm: 8.0,
            },
            colour_bgr: [0.0; 3],
        };
        assert!((cable.signed_distance_mm(50.0, 10.0) - 6.0).abs() < 1e-12);
        assert!((cable.signed_distance_mm(110.0, 0.0) - 6.0).abs() < 1e-12);
        let square = ClutterItem {
            kind: ClutterKind::Polygon {
                vertices: vec![
                    BedPoint::new(0.0, 0.0),
                    BedPoint::new(10.0, 0.0),
                    BedPoint::new(10.0, 10.0),
                    BedPoint::new(0.0, 10.0),
                ],
            },
            colour_bgr: [0.0; 3],
        };
        assert!((square.signed_distance_mm(5.0, 5.0) + 5.0).abs() < 1e-12);
        assert!((square.signed_distance_mm(2.0, 5.0) + 2.0).abs() < 1e-12);
        assert!((square.signed_distance_mm(13.0, 14.0) - 5.0).abs() < 1e-12);
        assert!((square.signed_distance_mm(-1.0, 5.0) - 1.0).abs() < 1e-12);
        assert_eq!(square.bounds_mm().1, BedPoint::new(10.0, 10.0));
    }

    #[test]
    fn random_set_is_deterministic_and_keeps_clear() {
        let avoid = [BedPoint::new(1000.0, 900.0)];
        let palette = Palette::default();
        let a = ClutterItem::random_set(8, 3, [2480.0, 1800.0], 65.0, &palette, &avoid, 150.0);
        let b = ClutterItem::random_set(8, 3, [2480.0, 1800.0], 65.0, &palette, &avoid, 150.0);
        assert_eq!(a, b);
        assert_eq!(a.len(), 8);
        assert!(
            a.iter()
                .any(|i| matches!(i.kind, ClutterKind::Cable { .. }))
        );
        for item in &a {
            assert!(item.signed_distance_mm(1000.0, 900.0) >= 150.0);
        }
    }
}
