//! The conditions of a real room (issue 16), as options of a
//! [`RenderConfig`](super::RenderConfig): a white-balance cast and its drift,
//! an illumination gradient, specular highlights on the pads and occluders
//! over them. Every option is off by default, and a configuration with all
//! of them off renders exactly the frames it rendered before they existed.
//!
//! - **Cast** c_k(t), per channel k (B, G, R): multiplies the channel gain,
//!   g_k = brightness × white_balance_k × c_k(t). With a drift the cast
//!   moves between two casts a and b with period T:
//!   c(t) = a + (b − a)·(1 − cos(2π t/T))/2, t the frame's capture time.
//! - **Gradient** G(p): the light falls off linearly across the image along
//!   a direction, from 1 on the bright side to 1/ratio on the dark side:
//!   G(p) = 1 − (1 − 1/ratio)·s(p), s ∈ [0, 1] the position of pixel p
//!   along the direction between the image's extreme corners. It multiplies
//!   the vignetting V(p).
//! - **Glare**: a specular highlight, an ellipse of near-white radiance
//!   placed inside one pad circle so that it covers a drawn fraction of the
//!   circle's area; drawn where the pad is (its coverage times the circle's),
//!   so a moving pad slides under it like under a lamp's reflection.
//! - **Occlusion**: a shape (strip, disc, finger, polygon) of a plain colour
//!   lying over one circle (and whatever else is under it), placed so that
//!   it covers a drawn fraction of the circle; it stays still in the bed
//!   during the exposure.
//!
//! Glare and occluders are drawn per robot and frame from their own random
//! stream of (seed, seq), so switching them on leaves every other draw of
//! the frame as it was. The fractions are measured on a grid of
//! [`COVERAGE_GRID`]² points over the circle (about 1 800 inside it, a
//! resolution of 0.06 % of its area).

use padtrack_types::{BedPoint, PadColour};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::clutter::{ClutterItem, ClutterKind};
use crate::error::{Error, Result, check_range};

/// Largest cast accepted: every channel's gain within 1 ± this.
pub const MAX_CAST_DEVIATION: f64 = 0.25;
/// Shortest drift period accepted, s.
pub const MIN_DRIFT_PERIOD_S: f64 = 1.0;
/// Longest drift period accepted, s (a day).
pub const MAX_DRIFT_PERIOD_S: f64 = 86_400.0;
/// Strongest illumination gradient accepted (bright : dark).
pub const MAX_GRADIENT_RATIO: f64 = 2.0;
/// Largest fraction of a circle a highlight may cover.
pub const MAX_GLARE_FRACTION: f64 = 0.25;
/// Brightest highlight accepted, grey levels at full light (above 255 the
/// highlight saturates).
pub const MAX_GLARE_LEVEL: f64 = 1000.0;
/// Most elongated highlight drawn: semi-axes ratio.
pub const MAX_GLARE_ASPECT: f64 = 2.0;
/// Smallest and largest fraction of a circle an occluder may cover.
pub const MIN_OCCLUDED_FRACTION: f64 = 0.01;
/// See [`MIN_OCCLUDED_FRACTION`].
pub const MAX_OCCLUDED_FRACTION: f64 = 0.99;
/// Sample points per side of the square grid over a circle that measures
/// its covered fractions.
pub const COVERAGE_GRID: usize = 48;
/// A highlight keeps this share of the circle radius clear of its edge.
const GLARE_EDGE_CLEARANCE: f64 = 0.05;
/// Bisection steps placing an occluder (the offset's bracket shrinks 2^-n).
const PLACEMENT_BISECTIONS: usize = 24;
/// An occluder's size is scaled by this until it can cover the fraction.
const OCCLUDER_GROWTH: f64 = 1.3;
/// Growth attempts before an occluder covers what it reaches.
const OCCLUDER_GROWTH_ATTEMPTS: usize = 8;
/// Length of a strip (a flat cable, a ruler, tape), mm.
const STRIP_LENGTH_MM: f64 = 300.0;
/// Length of a finger from its tip, mm.
const FINGER_LENGTH_MM: f64 = 110.0;
/// Vertices of an occluding polygon (a box corner, a lid, a tool).
const POLYGON_VERTICES: std::ops::RangeInclusive<usize> = 4..=7;

