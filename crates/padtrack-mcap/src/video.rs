//! Camera video in MCAP files: which topics hold images, and their frames
//! as BGR8 with both time stamps.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use foxglove::Decode;
use foxglove::messages::{CompressedImage, RawImage};
use mcap::records;
use padtrack_types::ImageBgr8;

use crate::cdr;
use crate::codec::{CompressedFormat, ImageCodec};
use crate::container::{Damage, RawMessage, RecordVisitor, Scanner, StartError};
use crate::error::{Error, ImageError, Result, io_error};
use crate::pixels::{RawView, raw_to_bgr};
use crate::summary::{Summary, read_summary};

/// What padtrack reads, for error messages.
pub const SUPPORTED_VIDEO: &str = "foxglove.RawImage / foxglove.CompressedImage (protobuf) and sensor_msgs/msg/Image / sensor_msgs/msg/CompressedImage (cdr)";

/// An MCAP file mapped into memory.
#[derive(Debug)]
pub struct McapFile {
    path: PathBuf,
    map: memmap2::Mmap,
}

impl McapFile {
    /// Maps `path`; refuses empty files and files without the MCAP magic.
    pub fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(|e| io_error(path, e))?;
        let len = file.metadata().map_err(|e| io_error(path, e))?.len();
        if len == 0 {
            return Err(Error::EmptyFile {
                path: path.to_owned(),
            });
        }
        // SAFETY: the map is read-only and lives as long as `self`. Another
        // process truncating the file while it is mapped would make reads
        // past the new end fault; recordings are not rewritten in place.
        #[allow(unsafe_code)]
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| io_error(path, e))?;
        if !map.starts_with(mcap::MAGIC) {
            return Err(Error::NotMcap {
                path: path.to_owned(),
            });
        }
        Ok(Self {
            path: path.to_owned(),
            map,
        })
    }

    /// The file's path, as opened.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The whole file, memory-mapped.
    pub fn bytes(&self) -> &[u8] {
        &self.map
    }
}

pub(crate) fn start_error(path: &Path, e: StartError) -> Error {
    match e {
        StartError::Empty => Error::EmptyFile {
            path: path.to_owned(),
        },
        StartError::NotMcap => Error::NotMcap {
            path: path.to_owned(),
        },
    }
}

/// The four image message types padtrack decodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ImageKind {
    /// `foxglove.RawImage`, protobuf.
    FoxgloveRaw,
    /// `foxglove.CompressedImage`, protobuf.
    FoxgloveCompressed,
    /// `sensor_msgs/msg/Image`, cdr.
    Ros2Raw,
    /// `sensor_msgs/msg/CompressedImage`, cdr.
    Ros2Compressed,
}

impl ImageKind {
    /// The schema name as files carry it.
    pub fn schema_name(self) -> &'static str {
        match self {
            ImageKind::FoxgloveRaw => "foxglove.RawImage",
            ImageKind::FoxgloveCompressed => "foxglove.CompressedImage",
            ImageKind::Ros2Raw => "sensor_msgs/msg/Image",
            ImageKind::Ros2Compressed => "sensor_msgs/msg/CompressedImage",
        }
    }

    /// Classifies a channel: `None` when its schema is no image type,
    /// `Some(Err(why))` for an image type in an encoding padtrack cannot
    /// decode.
    pub fn classify(
        schema_name: &str,
        message_encoding: &str,
    ) -> Option<std::result::Result<Self, String>> {
        let (kind, wanted) = match schema_name {
            "foxglove.RawImage" => (ImageKind::FoxgloveRaw, "protobuf"),
            "foxglove.CompressedImage" => (ImageKind::FoxgloveCompressed, "protobuf"),
            "sensor_msgs/msg/Image" => (ImageKind::Ros2Raw, "cdr"),
            "sensor_msgs/msg/CompressedImage" => (ImageKind::Ros2Compressed, "cdr"),
            "sensor_msgs/Image" | "sensor_msgs/CompressedImage" => {
                return Some(Err(format!(
                    "{schema_name} in `{message_encoding}` encoding (ROS 1) is not supported; padtrack reads {SUPPORTED_VIDEO}"
                )));
            }
            _ => return None,
        };
        if message_encoding == wanted {
            Some(Ok(kind))
        } else {
            Some(Err(format!(
                "{schema_name} in `{message_encoding}` message encoding is not supported (padtrack reads it as {wanted})"
            )))
        }
    }
}

