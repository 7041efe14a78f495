//! The JSON the command line prints for poses (`padtrack pose`, the JSON
//! lines of `replay --jsonl` and `record --jsonl`, and the pose fields of
//! `detect`). The field names are a contract outside tests rely on: a
//! field is renamed here or nowhere.

use serde::Serialize;

use crate::{BedPose, Nanos, PixelPoint, PoseCovariance, RobotPose};

/// A pose on the bed and the raw pixel it was measured at: the five
/// fields every pose output starts with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PixelPoseJson {
    /// Bed x of the pad's midpoint, millimetres.
    pub x_mm: f64,
    /// Bed y of the pad's midpoint, millimetres.
    pub y_mm: f64,
    /// Heading, radians counter-clockwise from bed +x, in (−π, π].
    pub theta_rad: f64,
    /// Column of the pad's midpoint in raw pixels.
    pub u_px: f64,
    /// Row of the pad's midpoint in raw pixels.
    pub v_px: f64,
}

impl PixelPoseJson {
    /// The pose and the midpoint pixel of its pad.
    pub fn new(pose: BedPose, pixel: PixelPoint) -> Self {
        Self {
            x_mm: pose.x_mm,
            y_mm: pose.y_mm,
            theta_rad: pose.theta_rad,
            u_px: pixel.u,
            v_px: pixel.v,
        }
    }
}

/// One robot of a pose line: its tracker id (`null` when it has none),
/// its pose and, when known, the pose's covariance and whether it is a
/// prediction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackedPoseJson {
    /// The tracker's robot id; `null` for single-frame detection.
    pub id: Option<u32>,
    /// The pose, its fields inlined into the robot's object.
    #[serde(flatten)]
    pub pose: PixelPoseJson,
    /// Covariance of (x_mm, y_mm, theta_rad), `[[xx, xy, xθ], [yx, yy, yθ],
    /// [θx, θy, θθ]]` (mm², mm·rad, rad²); absent when unknown.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub covariance: Option<PoseCovariance>,
    /// `true` on a coasted robot's prediction (never a measurement);
    /// absent on measurements.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub predicted: bool,
}

impl From<&RobotPose> for TrackedPoseJson {
    fn from(r: &RobotPose) -> Self {
        Self {
            id: r.id.map(|id| id.0),
            pose: PixelPoseJson::new(r.pose, r.pixel),
            covariance: r.covariance,
            predicted: r.predicted,
        }
    }
}

/// One frame of `--jsonl`: `{"log_time_ns": …, "robots": [{"id", "x_mm",
/// "y_mm", "theta_rad", "u_px", "v_px", "covariance"?, "predicted"?}, …]}`
/// (`covariance` when known, `"predicted": true` on predictions only).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseLine {
    /// Log time of the frame, nanoseconds.
    pub log_time_ns: Nanos,
    /// Every robot of the frame.
    pub robots: Vec<TrackedPoseJson>,
}

impl PoseLine {
    /// The line of the robots tracked in a frame logged at `log_time_ns`.
    pub fn new(log_time_ns: Nanos, robots: &[RobotPose]) -> Self {
        Self {
            log_time_ns,
            robots: robots.iter().map(TrackedPoseJson::from).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RobotId;

    #[test]
    fn pose_lines_keep_the_contract_field_names() {
        let robot = RobotPose {
            id: Some(RobotId(3)),
            name: None,
            pose: BedPose::new(1.5, -2.0, 0.25),
            pixel: PixelPoint::new(10.0, 20.5),
            quality: 1.0,
            capture_ns: 7,
            covariance: None,
            predicted: false,
        };
        let anonymous = RobotPose {
            id: None,
            ..robot.clone()
        };
        let line = serde_json::to_value(PoseLine::new(42, &[robot, anonymous])).unwrap();
        assert_eq!(
            line,
            serde_json::json!({
                "log_time_ns": 42,
                "robots": [
                    {"id": 3, "x_mm": 1.5, "y_mm": -2.0, "theta_rad": 0.25, "u_px": 10.0, "v_px": 20.5},
                    {"id": null, "x_mm": 1.5, "y_mm": -2.0, "theta_rad": 0.25, "u_px": 10.0, "v_px": 20.5},
                ]
            })
        );
    }

    #[test]
    fn pose_lines_add_the_covariance_and_flag_predictions_only() {
        let measured = RobotPose {
            id: Some(RobotId(1)),
            name: None,
            pose: BedPose::new(1.0, 2.0, 0.5),
            pixel: PixelPoint::new(3.0, 4.0),
            quality: 1.0,
            capture_ns: 0,
            covariance: Some(PoseCovariance::diagonal(0.5, 0.25)),
            predicted: false,
        };
        let predicted = RobotPose {
            predicted: true,
            ..measured.clone()
        };
        let line = serde_json::to_value(PoseLine::new(5, &[measured, predicted])).unwrap();
        let covariance =
            serde_json::json!([[0.25, 0.0, 0.0], [0.0, 0.25, 0.0], [0.0, 0.0, 0.0625]]);
        let base = serde_json::json!({"id": 1, "x_mm": 1.0, "y_mm": 2.0, "theta_rad": 0.5,
            "u_px": 3.0, "v_px": 4.0, "covariance": covariance});
        let mut flagged = base.clone();
        flagged["predicted"] = serde_json::json!(true);
        assert_eq!(line["robots"][0], base);
        assert_eq!(line["robots"][1], flagged);
    }
}
