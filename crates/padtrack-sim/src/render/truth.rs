//! What a frame shows: the ground truth carried with it.

use padtrack_geometry::PadGeometry;
use padtrack_types::{BedPoint, BedPose, FrameMeta, Nanos, PixelPoint, RobotId};
use serde::{Deserialize, Serialize};

/// The yellow and blue circle centres of a robot at `pose`: yellow ahead of
/// the reference point by half the spacing along the heading, blue behind.
pub fn pad_centres(pose: BedPose, pad: &PadGeometry) -> (BedPoint, BedPoint) {
    let (s, c) = pose.theta_rad.sin_cos();
    let h = 0.5 * pad.centre_distance_mm;
    (
        BedPoint::new(pose.x_mm + h * c, pose.y_mm + h * s),
        BedPoint::new(pose.x_mm - h * c, pose.y_mm - h * s),
    )
}

/// Ground truth of one robot in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotTruth {
    pub id: RobotId,
    /// True bed pose at the middle of the exposure.
    pub pose: BedPose,
    /// Raw (distorted) pixel of the yellow circle's centre at mid-exposure,
    /// jitter included. A blob's centroid near the margins differs from it
    /// by the lens' centroid bias.
    pub yellow_px: PixelPoint,
    /// Raw pixel of the blue circle's centre, as `yellow_px`.
    pub blue_px: PixelPoint,
    /// Poses averaged for motion blur.
    pub motion_samples: usize,
}

/// What a frame shows, carried with it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// Sequence number and capture time (middle of the exposure), ns.
    pub meta: FrameMeta,
    pub exposure_ns: Nanos,
    /// The frame's jitter (δu, δv), px.
    pub jitter_px: [f64; 2],
    pub robots: Vec<RobotTruth>,
}
