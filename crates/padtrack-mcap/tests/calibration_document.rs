//! The calibration attachment as a derived serde struct: the bytes every
//! recording carries are those the hand-built JSON document had, and a
//! wrong value is refused by its key.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Cursor;

use padtrack_geometry::{BedMapping, Calibration, Camera, CameraInfo, Homography};
use padtrack_mcap::writer::{self, RecordingOptions, RecordingWriter};
use serde_json::{Value, json};

/// The document as `calibration_document` built it by hand before the
/// derived struct (kept here as the reference the new bytes must match).
fn hand_built_document(camera: &Camera, calibration: &Calibration) -> Value {
    let bed = match &camera.bed {
        BedMapping::Scale(s) => json!({
            "type": "scale",
            "origin_px": [s.origin_u, s.origin_v],
            "mm_per_px": [s.mm_per_px_x, s.mm_per_px_y],
        }),
        BedMapping::Homography(h) => {
            let m = h.matrix();
            let rows: Vec<f64> = (0..3)
                .flat_map(|r| (0..3).map(move |c| (r, c)))
                .map(|(r, c)| m[(r, c)])
                .collect();
            json!({ "type": "homography", "pixel_to_mm_row_major": rows })
        }
    };
    let camera_info = camera.lens.map(|lens| {
        CameraInfo {
            image_width: camera.width,
            image_height: camera.height,
            camera_name: None,
            lens,
        }
        .to_yaml()
    });
    let robots: Vec<Value> = calibration
        .robots
        .iter()
        .map(|r| json!({ "name": r.name, "start_mm": r.start.map(|p| [p.x_mm, p.y_mm]) }))
        .collect();
    json!({
        "image_width": camera.width,
        "image_height": camera.height,
        "bed": bed,
        "pad": {
            "circle_diameter_mm": calibration.pad.circle_diameter_mm,
            "centre_distance_mm": calibration.pad.centre_distance_mm,
        },
        "robots": robots,
        "camera_info_yaml": camera_info,
    })
}

/// Calibrations covering each shape of the document: the paper's scale
/// and no lens; a lens, robots with and without a start, another pad; a
/// homography.
fn calibrations() -> Vec<(&'static str, Camera, Calibration)> {
    let plain = Calibration::default();
    let paper = (
        "paper scale, no lens",
        plain.camera(None).unwrap(),
        plain.clone(),
    );
    let text = "[image]\nwidth = 768\nheight = 576\n[pad]\ncircle_diameter_mm = 60.5\n\
                centre_distance_mm = 71.25\n[[robots]]\nname = \"alpha\"\nstart_mm = [100.0, 200.5]\n\
                [[robots]]\nname = \"beta\"\n";
    let robots = Calibration::from_toml(text, "c.toml").unwrap();
    let info = CameraInfo::from_yaml(
        "image_width: 768\nimage_height: 576\ncamera_matrix: {rows: 3, cols: 3, data: [700.25, 0, 384.5, 0, 702, 288.125, 0, 0, 1]}\n\
         distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [-0.2, 0.05, 0.001, -0.002, 0]}\n",
        "cam.yaml",
    )
    .unwrap();
    let lens = (
        "lens, robots, pad",
        robots.camera(Some((&info, "cam.yaml"))).unwrap(),
        robots,
    );
    let h = Homography::new(nalgebra::Matrix3::new(
        3.2, 0.01, -12.5, -0.02, -3.1, 1800.0, 1e-6, 2e-6, 1.0,
    ))
    .unwrap();
    let homography = (
        "homography",
        Camera {
            bed: BedMapping::Homography(h),
            ..plain.camera(None).unwrap()
        },
        plain,
    );
    vec![paper, lens, homography]
}

#[test]
fn the_attachment_bytes_are_those_of_the_hand_built_document() {
    for (name, camera, calibration) in calibrations() {
        let before = hand_built_document(&camera, &calibration);
        let document = writer::calibration_document(&camera, &calibration);
        let after: Value = serde_json::from_slice(&document.to_json().unwrap()).unwrap();
        // Field by field first, so a difference is named.
        let (Value::Object(before_map), Value::Object(after_map)) = (&before, &after) else {
            panic!("{name}: not JSON objects");
        };
        for (key, value) in before_map {
            assert_eq!(after_map.get(key), Some(value), "{name}: key `{key}`");
        }
        for key in after_map.keys() {
            assert!(before_map.contains_key(key), "{name}: new key `{key}`");
        }
        assert_eq!(
            String::from_utf8(document.to_json().unwrap()).unwrap(),
            String::from_utf8(serde_json::to_vec_pretty(&before).unwrap()).unwrap(),
            "{name}: bytes"
        );
        // And read back to what was written.
        let (back_calibration, back_camera) = writer::calibration_from_document(&after).unwrap();
        assert_eq!(back_camera, camera, "{name}");
        assert_eq!(back_calibration.robots, calibration.robots, "{name}");
        assert_eq!(back_calibration.pad, calibration.pad, "{name}");
    }
}

