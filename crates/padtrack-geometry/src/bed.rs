//! Mapping between ideal (undistorted) pixels and bed millimetres.
//!
//! Default (paper section 7): x_mm = 3.229 · (u − u₀), y_mm = 3.177 · (v₀ − v)
//! with (u₀, v₀) = (0, 575), the bottom-left pixel centre. A surveyed floor
//! replaces it by a homography (see [`crate::homography`]).

use padtrack_types::{BedPoint, FRAME_HEIGHT_PX, PixelPoint};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::homography::Homography;

/// The paper's resolution along x (the 768-pixel axis), mm per pixel.
pub const PAPER_MM_PER_PX_X: f64 = 3.229;
/// The paper's resolution along y (the 576-pixel axis), mm per pixel.
pub const PAPER_MM_PER_PX_Y: f64 = 3.177;
/// Step used to differentiate a mapping numerically, in pixels.
const JACOBIAN_STEP_PX: f64 = 0.5;

/// A pixel-to-millimetre scale along the two image axes: the paper's
/// resolution by default, or a mapping's local scale. It shows pixel
/// figures in millimetres (noise analysis) and turns speeds given in px/s
/// into mm/s (formations).
///
/// Serialised as `x_mm_per_px` and `y_mm_per_px`, the names the noise
/// analysis JSON has always carried.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PixelScale {
    /// Millimetres per pixel along u (bed x, the 768-pixel axis).
    #[serde(rename = "x_mm_per_px")]
    pub mm_per_px_x: f64,
    /// Millimetres per pixel along v (bed y, the 576-pixel axis).
    #[serde(rename = "y_mm_per_px")]
    pub mm_per_px_y: f64,
}

impl Default for PixelScale {
    /// The paper's [`PAPER_MM_PER_PX_X`] × [`PAPER_MM_PER_PX_Y`]
    /// (3.229 × 3.177 mm per pixel).
    fn default() -> Self {
        Self {
            mm_per_px_x: PAPER_MM_PER_PX_X,
            mm_per_px_y: PAPER_MM_PER_PX_Y,
        }
    }
}

impl PixelScale {
    /// mm/s along the unit direction (tx, ty) (in bed millimetres) of a
    /// speed in px/s: a unit move in mm covers
    /// sqrt((tx/sx)² + (ty/sy)²) pixels, with sx, sy the mm per pixel.
    /// A zero direction falls back to the x scale.
    pub fn mm_per_s(&self, px_per_s: f64, tangent: (f64, f64)) -> f64 {
        let pixels_per_mm = (tangent.0 / self.mm_per_px_x).hypot(tangent.1 / self.mm_per_px_y);
        if pixels_per_mm > 0.0 {
            px_per_s / pixels_per_mm
        } else {
            px_per_s * self.mm_per_px_x
        }
    }
}

/// An axis-aligned scale mapping with the bed y axis pointing up the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleMapping {
    /// Column u₀ of the pixel that maps to the bed origin, pixels.
    pub origin_u: f64,
    /// Row v₀ of the pixel that maps to the bed origin, pixels.
    pub origin_v: f64,
    /// mm per pixel along u (bed x).
    pub mm_per_px_x: f64,
    /// mm per pixel along v (bed y, reversed).
    pub mm_per_px_y: f64,
}

impl ScaleMapping {
    /// The paper's mapping: origin at the bottom-left pixel centre.
    pub fn paper() -> Self {
        Self {
            origin_u: 0.0,
            origin_v: f64::from(FRAME_HEIGHT_PX - 1),
            mm_per_px_x: PAPER_MM_PER_PX_X,
            mm_per_px_y: PAPER_MM_PER_PX_Y,
        }
    }
}

/// How ideal pixels map onto the bed plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BedMapping {
    /// Per-axis scale: x = (u − u₀)·sx, y = (v₀ − v)·sy (the paper's).
    Scale(ScaleMapping),
    /// Homography from ideal pixels to bed millimetres.
    Homography(Homography),
}

impl Default for BedMapping {
    fn default() -> Self {
        BedMapping::Scale(ScaleMapping::paper())
    }
}

impl BedMapping {
    /// Ideal pixel → bed millimetres.
    pub fn pixel_to_bed(&self, p: PixelPoint) -> Result<BedPoint> {
        match self {
            BedMapping::Scale(s) => Ok(BedPoint::new(
                s.mm_per_px_x * (p.u - s.origin_u),
                s.mm_per_px_y * (s.origin_v - p.v),
            )),
            BedMapping::Homography(h) => h
                .apply([p.u, p.v])
                .map(|[x, y]| BedPoint::new(x, y))
                .ok_or_else(|| Error::Unmappable {
                    u: p.u,
                    v: p.v,
                    reason: "pixel maps to the horizon of the floor homography".into(),
                }),
        }
    }

    /// Bed millimetres → ideal pixel.
    pub fn bed_to_pixel(&self, b: BedPoint) -> Result<PixelPoint> {
        match self {
            BedMapping::Scale(s) => Ok(PixelPoint::new(
                s.origin_u + b.x_mm / s.mm_per_px_x,
                s.origin_v - b.y_mm / s.mm_per_px_y,
            )),
            BedMapping::Homography(h) => h
                .apply_inverse([b.x_mm, b.y_mm])
                .map(|[u, v]| PixelPoint::new(u, v))
                .ok_or_else(|| Error::Unmappable {
                    u: b.x_mm,
                    v: b.y_mm,
                    reason: "bed point is outside the camera's view of the plane".into(),
                }),
        }
    }

    /// Local scale (mm per ideal pixel) along u and v at an ideal pixel: the
    /// norms of the columns of the mapping's Jacobian.
    pub fn local_mm_per_px(&self, p: PixelPoint) -> Result<(f64, f64)> {
        match self {
            BedMapping::Scale(s) => Ok((s.mm_per_px_x.abs(), s.mm_per_px_y.abs())),
            BedMapping::Homography(_) => {
                let h = JACOBIAN_STEP_PX;
                let du = self
                    .pixel_to_bed(PixelPoint::new(p.u + h, p.v))?
                    .distance(&self.pixel_to_bed(PixelPoint::new(p.u - h, p.v))?);
                let dv = self
                    .pixel_to_bed(PixelPoint::new(p.u, p.v + h))?
                    .distance(&self.pixel_to_bed(PixelPoint::new(p.u, p.v - h))?);
                Ok((du / (2.0 * h), dv / (2.0 * h)))
            }
        }
    }
}
