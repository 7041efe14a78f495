//! The companion channel of the poses: each robot's covariance, and the
//! tracker's predictions, which foxglove.PoseInFrame cannot carry.
//!
//! Topic [`POSE_COVARIANCE_TOPIC`] (`/padtrack/poses/covariance`), message
//! encoding `json`, schema `padtrack.PoseCovariances` (JSON Schema
//! [`POSE_COVARIANCE_SCHEMA`]), one message per frame that has a robot
//! with a covariance or a prediction, stamped like the frame's poses:
//!
//! ```json
//! {"timestamp_ns": 1040000000,
//!  "robots": [{"id": 1, "x_mm": 600.0, "y_mm": 700.0, "theta_rad": 0.0,
//!              "covariance": [[2.5e-3, 0.0, 0.0], [0.0, 2.5e-3, 0.0], [0.0, 0.0, 1e-5]],
//!              "predicted": false}]}
//! ```
//!
//! `covariance` is the symmetric 3 × 3 covariance of (x_mm, y_mm,
//! theta_rad), row by row (mm², mm·rad, rad²). A measured robot's entry
//! matches its pose on `/padtrack/robot/<id>/pose` (same stamp, same id);
//! a robot with `"predicted": true` was not seen in the frame, so it is
//! on no pose topic (consumers of measurements, `padtrack noise` among
//! them, never mistake it for one) and its pose is the entry's own.

use padtrack_types::{Nanos, PoseCovariance, RobotPose};
use serde::{Deserialize, Serialize};

/// Topic of the companion channel.
pub const POSE_COVARIANCE_TOPIC: &str = "/padtrack/poses/covariance";
/// Schema name of the companion channel.
pub const POSE_COVARIANCE_SCHEMA_NAME: &str = "padtrack.PoseCovariances";
/// JSON Schema of the companion channel's messages.
pub const POSE_COVARIANCE_SCHEMA: &str = r#"{"type":"object","title":"padtrack.PoseCovariances","description":"padtrack: each robot's (x_mm, y_mm, theta_rad) covariance in a frame, and the tracker's predictions of robots not seen in it (docs/recordings.md)","required":["timestamp_ns","robots"],"properties":{"timestamp_ns":{"type":"integer","minimum":0,"description":"capture time of the frame, ns (the poses' stamp)"},"robots":{"type":"array","items":{"type":"object","required":["id","x_mm","y_mm","theta_rad","covariance","predicted"],"properties":{"id":{"type":["integer","null"],"description":"tracker id"},"x_mm":{"type":"number"},"y_mm":{"type":"number"},"theta_rad":{"type":"number"},"covariance":{"type":["array","null"],"description":"3x3 covariance of (x_mm, y_mm, theta_rad), rows; mm^2, mm*rad, rad^2","items":{"type":"array","items":{"type":"number"},"minItems":3,"maxItems":3},"minItems":3,"maxItems":3},"predicted":{"type":"boolean","description":"true: a prediction of a robot not seen in the frame, never a measurement"}}}}}}"#;

/// One frame's message on the companion channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseCovariances {
    /// Capture time of the frame, ns (the stamp of its poses).
    pub timestamp_ns: Nanos,
    /// The robots with a covariance or a prediction.
    pub robots: Vec<CovarianceEntry>,
}

/// One robot of a [`PoseCovariances`] message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CovarianceEntry {
    /// Tracker id (`null` for single-frame detection).
    pub id: Option<u32>,
    /// Bed x, mm.
    pub x_mm: f64,
    /// Bed y, mm.
    pub y_mm: f64,
    /// Heading, rad.
    pub theta_rad: f64,
    /// Covariance of (x_mm, y_mm, theta_rad); `null` when unknown.
    pub covariance: Option<PoseCovariance>,
    /// A prediction of a robot not seen in the frame.
    pub predicted: bool,
}

impl PoseCovariances {
    /// The message of a frame's robots stamped `timestamp_ns`, or `None`
    /// when none has a covariance or is a prediction.
    pub fn of_frame(timestamp_ns: Nanos, robots: &[RobotPose]) -> Option<Self> {
        let robots: Vec<CovarianceEntry> = robots
            .iter()
            .filter(|r| r.covariance.is_some() || r.predicted)
            .map(|r| CovarianceEntry {
                id: r.id.map(|id| id.0),
                x_mm: r.pose.x_mm,
                y_mm: r.pose.y_mm,
                theta_rad: r.pose.theta_rad,
                covariance: r.covariance,
                predicted: r.predicted,
            })
            .collect();
        (!robots.is_empty()).then_some(Self {
            timestamp_ns,
            robots,
        })
    }
}