/// Grey plastic, BGR grey levels at full light.
pub const OCCLUDER_GREY_BGR: [f64; 3] = [128.0, 128.0, 128.0];
/// A dark object (a black cable, a sleeve).
pub const OCCLUDER_DARK_BGR: [f64; 3] = [30.0, 30.0, 33.0];
/// Skin under the lab's light.
pub const OCCLUDER_SKIN_BGR: [f64; 3] = [140.0, 170.0, 222.0];
/// An object of the floor's own colour (light wood).
pub const OCCLUDER_FLOOR_BGR: [f64; 3] = [112.0, 158.0, 196.0];

/// All the real-room conditions; the default has every one off.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RoomConditions {
    /// A global white-balance cast, possibly drifting.
    pub cast: Option<ColourCast>,
    /// An illumination gradient across the image.
    pub gradient: Option<LightGradient>,
    /// Specular highlights on the pads.
    pub glare: Option<GlareOptions>,
    /// Objects over the pads.
    pub occlusion: Option<OcclusionOptions>,
}

/// A white-balance cast: per-channel gains B, G, R (1 = none), and
/// optionally a drift to a second cast and back.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColourCast {
    /// The cast at t = 0: gains B, G, R, each within 1 ± [`MAX_CAST_DEVIATION`].
    pub gain_bgr: [f64; 3],
    /// Drift: the cast reached at half the period, as `gain_bgr`.
    #[serde(default)]
    pub drift_to_bgr: Option<[f64; 3]>,
    /// Period of the drift (there and back), s.
    #[serde(default = "default_drift_period_s")]
    pub drift_period_s: f64,
}

fn default_drift_period_s() -> f64 {
    300.0
}

impl ColourCast {
    /// The cast at capture time `t_ns`:
    /// c(t) = a + (b − a)·(1 − cos(2π t/T))/2, or a without a drift.
    pub fn at(&self, t_ns: padtrack_types::Nanos) -> [f64; 3] {
        let Some(to) = self.drift_to_bgr else {
            return self.gain_bgr;
        };
        let phase = std::f64::consts::TAU * (t_ns as f64 * 1e-9) / self.drift_period_s;
        let w = 0.5 * (1.0 - phase.cos());
        std::array::from_fn(|k| self.gain_bgr[k] + w * (to[k] - self.gain_bgr[k]))
    }
}

/// Light falling off linearly across the image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightGradient {
    /// Bright side : dark side, in [1, [`MAX_GRADIENT_RATIO`]].
    pub ratio: f64,
    /// Direction from bright to dark in the image, rad (0 = along +u, to
    /// the right; π/2 = along +v, downwards).
    pub direction_rad: f64,
}

impl LightGradient {
    /// G(u, v) for an image of `width` × `height` pixels.
    pub fn gain(&self, u: f64, v: f64, width: usize, height: usize) -> f64 {
        let (s, c) = self.direction_rad.sin_cos();
        let (w, h) = (
            (width as f64 - 1.0).max(0.0),
            (height as f64 - 1.0).max(0.0),
        );
        let along = |u: f64, v: f64| c * u + s * v;
        let corners = [along(0.0, 0.0), along(w, 0.0), along(0.0, h), along(w, h)];
        let lo = corners.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = corners.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let t = if hi > lo {
            ((along(u, v) - lo) / (hi - lo)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        1.0 - (1.0 - 1.0 / self.ratio) * t
    }
}

/// Specular highlights: one per affected robot, on one of its circles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GlareOptions {
    /// Fraction of the circle's area covered, drawn uniformly in
    /// `[min, max]` (within (0, [`MAX_GLARE_FRACTION`]]).
    pub fraction: [f64; 2],
    /// Radiance of the highlight, grey levels at full light (the same in
    /// B, G, R; above 255 it saturates).
    #[serde(default = "default_glare_level")]
    pub level: f64,
    /// Share of the robots that get a highlight, in [0, 1].
    #[serde(default = "one")]
    pub robot_share: f64,
}

fn default_glare_level() -> f64 {
    300.0
}

fn one() -> f64 {
    1.0
}

/// Occluders: one per affected robot, over one of its circles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OcclusionOptions {
    /// Fraction of the circle's area covered, drawn uniformly in
    /// `[min, max]` (within [[`MIN_OCCLUDED_FRACTION`], [`MAX_OCCLUDED_FRACTION`]]).
    pub fraction: [f64; 2],
    /// Shapes drawn from, uniformly (all of them by default).
    #[serde(default = "all_shapes")]
    pub shapes: Vec<OccluderShape>,
    /// Colours drawn from, uniformly (all of them by default).
    #[serde(default = "all_colours")]
    pub colours: Vec<OccluderColour>,
    /// Share of the robots that get an occluder, in [0, 1].
    #[serde(default = "one")]
    pub robot_share: f64,
}

