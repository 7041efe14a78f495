//! The formation as a Foxglove scene (`/padtrack/formation`): segments as
//! line strips, vertices as small grey spheres, and each robot's current
//! goal (its virtual point once the travel phase runs) as a coloured
//! sphere, in the bed frame, metres.

use foxglove::messages::{
    Color, LinePrimitive, Point3, SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive,
    Vector3, line_primitive,
};
use padtrack_control::Formation;
use padtrack_mcap::writer::{BED_FRAME, foxglove_pose};
use padtrack_types::{BedPoint, BedPose, RobotId};

/// Topic of the formation scene.
pub const FORMATION_TOPIC: &str = "/padtrack/formation";
/// Points per segment polyline.
const SEGMENT_POINTS: usize = 64;
/// Line width of the segments, m.
const SEGMENT_THICKNESS_M: f64 = 0.008;
/// Diameter of the vertex markers, m.
const VERTEX_DIAMETER_M: f64 = 0.04;
/// Diameter of the goal markers, m.
const GOAL_DIAMETER_M: f64 = 0.05;
/// Label height, m.
const LABEL_SIZE_M: f64 = 0.06;
const MM_PER_M: f64 = 1000.0;

/// The colour of robot `id` (shared with the report).
pub fn robot_colour(id: RobotId) -> (f64, f64, f64) {
    const PALETTE: [(f64, f64, f64); 6] = [
        (0.12, 0.47, 0.71),
        (0.84, 0.15, 0.16),
        (0.17, 0.63, 0.17),
        (0.58, 0.40, 0.74),
        (1.00, 0.50, 0.05),
        (0.55, 0.34, 0.29),
    ];
    PALETTE[(id.0 as usize).wrapping_sub(1) % PALETTE.len()]
}

fn colour((r, g, b): (f64, f64, f64), a: f64) -> Color {
    Color { r, g, b, a }
}

fn metres(p: BedPoint) -> Point3 {
    Point3 {
        x: p.x_mm / MM_PER_M,
        y: p.y_mm / MM_PER_M,
        z: 0.0,
    }
}

fn sphere(p: BedPoint, diameter_m: f64, c: Color) -> SpherePrimitive {
    SpherePrimitive {
        pose: Some(foxglove_pose(&BedPose::new(p.x_mm, p.y_mm, 0.0))),
        size: Some(Vector3 {
            x: diameter_m,
            y: diameter_m,
            z: diameter_m,
        }),
        color: Some(c),
    }
}

fn label(p: BedPoint, text: String, c: Color) -> TextPrimitive {
    TextPrimitive {
        pose: Some(foxglove_pose(&BedPose::new(p.x_mm, p.y_mm + 40.0, 0.0))),
        billboard: true,
        font_size: LABEL_SIZE_M,
        scale_invariant: false,
        color: Some(c),
        text,
    }
}

/// The whole formation scene with the current goals.
pub fn formation_scene(formation: &Formation, goals: &[(RobotId, BedPoint)]) -> SceneUpdate {
    let grey = colour((0.6, 0.6, 0.6), 1.0);
    let mut statics = SceneEntity {
        frame_id: BED_FRAME.into(),
        id: "formation".into(),
        ..Default::default()
    };
    for segment in &formation.segments {
        let length = segment.shape.length_mm();
        let points = (0..=SEGMENT_POINTS)
            .map(|k| {
                metres(
                    segment
                        .shape
                        .point_at(length * k as f64 / SEGMENT_POINTS as f64),
                )
            })
            .collect();
        statics.lines.push(LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            thickness: SEGMENT_THICKNESS_M,
            points,
            color: Some(colour((0.35, 0.35, 0.35), 1.0)),
            ..Default::default()
        });
    }
    for vertex in &formation.vertices {
        statics
            .spheres
            .push(sphere(vertex.point, VERTEX_DIAMETER_M, grey));
        statics
            .texts
            .push(label(vertex.point, vertex.name.clone(), grey));
    }
    let mut moving = SceneEntity {
        frame_id: BED_FRAME.into(),
        id: "virtual-points".into(),
        ..Default::default()
    };
    for &(id, goal) in goals {
        let c = colour(robot_colour(id), 0.9);
        moving.spheres.push(sphere(goal, GOAL_DIAMETER_M, c));
        moving.texts.push(label(goal, format!("goal {id}"), c));
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![statics, moving],
    }
}
