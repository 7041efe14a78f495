//! The calibration in a recording: a CameraCalibration message for
//! Foxglove and the [`CALIBRATION_ATTACHMENT`], a JSON document padtrack
//! reads back (`replay`, `noise`).

use foxglove::messages::{CameraCalibration, Timestamp};
use padtrack_geometry::{
    BedMapping, Calibration, Camera, CameraInfo, Homography, PadGeometry, RobotSpec, ScaleMapping,
};
use padtrack_types::BedPoint;

use super::topics::{CALIBRATION_ATTACHMENT, CAMERA_FRAME};
use crate::container::AttachmentRef;
use crate::error::{Error, Result};

/// Largest calibration attachment read, bytes (a calibration is a few kB;
/// the same limit as calibration files).
pub const MAX_CALIBRATION_BYTES: u64 = 1 << 20;

/// The camera as Foxglove's CameraCalibration. An ideal lens (no lens
/// model) has no known focal length: K is left zero, which Foxglove reads
/// as "uncalibrated".
pub fn calibration_message(camera: &Camera, stamp: Timestamp) -> CameraCalibration {
    let mut message = CameraCalibration {
        timestamp: Some(stamp),
        frame_id: CAMERA_FRAME.into(),
        width: camera.width,
        height: camera.height,
        ..Default::default()
    };
    match &camera.lens {
        Some(l) => {
            message.distortion_model = l.distortion.model_name().into();
            message.d = l.distortion.ros_coefficients();
            message.k = vec![l.fx, l.skew, l.cx, 0.0, l.fy, l.cy, 0.0, 0.0, 1.0];
            message.r = vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
            message.p = vec![
                l.fx, l.skew, l.cx, 0.0, 0.0, l.fy, l.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
            ];
        }
        None => {
            message.k = vec![0.0; 9];
            message.r = vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
            message.p = vec![0.0; 12];
        }
    }
    message
}

