//! What a recording holds: topics, schemas, counts, time span, image
//! sizes, and whether padtrack can read its video.

use std::collections::BTreeMap;
use std::ops::ControlFlow;

use mcap::records;

use crate::codec::ImageCodec;
use crate::container::{AttachmentRef, frame_at};
use crate::container::{Damage, RawMessage, RecordVisitor, Scanner};
use crate::error::Result;
use crate::summary::Summary;
use crate::video::{
    BookRead, ChannelBook, ImageKind, McapFile, channel_book, decode_image, start_error,
};

pub mod output;

/// Most bytes `info` copies out of a file (first image messages and
/// metadata), so a file of many huge channels cannot fill memory.
pub const MAX_INFO_COPY_BYTES: u64 = 256 << 20;

/// The Metadata record at `offset`, when one is there.
fn read_metadata_at(file: &[u8], offset: u64) -> Option<records::Metadata> {
    let (opcode, body) = frame_at(file, usize::try_from(offset).ok()?).ok()?;
    if opcode != mcap::records::op::METADATA
        || crate::container::check_structure(opcode, body).is_err()
    {
        return None;
    }
    match mcap::parse_record(opcode, body).ok()? {
        mcap::records::Record::Metadata(m) => Some(m),
        _ => None,
    }
}

/// The attachments a summary's index lists: name, media type, bytes.
fn index_attachments(summary: &Summary) -> Vec<(String, String, u64)> {
    summary
        .attachments
        .iter()
        .map(|a| (a.name.clone(), a.media_type.clone(), a.data_size))
        .collect()
}

/// One channel of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// The channel's id in the file.
    pub channel_id: u16,
    /// Its topic.
    pub topic: String,
    /// Its schema's name ("" when it has none).
    pub schema_name: String,
    /// Its schema's encoding (`protobuf`, `ros2msg`, ...).
    pub schema_encoding: String,
    /// Its messages' encoding (`protobuf`, `cdr`, `json`, ...).
    pub message_encoding: String,
    /// Messages on it.
    pub message_count: u64,
    /// For image topics: whether padtrack reads it, and what it saw.
    pub video: Option<VideoCheck>,
}

/// The verdict on one image topic, from its first message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VideoCheck {
    /// padtrack reads it: the first frame's size and what it is.
    Readable {
        /// Columns of the first frame, pixels.
        width: u32,
        /// Rows of the first frame, pixels.
        height: u32,
        /// Its schema.
        detail: String,
    },
    /// padtrack cannot read its first message.
    Unreadable {
        /// Why.
        reason: String,
    },
    /// No message on the topic could be reached.
    Empty,
}

/// A recording's contents.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct FileInfo {
    /// Size of the file, bytes.
    pub file_bytes: u64,
    /// Every channel, by id.
    pub topics: Vec<TopicInfo>,
    /// Messages in the file.
    pub message_count: u64,
    /// Log-time span of all messages, ns.
    pub start_ns: Option<u64>,
    /// Latest log time of any message, ns.
    pub end_ns: Option<u64>,
    /// Each attachment's name, media type and size in bytes.
    pub attachments: Vec<(String, String, u64)>,
    /// Each metadata record's entries, by record name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Chunks, when the summary counts them.
    pub chunk_count: Option<u64>,
    /// Whether the counts come from the file's summary (else from a scan).
    pub from_summary: bool,
    /// Footer and end magic seen: the writer finished the file.
    pub finished: bool,
    /// What the file's summary section holds; `None` when it has no
    /// readable one (no footer, a footer that says none, or damaged).
    pub summary: Option<SummaryContents>,
    /// Damage found, in file order.
    pub damage: Vec<Damage>,
}

/// What a readable summary section holds, for an honest status line (and
/// `info --json`'s `summary` object, whose keys are these fields' names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct SummaryContents {
    /// A Statistics record.
    pub statistics: bool,
    /// ChunkIndex records.
    pub chunk_indexes: usize,
    /// Some chunk index points at MessageIndex records.
    pub message_indexes: bool,
    /// AttachmentIndex records.
    pub attachment_indexes: usize,
    /// MetadataIndex records.
    pub metadata_indexes: usize,
    /// Schema records.
    pub schemas: usize,
    /// Channel records.
    pub channels: usize,
}

impl SummaryContents {
    /// What `summary` holds.
    pub fn of(summary: &Summary) -> Self {
        Self {
            statistics: summary.statistics.is_some(),
            chunk_indexes: summary.chunks.len(),
            message_indexes: summary.has_message_indexes(),
            attachment_indexes: summary.attachments.len(),
            metadata_indexes: summary.metadata.len(),
            schemas: summary.schemas.len(),
            channels: summary.channels.len(),
        }
    }

