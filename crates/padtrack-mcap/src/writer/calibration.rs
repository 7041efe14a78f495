//! The calibration in a recording: a CameraCalibration message for
//! Foxglove and the [`CALIBRATION_ATTACHMENT`], a JSON document padtrack
//! reads back (`replay`, `noise`).

use foxglove::messages::{CameraCalibration, Timestamp};
use padtrack_geometry::{
    BedMapping, Calibration, Camera, CameraInfo, Homography, PadGeometry, RobotSpec, ScaleMapping,
};
use padtrack_types::BedPoint;
use serde::{Deserialize, Serialize};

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

/// The [`CALIBRATION_ATTACHMENT`]: a self-contained JSON document of the
/// image size, bed mapping, pad geometry, named robots and (when there is a
/// lens model) the ROS camera_info YAML. [`calibration_document`] builds it
/// from a calibration; [`CalibrationDocument::into_calibration`] turns it
/// back, checked.
///
/// Keys the reader does not know are ignored (another writer may add its
/// own); `pad`, `robots` and `camera_info_yaml` may be absent or null.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationDocument {
    /// Image width, pixels (positive).
    #[serde(deserialize_with = "positive")]
    pub image_width: u32,
    /// Image height, pixels (positive).
    #[serde(deserialize_with = "positive")]
    pub image_height: u32,
    /// Pixel → bed mapping.
    pub bed: BedDocument,
    /// Pad geometry; absent means the paper's pad.
    #[serde(default)]
    pub pad: Option<PadDocument>,
    /// Named robots, in the calibration's order.
    #[serde(default)]
    pub robots: Option<Vec<RobotDocument>>,
    /// The lens as ROS camera_info YAML; null for an ideal lens.
    #[serde(default)]
    pub camera_info_yaml: Option<String>,
}

/// The bed mapping of a [`CalibrationDocument`], tagged by its `type`.
///
/// In JSON it is one flat object (`type` and the keys of that type), read
/// through a flat struct rather than as an internally tagged enum: serde
/// buffers those, and a wrong number would then be reported at `bed`
/// instead of at `bed.origin_px[1]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "BedFields", into = "BedFields")]
pub enum BedDocument {
    /// Per-axis scale: bed (x, y) mm = ((u − u₀)·sx, (v₀ − v)·sy).
    Scale {
        /// Pixel (u₀, v₀) of the bed origin, pixels.
        origin_px: [f64; 2],
        /// (sx, sy), millimetres per pixel along u and v.
        mm_per_px: [f64; 2],
    },
    /// A plane homography H, (x, y, 1)ᵀ ∝ H·(u, v, 1)ᵀ in millimetres.
    Homography {
        /// H's nine entries, row by row.
        pixel_to_mm_row_major: [f64; 9],
    },
}

/// The `type` of a [`BedDocument`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
enum BedKind {
    Scale,
    Homography,
}

/// A [`BedDocument`] as its JSON object: the keys of either type, those
/// of the other left out.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct BedFields {
    #[serde(rename = "type")]
    kind: BedKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    origin_px: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mm_per_px: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pixel_to_mm_row_major: Option<[f64; 9]>,
}

impl TryFrom<BedFields> for BedDocument {
    type Error = String;

    fn try_from(fields: BedFields) -> std::result::Result<Self, String> {
        let kind = match fields.kind {
            BedKind::Scale => "scale",
            BedKind::Homography => "homography",
        };
        let needs = |key: &str| format!("a {kind} mapping needs `{key}`");
        Ok(match fields.kind {
            BedKind::Scale => BedDocument::Scale {
                origin_px: fields.origin_px.ok_or_else(|| needs("origin_px"))?,
                mm_per_px: fields.mm_per_px.ok_or_else(|| needs("mm_per_px"))?,
            },
            BedKind::Homography => BedDocument::Homography {
                pixel_to_mm_row_major: fields
                    .pixel_to_mm_row_major
                    .ok_or_else(|| needs("pixel_to_mm_row_major"))?,
            },
        })
    }
}

impl From<BedDocument> for BedFields {
    fn from(bed: BedDocument) -> Self {
        match bed {
            BedDocument::Scale {
                origin_px,
                mm_per_px,
            } => BedFields {
                kind: BedKind::Scale,
                origin_px: Some(origin_px),
                mm_per_px: Some(mm_per_px),
                pixel_to_mm_row_major: None,
            },
            BedDocument::Homography {
                pixel_to_mm_row_major,
            } => BedFields {
                kind: BedKind::Homography,
                origin_px: None,
                mm_per_px: None,
                pixel_to_mm_row_major: Some(pixel_to_mm_row_major),
            },
        }
    }
}

/// The pad geometry of a [`CalibrationDocument`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PadDocument {
    /// Diameter of each coloured circle, millimetres.
    pub circle_diameter_mm: f64,
    /// Distance between the two circles' centres, millimetres.
    pub centre_distance_mm: f64,
}

/// A named robot of a [`CalibrationDocument`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotDocument {
    /// The robot's name in the calibration.
    pub name: String,
    /// Where it starts on the bed, (x, y) millimetres; null when not given.
    #[serde(default)]
    pub start_mm: Option<[f64; 2]>,
}

