//! What a frame shows: the ground truth carried with it.

use padtrack_geometry::PadGeometry;
use padtrack_types::{BedPoint, BedPose, FrameMeta, Nanos, PadColour, PixelPoint, RobotId};
use serde::{Deserialize, Serialize};

use super::room::{CircleTruth, Highlight, Occluder};

/// Where a colour's circle sits along the heading from the robot's
/// reference point, in units of the circles' centre spacing: the heading
/// points from blue to yellow (paper eq. 22).
pub fn heading_offset(colour: PadColour) -> f64 {
    match colour {
        PadColour::Yellow => 0.5,
        PadColour::Blue => -0.5,
    }
}

/// The centre of one colour's circle of a robot at `pose`:
/// p = (x, y) + k·d·(cos θ, sin θ), k the colour's [`heading_offset`] and
/// d the centre spacing.
pub fn pad_centre(pose: BedPose, pad: &PadGeometry, colour: PadColour) -> BedPoint {
    let (s, c) = pose.theta_rad.sin_cos();
    let h = heading_offset(colour) * pad.centre_distance_mm;
    BedPoint::new(pose.x_mm + h * c, pose.y_mm + h * s)
}

/// Every colour's circle centre of a robot at `pose`, indexed by
/// [`PadColour::index`].
pub fn pad_centres_by_colour(pose: BedPose, pad: &PadGeometry) -> [BedPoint; 2] {
    PadColour::ALL.map(|colour| pad_centre(pose, pad, colour))
}

/// The yellow and blue circle centres of a robot at `pose`: yellow ahead of
/// the reference point by half the spacing along the heading, blue behind.
pub fn pad_centres(pose: BedPose, pad: &PadGeometry) -> (BedPoint, BedPoint) {
    let [yellow, blue] = pad_centres_by_colour(pose, pad);
    (yellow, blue)
}

/// Ground truth of one robot in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotTruth {
    /// The robot's identity in the world.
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
    /// What each circle shows (inside the image, occluded, under glare),
    /// indexed by [`PadColour::index`].
    pub circles: [CircleTruth; PadColour::ALL.len()],
}

impl RobotTruth {
    /// The truth of one colour's circle.
    pub fn circle(&self, colour: PadColour) -> &CircleTruth {
        &self.circles[colour.index()]
    }

    /// The smaller visible fraction of the two circles.
    pub fn min_visible(&self) -> f64 {
        self.circles
            .iter()
            .map(|c| c.visible)
            .fold(f64::INFINITY, f64::min)
    }
}

/// What a frame shows, carried with it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// Sequence number and capture time (middle of the exposure), ns.
    pub meta: FrameMeta,
    /// Exposure time of the frame, ns.
    pub exposure_ns: Nanos,
    /// The frame's jitter (δu, δv), px.
    pub jitter_px: [f64; 2],
    /// Every robot drawn, in the world's order.
    pub robots: Vec<RobotTruth>,
    /// The specular highlights drawn (room conditions; empty when off).
    pub highlights: Vec<Highlight>,
    /// The occluders drawn (room conditions; empty when off).
    pub occluders: Vec<Occluder>,
}
