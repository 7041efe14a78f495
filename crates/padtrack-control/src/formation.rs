//! Formations as data (paper section 8).
//!
//! A formation has named vertices, segments (straight lines or circular
//! arcs) that pass through one or two vertices each, and an assignment of
//! robots to segments. For the first `approach_s` seconds each robot's goal
//! is the nearest point of its segment; then a virtual point starts there
//! and moves along the segment at the formation's speed towards the robot's
//! vertex, where it stops. Each robot tracks its virtual point.
//!
//! On a segment with two vertices and two robots, a robot without an
//! explicit vertex gets the vertex whose order along the segment matches
//! its own order at the start of the travel phase (so robots on one segment
//! never cross).
//!
//! The TOML format (see `calibration/formations/*.toml`):
//!
//! ```toml
//! name = "square"
//! approach_s = 3.0
//! speed = { px_per_s = 20.0 }         # or { mm_per_s = 64.0 }
//! [[vertices]]
//! name = "bl"
//! x_mm = 940.0
//! y_mm = 600.0
//! [[segments]]
//! name = "bottom"
//! shape = { kind = "line", from = [440.0, 600.0], to = [2040.0, 600.0] }
//! vertices = ["bl", "br"]
//! [[robots]]
//! robot = 1
//! segment = "bottom"                  # vertex = "bl" to pin it
//! ```
//!
//! Arcs: `shape = { kind = "arc", centre = [x, y], radius_mm = R,
//! start_deg = a, end_deg = b }`, counter-clockwise when b > a.

use std::f64::consts::TAU;

use padtrack_geometry::PixelScale;
use padtrack_geometry::limits::MAX_ABS_BED_COORDINATE_MM;
use padtrack_types::{BedPoint, MAX_ROBOTS_PER_FRAME, RobotId};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A vertex must lie this close to each segment that names it (mm).
pub const VERTEX_ON_SEGMENT_TOLERANCE_MM: f64 = 1.0;
/// Most vertices, and most segments, one formation may have.
pub const MAX_FORMATION_ELEMENTS: usize = 256;
/// Longest vertex or segment name, characters.
pub const MAX_FORMATION_NAME_CHARS: usize = 64;
/// Longest approach phase, s (an hour).
pub const MAX_APPROACH_S: f64 = 3600.0;
/// Fastest virtual point, mm/s (10 m/s; the robots do 0.3 m/s).
pub const MAX_TRAVEL_MM_PER_S: f64 = 10_000.0;
/// Fastest virtual point given in pixels, px/s.
pub const MAX_TRAVEL_PX_PER_S: f64 = 10_000.0;
/// Names of the built-in formations.
pub const PRESET_NAMES: &str = "triangle, square";

const TRIANGLE_TOML: &str = include_str!("../../../calibration/formations/triangle.toml");
const SQUARE_TOML: &str = include_str!("../../../calibration/formations/square.toml");

/// Speed of the virtual points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TravelSpeed {
    /// Speed in image pixels per second, converted with the pixel scale.
    PixelsPerSecond(f64),
    /// Speed on the bed, millimetres per second.
    MillimetresPerSecond(f64),
}

impl TravelSpeed {
    /// mm/s along a unit tangent.
    pub fn mm_per_s(&self, scale: &PixelScale, tangent: (f64, f64)) -> f64 {
        match *self {
            TravelSpeed::PixelsPerSecond(px) => scale.mm_per_s(px, tangent),
            TravelSpeed::MillimetresPerSecond(mm) => mm,
        }
    }
}

/// The geometry of one segment, parameterised by arc length s ∈ [0, L].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SegmentShape {
    /// Straight line from `from` to `to`.
    Line {
        /// Start, s = 0, millimetres.
        from: BedPoint,
        /// End, s = L, millimetres.
        to: BedPoint,
    },
    /// Circular arc from `start_rad`, sweeping `sweep_rad` (counter-clockwise
    /// when positive).
    Arc {
        /// Centre of the circle, millimetres.
        centre: BedPoint,
        /// Radius, millimetres.
        radius_mm: f64,
        /// Angle of the start point about the centre, from bed +x, radians.
        start_rad: f64,
        /// Angle swept, radians (L = radius · |sweep|).
        sweep_rad: f64,
    },
}

