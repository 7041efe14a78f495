//! The JSON of `padtrack detect`: one line per image, in argument order,
//!
//! ```text
//! {"image": "<path as given>", "robots": [{"x_mm", "y_mm", "theta_rad", "u_px", "v_px", …, "covariance"}, …]}
//! {"image": "<path as given>", "error": "…"}
//! ```
//!
//! The field names are a contract outside tests rely on. `detect` prints
//! measurements only: a robot the tracker coasts through a frame of a
//! sequence is not a detection of that image.

use padtrack_types::PoseCovariance;
use padtrack_types::output::PixelPoseJson;
use serde::Serialize;

use crate::detector::RobotDetection;
use crate::tracker::TrackedRobot;

/// One robot found in an image: the five pose fields, the detector's
/// uncertainties and quality, both circle centres (raw px, `[u, v]`) and,
/// in a tracked sequence, its tracker `id` and configured `name`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionJson {
    /// Pose on the bed and its pixel (`x_mm`, `y_mm`, `theta_rad`, `u_px`,
    /// `v_px`).
    #[serde(flatten)]
    pub pose: PixelPoseJson,
    /// Standard uncertainty of each position coordinate, mm.
    pub position_sigma_mm: f64,
    /// Standard uncertainty of the heading, rad.
    pub heading_sigma_rad: f64,
    /// In [0, 1], see [`RobotDetection::quality`].
    pub quality: f64,
    /// Yellow circle's raw centre, `[u, v]` px.
    pub yellow_px: [f64; 2],
    /// Blue circle's raw centre, `[u, v]` px.
    pub blue_px: [f64; 2],
    /// Tracker id (sequences only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub id: Option<u32>,
    /// Configured robot name (sequences only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Covariance of (x_mm, y_mm, theta_rad) from the measurement,
    /// `[[xx, xy, xθ], [yx, yy, yθ], [θx, θy, θθ]]` (mm², mm·rad, rad²).
    pub covariance: PoseCovariance,
}

impl From<&RobotDetection> for DetectionJson {
    fn from(r: &RobotDetection) -> Self {
        Self {
            pose: PixelPoseJson::new(r.pose, r.pixel()),
            position_sigma_mm: r.position_sigma_mm,
            heading_sigma_rad: r.heading_sigma_rad,
            quality: r.quality,
            yellow_px: [r.pad.yellow.centre.u, r.pad.yellow.centre.v],
            blue_px: [r.pad.blue.centre.u, r.pad.blue.centre.v],
            id: None,
            name: None,
            covariance: r.covariance,
        }
    }
}

impl From<&TrackedRobot> for DetectionJson {
    fn from(t: &TrackedRobot) -> Self {
        Self {
            id: Some(t.id.0),
            name: t.name.clone(),
            ..Self::from(&t.detection)
        }
    }
}

/// One line of `detect`: the robots of an image, or why it has none.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectLine {
    /// The image's path, as given.
    pub image: String,
    /// The robots found (absent when the image was refused).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robots: Option<Vec<DetectionJson>>,
    /// Why the image was refused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl DetectLine {
    /// The line of an image analysed (`Ok`) or refused (`Err`).
    pub fn new(image: String, result: Result<Vec<DetectionJson>, String>) -> Self {
        match result {
            Ok(robots) => Self {
                image,
                robots: Some(robots),
                error: None,
            },
            Err(error) => Self {
                image,
                robots: None,
                error: Some(error),
            },
        }
    }
}
