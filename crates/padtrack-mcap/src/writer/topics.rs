//! Names in padtrack's recordings: topics, frame ids, the calibration
//! attachment and the metadata record.

use padtrack_types::RobotId;

/// Image topic of raw frames.
pub const RAW_IMAGE_TOPIC: &str = "/camera/image";
/// Image topic of compressed frames.
pub const COMPRESSED_IMAGE_TOPIC: &str = "/camera/image/compressed";
/// Every frame's robots.
pub const POSES_TOPIC: &str = "/padtrack/poses";
/// Pad overlays (circles, heading lines, labels) for the image panel.
pub const ANNOTATIONS_TOPIC: &str = "/padtrack/annotations";
/// bed → robot frames.
pub const TRANSFORMS_TOPIC: &str = "/tf";
/// Camera intrinsics.
pub const CALIBRATION_TOPIC: &str = "/camera/calibration";
/// Frame of poses and parent of the robot frames.
pub const BED_FRAME: &str = "bed";
/// Frame of the camera images.
pub const CAMERA_FRAME: &str = "camera";
/// Name of the calibration attachment.
pub const CALIBRATION_ATTACHMENT: &str = "padtrack-calibration.json";
/// Name of the metadata record with tool version and settings.
pub const METADATA_NAME: &str = "padtrack";

/// The per-robot pose topic.
pub fn robot_pose_topic(id: RobotId) -> String {
    format!("/padtrack/robot/{id}/pose")
}

/// The frame id of a robot.
pub fn robot_frame(id: RobotId) -> String {
    format!("robot_{id}")
}
