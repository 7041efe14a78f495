//! padtrack's poses as ROS 2 messages, ready for rmw_zenoh_cpp: pure, with
//! no I/O, no clock and no Zenoh (docs/ros2.md).
//!
//! - [`cdr`]: XCDR1 little-endian encoding and bounded decoding behind the
//!   4-byte encapsulation header, as ROS 2 puts messages on the wire;
//! - [`msg`]: the messages padtrack publishes (builtin_interfaces/Time,
//!   std_msgs/Header, geometry_msgs, tf2_msgs/TFMessage, sensor_msgs'
//!   CameraInfo, CompressedImage and RegionOfInterest, padtrack_msgs/
//!   Health) and the [`msg::Message`] trait that encodes and decodes them;
//! - [`type_hash`]: their RIHS01 type hashes, computed from their type
//!   descriptions as rosidl does;
//! - [`convert`]: padtrack → ROS (REP 103: metres, yaw as a quaternion,
//!   the 6 × 6 covariance), stamps;
//! - [`names`]: topic names (`/padtrack/<name>/pose`) and the ROS 2 rules
//!   that robot names from a calibration file must follow;
//! - [`rmw_zenoh`]: rmw_zenoh_cpp's data key expressions, liveliness
//!   tokens, QoS encoding, GIDs and sample attachments.

#![warn(missing_docs)]

pub mod cdr;
pub mod convert;
mod error;
pub mod msg;
pub mod names;
pub mod rmw_zenoh;
pub mod type_hash;

pub use error::{Error, Result};
