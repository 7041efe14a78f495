//! Synthetic chessboard views seen through a known lens, for
//! `padtrack calibrate`'s tests and the bundled samples in
//! calibration/samples/ (`padtrack render-chessboards` writes them).
//!
//! Each view is a planar board at a chosen pose. For every raw (distorted)
//! pixel the renderer finds the ideal pinhole pixel (the lens model's exact
//! inverse), maps it onto the board plane through H⁻¹ with H = K [r1 r2 t],
//! and averages 64 sub-samples over the pixel's square (the sub-samples
//! follow the local Jacobian of that map). The optics' blur
//! ([`BLUR_SIGMA_PX`]) is left to the writer. Nothing is random: the same
//! inputs give the same bytes.

use nalgebra::{Matrix3, Rotation3, Vector3};
use padtrack_geometry::LensModel;
use padtrack_types::PixelPoint;

use crate::error::{Error, Result};

/// Grey levels (8-bit) of the scene.
const BLACK_LEVEL: f64 = 25.0;
const WHITE_LEVEL: f64 = 225.0;
const BACKGROUND_LEVEL: f64 = 110.0;
/// White border around the squares, in squares (findChessboardCorners needs
/// a quiet zone).
const MARGIN_SQUARES: f64 = 0.5;
/// Sub-samples per pixel, in a Hammersley pattern: its projections on
/// both axes are all distinct, so even an edge aligned with the pixel grid
/// is resolved to 1/64 px (a regular n×n grid would quantise it to 1/n).
const SAMPLES_PER_PIXEL: usize = 64;
/// Optical blur the views are meant to get, Gaussian σ in px (applied
/// by whoever writes them: a filter, not geometry).
pub const BLUR_SIGMA_PX: f64 = 1.2;
/// The board (with its margin) must stay this far inside the image, px.
const IMAGE_BORDER_PX: f64 = 6.0;
/// How much wider than the image's width the board appears, as a fraction
/// of the image width, when seen square-on.
const BOARD_WIDTH_FRACTION: f64 = 0.5;
/// Each attempt to fit a view inside the image moves its centre this
/// fraction of the way toward the image centre; each round of attempts
/// moves the board this fraction farther away.
const FIT_STEP_FRACTION: f64 = 0.1;
const FIT_MAX_STEPS: usize = 20;
/// Largest ideal → raw → ideal round-trip error, px, of a visible point.
const ROUND_TRIP_TOLERANCE_PX: f64 = 1e-3;
/// Points checked along each edge of the board's outline.
const OUTLINE_SAMPLES_PER_EDGE: usize = 16;

/// A view: where the board centre appears (fractions of the half-image from
/// the centre), how much nearer than the nominal distance it is, and its
/// tilt about the board's x and y axes and in-plane roll, degrees.
#[derive(Debug, Clone, Copy)]
struct ViewPose {
    centre: (f64, f64),
    nearness: f64,
    tilt_x_deg: f64,
    tilt_y_deg: f64,
    roll_deg: f64,
}

const fn pose(
    centre: (f64, f64),
    nearness: f64,
    tilt_x_deg: f64,
    tilt_y_deg: f64,
    roll_deg: f64,
) -> ViewPose {
    ViewPose {
        centre,
        nearness,
        tilt_x_deg,
        tilt_y_deg,
        roll_deg,
    }
}

/// Views spread over the image: corners and edges constrain the
/// distortion, tilts the focal length. Centres of ±1 are pushed into the
/// corners and edges as far as the board fits.
#[rustfmt::skip]
const VIEW_POSES: [ViewPose; 16] = [
    pose((0.0, 0.0), 1.0, 0.0, 0.0, 0.0),
    pose((-1.0, -1.0), 1.5, 10.0, -10.0, 0.0),
    pose((1.0, -1.0), 1.5, 10.0, 10.0, 0.0),
    pose((-1.0, 1.0), 1.5, -10.0, -10.0, 0.0),
    pose((1.0, 1.0), 1.5, -10.0, 10.0, 0.0),
    pose((0.0, -1.0), 1.1, 28.0, 0.0, 3.0),
    pose((0.0, 1.0), 1.1, -28.0, 4.0, -3.0),
    pose((-1.0, 0.0), 1.1, 0.0, -30.0, 80.0),
    pose((1.0, 0.0), 1.1, 4.0, 30.0, -80.0),
    pose((0.0, 0.0), 1.5, 12.0, -12.0, 25.0),
    pose((-0.3, 0.25), 0.85, -35.0, 10.0, -15.0),
    pose((0.3, -0.25), 0.85, 10.0, 35.0, 15.0),
    // Small boards reach deepest into the corners.
    pose((-1.0, -1.0), 0.6, 5.0, -8.0, 90.0),
    pose((1.0, 1.0), 0.6, -5.0, 8.0, 90.0),
    pose((1.0, -1.0), 0.6, 8.0, 8.0, 0.0),
    pose((-1.0, 1.0), 0.6, -8.0, -8.0, 0.0),
];