/// Time stamp and frame id read from an image message.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ImageStamp {
    /// The message's own stamp (header or `timestamp`), `None` when unset.
    pub stamp_ns: Option<u64>,
    /// The camera's frame id ("" when unset).
    pub frame_id: String,
}

fn malformed(kind: ImageKind, reason: impl ToString) -> ImageError {
    ImageError::Malformed {
        schema: kind.schema_name(),
        reason: reason.to_string(),
    }
}

fn foxglove_stamp(ts: Option<foxglove::messages::Timestamp>) -> Option<u64> {
    ts.map(|t| t.total_nanos()).filter(|&ns| ns != 0)
}

fn decode_compressed(
    codec: &mut dyn ImageCodec,
    format: &str,
    data: &[u8],
    out: &mut ImageBgr8,
) -> std::result::Result<(), ImageError> {
    let parsed = CompressedFormat::parse(format)
        .ok_or_else(|| ImageError::UnknownFormat(format.to_owned()))?;
    crate::codec::check_declared_size(parsed, data)?;
    codec.decode(parsed, data, out)?;
    Ok(())
}

/// Decodes one image message into `out`.
pub fn decode_image(
    kind: ImageKind,
    data: &[u8],
    codec: &mut dyn ImageCodec,
    out: &mut ImageBgr8,
) -> std::result::Result<ImageStamp, ImageError> {
    match kind {
        ImageKind::FoxgloveRaw => {
            let m = RawImage::decode(data).map_err(|e| malformed(kind, e))?;
            raw_to_bgr(
                &RawView {
                    width: m.width,
                    height: m.height,
                    step: m.step,
                    encoding: &m.encoding,
                    data: &m.data,
                },
                out,
            )?;
            Ok(ImageStamp {
                stamp_ns: foxglove_stamp(m.timestamp),
                frame_id: m.frame_id,
            })
        }
        ImageKind::FoxgloveCompressed => {
            let m = CompressedImage::decode(data).map_err(|e| malformed(kind, e))?;
            decode_compressed(codec, &m.format, &m.data, out)?;
            Ok(ImageStamp {
                stamp_ns: foxglove_stamp(m.timestamp),
                frame_id: m.frame_id,
            })
        }
        ImageKind::Ros2Raw => {
            let m = cdr::read_image(data).map_err(|e| malformed(kind, e))?;
            raw_to_bgr(
                &RawView {
                    width: m.width,
                    height: m.height,
                    step: m.step,
                    encoding: m.encoding,
                    data: m.data,
                },
                out,
            )?;
            Ok(ImageStamp {
                stamp_ns: m.header.stamp_ns(),
                frame_id: m.header.frame_id.to_owned(),
            })
        }
        ImageKind::Ros2Compressed => {
            let m = cdr::read_compressed_image(data).map_err(|e| malformed(kind, e))?;
            decode_compressed(codec, m.format, m.data, out)?;
            Ok(ImageStamp {
                stamp_ns: m.header.stamp_ns(),
                frame_id: m.header.frame_id.to_owned(),
            })
        }
    }
}

/// A schema as stored in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaRecord {
    /// The schema's id (never 0).
    pub id: u16,
    /// Its name (`foxglove.RawImage`).
    pub name: String,
    /// Its encoding (`protobuf`, `ros2msg`, ...).
    pub encoding: String,
    /// The schema itself.
    pub data: Vec<u8>,
}

/// A channel with its schema and what the file says about it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelRecord {
    /// The channel's id.
    pub id: u16,
    /// Its topic.
    pub topic: String,
    /// Its messages' encoding (`protobuf`, `cdr`).
    pub message_encoding: String,
    /// Its metadata entries.
    pub metadata: BTreeMap<String, String>,
    /// Its schema (`None` for schema id 0, or one the file does not define).
    pub schema: Option<SchemaRecord>,
}

