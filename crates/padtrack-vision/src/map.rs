//! The per-camera undistortion map: where every raw pixel's footprint lies
//! on the bed, and how large it is there.
//!
//! A raw pixel (u, v) covers the square [u ± ½] × [v ± ½] of the sensor; the
//! lens and the floor mapping carry that square to a small quadrilateral on
//! the bed. The map stores, per row, prefix sums of the quadrilateral's area
//! A and of its first moments A·x and A·y (bed millimetres), so that
//!
//! ```text
//! Σ_{u0 ≤ u < u1} A,  Σ A·x,  Σ A·y  =  P[u1] − P[u0]
//! ```
//!
//! costs one subtraction for any span of a row, and single-pixel values are
//! differences of neighbours. A disc's centroid computed with these weights
//! is the centroid *on the bed*, which for a circle is its centre: this is
//! what removes the lens bias at the margins (a centroid in raw pixels is
//! pulled toward the image centre by barrel distortion).
//!
//! For the per-pixel loops of the soft mask the map also keeps every
//! pixel's footprint directly, in f32 (area and centroid, row-major): a
//! centroid coordinate of up to a few metres is then exact to 0.2 µm, far
//! below the 30 µm the pipeline measures to, and the loops read three
//! floats instead of differencing six doubles.

use padtrack_geometry::Camera;
use padtrack_types::{PixelPoint, check_image_size};

use crate::error::{Error, Result};

/// Row-wise prefix sums of each raw pixel's bed footprint.
#[derive(Debug, Clone)]
pub struct BedMap {
    width: usize,
    height: usize,
    /// Prefix sums per row, `width + 1` entries each: area (mm²).
    area: Vec<f64>,
    /// Prefix sums of area × bed x (mm³).
    moment_x: Vec<f64>,
    /// Prefix sums of area × bed y (mm³).
    moment_y: Vec<f64>,
    /// Footprint area of every pixel, mm², row-major (`width` per row).
    pixel_area: Vec<f32>,
    /// Bed x of every pixel's footprint centroid, mm.
    pixel_x: Vec<f32>,
    /// Bed y of every pixel's footprint centroid, mm.
    pixel_y: Vec<f32>,
}

/// The per-pixel footprints of one row of a [`BedMap`] (f32).
#[derive(Debug, Clone, Copy)]
pub struct MapRow<'a> {
    /// Area of each pixel, mm².
    pub area: &'a [f32],
    /// Bed x of each pixel's centroid, mm.
    pub x: &'a [f32],
    /// Bed y of each pixel's centroid, mm.
    pub y: &'a [f32],
}

/// Signed area and centroid of a quadrilateral (shoelace formula).
fn quad_area_centroid(p: [[f64; 2]; 4]) -> (f64, [f64; 2]) {
    let mut a = 0.0;
    let mut cx = 0.0;
    let mut cy = 0.0;
    for i in 0..4 {
        let [x0, y0] = p[i];
        let [x1, y1] = p[(i + 1) % 4];
        let cross = x0 * y1 - x1 * y0;
        a += cross;
        cx += (x0 + x1) * cross;
        cy += (y0 + y1) * cross;
    }
    let a = 0.5 * a;
    if a.abs() < f64::MIN_POSITIVE {
        let mean = |k: usize| 0.25 * (p[0][k] + p[1][k] + p[2][k] + p[3][k]);
        return (0.0, [mean(0), mean(1)]);
    }
    (a, [cx / (6.0 * a), cy / (6.0 * a)])
}

/// The bed positions of one row of pixel corners (`None`: unmappable).
fn corner_row(camera: &Camera, v: usize, width: usize, out: &mut Vec<Option<[f64; 2]>>) {
    out.clear();
    out.extend((0..=width).map(|u| {
        let raw = PixelPoint::new(u as f64 - 0.5, v as f64 - 0.5);
        camera.raw_to_bed(raw).ok().map(|b| [b.x_mm, b.y_mm])
    }));
}