#[test]
fn a_recording_carries_the_hand_built_bytes() {
    // Read with the mcap crate, not padtrack's own reader.
    for (name, camera, calibration) in calibrations() {
        let mut w =
            RecordingWriter::new(Cursor::new(Vec::new()), RecordingOptions::default()).unwrap();
        w.write_calibration(&camera, &calibration, 1_000).unwrap();
        let bytes = w.finish().unwrap().into_inner();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let index = summary
            .attachment_indexes
            .iter()
            .find(|a| a.name == writer::CALIBRATION_ATTACHMENT)
            .unwrap();
        let attachment = mcap::read::attachment(&bytes, index).unwrap();
        assert_eq!(
            attachment.data.as_ref(),
            serde_json::to_vec_pretty(&hand_built_document(&camera, &calibration))
                .unwrap()
                .as_slice(),
            "{name}"
        );
    }
}

#[test]
fn another_writers_document_with_extra_and_missing_keys_reads() {
    // The layout tests/src/crafted.rs writes: no robots, no lens key, and
    // a key padtrack does not know.
    let text = br#"{"image_width": 768, "image_height": 576, "written_by": "a lab script",
        "bed": {"type": "scale", "origin_px": [0.0, 575.0], "mm_per_px": [3.229, 3.177]}}"#;
    let (calibration, camera) = writer::calibration_from_json(text).unwrap();
    assert_eq!((camera.width, camera.height), (768, 576));
    assert_eq!(camera.lens, None);
    assert!(calibration.robots.is_empty());
    assert_eq!(calibration.pad, Calibration::default().pad);
}

#[test]
fn a_wrong_value_is_refused_by_its_key() {
    let plain = Calibration::default();
    let good = hand_built_document(&plain.camera(None).unwrap(), &plain);
    type Change = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(&str, Change, &str)> = vec![
        (
            "zero width",
            Box::new(|d| d["image_width"] = json!(0)),
            "`image_width`: 0 is not a positive integer",
        ),
        (
            "width past u32",
            Box::new(|d| d["image_width"] = json!(1u64 << 32)),
            "`image_width`: 4294967296 is not a positive integer",
        ),
        (
            "fractional height",
            Box::new(|d| d["image_height"] = json!(1.5)),
            "`image_height`",
        ),
        (
            "origin as text",
            Box::new(|d| d["bed"]["origin_px"][1] = json!("575")),
            "`bed.origin_px[1]`",
        ),
        (
            "short scale",
            Box::new(|d| d["bed"]["mm_per_px"] = json!([3.2])),
            "`bed.mm_per_px`",
        ),
        (
            "unknown mapping",
            Box::new(|d| d["bed"]["type"] = json!("polar")),
            "`bed.type`: unknown variant `polar`",
        ),
        (
            "scale without its origin",
            Box::new(|d| {
                d["bed"].as_object_mut().unwrap().remove("origin_px");
            }),
            "`bed`: a scale mapping needs `origin_px`",
        ),
        (
            "nameless robot",
            Box::new(|d| d["robots"] = json!([{"start_mm": [1.0, 2.0]}])),
            "`robots[0]`: missing field `name`",
        ),
        (
            "pad number as null",
            Box::new(|d| d["pad"]["centre_distance_mm"] = Value::Null),
            "`pad.centre_distance_mm`",
        ),
        (
            "lens as a number",
            Box::new(|d| d["camera_info_yaml"] = json!(7)),
            "`camera_info_yaml`",
        ),
    ];
    for (name, change, needle) in cases {
        let mut doc = good.clone();
        change(&mut doc);
        for message in [
            writer::calibration_from_document(&doc)
                .unwrap_err()
                .to_string(),
            writer::calibration_from_json(&serde_json::to_vec(&doc).unwrap())
                .unwrap_err()
                .to_string(),
        ] {
            assert!(
                message.contains(writer::CALIBRATION_ATTACHMENT) && message.contains(needle),
                "{name}: {message}"
            );
        }
    }
    let mut text = serde_json::to_vec(&good).unwrap();
    text.extend_from_slice(b" {}");
    let message = writer::calibration_from_json(&text)
        .unwrap_err()
        .to_string();
    assert!(message.contains("trailing characters"), "{message}");
}