impl ChannelRecord {
    /// The schema's name, "" when there is none.
    pub fn schema_name(&self) -> &str {
        self.schema.as_ref().map_or("", |s| s.name.as_str())
    }
}

/// Most bytes of schema and channel definitions a [`ChannelBook`] keeps:
/// definitions past it are dropped (their messages then count as being on
/// unknown channels), so a file full of definitions cannot fill memory.
pub const MAX_DEFINITION_BYTES_TOTAL: u64 = 64 << 20;

/// Collects schemas and channels as a scan meets them.
#[derive(Debug, Default)]
pub(crate) struct ChannelBook {
    pub schemas: HashMap<u16, SchemaRecord>,
    pub channels: BTreeMap<u16, ChannelRecord>,
    /// Bytes of definitions kept, against [`MAX_DEFINITION_BYTES_TOTAL`].
    definition_bytes: u64,
    /// Definitions dropped for the limit.
    pub dropped_definitions: u64,
}

impl ChannelBook {
    /// Takes `bytes` from the definitions budget; `false` when it is spent.
    fn spend(&mut self, bytes: usize) -> bool {
        let total = self.definition_bytes.saturating_add(bytes as u64);
        if total > MAX_DEFINITION_BYTES_TOTAL {
            self.dropped_definitions += 1;
            return false;
        }
        self.definition_bytes = total;
        true
    }

    pub fn add_schema(&mut self, id: u16, name: &str, encoding: &str, data: &[u8]) {
        if self.schemas.contains_key(&id) || !self.spend(name.len() + encoding.len() + data.len()) {
            return;
        }
        self.schemas.insert(
            id,
            SchemaRecord {
                id,
                name: name.to_owned(),
                encoding: encoding.to_owned(),
                data: data.to_vec(),
            },
        );
    }

    /// Adds a channel; returns it when it is new, or when it was known
    /// without its schema and the schema is known now (a summary may repeat
    /// channels but not their schemas, which the data section holds).
    pub fn add_channel(&mut self, c: &records::Channel) -> Option<&ChannelRecord> {
        if let Some(known) = self.channels.get(&c.id) {
            let schema = match (&known.schema, c.schema_id) {
                (None, id) if id != 0 => self.schemas.get(&id).cloned(),
                _ => None,
            };
            let known = self.channels.get_mut(&c.id)?;
            known.schema = Some(schema?);
            return Some(known);
        }
        let metadata_bytes: usize = c.metadata.iter().map(|(k, v)| k.len() + v.len()).sum();
        if !self.spend(c.topic.len() + c.message_encoding.len() + metadata_bytes) {
            return None;
        }
        let record = ChannelRecord {
            id: c.id,
            topic: c.topic.clone(),
            message_encoding: c.message_encoding.clone(),
            metadata: c.metadata.clone(),
            schema: self.schemas.get(&c.schema_id).cloned(),
        };
        Some(self.channels.entry(c.id).or_insert(record))
    }

    pub fn from_summary(summary: &Summary) -> Self {
        let mut book = Self::default();
        for s in &summary.schemas {
            book.add_schema(s.id, &s.name, &s.encoding, &s.data);
        }
        for c in &summary.channels {
            book.add_channel(c);
        }
        book
    }
}