impl SegmentShape {
    /// Length L in mm.
    pub fn length_mm(&self) -> f64 {
        match *self {
            SegmentShape::Line { from, to } => from.distance(&to),
            SegmentShape::Arc {
                radius_mm,
                sweep_rad,
                ..
            } => radius_mm * sweep_rad.abs(),
        }
    }

    /// The point at arc length `s` (clamped to [0, L]).
    pub fn point_at(&self, s: f64) -> BedPoint {
        let s = s.clamp(0.0, self.length_mm());
        match *self {
            SegmentShape::Line { from, to } => {
                let length = self.length_mm();
                let t = if length > 0.0 { s / length } else { 0.0 };
                BedPoint::new(
                    from.x_mm + t * (to.x_mm - from.x_mm),
                    from.y_mm + t * (to.y_mm - from.y_mm),
                )
            }
            SegmentShape::Arc {
                centre,
                radius_mm,
                start_rad,
                sweep_rad,
            } => {
                let angle = start_rad + sweep_rad.signum() * s / radius_mm;
                BedPoint::new(
                    centre.x_mm + radius_mm * angle.cos(),
                    centre.y_mm + radius_mm * angle.sin(),
                )
            }
        }
    }

    /// Unit tangent (direction of increasing s) at `s`.
    pub fn tangent_at(&self, s: f64) -> (f64, f64) {
        match *self {
            SegmentShape::Line { from, to } => {
                let length = self.length_mm();
                if length > 0.0 {
                    (
                        (to.x_mm - from.x_mm) / length,
                        (to.y_mm - from.y_mm) / length,
                    )
                } else {
                    (1.0, 0.0)
                }
            }
            SegmentShape::Arc {
                radius_mm,
                start_rad,
                sweep_rad,
                ..
            } => {
                let direction = sweep_rad.signum();
                let angle = start_rad + direction * s.clamp(0.0, self.length_mm()) / radius_mm;
                (-direction * angle.sin(), direction * angle.cos())
            }
        }
    }

    /// Arc length of the point of the segment nearest to `p`.
    pub fn project(&self, p: BedPoint) -> f64 {
        let length = self.length_mm();
        match *self {
            SegmentShape::Line { from, to } => {
                if length == 0.0 {
                    return 0.0;
                }
                let (dx, dy) = (to.x_mm - from.x_mm, to.y_mm - from.y_mm);
                let t = ((p.x_mm - from.x_mm) * dx + (p.y_mm - from.y_mm) * dy) / (length * length);
                if t.is_nan() {
                    0.0
                } else {
                    t.clamp(0.0, 1.0) * length
                }
            }
            SegmentShape::Arc {
                centre,
                radius_mm,
                start_rad,
                sweep_rad,
            } => {
                let (dx, dy) = (p.x_mm - centre.x_mm, p.y_mm - centre.y_mm);
                if dx == 0.0 && dy == 0.0 {
                    return 0.0;
                }
                let angle = dy.atan2(dx);
                let along = (sweep_rad.signum() * (angle - start_rad)).rem_euclid(TAU);
                if along <= sweep_rad.abs() {
                    return along * radius_mm;
                }
                // Outside the arc's angular span: the nearer end.
                if p.distance(&self.point_at(0.0)) <= p.distance(&self.point_at(length)) {
                    0.0
                } else {
                    length
                }
            }
        }
    }
}

/// A named formation vertex.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vertex {
    /// The vertex's name in the formation file.
    pub name: String,
    /// Where it is on the bed, millimetres.
    pub point: BedPoint,
}

/// A segment with its vertices (indices into [`Formation::vertices`]) and
/// their arc lengths along it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// The segment's name in the formation file.
    pub name: String,
    /// Its geometry.
    pub shape: SegmentShape,
    /// Its vertices, indices into [`Formation::vertices`], in order along it.
    pub vertices: Vec<usize>,
    /// Arc length s of each of `vertices` along the segment, mm.
    pub vertex_s: Vec<f64>,
}

/// One robot's segment, and its vertex if pinned.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    /// The robot.
    pub robot: RobotId,
    /// Its segment, an index into [`Formation::segments`].
    pub segment: usize,
    /// Its vertex, an index into [`Formation::vertices`]; `None`: it travels the whole segment.
    pub vertex: Option<usize>,
}