    /// The parts present, as "statistics", "3 chunk indexes", ... (empty
    /// for an empty summary section).
    pub fn parts(&self) -> Vec<String> {
        fn count(n: usize, one: &str, many: &str) -> Option<String> {
            match n {
                0 => None,
                1 => Some(format!("1 {one}")),
                n => Some(format!("{n} {many}")),
            }
        }
        [
            self.statistics.then(|| "statistics".to_owned()),
            count(self.chunk_indexes, "chunk index", "chunk indexes"),
            self.message_indexes.then(|| "message indexes".to_owned()),
            count(
                self.attachment_indexes,
                "attachment index",
                "attachment indexes",
            ),
            count(self.metadata_indexes, "metadata index", "metadata indexes"),
            count(self.schemas, "schema", "schemas"),
            count(self.channels, "channel", "channels"),
        ]
        .into_iter()
        .flatten()
        .collect()
    }
}

/// Attachments and metadata records met by a walk over the top-level
/// records (chunks skipped unopened).
#[derive(Default)]
struct TopLevel {
    attachments: Vec<(String, String, u64)>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    kept_bytes: u64,
}

impl RecordVisitor for TopLevel {
    fn metadata(&mut self, m: &records::Metadata) {
        let bytes = m
            .metadata
            .iter()
            .map(|(k, v)| k.len() + v.len())
            .sum::<usize>();
        if keep(&mut self.kept_bytes, bytes) {
            self.metadata.insert(m.name.clone(), m.metadata.clone());
        }
    }

    fn attachment(&mut self, a: &AttachmentRef<'_>) -> ControlFlow<()> {
        if keep(&mut self.kept_bytes, a.name.len() + a.media_type.len()) {
            self.attachments.push((
                a.name.to_owned(),
                a.media_type.to_owned(),
                a.data.len() as u64,
            ));
        }
        ControlFlow::Continue(())
    }