impl RecordVisitor for ChannelBook {
    fn schema(&mut self, id: u16, name: &str, encoding: &str, data: &[u8]) {
        self.add_schema(id, name, encoding, data);
    }
    fn channel(&mut self, channel: &records::Channel) {
        self.add_channel(channel);
    }
    fn message(&mut self, _: &RawMessage<'_>) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// The channels of a file and where they were found.
#[derive(Debug)]
pub(crate) struct BookRead {
    pub book: ChannelBook,
    /// The file's summary, when it has a readable one.
    pub summary: Option<Summary>,
    /// What a scan for the channels met (empty when the summary had them).
    pub damage: Vec<Damage>,
}

/// The file's channels: from its summary when it has a readable one that
/// repeats them all with their schemas, from a scan otherwise (an
/// unfinished or damaged recording, or a writer that did not repeat them).
pub(crate) fn channel_book(file: &McapFile) -> Result<BookRead> {
    let summary = read_summary(file.bytes()).into_readable();
    if let Some(book) = summary
        .as_ref()
        .filter(|s| s.defines_every_channel())
        .map(ChannelBook::from_summary)
    {
        return Ok(BookRead {
            book,
            summary,
            damage: Vec::new(),
        });
    }
    let mut book = ChannelBook::default();
    let outcome = Scanner::new()
        .scan(file.bytes(), &mut book)
        .map_err(|e| start_error(file.path(), e))?;
    Ok(BookRead {
        book,
        summary,
        damage: outcome.damage,
    })
}

/// What an image-topic error adds about a damaged file.
fn damage_note(damage: &[Damage]) -> String {
    let real: Vec<String> = damage
        .iter()
        .filter(|d| !d.is_unfinished_only())
        .map(|d| d.to_string())
        .collect();
    if real.is_empty() {
        String::new()
    } else {
        format!(
            "; the file is damaged, so its definitions may be lost: {}",
            real.join("; ")
        )
    }
}

/// The image topic a replay reads.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VideoTopic {
    /// The topic.
    pub topic: String,
    /// Which of the four image types it carries.
    pub kind: ImageKind,
    /// The first channel of the topic (its schema and metadata are copied
    /// when the original images are kept).
    pub channel: ChannelRecord,
    /// Messages on the topic, when the file's summary says.
    pub message_count: Option<u64>,
}

fn topic_list(book: &ChannelBook) -> String {
    let topics: BTreeSet<String> = book
        .channels
        .values()
        .map(|c| format!("{} [{}]", c.topic, c.schema_name()))
        .collect();
    if topics.is_empty() {
        "none".into()
    } else {
        topics.into_iter().collect::<Vec<_>>().join(", ")
    }
}

/// Picks the image topic: `wanted` by name, or the only image topic.
pub fn select_video_topic(file: &McapFile, wanted: Option<&str>) -> Result<VideoTopic> {
    let BookRead {
        book,
        summary,
        damage,
    } = channel_book(file)?;
    let count_of = |topic: &str| -> Option<u64> {
        let stats = summary.as_ref()?.statistics.as_ref()?;
        Some(
            book.channels
                .values()
                .filter(|c| c.topic == topic)
                .map(|c| {
                    stats
                        .channel_message_counts
                        .get(&c.id)
                        .copied()
                        .unwrap_or(0)
                })
                .fold(0u64, u64::saturating_add),
        )
    };
    let make = |channel: &ChannelRecord, kind: ImageKind| VideoTopic {
        topic: channel.topic.clone(),
        kind,
        channel: channel.clone(),
        message_count: count_of(&channel.topic),
    };
    if let Some(wanted) = wanted {
        let channel = book
            .channels
            .values()
            .find(|c| c.topic == wanted)
            .ok_or_else(|| Error::TopicNotFound {
                topic: wanted.to_owned(),
                topics: topic_list(&book),
                damage: damage_note(&damage),
            })?;
        return match ImageKind::classify(channel.schema_name(), &channel.message_encoding) {
            Some(Ok(kind)) => Ok(make(channel, kind)),
            Some(Err(reason)) => Err(Error::UnsupportedTopic {
                topic: wanted.to_owned(),
                reason,
            }),
            None => Err(Error::UnsupportedTopic {
                topic: wanted.to_owned(),
                reason: format!(
                    "its schema `{}` is not an image type; padtrack reads {SUPPORTED_VIDEO}",
                    channel.schema_name()
                ),
            }),
        };
    }
    let mut readable: Vec<(&ChannelRecord, ImageKind)> = Vec::new();
    let mut unreadable: Vec<(String, String)> = Vec::new();
    for c in book.channels.values() {
        match ImageKind::classify(c.schema_name(), &c.message_encoding) {
            Some(Ok(kind)) if !readable.iter().any(|(r, _)| r.topic == c.topic) => {
                readable.push((c, kind));
            }
            Some(Err(reason)) => unreadable.push((c.topic.clone(), reason)),
            _ => {}
        }
    }
    match readable.as_slice() {
        [(channel, kind)] => Ok(make(channel, *kind)),
        [] => match unreadable.into_iter().next() {
            Some((topic, reason)) => Err(Error::UnsupportedTopic { topic, reason }),
            None => Err(Error::NoImageTopic {
                topics: topic_list(&book),
                supported: SUPPORTED_VIDEO,
                damage: damage_note(&damage),
            }),
        },
        several => Err(Error::AmbiguousImageTopic {
            topics: several
                .iter()
                .map(|(c, _)| c.topic.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        }),
    }
}

/// One decoded camera frame, lent to the caller's closure.
#[derive(Debug)]
pub struct VideoFrame<'a> {
    /// Position among the frames decoded so far (0-based).
    pub index: u64,
    /// When the message was logged, ns.
    pub log_time_ns: u64,
    /// When it was published, ns.
    pub publish_time_ns: u64,
    /// The message's own stamp; `None` when it has none.
    pub stamp_ns: Option<u64>,
    /// The camera's frame id.
    pub frame_id: &'a str,
    /// The frame, BGR8.
    pub image: &'a ImageBgr8,
    /// The message bytes as stored (to copy the original image).
    pub message_data: &'a [u8],
    /// The publisher's sequence number.
    pub sequence: u32,
}

impl VideoFrame<'_> {
    /// Capture time: the message's stamp, or log time when it has none.
    pub fn capture_ns(&self) -> u64 {
        self.stamp_ns.unwrap_or(self.log_time_ns)
    }
}

