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
//!
//! Layout: [`topics`] (topic, frame and record names), [`annotations`]
//! (poses, transforms and pad overlays as Foxglove messages), [`covariance`]
//! (the companion channel of covariances and predictions),
//! [`calibration`] (the CameraCalibration message and the calibration
//! attachment), [`unfinished`] (an earlier run's unfinished file set
//! aside); this module holds the writer itself.

use std::collections::{BTreeMap, HashMap};
use std::io::Write;

use mcap::write::NoSeek;

use foxglove::Encode;
use foxglove::messages::{CompressedImage, RawImage, Timestamp};
use padtrack_geometry::{Calibration, Camera};
use padtrack_types::{ImageBgr8, PadDetection, RobotPose};

use crate::codec::{CompressedFormat, ImageCodec};
use crate::error::{Error, Result};
use crate::video::ChannelRecord;

pub mod annotations;
pub mod calibration;
pub mod covariance;
pub mod topics;
pub mod unfinished;

pub use annotations::{TrackingMessages, annotations, foxglove_pose};
pub use calibration::{
    BedDocument, CalibrationDocument, MAX_CALIBRATION_BYTES, PadDocument, RobotDocument,
    calibration_document, calibration_from_document, calibration_from_json, calibration_message,
    read_calibration,
};
pub use covariance::{
    CovarianceEntry, POSE_COVARIANCE_SCHEMA, POSE_COVARIANCE_SCHEMA_NAME, POSE_COVARIANCE_TOPIC,
    PoseCovariances,
};
pub use topics::*;
pub use unfinished::{SetAside, is_unfinished_recording, set_aside_unfinished};

/// Chunk compression of [`RecordingOptions::compression`].
pub use mcap::Compression;

/// Target uncompressed chunk size, bytes: a few raw 768×576 frames.
pub const DEFAULT_CHUNK_BYTES: u64 = 4 * 1024 * 1024;
/// Longest log-time span of one chunk, ns: what a hard kill can lose of a
/// slow stream (poses only, compressed images).
pub const DEFAULT_MAX_CHUNK_NS: u64 = 1_000_000_000;
/// Bytes a Message record adds to its payload: opcode and length (9),
/// channel id, sequence, log and publish time (22).
const MESSAGE_RECORD_OVERHEAD_BYTES: u64 = 31;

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
    /// Whether and how camera frames are written.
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
    /// The image topic written.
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
    /// The CameraCalibration message not yet written: it takes the log
    /// time of the next message (see [`RecordingWriter::write_calibration`]),
    /// or this one's when the recording ends first.
    pending_calibration: Option<(Camera, u64)>,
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
    /// A recording written to `w` as `options` say, append-only (`w` is
    /// never sought, so a pipe or a socket does).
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
            pending_calibration: None,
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

    /// The options the recording is written with.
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
        self.write_pending_calibration(log_time_ns)?;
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

    /// The calibration as the [`CALIBRATION_ATTACHMENT`], written at once
    /// (at `log_time_ns`), and as a CameraCalibration message on
    /// [`CALIBRATION_TOPIC`], written with the log time and stamp of the
    /// recording's next message: callers write the calibration before
    /// their first frame, whose clock (simulated time from 0, a camera's,
    /// the wall clock, a replayed file's) they may not know yet, and every
    /// message of a recording must be on one timeline (a wall-clock
    /// calibration beside simulated frames made the demo recording span
    /// 57 years). A recording that ends with no other message gets it at
    /// `log_time_ns`.
    pub fn write_calibration(
        &mut self,
        camera: &Camera,
        calibration: &Calibration,
        log_time_ns: u64,
    ) -> Result<()> {
        // Checked now, so a time past 2106 fails here and not later.
        timestamp(log_time_ns)?;
        self.write_pending_calibration(log_time_ns)?;
        self.pending_calibration = Some((*camera, log_time_ns));
        let doc = calibration_document(camera, calibration)
            .to_json()
            .map_err(|e| Error::Encode {
                message: "calibration attachment",
                reason: e.to_string(),
            })?;
        self.attach(
            CALIBRATION_ATTACHMENT,
            "application/json",
            &doc,
            log_time_ns,
        )
    }

    /// Writes the calibration message [`Self::write_calibration`] left
    /// pending, at `log_time_ns`.
    fn write_pending_calibration(&mut self, log_time_ns: u64) -> Result<()> {
        let Some((camera, _)) = self.pending_calibration.take() else {
            return Ok(());
        };
        let message = calibration_message(&camera, timestamp(log_time_ns)?);
        self.log(
            CALIBRATION_TOPIC,
            &message,
            log_time_ns,
            "CameraCalibration",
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
        self.write_pending_calibration(log_time_ns)?;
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

    /// One frame's tracking: all measured robots as PosesInFrame, each
    /// identified one as PoseInFrame and as a bed → robot transform, the
    /// pads as an image overlay stamped like the image (`stamp_ns`), so
    /// Foxglove's image panel pairs them, and the covariances and
    /// predictions on the companion channel ([`covariance`]).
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
        )?;
        if let Some(message) = PoseCovariances::of_frame(stamp_ns, robots) {
            let json = serde_json::to_vec(&message).map_err(|e| Error::Encode {
                message: "pose covariances",
                reason: e.to_string(),
            })?;
            self.write_json(
                POSE_COVARIANCE_TOPIC,
                POSE_COVARIANCE_SCHEMA_NAME,
                POSE_COVARIANCE_SCHEMA.as_bytes(),
                &json,
                log_time_ns,
            )?;
        }
        Ok(())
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
        self.write_pending_calibration(log_time_ns)?;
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
        if let Some((_, log_time_ns)) = self.pending_calibration {
            self.write_pending_calibration(log_time_ns)?;
        }
        self.mcap.finish()?;
        let mut out = self.mcap.into_inner().into_inner();
        out.flush().map_err(|e| Error::Write(e.into()))?;
        Ok(out)
    }
}
