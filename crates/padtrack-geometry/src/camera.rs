//! The whole measurement model of the ceiling camera: raw pixel → ideal
//! pixel (lens) → bed millimetres (floor mapping), and back.

use padtrack_types::{BedPoint, BedPose, FRAME_HEIGHT_PX, FRAME_WIDTH_PX, PixelPoint};

use crate::bed::BedMapping;
use crate::error::Result;
use crate::lens::LensModel;
use crate::pose::pose_from_centres;

/// A calibrated camera: image size, optional lens model, floor mapping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// `None` is an ideal lens.
    pub lens: Option<LensModel>,
    /// Ideal (undistorted) pixel → bed millimetres.
    pub bed: BedMapping,
}

impl Default for Camera {
    /// The paper's camera: 768×576, ideal lens, 3.229 / 3.177 mm per pixel.
    fn default() -> Self {
        Self {
            width: FRAME_WIDTH_PX,
            height: FRAME_HEIGHT_PX,
            lens: None,
            bed: BedMapping::default(),
        }
    }
}

impl Camera {
    /// Checks the image size against `padtrack_types`' limits and every
    /// number of the lens and the floor mapping against
    /// [`crate::limits`], so that whoever sizes buffers from the camera
    /// (the undistortion map: one entry per pixel) can trust it. The error
    /// names `source_name` (where the camera came from) and the key.
    pub fn validate(&self, source_name: &str) -> Result<()> {
        crate::calibration::check_image(source_name, "image", self.width, self.height)?;
        crate::calibration::check_bed(source_name, &self.bed, self.width, self.height)?;
        if let Some(lens) = &self.lens {
            lens.validate()
                .map_err(|e| crate::error::key_error(source_name, "lens", e.to_string()))?;
        }
        Ok(())
    }

    /// Raw (distorted) pixel → ideal pinhole pixel.
    pub fn raw_to_ideal(&self, raw: PixelPoint) -> Result<PixelPoint> {
        match &self.lens {
            Some(lens) => lens.undistort(raw),
            None => Ok(raw),
        }
    }

    /// Ideal pinhole pixel → raw (distorted) pixel.
    pub fn ideal_to_raw(&self, ideal: PixelPoint) -> PixelPoint {
        match &self.lens {
            Some(lens) => lens.distort(ideal),
            None => ideal,
        }
    }

    /// Raw pixel → bed millimetres.
    pub fn raw_to_bed(&self, raw: PixelPoint) -> Result<BedPoint> {
        self.bed.pixel_to_bed(self.raw_to_ideal(raw)?)
    }

    /// Bed millimetres → raw pixel (where the camera sees a floor point).
    pub fn bed_to_raw(&self, bed: BedPoint) -> Result<PixelPoint> {
        Ok(self.ideal_to_raw(self.bed.bed_to_pixel(bed)?))
    }

    /// A robot's bed pose from its raw yellow and blue circle centres:
    /// undistort, map to the bed, then equation (22).
    pub fn pose_from_raw_centres(&self, yellow: PixelPoint, blue: PixelPoint) -> Result<BedPose> {
        pose_from_centres(self.raw_to_bed(yellow)?, self.raw_to_bed(blue)?)
    }

    /// Mean local scale in mm per raw pixel at a raw pixel (lens and floor
    /// together), for predicting how large a 65 mm circle looks there.
    pub fn mm_per_raw_px(&self, raw: PixelPoint) -> Result<f64> {
        const STEP_PX: f64 = 0.5;
        let du = self
            .raw_to_bed(PixelPoint::new(raw.u + STEP_PX, raw.v))?
            .distance(&self.raw_to_bed(PixelPoint::new(raw.u - STEP_PX, raw.v))?);
        let dv = self
            .raw_to_bed(PixelPoint::new(raw.u, raw.v + STEP_PX))?
            .distance(&self.raw_to_bed(PixelPoint::new(raw.u, raw.v - STEP_PX))?);
        Ok(0.5 * (du + dv) / (2.0 * STEP_PX))
    }

    /// Whether a raw pixel lies inside the image (pixel centres 0..w−1).
    pub fn contains(&self, raw: PixelPoint) -> bool {
        raw.u >= -0.5
            && raw.v >= -0.5
            && raw.u <= f64::from(self.width) - 0.5
            && raw.v <= f64::from(self.height) - 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lens::Distortion;

    #[test]
    fn default_mapping_matches_the_paper() {
        let cam = Camera::default();
        let p = cam.raw_to_bed(PixelPoint::new(0.0, 575.0)).unwrap();
        assert_eq!((p.x_mm, p.y_mm), (0.0, 0.0));
        let p = cam.raw_to_bed(PixelPoint::new(100.0, 475.0)).unwrap();
        assert!((p.x_mm - 322.9).abs() < 1e-9 && (p.y_mm - 317.7).abs() < 1e-9);
        let back = cam.bed_to_raw(p).unwrap();
        assert!(back.distance(&PixelPoint::new(100.0, 475.0)) < 1e-9);
    }

    #[test]
    fn validate_refuses_sizes_and_numbers_beyond_the_limits() {
        Camera::default().validate("paper").unwrap();
        let huge = Camera {
            width: u32::MAX,
            height: u32::MAX,
            ..Camera::default()
        };
        let msg = huge.validate("rec.mcap").unwrap_err().to_string();
        assert!(
            msg.contains("rec.mcap") && msg.contains("4294967295x4294967295"),
            "{msg}"
        );
        let mut lens = LensModel::new(700.0, 700.0, 384.0, 288.0, Distortion::None).unwrap();
        lens.skew = f64::INFINITY;
        let skewed = Camera {
            lens: Some(lens),
            ..Camera::default()
        };
        let msg = skewed.validate("cam").unwrap_err().to_string();
        assert!(
            msg.contains("key `lens`") && msg.contains("skew = inf"),
            "{msg}"
        );
    }

    #[test]
    fn distorted_camera_round_trips() {
        let cam = Camera {
            lens: Some(
                LensModel::new(
                    800.0,
                    800.0,
                    380.0,
                    290.0,
                    Distortion::PlumbBob([-0.25, 0.08, 0.0, 0.0, 0.0]),
                )
                .unwrap(),
            ),
            ..Camera::default()
        };
        let bed = BedPoint::new(2000.0, 1500.0);
        let raw = cam.bed_to_raw(bed).unwrap();
        assert!(cam.raw_to_bed(raw).unwrap().distance(&bed) < 1e-6);
        assert!(cam.mm_per_raw_px(raw).unwrap() > 3.2);
    }
}