/// Frames skipped for one reason.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkipGroup {
    /// Frames skipped for the reason.
    pub count: u64,
    /// Log time of the first such frame.
    pub first_log_time_ns: u64,
}

/// What a pass over the video read and what it had to leave out.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadReport {
    /// Frames handed to the closure.
    pub frames: u64,
    /// Frames left out, by reason (at most [`MAX_SKIP_REASONS`] reasons).
    pub skipped: BTreeMap<String, SkipGroup>,
    /// Damage to the file, in file order.
    pub damage: Vec<Damage>,
    /// The file was finished by its writer (footer present).
    pub finished: bool,
    /// The caller stopped the pass.
    pub stopped: bool,
    /// Frames whose log time is earlier than the frame before.
    pub out_of_order: u64,
    /// Damages past the scanner's list, counted only.
    pub damage_not_listed: u64,
}

impl ReadReport {
    /// Frames left out, all reasons.
    pub fn skipped_frames(&self) -> u64 {
        self.skipped.values().map(|g| g.count).sum()
    }

    /// Whether anything was left out or wrong.
    pub fn is_clean(&self) -> bool {
        self.skipped.is_empty() && self.damage.is_empty() && self.damage_not_listed == 0
    }

    /// Human-readable lines: one per skip reason and per damage.
    pub fn problems(&self) -> Vec<String> {
        let mut lines: Vec<String> = self
            .skipped
            .iter()
            .map(|(reason, g)| {
                format!(
                    "{} frame(s) skipped: {reason} (first at log time {} ns)",
                    g.count, g.first_log_time_ns
                )
            })
            .collect();
        lines.extend(self.damage.iter().map(|d| d.to_string()));
        if self.damage_not_listed > 0 {
            lines.push(format!(
                "{} more damaged records (not listed one by one)",
                self.damage_not_listed
            ));
        }
        if self.out_of_order > 0 {
            lines.push(format!(
                "{} frame(s) are earlier than the frame before them (processed in file order)",
                self.out_of_order
            ));
        }
        lines
    }
}

/// How a pass reads frames.
#[derive(Debug, Clone, Default)]
pub struct VideoOptions {
    /// Frames of any other size are skipped with a reason.
    pub expected_size: Option<(u32, u32)>,
    /// Skip chunk CRC checks (they cost a pass over the decompressed data).
    pub skip_chunk_crcs: bool,
}

struct FrameVisitor<'c, F> {
    book: ChannelBook,
    topic: String,
    kind: ImageKind,
    channel_ids: BTreeSet<u16>,
    codec: &'c mut dyn ImageCodec,
    options: VideoOptions,
    image: ImageBgr8,
    report: ReadReport,
    last_log_time: Option<u64>,
    on_frame: F,
}

