//! The lens calibration against views padtrack-sim renders through a known
//! camera (its own projection code, not OpenCV's): the intrinsics come back
//! within the 0.5 %, the detected corners lie on the true ones, and
//! unusable inputs fail with what is wrong.

// Helpers outside #[test] functions panic on purpose: a panic is a failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use opencv::core::{BORDER_REPLICATE, CV_8UC1, Mat, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;
use padtrack_calibrate::{
    BoardSize, DistortionModel, Error, ImageOutcome, LensCalibration, MIN_USABLE_VIEWS,
};
use padtrack_geometry::{Distortion, LensModel};
use padtrack_sim::chessboard::{BLUR_SIGMA_PX, Chessboard, ChessboardRenderer};

/// Relative tolerance on fx, fy, cx, cy (issue 9's 0.5 %).
const INTRINSICS_RELATIVE_TOLERANCE: f64 = 0.005;
/// Views rendered: enough to constrain the distortion.
const VIEWS: usize = 10;
const WIDTH_PX: u32 = 768;
const HEIGHT_PX: u32 = 576;
const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };
const SQUARE_MM: f64 = 25.0;

fn truth() -> LensModel {
    LensModel::new(
        655.0,
        650.0,
        379.25,
        294.5,
        Distortion::PlumbBob([-0.28, 0.085, -0.0005, 0.0008, -0.01]),
    )
    .unwrap()
}

/// View `index` as the camera sees it: rendered, then blurred by the optics.
fn view(renderer: &ChessboardRenderer, index: usize) -> Mat {
    let view = renderer.render(index).unwrap();
    let (rows, cols) = (HEIGHT_PX as i32, WIDTH_PX as i32);
    let sharp = Mat::new_rows_cols_with_data(rows, cols, &view.pixels)
        .unwrap()
        .try_clone()
        .unwrap();
    let mut blurred =
        Mat::new_rows_cols_with_default(rows, cols, CV_8UC1, Scalar::all(0.0)).unwrap();
    imgproc::gaussian_blur(
        &sharp,
        &mut blurred,
        Size::new(0, 0),
        BLUR_SIGMA_PX,
        BLUR_SIGMA_PX,
        BORDER_REPLICATE,
    )
    .unwrap();
    blurred
}

fn renderer() -> ChessboardRenderer {
    ChessboardRenderer::new(
        truth(),
        WIDTH_PX,
        HEIGHT_PX,
        Chessboard {
            inner_cols: BOARD.cols,
            inner_rows: BOARD.rows,
            square_mm: SQUARE_MM,
        },
    )
    .unwrap()
}

#[test]
fn rendered_views_recover_the_camera() {
    let renderer = renderer();
    let mut calibration = LensCalibration::new(BOARD, SQUARE_MM).unwrap();
    for index in 0..VIEWS {
        let outcome = calibration
            .add_image(&format!("view_{index:02}"), &view(&renderer, index))
            .unwrap();
        assert_eq!(outcome, ImageOutcome::Found, "view {index}");
    }
    let blank = Mat::new_rows_cols_with_default(
        HEIGHT_PX as i32,
        WIDTH_PX as i32,
        CV_8UC1,
        Scalar::all(128.0),
    )
    .unwrap();
    assert_eq!(
        calibration.add_image("blank", &blank).unwrap(),
        ImageOutcome::NoBoard
    );
    assert_eq!(calibration.images_without_board(), ["blank"]);

    let solution = calibration
        .solve(DistortionModel::PlumbBob, Some("test".into()))
        .unwrap();
    let (t, r) = (truth(), solution.camera_info.lens);
    for (name, want, got) in [
        ("fx", t.fx, r.fx),
        ("fy", t.fy, r.fy),
        ("cx", t.cx, r.cx),
        ("cy", t.cy, r.cy),
    ] {
        assert!(
            (got - want).abs() / want < INTRINSICS_RELATIVE_TOLERANCE,
            "{name}: {got} vs {want}"
        );
    }
    assert_eq!(
        (
            solution.camera_info.image_width,
            solution.camera_info.image_height
        ),
        (WIDTH_PX, HEIGHT_PX)
    );
    assert_eq!(solution.camera_info.camera_name.as_deref(), Some("test"));
    assert_eq!(solution.views.len(), VIEWS);
    assert_eq!(solution.views[3].name, "view_03");
    // Sub-pixel corners on blurred synthetic views: well under a pixel.
    assert!(solution.rms_px < 0.5, "{}", solution.rms_px);
    assert!(
        solution
            .views
            .iter()
            .all(|v| v.rms_px.is_finite() && v.rms_px < 1.0)
    );
}

#[test]
fn too_few_views_and_other_sizes_are_refused() {
    let renderer = renderer();
    let mut calibration = LensCalibration::new(BOARD, SQUARE_MM).unwrap();
    assert!(matches!(
        calibration.solve(DistortionModel::PlumbBob, None),
        Err(Error::NothingDecoded { images: 0 })
    ));
    for index in 0..MIN_USABLE_VIEWS - 1 {
        calibration
            .add_image(&format!("view_{index:02}"), &view(&renderer, index))
            .unwrap();
    }
    let error = calibration
        .solve(DistortionModel::PlumbBob, None)
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("only 4 of 4") && error.contains("at least 5"),
        "{error}"
    );
    let small = Mat::new_rows_cols_with_default(100, 100, CV_8UC1, Scalar::all(0.0)).unwrap();
    let error = calibration
        .add_image("small", &small)
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("small: image is 100x100 but view_00 is 768x576"),
        "{error}"
    );
    assert!(LensCalibration::new(BOARD, -1.0).is_err());
}
