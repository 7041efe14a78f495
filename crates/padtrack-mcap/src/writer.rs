//! Foxglove-ready recordings: camera frames, poses, pad overlays, robot
//! frames and the calibration, as foxglove::messages encoded by the
//! foxglove crate and written by the mcap crate (zstd chunks, summary,
//! indexes).
//!
//! Crash safety: the file is only ever appended to. Each chunk is built in
//! memory and written whole, with its real length, when it closes (the
//! mcap crate's seeking writer would instead write a placeholder length of
//! u64::MAX and come back to it, so a file cut by a hard kill ended in a
//! record no streaming reader can pass). A chunk closes when it holds
//! [`RecordingOptions::chunk_bytes`] of records or spans
//! [`RecordingOptions::max_chunk_ns`] of log time, and every closed chunk
//! is flushed to the output at once: a hard kill or power cut (once the
//! OS has written its cache) loses at most the chunk in progress. Schema
//! and channel definitions go in a small chunk of their own, so damage to
//! a chunk of messages never takes the definitions of later ones with it.
//!
//! Conventions (Foxglove and REP 103): positions in metres, orientations as
//! quaternions, a robot's heading θ is the rotation about the bed's z axis,
//! q = (0, 0, sin θ/2, cos θ/2). Image annotations put the origin at the
//! top-left corner of the top-left pixel, so a pixel centre (u, v) in
//! padtrack's OpenCV convention is drawn at (u + 0.5, v + 0.5).

use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::{Path, PathBuf};

use mcap::write::NoSeek;

use foxglove::Encode;
use foxglove::messages::{
    CameraCalibration, CircleAnnotation, Color, CompressedImage, FrameTransform, FrameTransforms,
    ImageAnnotations, Point2, PointsAnnotation, Pose, PoseInFrame, PosesInFrame, Quaternion,
    RawImage, TextAnnotation, Timestamp, Vector3, points_annotation,
};
use padtrack_geometry::{
    BedMapping, Calibration, Camera, CameraInfo, Homography, PadGeometry, RobotSpec, ScaleMapping,
};
use padtrack_types::{BedPoint, ImageBgr8, PadColour, PadDetection, RobotId, RobotPose};

use crate::codec::{CompressedFormat, ImageCodec};
use crate::container::AttachmentRef;
use crate::error::{Error, Result};
use crate::video::ChannelRecord;

/// Chunk compression of [`RecordingOptions::compression`].
pub use mcap::Compression;

/// Image topic of raw frames.
pub const RAW_IMAGE_TOPIC: &str = "/camera/image";
/// Image topic of compressed frames.
pub const COMPRESSED_IMAGE_TOPIC: &str = "/camera/image/compressed";
/// Every frame's robots.
pub const POSES_TOPIC: &str = "/padtrack/poses";
/// Pad overlays (circles, heading lines, labels) for the image panel.
pub const ANNOTATIONS_TOPIC: &str = "/padtrack/annotations";
/// bed → robot frames.
pub const TRANSFORMS_TOPIC: &str = "/tf";
/// Camera intrinsics.
pub const CALIBRATION_TOPIC: &str = "/camera/calibration";
/// Frame of poses and parent of the robot frames.
pub const BED_FRAME: &str = "bed";
/// Frame of the camera images.
pub const CAMERA_FRAME: &str = "camera";
/// Name of the calibration attachment.
pub const CALIBRATION_ATTACHMENT: &str = "padtrack-calibration.json";
/// Name of the metadata record with tool version and settings.
pub const METADATA_NAME: &str = "padtrack";
/// Largest calibration attachment read, bytes (a calibration is a few kB;
/// the same limit as calibration files).
pub const MAX_CALIBRATION_BYTES: u64 = 1 << 20;
/// Target uncompressed chunk size, bytes: a few raw 768×576 frames.
pub const DEFAULT_CHUNK_BYTES: u64 = 4 * 1024 * 1024;
/// Longest log-time span of one chunk, ns: what a hard kill can lose of a
/// slow stream (poses only, compressed images).
pub const DEFAULT_MAX_CHUNK_NS: u64 = 1_000_000_000;
/// Bytes a Message record adds to its payload: opcode and length (9),
/// channel id, sequence, log and publish time (22).
const MESSAGE_RECORD_OVERHEAD_BYTES: u64 = 31;