fn all_shapes() -> Vec<OccluderShape> {
    OccluderShape::ALL.to_vec()
}

fn all_colours() -> Vec<OccluderColour> {
    OccluderColour::ALL.to_vec()
}

/// The shape of an occluder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OccluderShape {
    /// A long rectangle across the circle (a flat cable, a ruler, tape).
    Strip,
    /// A disc (a lid, a coin, a ball seen from above).
    Disc,
    /// A finger: a capsule whose round tip reaches into the circle.
    Finger,
    /// A convex polygon of 4–7 vertices (a box corner, a tool).
    Polygon,
}

impl OccluderShape {
    /// Every shape.
    pub const ALL: [OccluderShape; 4] = [
        OccluderShape::Strip,
        OccluderShape::Disc,
        OccluderShape::Finger,
        OccluderShape::Polygon,
    ];
}

/// The colour of an occluder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OccluderColour {
    /// [`OCCLUDER_GREY_BGR`].
    Grey,
    /// [`OCCLUDER_DARK_BGR`].
    Dark,
    /// [`OCCLUDER_SKIN_BGR`].
    Skin,
    /// [`OCCLUDER_FLOOR_BGR`].
    Floor,
}

impl OccluderColour {
    /// Every colour.
    pub const ALL: [OccluderColour; 4] = [
        OccluderColour::Grey,
        OccluderColour::Dark,
        OccluderColour::Skin,
        OccluderColour::Floor,
    ];

    /// The colour's BGR at full light.
    pub fn bgr(self) -> [f64; 3] {
        match self {
            OccluderColour::Grey => OCCLUDER_GREY_BGR,
            OccluderColour::Dark => OCCLUDER_DARK_BGR,
            OccluderColour::Skin => OCCLUDER_SKIN_BGR,
            OccluderColour::Floor => OCCLUDER_FLOOR_BGR,
        }
    }
}

/// A specular highlight as drawn: an ellipse in bed millimetres over one
/// robot's circle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Highlight {
    /// Index of the robot in the frame's truth.
    pub robot: usize,
    /// The circle it lies on.
    pub colour: PadColour,
    /// Centre of the ellipse, bed mm.
    pub centre: BedPoint,
    /// Semi-axes (major, minor), mm.
    pub semi_axes_mm: [f64; 2],
    /// Direction of the major axis, rad.
    pub angle_rad: f64,
    /// Radiance, grey levels at full light.
    pub level: f64,
}

impl Highlight {
    /// Approximate signed distance to the ellipse's edge, mm (negative
    /// inside): with q the point in the ellipse's frame, k₀ = |q/a|,
    /// k₁ = |q/a²| (per axis), d ≈ k₀(k₀ − 1)/k₁, exact on the axes and
    /// within a few per cent of the distance elsewhere near the edge.
    pub fn signed_distance_mm(&self, x: f64, y: f64) -> f64 {
        let (s, c) = self.angle_rad.sin_cos();
        let (dx, dy) = (x - self.centre.x_mm, y - self.centre.y_mm);
        let (qx, qy) = (c * dx + s * dy, -s * dx + c * dy);
        let [a, b] = self.semi_axes_mm;
        let k0 = (qx / a).hypot(qy / b);
        let k1 = (qx / (a * a)).hypot(qy / (b * b));
        if k1 == 0.0 {
            -b.min(a)
        } else {
            k0 * (k0 - 1.0) / k1
        }
    }
}

/// An occluder as drawn, and the robot it was placed over.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Occluder {
    /// Index of the robot in the frame's truth.
    pub robot: usize,
    /// The circle it was placed over.
    pub colour: PadColour,
    /// Its shape (one of [`ClutterKind`]'s) and colour.
    pub item: ClutterItem,
}

impl RoomConditions {
    /// True when every condition is off.
    pub fn is_off(&self) -> bool {
        *self == RoomConditions::default()
    }

