//! Geometry hot-path costs: undistorting one detected centre and turning two
//! centres into a pose. `cargo bench -p padtrack-geometry`; figures in
//! docs/benchmarks.md.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use padtrack_geometry::{Camera, Distortion, LensModel, pose_from_centres};
use padtrack_types::{BedPoint, PixelPoint};

fn plumb_bob() -> LensModel {
    LensModel {
        fx: 640.0,
        fy: 636.0,
        cx: 386.5,
        cy: 290.25,
        skew: 0.0,
        distortion: Distortion::PlumbBob([-0.3, 0.095, 0.0006, -0.0004, -0.012]),
    }
}

fn rational() -> LensModel {
    LensModel {
        fx: 610.0,
        fy: 608.0,
        cx: 380.0,
        cy: 295.0,
        skew: 0.0,
        distortion: Distortion::RationalPolynomial([
            0.45, -0.08, -0.0007, 0.0005, 0.004, 0.78, 0.05, 0.002,
        ]),
    }
}

fn undistort(c: &mut Criterion) {
    let mut group = c.benchmark_group("undistort_point");
    // A margin point (most iterations) and a central one.
    let margin = PixelPoint::new(20.0, 30.0);
    let centre = PixelPoint::new(400.0, 300.0);
    for (name, lens) in [
        ("plumb_bob", plumb_bob()),
        ("rational_polynomial", rational()),
    ] {
        group.bench_function(format!("{name}/margin"), |b| {
            b.iter(|| lens.undistort(black_box(margin)))
        });
        group.bench_function(format!("{name}/centre"), |b| {
            b.iter(|| lens.undistort(black_box(centre)))
        });
    }
    group.finish();
}

fn pose(c: &mut Criterion) {
    let mut group = c.benchmark_group("pose");
    let (yellow, blue) = (BedPoint::new(1210.5, 840.25), BedPoint::new(1150.0, 880.0));
    group.bench_function("pose_from_centres", |b| {
        b.iter(|| pose_from_centres(black_box(yellow), black_box(blue)))
    });
    let camera = Camera {
        lens: Some(plumb_bob()),
        ..Camera::default()
    };
    let (yellow_px, blue_px) = (PixelPoint::new(712.0, 40.0), PixelPoint::new(700.0, 52.0));
    group.bench_function("pose_from_raw_centres/plumb_bob", |b| {
        b.iter(|| camera.pose_from_raw_centres(black_box(yellow_px), black_box(blue_px)))
    });
    group.finish();
}

criterion_group!(benches, undistort, pose);
criterion_main!(benches);