/// Millimetres per metre.
const MM_PER_M: f64 = 1000.0;
/// Outline width of the circle overlays, pixels.
const OVERLAY_LINE_PX: f64 = 2.0;
/// Font size of the robot labels, pixels.
const LABEL_FONT_PX: f64 = 14.0;

/// The per-robot pose topic.
pub fn robot_pose_topic(id: RobotId) -> String {
    format!("/padtrack/robot/{id}/pose")
}

/// The frame id of a robot.
pub fn robot_frame(id: RobotId) -> String {
    format!("robot_{id}")
}

/// How camera frames are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageOutput {
    /// foxglove.RawImage, bgr8.
    Raw,
    /// foxglove.CompressedImage.
    Compressed(CompressedFormat),
    /// No images (poses and overlays only).
    None,
}

/// How a recording is written.
#[derive(Debug, Clone)]
pub struct RecordingOptions {
    pub images: ImageOutput,
    /// Image topic; default [`RAW_IMAGE_TOPIC`] or [`COMPRESSED_IMAGE_TOPIC`].
    pub image_topic: Option<String>,
    /// A chunk closes once it holds this many bytes of records.
    pub chunk_bytes: u64,
    /// A chunk closes once its messages span this much log time, ns.
    pub max_chunk_ns: u64,
    /// Chunk compression: zstd by default (smallest files); lz4 or none
    /// replay several times faster when frames are noisy (see
    /// docs/benchmarks.md).
    pub compression: Option<mcap::Compression>,
    /// zstd worker threads (0: compress on the calling thread).
    pub compression_threads: u32,
}

impl Default for RecordingOptions {
    fn default() -> Self {
        Self {
            images: ImageOutput::Raw,
            image_topic: None,
            chunk_bytes: DEFAULT_CHUNK_BYTES,
            max_chunk_ns: DEFAULT_MAX_CHUNK_NS,
            compression: Some(mcap::Compression::Zstd),
            compression_threads: 0,
        }
    }
}

impl RecordingOptions {
    pub fn image_topic(&self) -> &str {
        match (&self.image_topic, self.images) {
            (Some(t), _) => t,
            (None, ImageOutput::Compressed(_)) => COMPRESSED_IMAGE_TOPIC,
            (None, _) => RAW_IMAGE_TOPIC,
        }
    }
}

/// Nanoseconds → a Foxglove timestamp.
pub fn timestamp(ns: u64) -> Result<Timestamp> {
    let sec = u32::try_from(ns / 1_000_000_000).map_err(|_| Error::Encode {
        message: "timestamp",
        reason: format!("{ns} ns is past the year 2106"),
    })?;
    Ok(Timestamp::new(sec, (ns % 1_000_000_000) as u32))
}

/// A pose on the bed in Foxglove's units.
pub fn foxglove_pose(pose: &padtrack_types::BedPose) -> Pose {
    let half = 0.5 * pose.theta_rad;
    Pose {
        position: Some(Vector3 {
            x: pose.x_mm / MM_PER_M,
            y: pose.y_mm / MM_PER_M,
            z: 0.0,
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: half.sin(),
            w: half.cos(),
        }),
    }
}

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

/// An unfinished recording moved out of the way of a new one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SetAside {
    pub original: PathBuf,
    pub kept_as: PathBuf,
}

impl std::fmt::Display for SetAside {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let recovered = self.kept_as.with_extension("recovered.mcap");
        write!(
            f,
            "{} is an unfinished recording (its writer was stopped by a hard kill or a power cut); \
             it is kept, untouched, as {}: recover it with `padtrack recover {} {}`",
            self.original.display(),
            self.kept_as.display(),
            self.kept_as.display(),
            recovered.display()
        )
    }
}