    /// Checks every option, naming the first one out of range.
    pub fn validate(&self) -> Result<()> {
        if let Some(cast) = &self.cast {
            let (lo, hi) = (1.0 - MAX_CAST_DEVIATION, 1.0 + MAX_CAST_DEVIATION);
            for gain in cast.gain_bgr {
                check_range("room.cast.gain_bgr", gain, lo, hi)?;
            }
            if let Some(to) = cast.drift_to_bgr {
                for gain in to {
                    check_range("room.cast.drift_to_bgr", gain, lo, hi)?;
                }
            }
            check_range(
                "room.cast.drift_period_s",
                cast.drift_period_s,
                MIN_DRIFT_PERIOD_S,
                MAX_DRIFT_PERIOD_S,
            )?;
        }
        if let Some(gradient) = &self.gradient {
            check_range(
                "room.gradient.ratio",
                gradient.ratio,
                1.0,
                MAX_GRADIENT_RATIO,
            )?;
            check_range(
                "room.gradient.direction_rad",
                gradient.direction_rad,
                -std::f64::consts::TAU,
                std::f64::consts::TAU,
            )?;
        }
        if let Some(glare) = &self.glare {
            check_fractions(
                "room.glare.fraction",
                glare.fraction,
                f64::MIN_POSITIVE,
                MAX_GLARE_FRACTION,
            )?;
            check_range("room.glare.level", glare.level, 0.0, MAX_GLARE_LEVEL)?;
            check_range("room.glare.robot_share", glare.robot_share, 0.0, 1.0)?;
        }
        if let Some(occlusion) = &self.occlusion {
            check_fractions(
                "room.occlusion.fraction",
                occlusion.fraction,
                MIN_OCCLUDED_FRACTION,
                MAX_OCCLUDED_FRACTION,
            )?;
            if occlusion.shapes.is_empty() {
                return Err(Error::Parameter {
                    name: "room.occlusion.shapes",
                    problem: "no shape to draw from".into(),
                });
            }
            if occlusion.colours.is_empty() {
                return Err(Error::Parameter {
                    name: "room.occlusion.colours",
                    problem: "no colour to draw from".into(),
                });
            }
            check_range(
                "room.occlusion.robot_share",
                occlusion.robot_share,
                0.0,
                1.0,
            )?;
        }
        Ok(())
    }
}

/// A `[min, max]` range of fractions within `[lo, hi]`, min ≤ max.
fn check_fractions(name: &'static str, range: [f64; 2], lo: f64, hi: f64) -> Result<()> {
    check_range(name, range[0], lo, hi)?;
    check_range(name, range[1], lo, hi)?;
    if range[0] > range[1] {
        return Err(Error::Parameter {
            name,
            problem: format!(
                "[{}, {}]: the minimum is above the maximum",
                range[0], range[1]
            ),
        });
    }
    Ok(())
}

/// The sample points of the coverage grid over a circle (cell centres of a
/// [`COVERAGE_GRID`]² grid over its bounding square that lie inside it).
pub fn circle_samples(centre: BedPoint, radius_mm: f64) -> impl Iterator<Item = (f64, f64)> {
    let n = COVERAGE_GRID;
    let step = 2.0 * radius_mm / n as f64;
    (0..n * n).filter_map(move |k| {
        let dx = -radius_mm + step * ((k % n) as f64 + 0.5);
        let dy = -radius_mm + step * ((k / n) as f64 + 0.5);
        (dx * dx + dy * dy <= radius_mm * radius_mm).then_some((centre.x_mm + dx, centre.y_mm + dy))
    })
}

/// Fraction of the circle's area inside a shape given by its signed
/// distance (negative inside), on the coverage grid.
pub fn covered_fraction(
    centre: BedPoint,
    radius_mm: f64,
    signed_distance_mm: impl Fn(f64, f64) -> f64,
) -> f64 {
    let (mut inside, mut total) = (0usize, 0usize);
    for (x, y) in circle_samples(centre, radius_mm) {
        total += 1;
        if signed_distance_mm(x, y) < 0.0 {
            inside += 1;
        }
    }
    inside as f64 / total.max(1) as f64
}

/// A highlight covering `fraction` of the circle (centre, radius), its
/// shape and position drawn from `rng`: an ellipse of semi-axes a ≥ b with
/// a·b = fraction·R² (so its area is the fraction of the circle's), aspect
/// a/b uniform in [1, [`MAX_GLARE_ASPECT`]], centred uniformly where it
/// stays inside the circle.
pub(super) fn place_highlight(
    rng: &mut ChaCha8Rng,
    robot: usize,
    colour: PadColour,
    centre: BedPoint,
    radius_mm: f64,
    fraction: f64,
    level: f64,
) -> Highlight {
    let aspect: f64 = rng.random_range(1.0..=MAX_GLARE_ASPECT);
    let ab = fraction * radius_mm * radius_mm;
    let (a, b) = ((ab * aspect).sqrt(), (ab / aspect).sqrt());
    let angle_rad = rng.random_range(0.0..std::f64::consts::PI);
    let reach = (radius_mm * (1.0 - GLARE_EDGE_CLEARANCE) - a).max(0.0);
    // Uniform in the disc of radius `reach`.
    let r = reach * rng.random_range(0.0f64..1.0).sqrt();
    let phi = rng.random_range(0.0..std::f64::consts::TAU);
    Highlight {
        robot,
        colour,
        centre: BedPoint::new(centre.x_mm + r * phi.cos(), centre.y_mm + r * phi.sin()),
        semi_axes_mm: [a, b],
        angle_rad,
        level,
    }
}