impl BedMap {
    /// Builds the map of a camera (one lens inversion per pixel corner).
    /// Corners that cannot be mapped give their pixels zero area, so they
    /// never contribute to a centroid.
    ///
    /// The map holds 3 f64 prefix sums and 3 f32 footprints per pixel
    /// (36 bytes); the image size is checked against
    /// [`padtrack_types::MAX_IMAGE_PIXELS`] (and every size computed with
    /// checked arithmetic) before anything is allocated.
    pub fn new(camera: &Camera) -> Result<Self> {
        let pixels = check_image_size(camera.width, camera.height)?;
        let too_large = || {
            Error::ImageLimit(padtrack_types::ImageLimitError {
                width: camera.width,
                height: camera.height,
            })
        };
        let width = usize::try_from(camera.width).map_err(|_| too_large())?;
        let height = usize::try_from(camera.height).map_err(|_| too_large())?;
        let stride = width + 1;
        let prefix_len = stride.checked_mul(height).ok_or_else(too_large)?;
        let mut area = vec![0.0; prefix_len];
        let mut moment_x = vec![0.0; prefix_len];
        let mut moment_y = vec![0.0; prefix_len];
        let mut pixel_area = vec![0f32; pixels];
        let mut pixel_x = vec![0f32; pixels];
        let mut pixel_y = vec![0f32; pixels];
        // Two rows of corners at a time, not the whole grid.
        let mut upper = Vec::with_capacity(stride);
        let mut lower = Vec::with_capacity(stride);
        corner_row(camera, 0, width, &mut upper);
        for v in 0..height {
            corner_row(camera, v + 1, width, &mut lower);
            let (mut sa, mut sx, mut sy) = (0.0, 0.0, 0.0);
            for u in 0..width {
                let quad = [upper[u], upper[u + 1], lower[u + 1], lower[u]];
                if let [Some(a), Some(b), Some(c), Some(d)] = quad {
                    let (signed, [cx, cy]) = quad_area_centroid([a, b, c, d]);
                    let a = signed.abs();
                    if a.is_finite() && cx.is_finite() && cy.is_finite() {
                        sa += a;
                        sx += a * cx;
                        sy += a * cy;
                        let k = v * width + u;
                        pixel_area[k] = a as f32;
                        pixel_x[k] = cx as f32;
                        pixel_y[k] = cy as f32;
                    }
                }
                let i = v * stride + u + 1;
                area[i] = sa;
                moment_x[i] = sx;
                moment_y[i] = sy;
            }
            std::mem::swap(&mut upper, &mut lower);
        }
        Ok(Self {
            width,
            height,
            area,
            moment_x,
            moment_y,
            pixel_area,
            pixel_x,
            pixel_y,
        })
    }

    /// Image width the map covers, px.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height the map covers, px.
    pub fn height(&self) -> usize {
        self.height
    }

    /// (A, A·x, A·y) of one pixel; the caller keeps (u, v) inside the image.
    #[inline(always)]
    pub fn pixel(&self, u: usize, v: usize) -> (f64, f64, f64) {
        let i = v * (self.width + 1) + u;
        (
            self.area[i + 1] - self.area[i],
            self.moment_x[i + 1] - self.moment_x[i],
            self.moment_y[i + 1] - self.moment_y[i],
        )
    }

