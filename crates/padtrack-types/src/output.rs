//! The JSON the command line prints for poses (`padtrack pose`, the JSON
//! lines of `replay --jsonl` and `record --jsonl`, and the pose fields of
//! `detect`). The field names are a contract outside tests rely on: a
//! field is renamed here or nowhere.

use serde::Serialize;

use crate::{BedPose, Nanos, PixelPoint, RobotPose};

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

/// One robot of a pose line: its tracker id (`null` when it has none)
/// and its pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackedPoseJson {
    /// The tracker's robot id; `null` for single-frame detection.
    pub id: Option<u32>,
    /// The pose, its fields inlined into the robot's object.
    #[serde(flatten)]
    pub pose: PixelPoseJson,
}

impl From<&RobotPose> for TrackedPoseJson {
    fn from(r: &RobotPose) -> Self {
        Self {
            id: r.id.map(|id| id.0),
            pose: PixelPoseJson::new(r.pose, r.pixel),
        }
    }
}

/// One frame of `--jsonl`: `{"log_time_ns": …, "robots": [{"id", "x_mm",
/// "y_mm", "theta_rad", "u_px", "v_px"}, …]}`.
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
}