/// Bytes at the end of a finished MCAP file: the footer record (opcode,
/// length, 20-byte body) and the closing magic.
const FINISHED_TAIL_BYTES: usize = 9 + 20 + 8;

/// Whether the regular file at `path` is an MCAP recording its writer never
/// finished: it starts with the MCAP magic and does not end with a footer
/// and the closing magic. Reads 8 bytes at each end.
pub fn is_unfinished_recording(path: &Path) -> Result<bool> {
    use std::io::{Read, Seek, SeekFrom};
    let io = |e| crate::error::io_error(path, e);
    let meta = match std::fs::symlink_metadata(path) {
        Ok(meta) => meta,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(io(e)),
    };
    // Devices, FIFOs and links are never opened (a FIFO would block).
    if !meta.is_file() || meta.len() < mcap::MAGIC.len() as u64 {
        return Ok(false);
    }
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut head = [0u8; 8];
    file.read_exact(&mut head).map_err(io)?;
    if head != mcap::MAGIC {
        return Ok(false);
    }
    if meta.len() < (mcap::MAGIC.len() + FINISHED_TAIL_BYTES) as u64 {
        return Ok(true);
    }
    let mut tail = [0u8; FINISHED_TAIL_BYTES];
    file.seek(SeekFrom::End(-(FINISHED_TAIL_BYTES as i64)))
        .map_err(io)?;
    file.read_exact(&mut tail).map_err(io)?;
    let footer = tail[0] == mcap::records::op::FOOTER && tail[1..9] == 20u64.to_le_bytes();
    Ok(!(footer && tail[FINISHED_TAIL_BYTES - 8..] == *mcap::MAGIC))
}

/// Before a recording is written to `path`: when `path` holds an
/// unfinished MCAP recording (an earlier run's, cut by a hard kill or a
/// power cut), renames it to `STEM.unfinished-N.mcap` beside it (N the
/// first free number) so that the new recording never overwrites it, and
/// says so. Finished recordings and other files are left as they are.
pub fn set_aside_unfinished(path: &Path) -> Result<Option<SetAside>> {
    if !is_unfinished_recording(path)? {
        return Ok(None);
    }
    let stem = path
        .file_stem()
        .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
    for n in 1..=MAX_SET_ASIDE {
        let kept_as = path.with_file_name(format!("{stem}.unfinished-{n}.mcap"));
        if std::fs::symlink_metadata(&kept_as).is_ok() {
            continue;
        }
        std::fs::rename(path, &kept_as).map_err(|e| crate::error::io_error(path, e))?;
        return Ok(Some(SetAside {
            original: path.to_owned(),
            kept_as,
        }));
    }
    Err(crate::error::io_error(
        path,
        std::io::Error::other(format!(
            "an unfinished recording, and {MAX_SET_ASIDE} earlier ones are already set aside beside it; recover or remove them"
        )),
    ))
}

/// Most unfinished recordings set aside beside one path.
const MAX_SET_ASIDE: u32 = 999;