/// The calibration as a self-contained JSON document: image size, bed
/// mapping, pad geometry, named robots and (when there is a lens model)
/// the ROS camera_info YAML. [`calibration_from_document`] reads it back.
pub fn calibration_document(camera: &Camera, calibration: &Calibration) -> serde_json::Value {
    let bed = match &camera.bed {
        BedMapping::Scale(s) => serde_json::json!({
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
            serde_json::json!({ "type": "homography", "pixel_to_mm_row_major": rows })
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
    let robots: Vec<serde_json::Value> = calibration
        .robots
        .iter()
        .map(|r| serde_json::json!({ "name": r.name, "start_mm": r.start.map(|p| [p.x_mm, p.y_mm]) }))
        .collect();
    serde_json::json!({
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

fn doc_error(reason: impl Into<String>) -> Error {
    Error::Calibration(format!("{CALIBRATION_ATTACHMENT}: {}", reason.into()))
}

fn doc_number(v: &serde_json::Value, what: &str) -> Result<f64> {
    v.as_f64()
        .filter(|x| x.is_finite())
        .ok_or_else(|| doc_error(format!("`{what}` is not a finite number")))
}

/// Reads a document written by [`calibration_document`].
pub fn calibration_from_document(doc: &serde_json::Value) -> Result<(Calibration, Camera)> {
    let size = |key: &str| {
        doc[key]
            .as_u64()
            .and_then(|n| u32::try_from(n).ok())
            .filter(|&n| n > 0)
            .ok_or_else(|| doc_error(format!("`{key}` is not a positive integer")))
    };
    let (width, height) = (size("image_width")?, size("image_height")?);
    let bed = match doc["bed"]["type"].as_str() {
        Some("scale") => BedMapping::Scale(ScaleMapping {
            origin_u: doc_number(&doc["bed"]["origin_px"][0], "bed.origin_px")?,
            origin_v: doc_number(&doc["bed"]["origin_px"][1], "bed.origin_px")?,
            mm_per_px_x: doc_number(&doc["bed"]["mm_per_px"][0], "bed.mm_per_px")?,
            mm_per_px_y: doc_number(&doc["bed"]["mm_per_px"][1], "bed.mm_per_px")?,
        }),
        Some("homography") => {
            let mut m = [0.0; 9];
            for (i, x) in m.iter_mut().enumerate() {
                *x = doc_number(
                    &doc["bed"]["pixel_to_mm_row_major"][i],
                    "bed.pixel_to_mm_row_major",
                )?;
            }
            BedMapping::Homography(
                Homography::new(nalgebra::Matrix3::from_row_slice(&m))
                    .map_err(|e| doc_error(e.to_string()))?,
            )
        }
        other => return Err(doc_error(format!("unknown bed mapping {other:?}"))),
    };
    let lens = match doc["camera_info_yaml"].as_str() {
        Some(yaml) => Some(
            CameraInfo::from_yaml(yaml, CALIBRATION_ATTACHMENT)
                .map_err(|e| doc_error(e.to_string()))?
                .lens,
        ),
        None => None,
    };
    let mut calibration = Calibration {
        image_width: width,
        image_height: height,
        bed,
        ..Calibration::default()
    };
    if doc["pad"].is_object() {
        calibration.pad = PadGeometry {
            circle_diameter_mm: doc_number(
                &doc["pad"]["circle_diameter_mm"],
                "pad.circle_diameter_mm",
            )?,
            centre_distance_mm: doc_number(
                &doc["pad"]["centre_distance_mm"],
                "pad.centre_distance_mm",
            )?,
        };
    }
    if let Some(robots) = doc["robots"].as_array() {
        for r in robots {
            let name = r["name"]
                .as_str()
                .ok_or_else(|| doc_error("a robot has no name"))?;
            let start = match r["start_mm"].as_array() {
                Some(p) => Some(BedPoint::new(
                    doc_number(&p[0], "robots.start_mm")?,
                    doc_number(&p[1], "robots.start_mm")?,
                )),
                None => None,
            };
            calibration.robots.push(RobotSpec {
                name: name.to_owned(),
                start,
            });
        }
    }
    let camera = Camera {
        width,
        height,
        lens,
        bed,
    };
    Ok((calibration, camera))
}

/// The calibration a padtrack recording carries in its
/// [`CALIBRATION_ATTACHMENT`], found through the summary's attachment
/// index or, when there is no index that lists every attachment (an
/// unfinished file, another writer's file without one), by a walk over the
/// top-level records.
pub fn read_calibration(file: &crate::video::McapFile) -> Option<Result<(Calibration, Camera)>> {
    use crate::container::{RawMessage, RecordVisitor, Scanner};
    struct Find(Option<Vec<u8>>);
    impl RecordVisitor for Find {
        fn message(&mut self, _: &RawMessage<'_>) -> std::ops::ControlFlow<()> {
            std::ops::ControlFlow::Continue(())
        }
        fn attachment(&mut self, a: &AttachmentRef<'_>) -> std::ops::ControlFlow<()> {
            if a.name == CALIBRATION_ATTACHMENT && a.data.len() as u64 <= MAX_CALIBRATION_BYTES {
                self.0 = Some(a.data.to_vec());
                return std::ops::ControlFlow::Break(());
            }
            std::ops::ControlFlow::Continue(())
        }
    }
    let summary = crate::summary::read_summary(file.bytes());
    let summary = summary.readable();
    let indexed = summary.and_then(|s| {
        s.attachments
            .iter()
            .find(|a| a.name == CALIBRATION_ATTACHMENT)
    });
    let data = match (indexed, summary) {
        (Some(index), _) => match attachment_at(file.bytes(), index.offset) {
            Ok(a) => a.data.to_vec(),
            Err(reason) => {
                return Some(Err(doc_error(format!(
                    "the attachment at byte {}: {reason}",
                    index.offset
                ))));
            }
        },
        // The statistics say the index lists every attachment: it has none.
        (None, Some(summary)) if summary.indexes_every_attachment() => return None,
        // No summary, or one whose writer left attachments out of its index
        // (another tool's file): the top-level records are walked.
        (None, _) => {
            let mut find = Find(None);
            let mut scanner = Scanner::new();
            scanner.skip_chunks = true;
            scanner.scan(file.bytes(), &mut find).ok()?;
            find.0?
        }
    };
    // What a recording says is input like any file: its sizes and numbers
    // are checked before anything is sized from them.
    let name = format!("{} (calibration attachment)", file.path().display());
    Some(
        serde_json::from_slice(&data)
            .map_err(|e| doc_error(e.to_string()))
            .and_then(|doc| calibration_from_document(&doc))
            .and_then(|(calibration, camera)| {
                calibration
                    .validate(&name)
                    .and_then(|()| camera.validate(&name))
                    .map_err(|e| crate::Error::Calibration(e.to_string()))?;
                Ok((calibration, camera))
            }),
    )
}

/// The Attachment record at `offset` of `file`, its lengths and CRC checked.
fn attachment_at(file: &[u8], offset: u64) -> std::result::Result<AttachmentRef<'_>, String> {
    let at = usize::try_from(offset).map_err(|_| "outside the file".to_owned())?;
    let (opcode, body) =
        crate::container::frame_at(file, at).map_err(|_| "runs past the end of the file")?;
    if opcode != mcap::records::op::ATTACHMENT {
        return Err(format!("opcode {opcode:#04x} is not an attachment"));
    }
    let a = crate::container::parse_attachment(body, true)?;
    if a.data.len() as u64 > MAX_CALIBRATION_BYTES {
        return Err(format!(
            "{} bytes (a calibration is at most MAX_CALIBRATION_BYTES = {MAX_CALIBRATION_BYTES})",
            a.data.len()
        ));
    }
    Ok(a)
}
