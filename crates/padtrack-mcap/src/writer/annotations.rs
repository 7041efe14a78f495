//! One frame's tracking as Foxglove messages: poses (metres, quaternions,
//! REP 103), bed → robot transforms and the pad overlay of the image panel
//! (origin at the top-left corner of the top-left pixel, so a pixel centre
//! (u, v) in padtrack's OpenCV convention is drawn at (u + 0.5, v + 0.5)).

use foxglove::messages::{
    CircleAnnotation, Color, FrameTransform, FrameTransforms, ImageAnnotations, Point2,
    PointsAnnotation, Pose, PoseInFrame, PosesInFrame, Quaternion, TextAnnotation, Timestamp,
    Vector3, points_annotation,
};
use padtrack_types::{PadColour, PadDetection, RobotId, RobotPose};

use super::topics::{BED_FRAME, robot_frame};

/// Millimetres per metre.
const MM_PER_M: f64 = 1000.0;
/// Outline width of the circle overlays, pixels.
const OVERLAY_LINE_PX: f64 = 2.0;
/// Font size of the robot labels, pixels.
const LABEL_FONT_PX: f64 = 14.0;

/// A pose on the bed in Foxglove's units.
pub fn foxglove_pose(pose: &padtrack_types::BedPose) -> Pose {
    let half = 0.5 * pose.theta_rad;
    Pose {
        position: Some(Vector3 {
            x: pose.x_mm / MM_PER_M,
            y: pose.y_mm / MM_PER_M,
            z: 0.0,
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: half.sin(),
            w: half.cos(),
        }),
    }
}

fn colour(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

fn pad_colour(c: PadColour) -> Color {
    match c {
        PadColour::Yellow => colour(1.0, 0.85, 0.0, 1.0),
        PadColour::Blue => colour(0.1, 0.45, 1.0, 1.0),
    }
}

fn overlay_point(p: padtrack_types::PixelPoint) -> Point2 {
    Point2 {
        x: p.u + 0.5,
        y: p.v + 0.5,
    }
}

/// One frame's robots as Foxglove messages: all measured robots as
/// PosesInFrame, each identified one as PoseInFrame and as a bed → robot
/// transform (metres and quaternions, frame `bed`). Predictions (robots
/// the tracker coasts) are left out: these topics carry measurements only,
/// and predictions go on the companion channel ([`super::covariance`]).
/// Shared by recordings and the live view so both show the same thing.
#[derive(Debug, Clone, Default)]
pub struct TrackingMessages {
    /// Every robot of the frame, on [`super::POSES_TOPIC`].
    pub poses: PosesInFrame,
    /// Each identified robot's pose, for its own topic.
    pub robots: Vec<(RobotId, PoseInFrame)>,
    /// The bed → robot transforms of the identified robots.
    pub transforms: FrameTransforms,
}

impl TrackingMessages {
    /// The messages of `robots`, stamped `stamp`.
    pub fn new(stamp: Timestamp, robots: &[RobotPose]) -> Self {
        let measured = || robots.iter().filter(|r| !r.predicted);
        let mut out = Self {
            poses: PosesInFrame {
                timestamp: Some(stamp),
                frame_id: BED_FRAME.into(),
                poses: measured().map(|r| foxglove_pose(&r.pose)).collect(),
            },
            ..Self::default()
        };
        for robot in measured() {
            let Some(id) = robot.id else { continue };
            let pose = foxglove_pose(&robot.pose);
            out.transforms.transforms.push(FrameTransform {
                timestamp: Some(stamp),
                parent_frame_id: BED_FRAME.into(),
                child_frame_id: robot_frame(id),
                translation: pose.position,
                rotation: pose.orientation,
            });
            out.robots.push((
                id,
                PoseInFrame {
                    timestamp: Some(stamp),
                    frame_id: BED_FRAME.into(),
                    pose: Some(pose),
                },
            ));
        }
        out
    }
}

/// The pad overlay of one frame: both circles of each pad, a line from the
/// blue to the yellow centre (the heading), and each measured robot's id.
pub fn annotations(
    stamp: Timestamp,
    robots: &[RobotPose],
    pads: &[PadDetection],
) -> ImageAnnotations {
    let mut out = ImageAnnotations {
        timestamp: Some(stamp),
        ..Default::default()
    };
    for pad in pads {
        for circle in [&pad.yellow, &pad.blue] {
            out.circles.push(CircleAnnotation {
                timestamp: Some(stamp),
                position: Some(overlay_point(circle.centre)),
                diameter: 2.0 * circle.radius_px,
                thickness: OVERLAY_LINE_PX,
                fill_color: Some(colour(0.0, 0.0, 0.0, 0.0)),
                outline_color: Some(pad_colour(circle.colour)),
                metadata: Vec::new(),
            });
        }
        out.points.push(PointsAnnotation {
            timestamp: Some(stamp),
            r#type: points_annotation::Type::LineList as i32,
            points: vec![
                overlay_point(pad.blue.centre),
                overlay_point(pad.yellow.centre),
            ],
            outline_color: Some(colour(1.0, 1.0, 1.0, 1.0)),
            thickness: OVERLAY_LINE_PX,
            ..Default::default()
        });
    }
    for robot in robots.iter().filter(|r| !r.predicted) {
        let label = match (&robot.name, robot.id) {
            (Some(name), _) => name.clone(),
            (None, Some(id)) => id.to_string(),
            (None, None) => continue,
        };
        out.texts.push(TextAnnotation {
            timestamp: Some(stamp),
            position: Some(overlay_point(robot.pixel)),
            text: label,
            font_size: LABEL_FONT_PX,
            text_color: Some(colour(1.0, 1.0, 1.0, 1.0)),
            background_color: Some(colour(0.0, 0.0, 0.0, 0.6)),
            metadata: Vec::new(),
        });
    }
    out
}