/// The board plane's extent, mm: squares from (0, 0) to (width, height),
/// corner (i, j) of the inner grid at ((i + 1)·s, (j + 1)·s) so it matches
/// calibrate's object points up to a shift.
#[derive(Debug, Clone, Copy)]
struct Board {
    squares_x: f64,
    squares_y: f64,
    square_mm: f64,
}

impl Board {
    fn width_mm(&self) -> f64 {
        self.squares_x * self.square_mm
    }
    fn height_mm(&self) -> f64 {
        self.squares_y * self.square_mm
    }

    /// Grey level of the scene at a board-plane point, mm.
    fn level(&self, x: f64, y: f64) -> f64 {
        let margin = MARGIN_SQUARES * self.square_mm;
        if x < -margin
            || y < -margin
            || x > self.width_mm() + margin
            || y > self.height_mm() + margin
        {
            return BACKGROUND_LEVEL;
        }
        if x < 0.0 || y < 0.0 || x >= self.width_mm() || y >= self.height_mm() {
            return WHITE_LEVEL;
        }
        let (i, j) = (
            (x / self.square_mm).floor() as i64,
            (y / self.square_mm).floor() as i64,
        );
        if (i + j) % 2 == 0 {
            BLACK_LEVEL
        } else {
            WHITE_LEVEL
        }
    }

    /// The four outer corners of the white margin, mm.
    fn outline(&self) -> [(f64, f64); 4] {
        let m = MARGIN_SQUARES * self.square_mm;
        let (w, h) = (self.width_mm() + m, self.height_mm() + m);
        [(-m, -m), (w, -m), (w, h), (-m, h)]
    }
}

fn intrinsic_matrix(lens: &LensModel) -> Matrix3<f64> {
    Matrix3::new(
        lens.fx, lens.skew, lens.cx, 0.0, lens.fy, lens.cy, 0.0, 0.0, 1.0,
    )
}

/// Homography board mm → ideal pixel for a pose, with the board centre
/// seen at ideal pixel `centre_px` at depth `depth_mm`.
fn board_homography(
    lens: &LensModel,
    board: &Board,
    pose: &ViewPose,
    centre_px: (f64, f64),
    depth_mm: f64,
) -> Matrix3<f64> {
    let k = intrinsic_matrix(lens);
    let rotation = Rotation3::from_euler_angles(
        pose.tilt_x_deg.to_radians(),
        pose.tilt_y_deg.to_radians(),
        pose.roll_deg.to_radians(),
    );
    let r = rotation.matrix();
    let ray = Vector3::new(
        (centre_px.0 - lens.cx) / lens.fx,
        (centre_px.1 - lens.cy) / lens.fy,
        1.0,
    );
    let board_centre = Vector3::new(0.5 * board.width_mm(), 0.5 * board.height_mm(), 0.0);
    let t = ray * depth_mm - r * board_centre;
    let extrinsic = Matrix3::from_columns(&[r.column(0).into_owned(), r.column(1).into_owned(), t]);
    k * extrinsic
}

fn project(h: &Matrix3<f64>, x: f64, y: f64) -> Option<(f64, f64)> {
    let p = h * Vector3::new(x, y, 1.0);
    (p.z > 0.0).then(|| (p.x / p.z, p.y / p.z))
}

