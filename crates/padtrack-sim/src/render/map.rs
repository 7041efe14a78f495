//! The camera's inverse map, computed once per camera: for every raw
//! (distorted) pixel centre, the bed point it sees and the local scale.
//!
//! Shapes are drawn in bed millimetres, where pads are true circles, so the
//! renderer only ever maps raw pixels to the bed: raw → ideal by the lens
//! model's inverse ([`padtrack_geometry::LensModel::undistort`], the same
//! model padtrack-geometry undistorts with, so distortion is applied in the
//! forward direction exactly) → bed by the floor mapping.

use padtrack_geometry::Camera;
use padtrack_types::{BedPoint, PixelPoint};

/// A rectangle of raw pixels, inclusive-exclusive, clipped to the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PixelRect {
    /// First column.
    pub u0: usize,
    /// First row.
    pub v0: usize,
    /// One past the last column.
    pub u1: usize,
    /// One past the last row.
    pub v1: usize,
}

impl PixelRect {
    /// True when it holds no pixel.
    pub fn is_empty(&self) -> bool {
        self.u0 >= self.u1 || self.v0 >= self.v1
    }

    /// The smallest rectangle holding both.
    pub fn union(&self, other: &PixelRect) -> PixelRect {
        PixelRect {
            u0: self.u0.min(other.u0),
            v0: self.v0.min(other.v0),
            u1: self.u1.max(other.u1),
            v1: self.v1.max(other.v1),
        }
    }

    /// Pixels it holds.
    pub fn area(&self) -> usize {
        if self.is_empty() {
            0
        } else {
            (self.u1 - self.u0) * (self.v1 - self.v0)
        }
    }
}

/// Points sampled along each side of a bed rectangle to bound its image.
const BOUNDARY_SAMPLES_PER_SIDE: usize = 8;

/// Per raw pixel: bed coordinates (mm) and pixels per mm.
#[derive(Debug, Clone)]
pub struct PixelMap {
    camera: Camera,
    width: usize,
    height: usize,
    bed_x_mm: Vec<f64>,
    bed_y_mm: Vec<f64>,
    /// Pixels per millimetre (isotropic mean, √(1/|det J|)); 0 where the
    /// pixel cannot be mapped.
    px_per_mm: Vec<f32>,
    unmappable: usize,
}

impl PixelMap {
    /// Maps every pixel of `camera`. Pixels the lens model cannot invert
    /// (far outside a strongly distorted lens' valid zone) are marked
    /// unmappable and render black.
    pub fn new(camera: &Camera) -> Self {
        let width = camera.width as usize;
        let height = camera.height as usize;
        let n = width * height;
        let mut bed_x_mm = vec![f64::NAN; n];
        let mut bed_y_mm = vec![f64::NAN; n];
        let mut unmappable = 0;
        for v in 0..height {
            for u in 0..width {
                let raw = PixelPoint::new(u as f64, v as f64);
                match camera.raw_to_bed(raw) {
                    Ok(p) if p.x_mm.is_finite() && p.y_mm.is_finite() => {
                        bed_x_mm[v * width + u] = p.x_mm;
                        bed_y_mm[v * width + u] = p.y_mm;
                    }
                    _ => unmappable += 1,
                }
            }
        }
        let mut px_per_mm = vec![0.0f32; n];
        for v in 0..height {
            for u in 0..width {
                let (ul, ur) = (u.saturating_sub(1), (u + 1).min(width - 1));
                let (vu, vd) = (v.saturating_sub(1), (v + 1).min(height - 1));
                let du = (ur - ul) as f64;
                let dv = (vd - vu) as f64;
                let jxu = (bed_x_mm[v * width + ur] - bed_x_mm[v * width + ul]) / du;
                let jyu = (bed_y_mm[v * width + ur] - bed_y_mm[v * width + ul]) / du;
                let jxv = (bed_x_mm[vd * width + u] - bed_x_mm[vu * width + u]) / dv;
                let jyv = (bed_y_mm[vd * width + u] - bed_y_mm[vu * width + u]) / dv;
                let det = (jxu * jyv - jyu * jxv).abs();
                if det.is_finite() && det > 0.0 {
                    px_per_mm[v * width + u] = (1.0 / det.sqrt()) as f32;
                }
            }
        }
        Self {
            camera: *camera,
            width,
            height,
            bed_x_mm,
            bed_y_mm,
            px_per_mm,
            unmappable,
        }
    }

