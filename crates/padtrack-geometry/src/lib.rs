//! Pure maths of padtrack: no OpenCV, no file system, no clock.
//!
//! - [`pose`]: pad → pose by the paper's equation (22);
//! - [`lens`]: OpenCV/ROS distortion models and their inversion;
//! - [`camera_info`]: ROS camera_info YAML;
//! - [`bed`] and [`homography`]: ideal pixel ↔ bed millimetres;
//! - [`camera`]: the whole raw-pixel ↔ bed chain;
//! - [`calibration`]: padtrack calibration TOML;
//! - [`limits`]: the plausible ranges every number is checked against.
//!
//! Conventions are in `docs/frames.md`.

#![warn(missing_docs)]

pub mod bed;
pub mod calibration;
pub mod camera;
pub mod camera_info;
mod error;
pub mod homography;
pub mod lens;
pub mod limits;
pub mod pose;
mod yaml_value;

pub use bed::{BedMapping, PAPER_MM_PER_PX_X, PAPER_MM_PER_PX_Y, PixelScale, ScaleMapping};
pub use calibration::{Calibration, PadGeometry, RobotSpec, resolve_camera};
pub use camera::Camera;
pub use camera_info::CameraInfo;
pub use error::{Error, FileFormat, Result};
pub use homography::Homography;
pub use lens::{Distortion, LensModel};
pub use pose::{heading_eq22, pose_from_centres, wrap_angle};