/// The view's homography, moved toward the image centre (and, if that is not
/// enough, backed away from the camera) until the whole board with its
/// margin is in front of the camera and inside the raw image.
fn fit_view(
    lens: &LensModel,
    width: f64,
    height: f64,
    board: &Board,
    pose: &ViewPose,
) -> Option<Matrix3<f64>> {
    let nominal_depth_mm = lens.fx * (board.width_mm() + 2.0 * MARGIN_SQUARES * board.square_mm)
        / (BOARD_WIDTH_FRACTION * width)
        / pose.nearness;
    let (half_w, half_h) = (0.5 * (width - 1.0), 0.5 * (height - 1.0));
    let outline = board.outline();
    for depth_step in 0..FIT_MAX_STEPS {
        let depth_mm = nominal_depth_mm * (1.0 + FIT_STEP_FRACTION).powi(depth_step as i32);
        let mut centre = pose.centre;
        for _ in 0..FIT_MAX_STEPS {
            let centre_px = (half_w * (1.0 + centre.0), half_h * (1.0 + centre.1));
            let h = board_homography(lens, board, pose, centre_px, depth_mm);
            // Lens distortion bends the edges: check points along them too.
            let mut samples = (0..4).flat_map(|edge| {
                let (a, b) = (outline[edge], outline[(edge + 1) % 4]);
                (0..OUTLINE_SAMPLES_PER_EDGE).map(move |i| {
                    let s = i as f64 / OUTLINE_SAMPLES_PER_EDGE as f64;
                    (a.0 + s * (b.0 - a.0), a.1 + s * (b.1 - a.1))
                })
            });
            let inside = samples.all(|(x, y)| {
                let Some((u, v)) = project(&h, x, y) else {
                    return false;
                };
                let ideal = PixelPoint::new(u, v);
                let raw = lens.distort(ideal);
                // Past a strong barrel lens's fold, far-out points wrap back
                // into the image: only points the lens inverts back count.
                let invertible = lens
                    .undistort(raw)
                    .is_ok_and(|back| back.distance(&ideal) < ROUND_TRIP_TOLERANCE_PX);
                invertible
                    && raw.u >= IMAGE_BORDER_PX
                    && raw.v >= IMAGE_BORDER_PX
                    && raw.u <= width - 1.0 - IMAGE_BORDER_PX
                    && raw.v <= height - 1.0 - IMAGE_BORDER_PX
            });
            if inside {
                return Some(h);
            }
            centre = (
                centre.0 * (1.0 - FIT_STEP_FRACTION),
                centre.1 * (1.0 - FIT_STEP_FRACTION),
            );
        }
    }
    None
}

/// Board-plane coordinates (mm) of every raw pixel centre, row-major; NaN
/// where the pixel has no ideal point or looks away from the board plane.
fn board_coordinates(ideal: &[Option<PixelPoint>], h_inverse: &Matrix3<f64>) -> Vec<(f64, f64)> {
    ideal
        .iter()
        .map(|p| match p {
            Some(p) => project(h_inverse, p.u, p.v).unwrap_or((f64::NAN, f64::NAN)),
            None => (f64::NAN, f64::NAN),
        })
        .collect()
}

/// Sub-sample offsets within a pixel (−0.5..0.5 on each axis): the
/// Hammersley points (k + ½)/n and the base-2 radical inverse of k.
fn hammersley_offsets() -> Vec<(f64, f64)> {
    let n = SAMPLES_PER_PIXEL;
    (0..n)
        .map(|k| {
            let bits = (k as u32).reverse_bits();
            let radical_inverse = f64::from(bits) / 2f64.powi(32);
            (
                (k as f64 + 0.5) / n as f64 - 0.5,
                radical_inverse + 0.5 / n as f64 - 0.5,
            )
        })
        .collect()
}

fn render_view(board: &Board, coords: &[(f64, f64)], width: usize, height: usize) -> Vec<u8> {
    let at = |u: usize, v: usize| coords[v * width + u];
    let offsets = hammersley_offsets();
    let mut pixels = vec![0u8; width * height];
    for v in 0..height {
        for u in 0..width {
            let (x, y) = at(u, v);
            if !x.is_finite() || !y.is_finite() {
                pixels[v * width + u] = BACKGROUND_LEVEL as u8;
                continue;
            }
            // Local Jacobian of (x, y) with respect to (u, v), one-sided at
            // the image border.
            let (ul, ur) = (u.saturating_sub(1), (u + 1).min(width - 1));
            let (vt, vb) = (v.saturating_sub(1), (v + 1).min(height - 1));
            let (xl, yl) = at(ul, v);
            let (xr, yr) = at(ur, v);
            let (xt, yt) = at(u, vt);
            let (xb, yb) = at(u, vb);
            let du = (ur - ul) as f64;
            let dv = (vb - vt) as f64;
            let (dxdu, dydu) = ((xr - xl) / du, (yr - yl) / du);
            let (dxdv, dydv) = ((xb - xt) / dv, (yb - yt) / dv);
            let jacobian_ok = [dxdu, dydu, dxdv, dydv].iter().all(|d| d.is_finite());
            let mut sum = 0.0;
            for &(ou, ov) in &offsets {
                let (sx, sy) = if jacobian_ok {
                    (x + dxdu * ou + dxdv * ov, y + dydu * ou + dydv * ov)
                } else {
                    (x, y)
                };
                sum += board.level(sx, sy);
            }
            let mean = sum / offsets.len() as f64;
            pixels[v * width + u] = mean.round().clamp(0.0, 255.0) as u8;
        }
    }
    pixels
}

/// Views [`ChessboardRenderer::render`] knows.
pub const VIEW_COUNT: usize = VIEW_POSES.len();