    /// The camera mapped.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Image width, px.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height, px.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Pixels the lens model could not invert.
    pub fn unmappable_pixels(&self) -> usize {
        self.unmappable
    }

    /// Bed x (mm) of every pixel, row-major; NaN where unmappable.
    pub fn bed_x_mm(&self) -> &[f64] {
        &self.bed_x_mm
    }

    /// Bed y (mm) of every pixel, row-major; NaN where unmappable.
    pub fn bed_y_mm(&self) -> &[f64] {
        &self.bed_y_mm
    }

    /// Pixels per mm of every pixel, row-major; 0 where unmappable.
    pub fn px_per_mm(&self) -> &[f32] {
        &self.px_per_mm
    }

    /// Local scale at a bed point (pixels per mm), from the camera.
    pub fn px_per_mm_at(&self, p: BedPoint) -> f64 {
        match self.camera.bed_to_raw(p) {
            Ok(raw) => {
                let u = raw.u.round().clamp(0.0, (self.width - 1) as f64) as usize;
                let v = raw.v.round().clamp(0.0, (self.height - 1) as f64) as usize;
                let s = f64::from(self.px_per_mm[v * self.width + u]);
                if s > 0.0 { s } else { self.nominal_px_per_mm() }
            }
            Err(_) => self.nominal_px_per_mm(),
        }
    }

    /// Scale at the image centre, pixels per mm.
    pub fn nominal_px_per_mm(&self) -> f64 {
        let s = f64::from(self.px_per_mm[(self.height / 2) * self.width + self.width / 2]);
        if s > 0.0 { s } else { 1.0 / 3.2 }
    }

    /// Jacobian d(bed mm)/d(raw px) at a raw pixel, columns (∂/∂u, ∂/∂v),
    /// by central differences of the camera model.
    pub fn bed_jacobian(&self, raw: PixelPoint) -> Option<[[f64; 2]; 2]> {
        const STEP_PX: f64 = 0.5;
        let at = |du: f64, dv: f64| {
            self.camera
                .raw_to_bed(PixelPoint::new(raw.u + du, raw.v + dv))
                .ok()
        };
        let (xp, xm) = (at(STEP_PX, 0.0)?, at(-STEP_PX, 0.0)?);
        let (yp, ym) = (at(0.0, STEP_PX)?, at(0.0, -STEP_PX)?);
        let s = 1.0 / (2.0 * STEP_PX);
        Some([
            [(xp.x_mm - xm.x_mm) * s, (yp.x_mm - ym.x_mm) * s],
            [(xp.y_mm - xm.y_mm) * s, (yp.y_mm - ym.y_mm) * s],
        ])
    }

    /// Raw pixels that may see any point of the bed rectangle
    /// `[min, max]`, grown by `margin_px`; `None` when none of it is seen.
    pub fn raw_rect_of_bed_rect(
        &self,
        min: BedPoint,
        max: BedPoint,
        margin_px: f64,
    ) -> Option<PixelRect> {
        let mut lo = (f64::INFINITY, f64::INFINITY);
        let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        let n = BOUNDARY_SAMPLES_PER_SIDE;
        for i in 0..=n {
            let f = i as f64 / n as f64;
            let x = min.x_mm + f * (max.x_mm - min.x_mm);
            let y = min.y_mm + f * (max.y_mm - min.y_mm);
            for p in [
                BedPoint::new(x, min.y_mm),
                BedPoint::new(x, max.y_mm),
                BedPoint::new(min.x_mm, y),
                BedPoint::new(max.x_mm, y),
            ] {
                if let Ok(raw) = self.camera.bed_to_raw(p) {
                    lo = (lo.0.min(raw.u), lo.1.min(raw.v));
                    hi = (hi.0.max(raw.u), hi.1.max(raw.v));
                }
            }
        }
        if !(lo.0.is_finite() && lo.1.is_finite() && hi.0.is_finite() && hi.1.is_finite()) {
            return None;
        }
        let clip = |x: f64, limit: usize| x.clamp(0.0, limit as f64) as usize;
        let rect = PixelRect {
            u0: clip((lo.0 - margin_px).floor(), self.width),
            v0: clip((lo.1 - margin_px).floor(), self.height),
            u1: clip((hi.0 + margin_px).ceil() + 1.0, self.width),
            v1: clip((hi.1 + margin_px).ceil() + 1.0, self.height),
        };
        (!rect.is_empty()).then_some(rect)
    }
}