/// Most distinct skip reasons listed; later ones are counted together, so
/// a file of ever-different broken frames cannot fill memory with reasons.
pub const MAX_SKIP_REASONS: usize = 100;
/// The reason frames past [`MAX_SKIP_REASONS`] are counted under.
const OTHER_SKIP_REASONS: &str = "other reasons (too many kinds to list)";

impl<F> FrameVisitor<'_, F> {
    fn skip(&mut self, reason: String, log_time: u64) {
        let reason = if self.report.skipped.len() >= MAX_SKIP_REASONS
            && !self.report.skipped.contains_key(&reason)
        {
            OTHER_SKIP_REASONS.to_owned()
        } else {
            reason
        };
        self.report
            .skipped
            .entry(reason)
            .or_insert(SkipGroup {
                count: 0,
                first_log_time_ns: log_time,
            })
            .count += 1;
    }
}

impl<F: FnMut(&VideoFrame<'_>) -> ControlFlow<()>> RecordVisitor for FrameVisitor<'_, F> {
    fn schema(&mut self, id: u16, name: &str, encoding: &str, data: &[u8]) {
        self.book.add_schema(id, name, encoding, data);
    }

    fn channel(&mut self, channel: &records::Channel) {
        if let Some(c) = self.book.add_channel(channel)
            && c.topic == self.topic
        {
            match ImageKind::classify(c.schema_name(), &c.message_encoding) {
                Some(Ok(kind)) if kind == self.kind => {
                    self.channel_ids.insert(c.id);
                }
                _ => {}
            }
        }
    }

    fn message(&mut self, m: &RawMessage<'_>) -> ControlFlow<()> {
        if !self.channel_ids.contains(&m.channel_id) {
            return ControlFlow::Continue(());
        }
        let stamp = match decode_image(self.kind, m.data, self.codec, &mut self.image) {
            Ok(stamp) => stamp,
            Err(e) => {
                self.skip(e.to_string(), m.log_time);
                return ControlFlow::Continue(());
            }
        };
        if let Some((w, h)) = self.options.expected_size
            && (self.image.width(), self.image.height()) != (w, h)
        {
            let reason = format!(
                "image is {}x{}, the calibration is for {w}x{h}",
                self.image.width(),
                self.image.height()
            );
            self.skip(reason, m.log_time);
            return ControlFlow::Continue(());
        }
        if self.last_log_time.is_some_and(|t| m.log_time < t) {
            self.report.out_of_order += 1;
        }
        self.last_log_time = Some(m.log_time);
        let frame = VideoFrame {
            index: self.report.frames,
            log_time_ns: m.log_time,
            publish_time_ns: m.publish_time,
            stamp_ns: stamp.stamp_ns,
            frame_id: &stamp.frame_id,
            image: &self.image,
            message_data: m.data,
            sequence: m.sequence,
        };
        self.report.frames += 1;
        (self.on_frame)(&frame)
    }
}

/// Reads every frame of `topic` in file order, handing each to `on_frame`
/// (return `Break` to stop). Frames that cannot be decoded, or are not
/// `expected_size`, are skipped and counted by reason; damage to the file
/// is reported, and everything readable around it is still read.
pub fn read_video(
    file: &McapFile,
    topic: &VideoTopic,
    options: &VideoOptions,
    codec: &mut dyn ImageCodec,
    on_frame: impl FnMut(&VideoFrame<'_>) -> ControlFlow<()>,
) -> Result<ReadReport> {
    let mut visitor = FrameVisitor {
        book: ChannelBook::default(),
        topic: topic.topic.clone(),
        kind: topic.kind,
        channel_ids: BTreeSet::new(),
        codec,
        options: options.clone(),
        image: ImageBgr8::default(),
        report: ReadReport::default(),
        last_log_time: None,
        on_frame,
    };
    let mut scanner = Scanner::new();
    scanner.verify_chunk_crcs = !options.skip_chunk_crcs;
    let outcome = scanner
        .scan(file.bytes(), &mut visitor)
        .map_err(|e| start_error(file.path(), e))?;
    let mut report = visitor.report;
    report.damage = outcome.damage;
    report.damage_not_listed = outcome.damage_not_listed;
    report.finished = outcome.finished;
    report.stopped = outcome.stopped;
    Ok(report)
}