/// An occluder of `shape` covering `fraction` of the circle (centre,
/// radius): its size and approach direction φ are drawn from `rng`, then
/// its offset t along φ (from the circle's centre outwards) is bisected
/// until the covered fraction is `fraction`. The area of the intersection
/// of two convex shapes has a concave square root in their offset
/// (Brunn–Minkowski), so between the deepest position and the first
/// contact the fraction passes every value once it is below its maximum.
pub(super) fn place_occluder(
    rng: &mut ChaCha8Rng,
    shape: OccluderShape,
    colour_bgr: [f64; 3],
    centre: BedPoint,
    radius_mm: f64,
    fraction: f64,
) -> ClutterItem {
    let phi = rng.random_range(0.0..std::f64::consts::TAU);
    let dir = (phi.cos(), phi.sin());
    let r = radius_mm;
    let mut size = match shape {
        OccluderShape::Strip => rng.random_range(0.9..2.0) * r,
        OccluderShape::Disc => rng.random_range(1.0..1.6) * r,
        OccluderShape::Finger => rng.random_range(0.55..0.9) * r,
        OccluderShape::Polygon => rng.random_range(1.2..2.0) * r,
    };
    let polygon_unit: Vec<(f64, f64)> = if shape == OccluderShape::Polygon {
        let n = rng.random_range(POLYGON_VERTICES);
        let mut angles: Vec<f64> = (0..n)
            .map(|k| {
                let base = std::f64::consts::TAU * k as f64 / n as f64;
                base + rng.random_range(-0.3..0.3) * std::f64::consts::TAU / n as f64
            })
            .collect();
        angles.sort_by(f64::total_cmp);
        let stretch = rng.random_range(0.7..1.0);
        let spin = rng.random_range(0.0..std::f64::consts::TAU);
        angles
            .iter()
            .map(|a| {
                let (x, y) = (a.cos(), stretch * a.sin());
                let (s, c) = spin.sin_cos();
                (c * x - s * y, s * x + c * y)
            })
            .collect()
    } else {
        Vec::new()
    };
    // The shape at offset t along φ, and the offsets of its deepest
    // position and of no contact.
    let build = |size: f64, t: f64| -> ClutterItem {
        let at = |d: f64| BedPoint::new(centre.x_mm + d * dir.0, centre.y_mm + d * dir.1);
        let kind = match shape {
            OccluderShape::Strip => ClutterKind::Tape {
                centre: at(t + 0.5 * size),
                length_mm: STRIP_LENGTH_MM,
                width_mm: size,
                angle_rad: phi + std::f64::consts::FRAC_PI_2,
            },
            OccluderShape::Disc => ClutterKind::Disc {
                centre: at(t + size),
                diameter_mm: 2.0 * size,
            },
            OccluderShape::Finger => ClutterKind::Cable {
                points: vec![at(t + size), at(t + size + FINGER_LENGTH_MM)],
                width_mm: 2.0 * size,
            },
            OccluderShape::Polygon => {
                let c = at(t + size);
                ClutterKind::Polygon {
                    vertices: polygon_unit
                        .iter()
                        .map(|(x, y)| BedPoint::new(c.x_mm + size * x, c.y_mm + size * y))
                        .collect(),
                }
            }
        };
        ClutterItem { kind, colour_bgr }
    };
    // t is the offset of the shape's near edge along φ: t = −r puts it at
    // the far side of the circle (deepest), t = r just outside.
    let cover =
        |item: &ClutterItem| covered_fraction(centre, r, |x, y| item.signed_distance_mm(x, y));
    let deepest = |size: f64| match shape {
        // The strip's middle, the disc's and the polygon's centre over
        // the circle's centre.
        OccluderShape::Strip => -0.5 * size,
        OccluderShape::Disc | OccluderShape::Polygon => -size,
        OccluderShape::Finger => -r - size,
    };
    for _ in 0..OCCLUDER_GROWTH_ATTEMPTS {
        if cover(&build(size, deepest(size))) >= fraction {
            break;
        }
        size *= OCCLUDER_GROWTH;
    }
    let (mut inner, mut outer) = (deepest(size), r);
    if cover(&build(size, inner)) < fraction {
        return build(size, inner);
    }
    for _ in 0..PLACEMENT_BISECTIONS {
        let mid = 0.5 * (inner + outer);
        if cover(&build(size, mid)) >= fraction {
            inner = mid;
        } else {
            outer = mid;
        }
    }
    build(size, inner)
}