/// The calibration as its [`CalibrationDocument`].
pub fn calibration_document(camera: &Camera, calibration: &Calibration) -> CalibrationDocument {
    let bed = match &camera.bed {
        BedMapping::Scale(s) => BedDocument::Scale {
            origin_px: [s.origin_u, s.origin_v],
            mm_per_px: [s.mm_per_px_x, s.mm_per_px_y],
        },
        BedMapping::Homography(h) => {
            let m = h.matrix();
            let mut rows = [0.0; 9];
            for (i, x) in rows.iter_mut().enumerate() {
                *x = m[(i / 3, i % 3)];
            }
            BedDocument::Homography {
                pixel_to_mm_row_major: rows,
            }
        }
    };
    let camera_info_yaml = camera.lens.map(|lens| {
        CameraInfo {
            image_width: camera.width,
            image_height: camera.height,
            camera_name: None,
            lens,
        }
        .to_yaml()
    });
    let robots = calibration
        .robots
        .iter()
        .map(|r| RobotDocument {
            name: r.name.clone(),
            start_mm: r.start.map(|p| [p.x_mm, p.y_mm]),
        })
        .collect();
    CalibrationDocument {
        image_width: camera.width,
        image_height: camera.height,
        bed,
        pad: Some(PadDocument {
            circle_diameter_mm: calibration.pad.circle_diameter_mm,
            centre_distance_mm: calibration.pad.centre_distance_mm,
        }),
        robots: Some(robots),
        camera_info_yaml,
    }
}

fn doc_error(reason: impl Into<String>) -> Error {
    Error::Calibration(format!("{CALIBRATION_ATTACHMENT}: {}", reason.into()))
}

/// A deserialisation error, named by the key it is at (`bed.origin_px[1]`).
fn key_error<E: std::fmt::Display>(e: &serde_path_to_error::Error<E>) -> Error {
    let key = e.path().to_string();
    if key == "." {
        doc_error(e.inner().to_string())
    } else {
        doc_error(format!("`{key}`: {}", e.inner()))
    }
}

/// An image side: an integer from 1 to 2³² − 1.
fn positive<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<u32, D::Error> {
    let side = u64::deserialize(d)?;
    u32::try_from(side)
        .ok()
        .filter(|&n| n > 0)
        .ok_or_else(|| serde::de::Error::custom(format!("{side} is not a positive integer")))
}

fn finite(values: &[f64], key: &str) -> Result<()> {
    if values.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(doc_error(format!("`{key}` is not a finite number")))
    }
}

impl CalibrationDocument {
    /// The document as the attachment's bytes: pretty JSON with its keys
    /// sorted, as every padtrack recording has carried it.
    pub fn to_json(&self) -> serde_json::Result<Vec<u8>> {
        // Through a Value, whose map orders keys: the bed's `type` stays
        // after its numbers, byte for byte as before the derived struct.
        serde_json::to_vec_pretty(&serde_json::to_value(self)?)
    }

    /// The calibration and camera the document describes (sizes, bed
    /// mapping and lens checked for what the JSON types cannot say: finite
    /// numbers, an invertible homography, well-formed camera_info).
    pub fn into_calibration(self) -> Result<(Calibration, Camera)> {
        let (width, height) = (self.image_width, self.image_height);
        let bed = match self.bed {
            BedDocument::Scale {
                origin_px,
                mm_per_px,
            } => {
                finite(&origin_px, "bed.origin_px")?;
                finite(&mm_per_px, "bed.mm_per_px")?;
                BedMapping::Scale(ScaleMapping {
                    origin_u: origin_px[0],
                    origin_v: origin_px[1],
                    mm_per_px_x: mm_per_px[0],
                    mm_per_px_y: mm_per_px[1],
                })
            }
            BedDocument::Homography {
                pixel_to_mm_row_major,
            } => {
                finite(&pixel_to_mm_row_major, "bed.pixel_to_mm_row_major")?;
                BedMapping::Homography(
                    Homography::new(nalgebra::Matrix3::from_row_slice(&pixel_to_mm_row_major))
                        .map_err(|e| doc_error(e.to_string()))?,
                )
            }
        };
        let lens = match &self.camera_info_yaml {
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
        if let Some(pad) = self.pad {
            finite(&[pad.circle_diameter_mm], "pad.circle_diameter_mm")?;
            finite(&[pad.centre_distance_mm], "pad.centre_distance_mm")?;
            calibration.pad = PadGeometry {
                circle_diameter_mm: pad.circle_diameter_mm,
                centre_distance_mm: pad.centre_distance_mm,
            };
        }
        for robot in self.robots.unwrap_or_default() {
            let start = match robot.start_mm {
                Some(p) => {
                    finite(&p, "robots.start_mm")?;
                    Some(BedPoint::new(p[0], p[1]))
                }
                None => None,
            };
            calibration.robots.push(RobotSpec {
                name: robot.name,
                start,
            });
        }
        let camera = Camera {
            width,
            height,
            lens,
            bed,
        };
        Ok((calibration, camera))
    }
}

/// Reads a document written by [`calibration_document`], given as JSON
/// already parsed; a wrong or missing value is named by its key.
pub fn calibration_from_document(doc: &serde_json::Value) -> Result<(Calibration, Camera)> {
    let doc: CalibrationDocument =
        serde_path_to_error::deserialize(doc).map_err(|e| key_error(&e))?;
    doc.into_calibration()
}

/// Reads the attachment's bytes: [`calibration_from_document`] on JSON
/// text, whose errors also say the line and column.
pub fn calibration_from_json(bytes: &[u8]) -> Result<(Calibration, Camera)> {
    let mut json = serde_json::Deserializer::from_slice(bytes);
    let doc: CalibrationDocument =
        serde_path_to_error::deserialize(&mut json).map_err(|e| key_error(&e))?;
    json.end().map_err(|e| doc_error(e.to_string()))?;
    doc.into_calibration()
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
        calibration_from_json(&data).and_then(|(calibration, camera)| {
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