/// The calibration a padtrack recording carries in its
/// [`CALIBRATION_ATTACHMENT`], found through the summary or, in an
/// unfinished file, by a walk over the top-level records.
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
    let data = match summary.readable() {
        Some(summary) => {
            let index = summary
                .attachments
                .iter()
                .find(|a| a.name == CALIBRATION_ATTACHMENT)?;
            match attachment_at(file.bytes(), index.offset) {
                Ok(a) => a.data.to_vec(),
                Err(reason) => {
                    return Some(Err(doc_error(format!(
                        "the attachment at byte {}: {reason}",
                        index.offset
                    ))));
                }
            }
        }
        None => {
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

fn encode_into<T: Encode>(message: &T, buf: &mut Vec<u8>, name: &'static str) -> Result<()>
where
    T::Error: std::fmt::Display,
{
    buf.clear();
    if let Some(n) = message.encoded_len() {
        buf.reserve(n);
    }
    message.encode(buf).map_err(|e| Error::Encode {
        message: name,
        reason: e.to_string(),
    })
}

#[derive(Debug, Clone, Copy)]
struct ChannelSlot {
    id: u16,
    sequence: u32,
}

fn colour(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

fn pad_colour(c: PadColour) -> Color {
    match c {
        PadColour::Yellow => colour(1.0, 0.85, 0.0, 1.0),
        PadColour::Blue => colour(0.1, 0.45, 1.0, 1.0),
    }
}

fn overlay_point(p: padtrack_types::PixelPoint) -> Point2 {
    Point2 {
        x: p.u + 0.5,
        y: p.v + 0.5,
    }
}

/// Writes one recording, appending only (see the module docs).
pub struct RecordingWriter<W: Write> {
    mcap: mcap::Writer<NoSeek<W>>,
    options: RecordingOptions,
    channels: HashMap<String, ChannelSlot>,
    copied: HashMap<u16, u16>,
    buf: Vec<u8>,
    image_bytes: Vec<u8>,
    /// Bytes of records in the chunk in progress.
    chunk_fill_bytes: u64,
    /// Log time of the chunk's first message.
    chunk_start_ns: Option<u64>,
}

impl<W: Write> std::fmt::Debug for RecordingWriter<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("options", &self.options)
            .finish_non_exhaustive()
    }
}

/// The mcap crate's options for an append-only recording: chunks buffered
/// in memory and written whole, closed by [`RecordingWriter`] itself.
pub(crate) fn append_only_options(compression: Option<mcap::Compression>) -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .compression(compression)
        .disable_seeking(true)
        .chunk_size(None)
        .library(format!(
            "padtrack-mcap/{} ({})",
            env!("CARGO_PKG_VERSION"),
            mcap::LIBRARY_IDENTIFIER
        ))
}

impl<W: Write> RecordingWriter<W> {
    pub fn new(w: W, options: RecordingOptions) -> Result<Self> {
        let mcap = append_only_options(options.compression)
            .compression_threads(options.compression_threads)
            .create(NoSeek::new(w))?;
        Ok(Self {
            mcap,
            options,
            channels: HashMap::new(),
            copied: HashMap::new(),
            buf: Vec::new(),
            image_bytes: Vec::new(),
            chunk_fill_bytes: 0,
            chunk_start_ns: None,
        })
    }

    /// Counts a message written into the chunk in progress and closes the
    /// chunk when it is full or spans [`RecordingOptions::max_chunk_ns`].
    fn after_message(&mut self, payload_bytes: usize, log_time_ns: u64) -> Result<()> {
        self.chunk_fill_bytes = self
            .chunk_fill_bytes
            .saturating_add(payload_bytes as u64 + MESSAGE_RECORD_OVERHEAD_BYTES);
        let start = *self.chunk_start_ns.get_or_insert(log_time_ns);
        if self.chunk_fill_bytes >= self.options.chunk_bytes
            || log_time_ns.saturating_sub(start) >= self.options.max_chunk_ns
        {
            self.flush()?;
        }
        Ok(())
    }

    /// Adds a schema and a channel in a chunk of their own (see the module
    /// docs); returns the channel id.
    fn add_definitions(
        &mut self,
        schema: Option<(&str, &str, &[u8])>,
        topic: &str,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16> {
        self.flush()?;
        let schema_id = match schema {
            Some((name, encoding, data)) => self.mcap.add_schema(name, encoding, data)?,
            None => 0,
        };
        let id = self
            .mcap
            .add_channel(schema_id, topic, message_encoding, metadata)?;
        self.flush()?;
        Ok(id)
    }

    pub fn options(&self) -> &RecordingOptions {
        &self.options
    }

    /// The channel of `topic` carrying `T`, added on first use.
    fn slot<T: Encode>(&mut self, topic: &str) -> Result<&mut ChannelSlot> {
        if !self.channels.contains_key(topic) {
            let schema = T::get_schema().ok_or(Error::Encode {
                message: "schema",
                reason: format!("no schema for topic {topic}"),
            })?;
            let id = self.add_definitions(
                Some((&schema.name, &schema.encoding, &schema.data)),
                topic,
                &T::get_message_encoding(),
                &BTreeMap::new(),
            )?;
            self.channels
                .insert(topic.to_owned(), ChannelSlot { id, sequence: 0 });
        }
        self.channels.get_mut(topic).ok_or(Error::Encode {
            message: "channel",
            reason: format!("channel {topic} vanished"),
        })
    }

    fn log<T: Encode>(
        &mut self,
        topic: &str,
        message: &T,
        log_time_ns: u64,
        name: &'static str,
    ) -> Result<()>
    where
        T::Error: std::fmt::Display,
    {
        let mut buf = std::mem::take(&mut self.buf);
        let result = encode_into(message, &mut buf, name).and_then(|()| {
            let slot = self.slot::<T>(topic)?;
            let header = mcap::records::MessageHeader {
                channel_id: slot.id,
                sequence: slot.sequence,
                log_time: log_time_ns,
                publish_time: log_time_ns,
            };
            slot.sequence = slot.sequence.wrapping_add(1);
            self.mcap.write_to_known_channel(&header, &buf)?;
            self.after_message(buf.len(), log_time_ns)
        });
        self.buf = buf;
        result
    }

    /// A metadata record (tool version, settings, ...).
    pub fn write_metadata(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<()> {
        self.flush()?;
        self.mcap.write_metadata(&mcap::records::Metadata {
            name: name.to_owned(),
            metadata: entries,
        })?;
        self.flush()
    }

    /// An attachment (a calibration file, ...).
    pub fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        data: &[u8],
        log_time_ns: u64,
    ) -> Result<()> {
        self.flush()?;
        self.mcap.attach(&mcap::Attachment {
            log_time: log_time_ns,
            create_time: log_time_ns,
            name: name.to_owned(),
            media_type: media_type.to_owned(),
            data: std::borrow::Cow::Borrowed(data),
        })?;
        self.flush()
    }

    /// The calibration as a CameraCalibration message and as the
    /// [`CALIBRATION_ATTACHMENT`].
    pub fn write_calibration(
        &mut self,
        camera: &Camera,
        calibration: &Calibration,
        log_time_ns: u64,
    ) -> Result<()> {
        let message = calibration_message(camera, timestamp(log_time_ns)?);
        self.log(
            CALIBRATION_TOPIC,
            &message,
            log_time_ns,
            "CameraCalibration",
        )?;
        let doc =
            serde_json::to_vec_pretty(&calibration_document(camera, calibration)).map_err(|e| {
                Error::Encode {
                    message: "calibration attachment",
                    reason: e.to_string(),
                }
            })?;
        self.attach(
            CALIBRATION_ATTACHMENT,
            "application/json",
            &doc,
            log_time_ns,
        )
    }

    /// A camera frame in the configured [`ImageOutput`]. `stamp_ns` is the
    /// capture time written into the message.
    pub fn write_image(
        &mut self,
        log_time_ns: u64,
        stamp_ns: u64,
        image: &ImageBgr8,
        codec: &mut dyn ImageCodec,
    ) -> Result<()> {
        let topic = self.options.image_topic().to_owned();
        match self.options.images {
            ImageOutput::None => Ok(()),
            ImageOutput::Raw => {
                let message = RawImage {
                    timestamp: Some(timestamp(stamp_ns)?),
                    frame_id: CAMERA_FRAME.into(),
                    width: image.width(),
                    height: image.height(),
                    encoding: "bgr8".into(),
                    step: 3 * image.width(),
                    data: foxglove::bytes::Bytes::copy_from_slice(image.data()),
                };
                self.log(&topic, &message, log_time_ns, "RawImage")
            }
            ImageOutput::Compressed(format) => {
                let mut bytes = std::mem::take(&mut self.image_bytes);
                let encoded = codec.encode(format, image, &mut bytes);
                let result = encoded.map_err(Error::from).and_then(|()| {
                    let message = CompressedImage {
                        timestamp: Some(timestamp(stamp_ns)?),
                        frame_id: CAMERA_FRAME.into(),
                        data: foxglove::bytes::Bytes::copy_from_slice(&bytes),
                        format: format.name().into(),
                    };
                    self.log(&topic, &message, log_time_ns, "CompressedImage")
                });
                self.image_bytes = bytes;
                result
            }
        }
    }

    /// Copies a message as it was stored in another file (same schema,
    /// channel metadata and bytes): replay keeps the original images so.
    pub fn copy_message(
        &mut self,
        channel: &ChannelRecord,
        log_time_ns: u64,
        publish_time_ns: u64,
        sequence: u32,
        data: &[u8],
    ) -> Result<()> {
        let id = match self.copied.get(&channel.id) {
            Some(&id) => id,
            None => {
                let schema = channel
                    .schema
                    .as_ref()
                    .map(|s| (s.name.as_str(), s.encoding.as_str(), s.data.as_slice()));
                let id = self.add_definitions(
                    schema,
                    &channel.topic,
                    &channel.message_encoding,
                    &channel.metadata,
                )?;
                self.copied.insert(channel.id, id);
                id
            }
        };
        self.mcap.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence,
                log_time: log_time_ns,
                publish_time: publish_time_ns,
            },
            data,
        )?;
        self.after_message(data.len(), log_time_ns)
    }

    /// One frame's tracking: all robots as PosesInFrame, each identified
    /// robot as PoseInFrame and as a bed → robot transform, and the pads as
    /// an image overlay stamped like the image (`stamp_ns`), so Foxglove's
    /// image panel pairs them.
    pub fn write_tracking(
        &mut self,
        log_time_ns: u64,
        stamp_ns: u64,
        robots: &[RobotPose],
        pads: &[PadDetection],
    ) -> Result<()> {
        let stamp = timestamp(stamp_ns)?;
        let messages = TrackingMessages::new(stamp, robots);
        self.log(POSES_TOPIC, &messages.poses, log_time_ns, "PosesInFrame")?;
        for (id, message) in &messages.robots {
            self.log(&robot_pose_topic(*id), message, log_time_ns, "PoseInFrame")?;
        }
        if !messages.transforms.transforms.is_empty() {
            self.log(
                TRANSFORMS_TOPIC,
                &messages.transforms,
                log_time_ns,
                "FrameTransforms",
            )?;
        }
        let annotations = annotations(stamp, robots, pads);
        self.log(
            ANNOTATIONS_TOPIC,
            &annotations,
            log_time_ns,
            "ImageAnnotations",
        )
    }

    /// Any foxglove message (a SceneUpdate, ...) on `topic`; the channel and
    /// its schema are added on first use.
    pub fn write_message<T: Encode>(
        &mut self,
        topic: &str,
        message: &T,
        log_time_ns: u64,
    ) -> Result<()>
    where
        T::Error: std::fmt::Display,
    {
        self.log(topic, message, log_time_ns, "message")
    }

    /// A JSON message on `topic` (message encoding `json`, schema encoding
    /// `jsonschema`); the channel is added on first use with `schema_name`
    /// and `json_schema`, later calls reuse it.
    pub fn write_json(
        &mut self,
        topic: &str,
        schema_name: &str,
        json_schema: &[u8],
        json: &[u8],
        log_time_ns: u64,
    ) -> Result<()> {
        if !self.channels.contains_key(topic) {
            let id = self.add_definitions(
                Some((schema_name, "jsonschema", json_schema)),
                topic,
                "json",
                &BTreeMap::new(),
            )?;
            self.channels
                .insert(topic.to_owned(), ChannelSlot { id, sequence: 0 });
        }
        let Some(slot) = self.channels.get_mut(topic) else {
            return Err(Error::Encode {
                message: "channel",
                reason: format!("channel {topic} vanished"),
            });
        };
        let header = mcap::records::MessageHeader {
            channel_id: slot.id,
            sequence: slot.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        slot.sequence = slot.sequence.wrapping_add(1);
        self.mcap.write_to_known_channel(&header, json)?;
        self.after_message(json.len(), log_time_ns)
    }

    /// Ends the current chunk and flushes it to the output, so a crash
    /// after this point loses nothing written before it.
    pub fn flush(&mut self) -> Result<()> {
        self.mcap.flush()?;
        self.chunk_fill_bytes = 0;
        self.chunk_start_ns = None;
        Ok(())
    }

    /// Writes the summary, indexes and footer; returns the output.
    pub fn finish(mut self) -> Result<W> {
        self.mcap.finish()?;
        let mut out = self.mcap.into_inner().into_inner();
        out.flush().map_err(|e| Error::Write(e.into()))?;
        Ok(out)
    }
}

/// One frame's robots as Foxglove messages: all robots as PosesInFrame,
/// each identified robot as PoseInFrame and as a bed → robot transform
/// (metres and quaternions, frame `bed`). Shared by recordings and the
/// live view so both show the same thing.
#[derive(Debug, Clone, Default)]
pub struct TrackingMessages {
    pub poses: PosesInFrame,
    pub robots: Vec<(RobotId, PoseInFrame)>,
    pub transforms: FrameTransforms,
}

impl TrackingMessages {
    pub fn new(stamp: Timestamp, robots: &[RobotPose]) -> Self {
        let mut out = Self {
            poses: PosesInFrame {
                timestamp: Some(stamp),
                frame_id: BED_FRAME.into(),
                poses: robots.iter().map(|r| foxglove_pose(&r.pose)).collect(),
            },
            ..Self::default()
        };
        for robot in robots {
            let Some(id) = robot.id else { continue };
            let pose = foxglove_pose(&robot.pose);
            out.transforms.transforms.push(FrameTransform {
                timestamp: Some(stamp),
                parent_frame_id: BED_FRAME.into(),
                child_frame_id: robot_frame(id),
                translation: pose.position,
                rotation: pose.orientation,
            });
            out.robots.push((
                id,
                PoseInFrame {
                    timestamp: Some(stamp),
                    frame_id: BED_FRAME.into(),
                    pose: Some(pose),
                },
            ));
        }
        out
    }
}

/// The pad overlay of one frame: both circles of each pad, a line from the
/// blue to the yellow centre (the heading), and each robot's id.
pub fn annotations(
    stamp: Timestamp,
    robots: &[RobotPose],
    pads: &[PadDetection],
) -> ImageAnnotations {
    let mut out = ImageAnnotations {
        timestamp: Some(stamp),
        ..Default::default()
    };
    for pad in pads {
        for circle in [&pad.yellow, &pad.blue] {
            out.circles.push(CircleAnnotation {
                timestamp: Some(stamp),
                position: Some(overlay_point(circle.centre)),
                diameter: 2.0 * circle.radius_px,
                thickness: OVERLAY_LINE_PX,
                fill_color: Some(colour(0.0, 0.0, 0.0, 0.0)),
                outline_color: Some(pad_colour(circle.colour)),
                metadata: Vec::new(),
            });
        }
        out.points.push(PointsAnnotation {
            timestamp: Some(stamp),
            r#type: points_annotation::Type::LineList as i32,
            points: vec![
                overlay_point(pad.blue.centre),
                overlay_point(pad.yellow.centre),
            ],
            outline_color: Some(colour(1.0, 1.0, 1.0, 1.0)),
            thickness: OVERLAY_LINE_PX,
            ..Default::default()
        });
    }
    for robot in robots {
        let label = match (&robot.name, robot.id) {
            (Some(name), _) => name.clone(),
            (None, Some(id)) => id.to_string(),
            (None, None) => continue,
        };
        out.texts.push(TextAnnotation {
            timestamp: Some(stamp),
            position: Some(overlay_point(robot.pixel)),
            text: label,
            font_size: LABEL_FONT_PX,
            text_color: Some(colour(1.0, 1.0, 1.0, 1.0)),
            background_color: Some(colour(0.0, 0.0, 0.0, 0.6)),
            metadata: Vec::new(),
        });
    }
    out
}
