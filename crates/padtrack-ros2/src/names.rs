//! padtrack's topic names and the ROS 2 rules they must follow.
//!
//! A fully qualified topic name (rmw's `rmw_validate_full_topic_name`,
//! after design.ros2.org's "Topic and Service name mapping"): starts with
//! `/`, does not end with one, holds only ASCII letters, digits, `_` and
//! `/`, never `//`, no token (the text between slashes) starts with a
//! digit, and it is at most [`MAX_TOPIC_NAME_LEN`] characters. padtrack is
//! stricter in one way the design article asks for: no `__` either.
//!
//! A robot's names come from the calibration file, so they are input:
//! [`validate_name_token`] refuses a bad one with an error naming it and
//! the rule; [`sanitize_name_token`] is the forgiving alternative.

use padtrack_types::RobotPose;

use crate::error::{Error, Result};

/// Longest fully qualified topic name rmw accepts: 255, less 8 reserved
/// for middleware prefixes (`RMW_TOPIC_MAX_NAME_LENGTH`).
pub const MAX_TOPIC_NAME_LEN: usize = 255 - 8;

/// Longest name shown in an error, characters (a name is input; it can be
/// any length).
const MAX_NAME_IN_ERROR_CHARS: usize = 64;

/// The frame padtrack's poses are in unless configured otherwise.
pub const DEFAULT_BED_FRAME_ID: &str = "bed";

/// Every robot of a frame, geometry_msgs/msg/PoseArray.
pub const POSES_TOPIC: &str = "/padtrack/poses";

/// The transforms from the bed to each robot, tf2_msgs/msg/TFMessage.
pub const TF_TOPIC: &str = "/tf";

/// The camera's lens model, sensor_msgs/msg/CameraInfo.
pub const CAMERA_INFO_TOPIC: &str = "/camera/camera_info";

/// Camera frames on demand, sensor_msgs/msg/CompressedImage.
pub const COMPRESSED_IMAGE_TOPIC: &str = "/camera/image/compressed";

/// The tracker's health, padtrack_msgs/msg/Health.
pub const HEALTH_TOPIC: &str = "/padtrack/health";

/// Why a name token breaks the rules, or `None` if it does not.
fn token_problem(token: &str) -> Option<String> {
    let first = token.chars().next()?;
    if let Some(bad) = token
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
    {
        return Some(format!(
            "contains {bad:?}; only ASCII letters, digits and `_` are allowed"
        ));
    }
    if first.is_ascii_digit() {
        return Some("starts with a digit".to_owned());
    }
    if token.contains("__") {
        return Some("contains `__` (repeated underscores)".to_owned());
    }
    None
}

fn invalid(what: &'static str, name: &str, reason: impl Into<String>) -> Error {
    let shown: String = name.chars().take(MAX_NAME_IN_ERROR_CHARS).collect();
    Error::InvalidName {
        what,
        name: if shown.len() < name.len() {
            format!("{shown}…")
        } else {
            shown
        },
        reason: reason.into(),
    }
}

/// Checks that `name` can be one token of a topic name (a robot's name
/// in `/padtrack/<name>/pose`); `what` says what it is in the error.
pub fn validate_name_token(what: &'static str, name: &str) -> Result<()> {
    if name.is_empty() {
        return Err(invalid(what, name, "is empty"));
    }
    match token_problem(name) {
        Some(reason) => Err(invalid(what, name, reason)),
        None => Ok(()),
    }
}

/// The nearest valid token to `name`: each disallowed character becomes
/// `_`, runs of `_` become one, leading and trailing `_` go, and a name
/// left empty or starting with a digit gets `robot_` in front.
pub fn sanitize_name_token(name: &str) -> String {
    let mut token = String::with_capacity(name.len());
    for c in name.chars() {
        let c = if c.is_ascii_alphanumeric() { c } else { '_' };
        if !(c == '_' && token.ends_with('_')) {
            token.push(c);
        }
    }
    let token = token.trim_matches('_');
    if token.is_empty() || token.starts_with(|c: char| c.is_ascii_digit()) {
        format!("robot_{token}")
    } else {
        token.to_owned()
    }
}

/// Checks a fully qualified topic name against the rules of the module
/// docs.
pub fn validate_full_topic_name(topic: &str) -> Result<()> {
    const WHAT: &str = "topic";
    let Some(rest) = topic.strip_prefix('/') else {
        return Err(invalid(WHAT, topic, "does not start with `/`"));
    };
    if rest.is_empty() {
        return Err(invalid(WHAT, topic, "names no topic"));
    }
    if rest.ends_with('/') {
        return Err(invalid(WHAT, topic, "ends with `/`"));
    }
    for token in rest.split('/') {
        if token.is_empty() {
            return Err(invalid(WHAT, topic, "contains `//`"));
        }
        if let Some(reason) = token_problem(token) {
            return Err(invalid(WHAT, topic, format!("token `{token}` {reason}")));
        }
    }
    if topic.len() > MAX_TOPIC_NAME_LEN {
        return Err(invalid(
            WHAT,
            topic,
            format!(
                "is {} characters long, more than {MAX_TOPIC_NAME_LEN}",
                topic.len()
            ),
        ));
    }
    Ok(())
}

/// Checks a tf frame id (the configurable bed frame): tokens as in topic
/// names, separated by `/`, with no leading `/` (tf2 strips it and warns).
pub fn validate_frame_id(frame_id: &str) -> Result<()> {
    if frame_id.starts_with('/') {
        return Err(invalid("frame id", frame_id, "starts with `/`"));
    }
    validate_full_topic_name(&format!("/{frame_id}")).map_err(|e| match e {
        Error::InvalidName { reason, .. } => invalid("frame id", frame_id, reason),
        other => other,
    })
}

/// The name a robot's topics and tf frame use: its configured name
/// (validated), else `robot_<id>`; a pose with neither is an error.
pub fn robot_name(robot: &RobotPose) -> Result<String> {
    match (&robot.name, robot.id) {
        (Some(name), _) => {
            validate_name_token("robot name", name)?;
            Ok(name.clone())
        }
        (None, Some(id)) => Ok(format!("robot_{id}")),
        (None, None) => Err(invalid(
            "robot",
            "",
            "has neither a configured name nor a tracker id",
        )),
    }
}

/// `/padtrack/<name>/pose`, checked.
pub fn pose_topic(robot_name: &str) -> Result<String> {
    robot_topic(robot_name, "/pose")
}

/// `/padtrack/<name>/pose_with_covariance`, checked.
pub fn pose_with_covariance_topic(robot_name: &str) -> Result<String> {
    robot_topic(robot_name, "/pose_with_covariance")
}

/// `/<name>/cmd_vel` (the ROS convention for a robot's velocity
/// commands), checked.
pub fn cmd_vel_topic(robot_name: &str) -> Result<String> {
    validate_name_token("robot name", robot_name)?;
    let topic = format!("/{robot_name}/cmd_vel");
    validate_full_topic_name(&topic)?;
    Ok(topic)
}

fn robot_topic(robot_name: &str, suffix: &str) -> Result<String> {
    validate_name_token("robot name", robot_name)?;
    let topic = format!("/padtrack/{robot_name}{suffix}");
    validate_full_topic_name(&topic)?;
    Ok(topic)
}