/// What one pad circle shows in a frame: fractions of its area at
/// mid-exposure, on the coverage grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CircleTruth {
    /// Inside the image (raw pixels −½ … size − ½ through the lens).
    pub in_image: f64,
    /// Inside the image and under an occluder.
    pub occluded: f64,
    /// Inside the image, under a highlight and not occluded.
    pub glare: f64,
    /// Inside the image and not occluded: what the camera sees of the
    /// circle (highlights included).
    pub visible: f64,
}

impl CircleTruth {
    /// A circle seen whole.
    pub const WHOLE: CircleTruth = CircleTruth {
        in_image: 1.0,
        occluded: 0.0,
        glare: 0.0,
        visible: 1.0,
    };

    /// True when part of the circle lies outside the image.
    pub fn cut_by_border(&self) -> bool {
        self.in_image < 1.0
    }

    /// True when an occluder covers part of it.
    pub fn occluded_at_all(&self) -> bool {
        self.occluded > 0.0
    }

    /// True when a highlight covers part of it.
    pub fn glared(&self) -> bool {
        self.glare > 0.0
    }
}

/// Outline points checked for a circle lying whole in the image.
const OUTLINE_POINTS: usize = 32;
/// The outline must lie this far inside the image for the fast path, px.
const OUTLINE_MARGIN_PX: f64 = 1.0;

/// The truth of one circle (centre and radius in bed mm) among the frame's
/// occluders and its own highlight.
pub(super) fn circle_truth(
    camera: &padtrack_geometry::Camera,
    centre: BedPoint,
    radius_mm: f64,
    occluders: &[Occluder],
    highlight: Option<&Highlight>,
) -> CircleTruth {
    let (w, h) = (f64::from(camera.width), f64::from(camera.height));
    let in_image = |p: BedPoint, margin: f64| {
        camera.bed_to_raw(p).is_ok_and(|raw| {
            raw.u >= -0.5 + margin
                && raw.v >= -0.5 + margin
                && raw.u <= w - 0.5 - margin
                && raw.v <= h - 0.5 - margin
        })
    };
    let near: Vec<&ClutterItem> = occluders
        .iter()
        .map(|o| &o.item)
        .filter(|item| {
            let (lo, hi) = item.bounds_mm();
            lo.x_mm <= centre.x_mm + radius_mm
                && hi.x_mm >= centre.x_mm - radius_mm
                && lo.y_mm <= centre.y_mm + radius_mm
                && hi.y_mm >= centre.y_mm - radius_mm
        })
        .collect();
    let whole_in_image = (0..OUTLINE_POINTS).all(|k| {
        let a = std::f64::consts::TAU * k as f64 / OUTLINE_POINTS as f64;
        in_image(
            BedPoint::new(
                centre.x_mm + radius_mm * a.cos(),
                centre.y_mm + radius_mm * a.sin(),
            ),
            OUTLINE_MARGIN_PX,
        )
    });
    if near.is_empty() && highlight.is_none() && whole_in_image {
        return CircleTruth::WHOLE;
    }
    let (mut total, mut seen, mut occluded, mut glare) = (0usize, 0usize, 0usize, 0usize);
    for (x, y) in circle_samples(centre, radius_mm) {
        total += 1;
        if !(whole_in_image || in_image(BedPoint::new(x, y), 0.0)) {
            continue;
        }
        seen += 1;
        if near.iter().any(|item| item.signed_distance_mm(x, y) < 0.0) {
            occluded += 1;
        } else if highlight.is_some_and(|g| g.signed_distance_mm(x, y) < 0.0) {
            glare += 1;
        }
    }
    let total = total.max(1) as f64;
    CircleTruth {
        in_image: seen as f64 / total,
        occluded: occluded as f64 / total,
        glare: glare as f64 / total,
        visible: (seen - occluded) as f64 / total,
    }
}