    /// The per-pixel footprints of one row, for tight loops along it.
    #[inline(always)]
    pub fn row(&self, v: usize) -> MapRow<'_> {
        let r = v * self.width..(v + 1) * self.width;
        MapRow {
            area: &self.pixel_area[r.clone()],
            x: &self.pixel_x[r.clone()],
            y: &self.pixel_y[r],
        }
    }

    /// Every pixel's footprint (row-major), for the soft-mask loops.
    pub(crate) fn footprints(&self) -> crate::lanes::Footprints<'_> {
        crate::lanes::Footprints {
            area: &self.pixel_area,
            x: &self.pixel_x,
            y: &self.pixel_y,
        }
    }

    /// (ΣA, ΣA·x, ΣA·y) over the pixels `u0..u1` of row `v`.
    #[inline(always)]
    pub fn span(&self, v: usize, u0: usize, u1: usize) -> (f64, f64, f64) {
        let row = v * (self.width + 1);
        let (a, b) = (row + u0, row + u1);
        (
            self.area[b] - self.area[a],
            self.moment_x[b] - self.moment_x[a],
            self.moment_y[b] - self.moment_y[a],
        )
    }

    /// Bed footprint area of one pixel, mm² (0 where unmappable).
    pub fn pixel_area(&self, u: usize, v: usize) -> f64 {
        self.pixel(u, v).0
    }

    /// Bed point at the centroid of one pixel's footprint, mm.
    pub fn pixel_bed(&self, u: usize, v: usize) -> Option<[f64; 2]> {
        let (a, ax, ay) = self.pixel(u, v);
        (a > 0.0).then(|| [ax / a, ay / a])
    }

    /// Mean mm per raw pixel at a pixel: √(footprint area).
    pub fn mm_per_px(&self, u: usize, v: usize) -> f64 {
        self.pixel_area(u, v).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use padtrack_geometry::{Distortion, LensModel};

    #[test]
    fn paper_camera_has_uniform_pixels() {
        let map = BedMap::new(&Camera::default()).unwrap();
        let (a, ax, ay) = map.pixel(100, 475);
        assert!((a - 3.229 * 3.177).abs() < 1e-9);
        assert!((ax / a - 322.9).abs() < 1e-9 && (ay / a - 317.7).abs() < 1e-9);
        let (sa, _, _) = map.span(10, 5, 15);
        assert!((sa - 10.0 * a).abs() < 1e-8);
        let row = map.row(475);
        assert!((f64::from(row.area[100]) - a).abs() < 1e-5);
        assert!((f64::from(row.x[100]) - 322.9).abs() < 1e-4);
        assert!((f64::from(row.y[100]) - 317.7).abs() < 1e-4);
    }

    #[test]
    fn sizes_beyond_the_limits_are_an_error_not_an_overflow() {
        // Regression: 4294967295 × 4294967295 overflowed `corner_w *
        // (height + 1)` and 100000 × 100000 aborted allocating 240 GB.
        for (width, height) in [(u32::MAX, u32::MAX), (100_000, 100_000), (0, 576)] {
            let camera = Camera {
                width,
                height,
                ..Camera::default()
            };
            let e = BedMap::new(&camera).unwrap_err();
            assert!(matches!(e, Error::ImageLimit(_)), "{e}");
            assert!(e.to_string().contains(&format!("{width}x{height}")), "{e}");
        }
        let small = Camera {
            width: 3,
            height: 2,
            ..Camera::default()
        };
        let map = BedMap::new(&small).unwrap();
        assert_eq!((map.width(), map.height()), (3, 2));
        assert!(map.pixel_area(2, 1) > 0.0);
    }

    #[test]
    fn barrel_lens_makes_margin_pixels_larger() {
        let camera = Camera {
            lens: Some(
                LensModel::new(
                    700.0,
                    700.0,
                    384.0,
                    288.0,
                    Distortion::PlumbBob([-0.3, 0.1, 0.0, 0.0, 0.0]),
                )
                .unwrap(),
            ),
            ..Camera::default()
        };
        let map = BedMap::new(&camera).unwrap();
        assert!(map.mm_per_px(5, 5) > 1.1 * map.mm_per_px(384, 288));
        // The footprint centroid lies where the camera maps the pixel centre.
        let [x, y] = map.pixel_bed(20, 30).unwrap();
        let b = camera.raw_to_bed(PixelPoint::new(20.0, 30.0)).unwrap();
        assert!((x - b.x_mm).abs() < 0.01 && (y - b.y_mm).abs() < 0.01);
    }
}