    fn message(&mut self, _: &RawMessage<'_>) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// Takes `bytes` from a copy budget of [`MAX_INFO_COPY_BYTES`].
fn keep(kept_bytes: &mut u64, bytes: usize) -> bool {
    let total = kept_bytes.saturating_add(bytes as u64);
    if total > MAX_INFO_COPY_BYTES {
        return false;
    }
    *kept_bytes = total;
    true
}

struct CountVisitor {
    book: ChannelBook,
    counts: BTreeMap<u16, u64>,
    first: BTreeMap<u16, Vec<u8>>,
    image_channels: Vec<u16>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    span: Option<(u64, u64)>,
    /// Stop as soon as every image channel has a sample (summary known).
    sample_only: bool,
    /// Attachments met by the scan: name, media type, bytes.
    attachments: Vec<(String, String, u64)>,
    /// Bytes copied so far, against [`MAX_INFO_COPY_BYTES`].
    kept_bytes: u64,
}

impl CountVisitor {
    /// Takes `bytes` from the copy budget.
    fn keep(&mut self, bytes: usize) -> bool {
        keep(&mut self.kept_bytes, bytes)
    }
}

impl RecordVisitor for CountVisitor {
    fn schema(&mut self, id: u16, name: &str, encoding: &str, data: &[u8]) {
        self.book.add_schema(id, name, encoding, data);
    }

    fn channel(&mut self, channel: &records::Channel) {
        if let Some(c) = self.book.add_channel(channel)
            && ImageKind::classify(c.schema_name(), &c.message_encoding).is_some()
            && !self.image_channels.contains(&c.id)
        {
            self.image_channels.push(c.id);
        }
    }

    fn metadata(&mut self, m: &records::Metadata) {
        if self.keep(m.metadata.iter().map(|(k, v)| k.len() + v.len()).sum()) {
            self.metadata.insert(m.name.clone(), m.metadata.clone());
        }
    }

    fn attachment(&mut self, a: &AttachmentRef<'_>) -> ControlFlow<()> {
        if self.keep(a.name.len() + a.media_type.len()) {
            self.attachments.push((
                a.name.to_owned(),
                a.media_type.to_owned(),
                a.data.len() as u64,
            ));
        }
        ControlFlow::Continue(())
    }

    fn message(&mut self, m: &RawMessage<'_>) -> ControlFlow<()> {
        let count = self.counts.entry(m.channel_id).or_insert(0);
        *count = count.saturating_add(1);
        self.span = Some(match self.span {
            None => (m.log_time, m.log_time),
            Some((a, b)) => (a.min(m.log_time), b.max(m.log_time)),
        });
        if self.image_channels.contains(&m.channel_id)
            && !self.first.contains_key(&m.channel_id)
            && self.keep(m.data.len())
        {
            self.first.insert(m.channel_id, m.data.to_vec());
        }
        if self.sample_only
            && self
                .image_channels
                .iter()
                .all(|c| self.first.contains_key(c))
        {
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }
}

/// Describes `file`. With `verify`, every chunk is read and checked even
/// when the file has a summary.
pub fn inspect(file: &McapFile, codec: &mut dyn ImageCodec, verify: bool) -> Result<FileInfo> {
    let BookRead { book, summary, .. } = channel_book(file)?;
    let mut info = FileInfo {
        file_bytes: file.bytes().len() as u64,
        ..Default::default()
    };
    let image_channels: Vec<u16> = book
        .channels
        .values()
        .filter(|c| ImageKind::classify(c.schema_name(), &c.message_encoding).is_some())
        .map(|c| c.id)
        .collect();
    let use_summary = summary.as_ref().is_some_and(|s| s.statistics.is_some()) && !verify;
    let mut visitor = CountVisitor {
        book,
        counts: BTreeMap::new(),
        first: BTreeMap::new(),
        image_channels,
        metadata: BTreeMap::new(),
        span: None,
        sample_only: use_summary,
        attachments: Vec::new(),
        kept_bytes: 0,
    };
    let outcome = Scanner::new()
        .scan(file.bytes(), &mut visitor)
        .map_err(|e| start_error(file.path(), e))?;
    info.damage = outcome.damage;
    // A sampling scan stops early; a readable summary means a footer.
    info.finished = outcome.finished || (use_summary && summary.is_some());
    if use_summary {
        info.damage.retain(|d| !d.is_unfinished_only());
    }
    if !use_summary && !outcome.stopped {
        info.chunk_count = Some(outcome.chunks);
    }
    let mut counts = visitor.counts.clone();
    info.summary = summary.as_ref().map(SummaryContents::of);
    if let (true, Some(summary)) = (use_summary, &summary) {
        info.from_summary = true;
        if let Some(stats) = &summary.statistics {
            counts = stats.channel_message_counts.clone();
            if stats.message_count > 0 {
                info.start_ns = Some(stats.message_start_time);
                info.end_ns = Some(stats.message_end_time);
            }
            info.chunk_count = Some(u64::from(stats.chunk_count));
        }
        // A writer may leave out the attachment or metadata index (the
        // statistics still count the records): then the top-level records
        // are walked, chunks skipped unopened, to find them.
        let (every_attachment, every_metadata) = (
            summary.indexes_every_attachment(),
            summary.indexes_every_metadata(),
        );
        let mut walked = TopLevel {
            kept_bytes: visitor.kept_bytes,
            ..TopLevel::default()
        };
        if !every_attachment || !every_metadata {
            let mut scanner = Scanner::new();
            scanner.skip_chunks = true;
            scanner
                .scan(file.bytes(), &mut walked)
                .map_err(|e| start_error(file.path(), e))?;
            visitor.kept_bytes = walked.kept_bytes;
        }
        if every_metadata {
            for index in &summary.metadata {
                if let Some(m) = read_metadata_at(file.bytes(), index.offset)
                    && visitor.keep(m.metadata.iter().map(|(k, v)| k.len() + v.len()).sum())
                {
                    info.metadata.insert(m.name, m.metadata);
                }
            }
        } else {
            info.metadata = walked.metadata;
        }
        info.attachments = if every_attachment {
            index_attachments(summary)
        } else {
            walked.attachments
        };
    } else {
        info.start_ns = visitor.span.map(|s| s.0);
        info.end_ns = visitor.span.map(|s| s.1);
        info.metadata = visitor.metadata.clone();
        // The scan read every record; the index can only know more when
        // damage hid some of them from the scan.
        info.attachments = match &summary {
            Some(summary) if summary.attachments.len() > visitor.attachments.len() => {
                index_attachments(summary)
            }
            _ => visitor.attachments.clone(),
        };
    }
    let mut image = padtrack_types::ImageBgr8::default();
    for c in visitor.book.channels.values() {
        let count = counts.get(&c.id).copied().unwrap_or(0);
        info.message_count = info.message_count.saturating_add(count);
        let video =
            ImageKind::classify(c.schema_name(), &c.message_encoding).map(|kind| match kind {
                Err(reason) => VideoCheck::Unreadable { reason },
                Ok(kind) => match visitor.first.get(&c.id) {
                    None => VideoCheck::Empty,
                    Some(data) => match decode_image(kind, data, codec, &mut image) {
                        Ok(_) => VideoCheck::Readable {
                            width: image.width(),
                            height: image.height(),
                            detail: kind.schema_name().to_owned(),
                        },
                        Err(e) => VideoCheck::Unreadable {
                            reason: e.to_string(),
                        },
                    },
                },
            });
        info.topics.push(TopicInfo {
            channel_id: c.id,
            topic: c.topic.clone(),
            schema_name: c.schema_name().to_owned(),
            schema_encoding: c
                .schema
                .as_ref()
                .map(|s| s.encoding.clone())
                .unwrap_or_default(),
            message_encoding: c.message_encoding.clone(),
            message_count: count,
            video,
        });
    }
    Ok(info)
}