/// A validated formation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Formation {
    /// The formation's name.
    pub name: String,
    /// Approach phase length, s.
    pub approach_s: f64,
    /// Speed of the virtual points along their segments.
    pub speed: TravelSpeed,
    /// Named vertices.
    pub vertices: Vec<Vertex>,
    /// Segments the robots travel.
    pub segments: Vec<Segment>,
    /// Which robot travels which segment.
    pub assignments: Vec<Assignment>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FormationFile {
    name: String,
    approach_s: f64,
    speed: SpeedFile,
    vertices: Vec<VertexFile>,
    segments: Vec<SegmentFile>,
    robots: Vec<AssignmentFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpeedFile {
    px_per_s: Option<f64>,
    mm_per_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VertexFile {
    name: String,
    x_mm: f64,
    y_mm: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SegmentFile {
    name: String,
    shape: ShapeFile,
    vertices: Vec<String>,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
enum ShapeFile {
    Line {
        from: [f64; 2],
        to: [f64; 2],
    },
    Arc {
        centre: [f64; 2],
        radius_mm: f64,
        start_deg: f64,
        end_deg: f64,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AssignmentFile {
    robot: u32,
    segment: String,
    vertex: Option<String>,
}

impl Formation {
    /// A built-in formation: `triangle` or `square`.
    pub fn preset(name: &str) -> Result<Formation> {
        match name {
            "triangle" => Formation::from_toml(TRIANGLE_TOML),
            "square" => Formation::from_toml(SQUARE_TOML),
            _ => Err(Error::UnknownPreset {
                kind: "formation",
                name: name.to_owned(),
                known: PRESET_NAMES,
            }),
        }
    }

    /// Parses and validates a formation TOML text.
    pub fn from_toml(text: &str) -> Result<Formation> {
        let file: FormationFile = toml::from_str(text)?;
        let name = file.name.clone();
        let fail = |reason: String| Error::Formation {
            formation: name.clone(),
            reason,
        };
        check_name("formation", &file.name).map_err(fail)?;
        for (what, count) in [
            ("vertices", file.vertices.len()),
            ("segments", file.segments.len()),
        ] {
            if count > MAX_FORMATION_ELEMENTS {
                return Err(fail(format!(
                    "{count} {what}; at most {MAX_FORMATION_ELEMENTS} are taken"
                )));
            }
        }
        if file.robots.len() > MAX_ROBOTS_PER_FRAME {
            return Err(fail(format!(
                "{} robots; at most {MAX_ROBOTS_PER_FRAME} are taken",
                file.robots.len()
            )));
        }
        if !(file.approach_s.is_finite() && (0.0..=MAX_APPROACH_S).contains(&file.approach_s)) {
            return Err(fail(format!(
                "approach_s = {} must be a finite number from 0 to {MAX_APPROACH_S} s",
                file.approach_s
            )));
        }
        let in_speed_range = |v: f64, max: f64| v.is_finite() && v > 0.0 && v <= max;
        let speed = match (file.speed.px_per_s, file.speed.mm_per_s) {
            (Some(px), None) if in_speed_range(px, MAX_TRAVEL_PX_PER_S) => {
                TravelSpeed::PixelsPerSecond(px)
            }
            (None, Some(mm)) if in_speed_range(mm, MAX_TRAVEL_MM_PER_S) => {
                TravelSpeed::MillimetresPerSecond(mm)
            }
            _ => {
                return Err(fail(format!(
                    "speed needs exactly one of px_per_s (0 < px_per_s ≤ {MAX_TRAVEL_PX_PER_S}) \
                     or mm_per_s (0 < mm_per_s ≤ {MAX_TRAVEL_MM_PER_S})"
                )));
            }
        };
        let mut vertices = Vec::with_capacity(file.vertices.len());
        for v in &file.vertices {
            check_name("vertex", &v.name).map_err(fail)?;
            if !(v.x_mm.is_finite() && v.y_mm.is_finite()) {
                return Err(fail(format!(
                    "vertex `{}` has a non-finite coordinate",
                    v.name
                )));
            }
            if !on_bed(&[v.x_mm, v.y_mm]) {
                return Err(fail(format!(
                    "vertex `{}` lies beyond ±{MAX_ABS_BED_COORDINATE_MM} mm",
                    v.name
                )));
            }
            if vertices.iter().any(|w: &Vertex| w.name == v.name) {
                return Err(fail(format!("vertex `{}` is defined twice", v.name)));
            }
            vertices.push(Vertex {
                name: v.name.clone(),
                point: BedPoint::new(v.x_mm, v.y_mm),
            });
        }
        let mut segments: Vec<Segment> = Vec::with_capacity(file.segments.len());
        for seg in &file.segments {
            check_name("segment", &seg.name).map_err(fail)?;
            if segments.iter().any(|s| s.name == seg.name) {
                return Err(fail(format!("segment `{}` is defined twice", seg.name)));
            }
            let shape = shape_from_file(&seg.shape)
                .map_err(|reason| fail(format!("segment `{}`: {reason}", seg.name)))?;
            if seg.vertices.is_empty() || seg.vertices.len() > 2 {
                return Err(fail(format!(
                    "segment `{}` must pass through one or two vertices, not {}",
                    seg.name,
                    seg.vertices.len()
                )));
            }
            let mut indices = Vec::new();
            let mut vertex_s = Vec::new();
            for vname in &seg.vertices {
                let index = vertices
                    .iter()
                    .position(|v| &v.name == vname)
                    .ok_or_else(|| {
                        fail(format!(
                            "segment `{}` names unknown vertex `{vname}`",
                            seg.name
                        ))
                    })?;
                let s = shape.project(vertices[index].point);
                let off = shape.point_at(s).distance(&vertices[index].point);
                if off > VERTEX_ON_SEGMENT_TOLERANCE_MM {
                    return Err(fail(format!(
                        "vertex `{vname}` is {off:.1} mm off segment `{}` (tolerance {VERTEX_ON_SEGMENT_TOLERANCE_MM} mm)",
                        seg.name
                    )));
                }
                indices.push(index);
                vertex_s.push(s);
            }
            segments.push(Segment {
                name: seg.name.clone(),
                shape,
                vertices: indices,
                vertex_s,
            });
        }
        let mut assignments: Vec<Assignment> = Vec::with_capacity(file.robots.len());
        for a in &file.robots {
            let robot = RobotId(a.robot);
            if assignments.iter().any(|b| b.robot == robot) {
                return Err(fail(format!("robot {robot} is assigned twice")));
            }
            let segment = segments
                .iter()
                .position(|s| s.name == a.segment)
                .ok_or_else(|| {
                    fail(format!(
                        "robot {robot} names unknown segment `{}`",
                        a.segment
                    ))
                })?;
            let vertex = match &a.vertex {
                None => None,
                Some(vname) => Some(
                    segments[segment]
                        .vertices
                        .iter()
                        .copied()
                        .find(|&i| &vertices[i].name == vname)
                        .ok_or_else(|| {
                            fail(format!(
                                "robot {robot}: vertex `{vname}` is not on segment `{}`",
                                a.segment
                            ))
                        })?,
                ),
            };
            assignments.push(Assignment {
                robot,
                segment,
                vertex,
            });
        }
        if assignments.is_empty() {
            return Err(fail("no robots assigned".into()));
        }
        for (index, seg) in segments.iter().enumerate() {
            let on_segment: Vec<&Assignment> =
                assignments.iter().filter(|a| a.segment == index).collect();
            if on_segment.len() > seg.vertices.len() {
                return Err(fail(format!(
                    "segment `{}` has {} robots but only {} vertices",
                    seg.name,
                    on_segment.len(),
                    seg.vertices.len()
                )));
            }
            let pinned: Vec<usize> = on_segment.iter().filter_map(|a| a.vertex).collect();
            for (i, v) in pinned.iter().enumerate() {
                if pinned[..i].contains(v) {
                    return Err(fail(format!(
                        "two robots are pinned to vertex `{}`",
                        vertices[*v].name
                    )));
                }
            }
        }
        Ok(Formation {
            name,
            approach_s: file.approach_s,
            speed,
            vertices,
            segments,
            assignments,
        })
    }

    /// The robots of the formation, in assignment order.
    pub fn robots(&self) -> Vec<RobotId> {
        self.assignments.iter().map(|a| a.robot).collect()
    }
}

/// Every coordinate within ±[`MAX_ABS_BED_COORDINATE_MM`].
fn on_bed(values: &[f64]) -> bool {
    values.iter().all(|v| v.abs() <= MAX_ABS_BED_COORDINATE_MM)
}

/// A name: not empty, at most [`MAX_FORMATION_NAME_CHARS`], no control
/// characters (names end up in reports and logs).
fn check_name(what: &str, name: &str) -> std::result::Result<(), String> {
    if name.trim().is_empty() {
        return Err(format!("a {what} name is empty"));
    }
    if name.chars().count() > MAX_FORMATION_NAME_CHARS || name.chars().any(char::is_control) {
        let shown: String = name.chars().take(MAX_FORMATION_NAME_CHARS).collect();
        return Err(format!(
            "{what} name `{}…` is longer than {MAX_FORMATION_NAME_CHARS} characters or has control characters",
            shown.escape_debug()
        ));
    }
    Ok(())
}

fn shape_from_file(shape: &ShapeFile) -> std::result::Result<SegmentShape, String> {
    let all_finite = |values: &[f64]| values.iter().all(|v| v.is_finite());
    match *shape {
        ShapeFile::Line { from, to } => {
            if !all_finite(&[from[0], from[1], to[0], to[1]]) {
                return Err("non-finite line end".into());
            }
            if !on_bed(&[from[0], from[1], to[0], to[1]]) {
                return Err(format!("line end beyond ±{MAX_ABS_BED_COORDINATE_MM} mm"));
            }
            let shape = SegmentShape::Line {
                from: BedPoint::new(from[0], from[1]),
                to: BedPoint::new(to[0], to[1]),
            };
            if shape.length_mm() <= 0.0 {
                return Err("line has zero length".into());
            }
            Ok(shape)
        }
        ShapeFile::Arc {
            centre,
            radius_mm,
            start_deg,
            end_deg,
        } => {
            if !all_finite(&[centre[0], centre[1], radius_mm, start_deg, end_deg]) {
                return Err("non-finite arc parameter".into());
            }
            if !on_bed(&[centre[0], centre[1], radius_mm])
                || start_deg.abs() > 360.0
                || end_deg.abs() > 720.0
            {
                return Err(format!(
                    "arc beyond ±{MAX_ABS_BED_COORDINATE_MM} mm (centre, radius) or its angles \
                     beyond ±360° (start_deg) and ±720° (end_deg)"
                ));
            }
            let sweep = (end_deg - start_deg).to_radians();
            if radius_mm <= 0.0 || sweep == 0.0 || sweep.abs() > TAU {
                return Err("arc needs radius_mm > 0 and 0 < |end_deg − start_deg| ≤ 360".into());
            }
            Ok(SegmentShape::Arc {
                centre: BedPoint::new(centre[0], centre[1]),
                radius_mm,
                start_rad: start_deg.to_radians(),
                sweep_rad: sweep,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn presets_parse() {
        let t = Formation::preset("triangle").unwrap();
        assert_eq!(t.assignments.len(), 3);
        assert_eq!(t.segments.len(), 3);
        assert_eq!(t.approach_s, 8.0);
        assert_eq!(t.speed, TravelSpeed::PixelsPerSecond(20.0));
        // Equilateral.
        let p: Vec<BedPoint> = t.vertices.iter().map(|v| v.point).collect();
        let sides = [
            p[0].distance(&p[1]),
            p[1].distance(&p[2]),
            p[2].distance(&p[0]),
        ];
        for s in sides {
            assert!((s - sides[0]).abs() < 0.5, "{sides:?}");
        }
        let s = Formation::preset("square").unwrap();
        assert_eq!(s.assignments.len(), 4);
        assert_eq!(s.segments.len(), 2);
        assert_eq!(s.approach_s, 3.0);
        let q: Vec<BedPoint> = s.vertices.iter().map(|v| v.point).collect();
        let side = q[0].distance(&q[1]);
        let mut distances: Vec<f64> = (0..4)
            .flat_map(|i| ((i + 1)..4).map(move |j| (i, j)))
            .map(|(i, j)| q[i].distance(&q[j]) / side)
            .collect();
        distances.sort_by(f64::total_cmp);
        for (d, want) in distances
            .iter()
            .zip([1.0, 1.0, 1.0, 1.0, 2f64.sqrt(), 2f64.sqrt()])
        {
            assert!((d - want).abs() < 1e-3, "{distances:?}");
        }
        assert!(Formation::preset("hexagon").is_err());
    }

    #[test]
    fn bad_formations_name_the_problem() {
        let good = include_str!("../../../calibration/formations/square.toml");
        let cases = [
            (
                good.replace("approach_s = 3.0", "approach_s = -1.0"),
                "approach_s",
            ),
            (
                good.replace("vertices = [\"bl\", \"br\"]", "vertices = [\"bl\", \"zz\"]"),
                "zz",
            ),
            (
                good.replace("segment = \"bottom\"", "segment = \"nowhere\""),
                "nowhere",
            ),
            (
                good.replace("x_mm = 940.0", "x_mm = 930.0")
                    .replace("y_mm = 600.0", "y_mm = 620.0"),
                "off segment",
            ),
            (good.replace("px_per_s = 20.0", "px_per_s = 0.0"), "speed"),
            // Absurd numbers and sizes (issue 14).
            (good.replace("px_per_s = 20.0", "px_per_s = 1e300"), "speed"),
            (
                good.replace("approach_s = 3.0", "approach_s = 1e300"),
                "approach_s",
            ),
            (good.replace("x_mm = 940.0", "x_mm = 1e300"), "beyond"),
            (
                good.replace("name = \"bl\"", &format!("name = \"{}\"", "v".repeat(100))),
                "longer than 64",
            ),
            (String::new(), "missing field `name`"),
            (
                good.replace("name = \"square\"", "name = \"square\"\ncolour = 3"),
                "colour",
            ),
        ];
        for (text, needle) in cases {
            let err = Formation::from_toml(&text).unwrap_err().to_string();
            assert!(err.contains(needle), "{needle}: {err}");
        }
    }

    #[test]
    fn arc_geometry() {
        let arc = SegmentShape::Arc {
            centre: BedPoint::new(0.0, 0.0),
            radius_mm: 100.0,
            start_rad: 0.0,
            sweep_rad: std::f64::consts::FRAC_PI_2,
        };
        assert!((arc.length_mm() - 50.0 * std::f64::consts::PI).abs() < 1e-9);
        let mid = arc.point_at(arc.length_mm() / 2.0);
        assert!((mid.x_mm - mid.y_mm).abs() < 1e-9);
        let s = arc.project(BedPoint::new(300.0, 300.0));
        assert!((s - arc.length_mm() / 2.0).abs() < 1e-9);
        assert_eq!(arc.project(BedPoint::new(100.0, -50.0)), 0.0);
        let (tx, ty) = arc.tangent_at(0.0);
        assert!(tx.abs() < 1e-12 && (ty - 1.0).abs() < 1e-12);
    }

    #[test]
    fn pixel_speed_follows_the_axis_scales() {
        let scale = PixelScale::default();
        assert!((scale.mm_per_s(20.0, (1.0, 0.0)) - 64.58).abs() < 1e-9);
        assert!((scale.mm_per_s(20.0, (0.0, -1.0)) - 63.54).abs() < 1e-9);
    }

    proptest! {
        /// The projection is the nearest point of a line segment.
        #[test]
        fn projection_is_nearest(
            ax in -500.0f64..500.0, ay in -500.0f64..500.0,
            bx in -500.0f64..500.0, by in -500.0f64..500.0,
            px in -800.0f64..800.0, py in -800.0f64..800.0,
        ) {
            let line = SegmentShape::Line { from: BedPoint::new(ax, ay), to: BedPoint::new(bx, by) };
            prop_assume!(line.length_mm() > 1.0);
            let p = BedPoint::new(px, py);
            let best = line.point_at(line.project(p)).distance(&p);
            for k in 0..=100 {
                let q = line.point_at(line.length_mm() * k as f64 / 100.0);
                prop_assert!(best <= q.distance(&p) + 1e-9);
            }
        }
    }
}
