//! padtrack-geometry's pure-Rust undistortion against OpenCV's
//! `undistortPoints` (P = K) on a dense grid over the whole 768×576 image.
//!
//! OpenCV inverts the distortion by fixed-point iteration, by default only
//! five steps (`TermCriteria(COUNT, 5, 0.01)`); with strong barrel distortion
//! that leaves errors of a pixel or more at the margins, so it is not the
//! exact inverse. We call `undistortPoints` with a criteria of many
//! iterations and a tiny reprojection tolerance so OpenCV converges to the
//! exact inverse too, and compare the two converged answers.

// Test helpers outside #[test] functions panic on purpose: a panic is a
// test failure (clippy.toml allows unwrap only inside #[test] itself).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use opencv::calib3d;
use opencv::core::{CV_64F, Mat, Point2d, TermCriteria, TermCriteria_Type, Vector};
use opencv::prelude::*;
use padtrack_geometry::{Distortion, LensModel};
use padtrack_types::PixelPoint;

/// Agreement the issue asks for, px.
const AGREEMENT_PX: f64 = 1e-3;
/// Grid step, px: every third pixel centre, plus the image's outer edges.
const GRID_STEP_PX: usize = 3;
const WIDTH_PX: usize = 768;
const HEIGHT_PX: usize = 576;
/// OpenCV iteration budget and reprojection tolerance (px) for convergence.
const OPENCV_MAX_ITERATIONS: i32 = 1000;
const OPENCV_EPSILON_PX: f64 = 1e-10;

/// Grid coordinates along one axis: pixel centres every GRID_STEP_PX, the
/// last pixel centre, and the image's outer edges at −0.5 and n − 0.5.
fn axis(n: usize) -> Vec<f64> {
    let mut values: Vec<f64> = (0..n).step_by(GRID_STEP_PX).map(|i| i as f64).collect();
    values.extend([(n - 1) as f64, -0.5, n as f64 - 0.5]);
    values
}

fn grid() -> Vec<PixelPoint> {
    let us = axis(WIDTH_PX);
    let vs = axis(HEIGHT_PX);
    vs.iter()
        .flat_map(|&v| us.iter().map(move |&u| PixelPoint::new(u, v)))
        .collect()
}

fn camera_matrix(lens: &LensModel) -> Mat {
    let rows = [
        [lens.fx, lens.skew, lens.cx],
        [0.0, lens.fy, lens.cy],
        [0.0, 0.0, 1.0],
    ];
    Mat::from_slice_2d(&rows).unwrap()
}

fn opencv_undistort(
    lens: &LensModel,
    points: &[PixelPoint],
    criteria: TermCriteria,
) -> Vec<PixelPoint> {
    let k = camera_matrix(lens);
    let d = Mat::from_slice(&lens.distortion.ros_coefficients())
        .unwrap()
        .try_clone()
        .unwrap();
    assert_eq!(d.typ(), CV_64F);
    let src: Vector<Point2d> = points.iter().map(|p| Point2d::new(p.u, p.v)).collect();
    let mut dst = Vector::<Point2d>::new();
    calib3d::undistort_points_iter(&src, &mut dst, &k, &d, &Mat::default(), &k, criteria).unwrap();
    dst.iter().map(|p| PixelPoint::new(p.x, p.y)).collect()
}

/// Largest distance, px, between our undistortion and OpenCV's.
fn max_disagreement(lens: &LensModel, criteria: TermCriteria) -> (f64, PixelPoint) {
    let points = grid();
    let reference = opencv_undistort(lens, &points, criteria);
    let mut worst = (0.0, PixelPoint::default());
    for (raw, expected) in points.iter().zip(&reference) {
        let ours = lens
            .undistort(*raw)
            .unwrap_or_else(|e| panic!("{raw:?}: {e}"));
        let d = ours.distance(expected);
        if d > worst.0 {
            worst = (d, *raw);
        }
    }
    worst
}

fn converged() -> TermCriteria {
    TermCriteria::new(
        TermCriteria_Type::COUNT as i32 | TermCriteria_Type::EPS as i32,
        OPENCV_MAX_ITERATIONS,
        OPENCV_EPSILON_PX,
    )
    .unwrap()
}

fn opencv_default() -> TermCriteria {
    // cv::undistortPoints without criteria uses 5 fixed-point iterations.
    TermCriteria::new(TermCriteria_Type::COUNT as i32, 5, 0.01).unwrap()
}

fn check(name: &str, lens: LensModel) {
    let (worst, at) = max_disagreement(&lens, converged());
    let (default_worst, default_at) = max_disagreement(&lens, opencv_default());
    eprintln!(
        "{name}: max |ours − OpenCV converged| = {worst:.3e} px at {at:?}; \
         vs OpenCV's default 5 iterations: {default_worst:.3e} px at {default_at:?}"
    );
    assert!(
        worst < AGREEMENT_PX,
        "{name}: disagreement {worst} px at {at:?}"
    );
}

#[test]
fn plumb_bob_strong_barrel_agrees_with_opencv() {
    let lens = LensModel::new(
        640.0,
        636.0,
        386.5,
        290.25,
        Distortion::PlumbBob([-0.3, 0.095, 0.0006, -0.0004, -0.012]),
    )
    .unwrap();
    check("plumb_bob k1 = -0.3", lens);
}

#[test]
fn plumb_bob_pure_k1_barrel_agrees_with_opencv() {
    // k1 alone: the hardest case for the fixed-point start (no k2 to stiffen
    // the margins).
    let lens = LensModel::new(
        700.0,
        700.0,
        383.5,
        287.5,
        Distortion::PlumbBob([-0.3, 0.0, 0.0, 0.0, 0.0]),
    )
    .unwrap();
    check("plumb_bob k1 = -0.3 only", lens);
}

#[test]
fn rational_polynomial_agrees_with_opencv() {
    let lens = LensModel::new(
        610.0,
        608.0,
        380.0,
        295.0,
        Distortion::RationalPolynomial([0.45, -0.08, -0.0007, 0.0005, 0.004, 0.78, 0.05, 0.002]),
    )
    .unwrap();
    check("rational_polynomial", lens);
}