/// A chessboard: inner corners (where four squares meet) along each axis
/// and the side of one square.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chessboard {
    /// Inner corners along a row.
    pub inner_cols: u32,
    /// Inner corners along a column.
    pub inner_rows: u32,
    /// Side of one square, mm.
    pub square_mm: f64,
}

/// One rendered view: 8-bit grey pixels, row-major, before the optics'
/// blur, and the true raw pixel `[u, v]` of every inner corner in OpenCV's
/// order (row by row, along a row first).
#[derive(Debug, Clone, PartialEq)]
pub struct ChessboardView {
    /// Grey pixels, row-major.
    pub pixels: Vec<u8>,
    /// True raw pixel `[u, v]` of every inner corner.
    pub corners_px: Vec<[f64; 2]>,
}

/// Renders views of one board through one lens.
#[derive(Debug, Clone)]
pub struct ChessboardRenderer {
    lens: LensModel,
    width: usize,
    height: usize,
    chessboard: Chessboard,
    board: Board,
    /// The ideal pixel of every raw pixel, row-major (`None` where the lens
    /// has no inverse): the same for every view, computed once.
    ideal: Vec<Option<PixelPoint>>,
}

impl ChessboardRenderer {
    /// A renderer of `width × height` views through `lens`.
    pub fn new(lens: LensModel, width: u32, height: u32, chessboard: Chessboard) -> Result<Self> {
        padtrack_types::check_image_size(width, height).map_err(|e| Error::Parameter {
            name: "image size",
            problem: e.to_string(),
        })?;
        if !(chessboard.square_mm.is_finite() && chessboard.square_mm > 0.0) {
            return Err(Error::Parameter {
                name: "square_mm",
                problem: format!("{} is not a positive length", chessboard.square_mm),
            });
        }
        let (width, height) = (width as usize, height as usize);
        let ideal = (0..height)
            .flat_map(|v| (0..width).map(move |u| (u, v)))
            .map(|(u, v)| lens.undistort(PixelPoint::new(u as f64, v as f64)).ok())
            .collect();
        Ok(Self {
            lens,
            width,
            height,
            chessboard,
            board: Board {
                squares_x: f64::from(chessboard.inner_cols + 1),
                squares_y: f64::from(chessboard.inner_rows + 1),
                square_mm: chessboard.square_mm,
            },
            ideal,
        })
    }

    /// View `index` (below [`VIEW_COUNT`]).
    pub fn render(&self, index: usize) -> Result<ChessboardView> {
        let problem = |problem: &'static str| Error::Chessboard {
            view: index,
            problem,
        };
        let pose = VIEW_POSES.get(index).ok_or(problem("no such view"))?;
        let (lens, board) = (&self.lens, &self.board);
        let h = fit_view(lens, self.width as f64, self.height as f64, board, pose).ok_or(
            problem("the board does not fit in the image with this lens"),
        )?;
        let h_inverse = h
            .try_inverse()
            .ok_or(problem("the board is seen edge-on"))?;
        let pixels = render_view(
            board,
            &board_coordinates(&self.ideal, &h_inverse),
            self.width,
            self.height,
        );
        let mut corners_px = Vec::new();
        for row in 0..self.chessboard.inner_rows {
            for col in 0..self.chessboard.inner_cols {
                let (x, y) = (
                    f64::from(col + 1) * board.square_mm,
                    f64::from(row + 1) * board.square_mm,
                );
                let (u, v) = project(&h, x, y).ok_or(problem("a corner is behind the camera"))?;
                let raw = lens.distort(PixelPoint::new(u, v));
                corners_px.push([raw.u, raw.v]);
            }
        }
        Ok(ChessboardView { pixels, corners_px })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_are_deterministic_and_hold_both_grey_levels() {
        let lens = LensModel::new(
            400.0,
            400.0,
            159.5,
            119.5,
            padtrack_geometry::Distortion::None,
        )
        .unwrap();
        let board = Chessboard {
            inner_cols: 5,
            inner_rows: 4,
            square_mm: 20.0,
        };
        let renderer = ChessboardRenderer::new(lens, 320, 240, board).unwrap();
        let view = renderer.render(0).unwrap();
        assert_eq!(view.pixels.len(), 320 * 240);
        assert_eq!(view.corners_px.len(), 20);
        assert_eq!(renderer.render(0).unwrap(), view);
        let (min, max) = view
            .pixels
            .iter()
            .fold((u8::MAX, 0), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        assert_eq!((min, max), (BLACK_LEVEL as u8, WHITE_LEVEL as u8));
        // The square-on central view: corners inside the image, one square
        // apart along a row.
        let [a, b] = [view.corners_px[0], view.corners_px[1]];
        assert!(a[0] > 0.0 && a[1] > 0.0 && b[0] > a[0]);
        assert!(renderer.render(VIEW_COUNT).is_err());
    }
}
