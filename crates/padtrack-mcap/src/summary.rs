//! The summary section of an MCAP file, read with every length checked.
//!
//! The mcap crate's `Summary::read` trusts the file: on hostile input it can
//! panic or allocate what a length field asks. This reader takes only what
//! the scanner and `info` need (chunk, attachment and metadata indexes,
//! statistics, schemas and channels), checks each record against the
//! section it lies in, caps every list ([`MAX_SUMMARY_ENTRIES`]) and, when
//! the footer carries one, checks the summary CRC, so a summary it returns
//! can be used to find chunks past damage.
//!
//! Layout (MCAP spec): `... DataEnd | summary records | summary offsets |
//! Footer (opcode 0x02, length 20: summary_start u64, summary_offset_start
//! u64, summary_crc u32) | magic`. The CRC-32 covers the bytes from
//! `summary_start` to the end of the footer's `summary_offset_start`.

use std::collections::BTreeMap;

use mcap::records::{self, Record, op};

use crate::bytes::read_u64;
use crate::container::{MAX_DEFINITION_RECORD_BYTES, RECORD_PREFIX_BYTES};
use crate::video::MAX_DEFINITION_BYTES_TOTAL;

/// Most entries of one kind (chunk indexes, attachment indexes, …) taken
/// from a summary: about 12 days of one chunk a second. A summary with
/// more is refused rather than held in memory.
pub const MAX_SUMMARY_ENTRIES: usize = 1 << 20;
/// Body length of the Footer record, bytes.
const FOOTER_BODY_BYTES: usize = 20;
/// Footer record including its opcode and length.
const FOOTER_RECORD_BYTES: usize = RECORD_PREFIX_BYTES + FOOTER_BODY_BYTES;
/// Bytes of the footer covered by the summary CRC: opcode, length,
/// summary_start, summary_offset_start (everything but the CRC itself).
const FOOTER_CRC_COVERED_BYTES: usize = RECORD_PREFIX_BYTES + 16;

/// Where one chunk lies, from its ChunkIndex record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChunkEntry {
    /// Byte offset of the chunk record in the file.
    pub start: u64,
    /// Chunk record length including its opcode and length prefix.
    pub length: u64,
    /// Earliest log time of its messages, ns.
    pub message_start_time: u64,
    /// Latest log time of its messages, ns.
    pub message_end_time: u64,
    /// Offsets of the chunk's MessageIndex records, one per channel.
    pub message_index_offsets: Vec<(u16, u64)>,
}

/// An attachment, from its AttachmentIndex record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentEntry {
    /// Byte offset of the attachment record in the file.
    pub offset: u64,
    /// Record length including its opcode and length prefix.
    pub length: u64,
    /// Bytes of the attached data.
    pub data_size: u64,
    /// The attachment's name.
    pub name: String,
    /// Its media type.
    pub media_type: String,
}

/// A metadata record, from its MetadataIndex record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetadataEntry {
    /// Byte offset of the metadata record in the file.
    pub offset: u64,
    /// Record length including its opcode and length prefix.
    pub length: u64,
    /// The metadata record's name.
    pub name: String,
}

/// The Statistics record.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Statistics {
    /// Messages in the file.
    pub message_count: u64,
    /// Attachments and metadata records in the file: with them, a reader
    /// knows whether the summary indexes all of them.
    pub attachment_count: u32,
    /// Metadata records in the file.
    pub metadata_count: u32,
    /// Channels in the file: with it, whether the summary repeats them all.
    pub channel_count: u32,
    /// Chunks in the file.
    pub chunk_count: u32,
    /// Earliest log time of any message, ns.
    pub message_start_time: u64,
    /// Latest log time of any message, ns.
    pub message_end_time: u64,
    /// Messages per channel id.
    pub channel_message_counts: BTreeMap<u16, u64>,
}

/// A schema repeated in the summary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SummarySchema {
    /// The schema's id (never 0).
    pub id: u16,
    /// Its name (`foxglove.RawImage`).
    pub name: String,
    /// Its encoding (`protobuf`, `ros2msg`, `jsonschema`).
    pub encoding: String,
    /// The schema itself.
    pub data: Vec<u8>,
}

/// What a readable summary says.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    /// Byte offset of the summary section: the data section ends here.
    pub summary_start: u64,
    /// Sorted by start offset.
    pub chunks: Vec<ChunkEntry>,
    /// From the AttachmentIndex records.
    pub attachments: Vec<AttachmentEntry>,
    /// From the MetadataIndex records.
    pub metadata: Vec<MetadataEntry>,
    /// The Statistics record, when there is one.
    pub statistics: Option<Statistics>,
    /// Schemas the summary repeats.
    pub schemas: Vec<SummarySchema>,
    /// Channels the summary repeats.
    pub channels: Vec<records::Channel>,
}

/// The footer's view of the file.
#[derive(Debug)]
pub enum SummaryRead {
    /// No footer at the end (an unfinished or cut file).
    NoFooter,
    /// A footer that says there is no summary.
    NoSummary,
    /// A footer whose summary cannot be trusted; the reason names what.
    Damaged(String),
    /// A summary whose lengths and CRC hold.
    Readable(Summary),
}

impl Summary {
    /// Whether the attachment index lists every attachment of the file:
    /// only the statistics can say (a writer may leave the index out, and
    /// an index without statistics may be partial), so without them it is
    /// `false`.
    pub fn indexes_every_attachment(&self) -> bool {
        self.statistics
            .as_ref()
            .is_some_and(|s| s.attachment_count as usize <= self.attachments.len())
    }

    /// Whether the metadata index lists every metadata record (as
    /// [`Self::indexes_every_attachment`]).
    pub fn indexes_every_metadata(&self) -> bool {
        self.statistics
            .as_ref()
            .is_some_and(|s| s.metadata_count as usize <= self.metadata.len())
    }

    /// Whether the summary repeats every channel of the file and the
    /// schema of each (a writer may leave them out: then only a scan of
    /// the data finds them). Without statistics to count them, a summary
    /// that repeats some channels is taken to repeat all.
    pub fn defines_every_channel(&self) -> bool {
        let every_channel = match &self.statistics {
            Some(s) => s.channel_count as usize <= self.channels.len(),
            None => !self.channels.is_empty(),
        };
        every_channel
            && self
                .channels
                .iter()
                .all(|c| c.schema_id == 0 || self.schemas.iter().any(|s| s.id == c.schema_id))
    }

    /// Whether any chunk index points at message indexes.
    pub fn has_message_indexes(&self) -> bool {
        self.chunks
            .iter()
            .any(|c| !c.message_index_offsets.is_empty())
    }
}

impl SummaryRead {
    /// The summary, when it is readable.
    pub fn readable(&self) -> Option<&Summary> {
        match self {
            SummaryRead::Readable(s) => Some(s),
            _ => None,
        }
    }

    /// The summary, when it is readable, by value.
    pub fn into_readable(self) -> Option<Summary> {
        match self {
            SummaryRead::Readable(s) => Some(s),
            _ => None,
        }
    }
}

/// Reads bounded little-endian fields from a record body.
pub(crate) struct Fields<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Fields<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, pos: 0 }
    }

    pub(crate) fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.pos.checked_add(n)?;
        let slice = self.bytes.get(self.pos..end)?;
        self.pos = end;
        Some(slice)
    }

    pub(crate) fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes(self.take(2)?.try_into().ok()?))
    }

    pub(crate) fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }

    pub(crate) fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }

    /// A `u32`-length-prefixed UTF-8 string.
    pub(crate) fn string(&mut self) -> Option<&'a str> {
        let len = self.u32()? as usize;
        std::str::from_utf8(self.take(len)?).ok()
    }

    /// A `u32`-byte-length-prefixed map of `(u16, u64)` pairs.
    pub(crate) fn u16_u64_map(&mut self) -> Option<Vec<(u16, u64)>> {
        /// One serialised (u16, u64) entry.
        const ENTRY_BYTES: usize = 10;
        let len = self.u32()? as usize;
        let bytes = self.take(len)?;
        if !len.is_multiple_of(ENTRY_BYTES) {
            return None;
        }
        // Bounded by the record: one entry per 10 bytes of it.
        let mut entries = Vec::with_capacity(len / ENTRY_BYTES);
        let mut map = Fields::new(bytes);
        while let (Some(k), Some(v)) = (map.u16(), map.u64()) {
            entries.push((k, v));
        }
        Some(entries)
    }

    /// A `u32`-byte-length-prefixed map of string pairs, walked whole so
    /// that every string length inside it is known to fit (the mcap
    /// crate's parser allocates what a length claims before reading).
    pub(crate) fn string_map(&mut self) -> Option<()> {
        let len = self.u32()? as usize;
        let mut map = Fields::new(self.take(len)?);
        while !map.at_end() {
            map.string()?;
            map.string()?;
        }
        Some(())
    }

    pub(crate) fn rest(&self) -> &'a [u8] {
        &self.bytes[self.pos.min(self.bytes.len())..]
    }

    pub(crate) fn at_end(&self) -> bool {
        self.pos == self.bytes.len()
    }
}

fn parse_chunk_index(body: &[u8]) -> Option<ChunkEntry> {
    let mut f = Fields::new(body);
    let message_start_time = f.u64()?;
    let message_end_time = f.u64()?;
    let start = f.u64()?;
    let length = f.u64()?;
    let message_index_offsets = f.u16_u64_map()?;
    let _message_index_length = f.u64()?;
    let _compression = f.string()?;
    let _compressed_size = f.u64()?;
    let _uncompressed_size = f.u64()?;
    Some(ChunkEntry {
        start,
        length,
        message_start_time,
        message_end_time,
        message_index_offsets,
    })
}

fn parse_attachment_index(body: &[u8]) -> Option<AttachmentEntry> {
    let mut f = Fields::new(body);
    let offset = f.u64()?;
    let length = f.u64()?;
    let _log_time = f.u64()?;
    let _create_time = f.u64()?;
    let data_size = f.u64()?;
    let name = f.string()?.to_owned();
    let media_type = f.string()?.to_owned();
    Some(AttachmentEntry {
        offset,
        length,
        data_size,
        name,
        media_type,
    })
}

fn parse_metadata_index(body: &[u8]) -> Option<MetadataEntry> {
    let mut f = Fields::new(body);
    let offset = f.u64()?;
    let length = f.u64()?;
    let name = f.string()?.to_owned();
    Some(MetadataEntry {
        offset,
        length,
        name,
    })
}

fn parse_statistics(body: &[u8]) -> Option<Statistics> {
    let mut f = Fields::new(body);
    let message_count = f.u64()?;
    let _schema_count = f.u16()?;
    let channel_count = f.u32()?;
    let attachment_count = f.u32()?;
    let metadata_count = f.u32()?;
    let chunk_count = f.u32()?;
    let message_start_time = f.u64()?;
    let message_end_time = f.u64()?;
    let channel_message_counts = f.u16_u64_map()?.into_iter().collect();
    Some(Statistics {
        message_count,
        attachment_count,
        metadata_count,
        channel_count,
        chunk_count,
        message_start_time,
        message_end_time,
        channel_message_counts,
    })
}

fn push_capped<T>(list: &mut Vec<T>, item: T, what: &str) -> Result<(), String> {
    if list.len() >= MAX_SUMMARY_ENTRIES {
        return Err(format!(
            "more than {MAX_SUMMARY_ENTRIES} {what} records (limit MAX_SUMMARY_ENTRIES)"
        ));
    }
    list.push(item);
    Ok(())
}

/// Reads the footer and, through it, the summary section of `file` (a
/// whole MCAP file).
pub fn read_summary(file: &[u8]) -> SummaryRead {
    let magic = mcap::MAGIC.len();
    let Some(footer_at) = file.len().checked_sub(magic + FOOTER_RECORD_BYTES) else {
        return SummaryRead::NoFooter;
    };
    if footer_at < magic
        || !file.ends_with(mcap::MAGIC)
        || file[footer_at] != op::FOOTER
        || read_u64(file, footer_at + 1) != Some(FOOTER_BODY_BYTES as u64)
    {
        return SummaryRead::NoFooter;
    }
    let body = footer_at + RECORD_PREFIX_BYTES;
    let (Some(summary_start), Some(crc_bytes)) =
        (read_u64(file, body), file.get(body + 16..body + 20))
    else {
        return SummaryRead::NoFooter;
    };
    let stored_crc = u32::from_le_bytes([crc_bytes[0], crc_bytes[1], crc_bytes[2], crc_bytes[3]]);
    if summary_start == 0 {
        return SummaryRead::NoSummary;
    }
    let damaged = |reason: String| SummaryRead::Damaged(reason);
    let start = match usize::try_from(summary_start) {
        Ok(s) if s >= magic && s <= footer_at => s,
        _ => {
            return damaged(format!(
                "the footer at byte {footer_at} puts the summary at byte {summary_start}, outside the file's data"
            ));
        }
    };
    if stored_crc != 0 {
        let computed = crc32fast::hash(&file[start..footer_at + FOOTER_CRC_COVERED_BYTES]);
        if computed != stored_crc {
            return damaged(format!(
                "summary CRC mismatch (stored {stored_crc:08x}, computed {computed:08x})"
            ));
        }
    }
    match parse_section(&file[start..footer_at], start) {
        Ok(mut summary) => {
            summary.summary_start = summary_start;
            summary.chunks.sort_by_key(|c| c.start);
            SummaryRead::Readable(summary)
        }
        Err(reason) => damaged(reason),
    }
}

fn parse_section(section: &[u8], base: usize) -> Result<Summary, String> {
    let mut summary = Summary::default();
    let mut pos = 0usize;
    // Schemas and channels are copied: bounded like every reader's.
    let mut definition_bytes = 0u64;
    while pos < section.len() {
        let at = base + pos;
        let (opcode, body) = crate::container::frame_at(section, pos)
            .map_err(|_| format!("summary record at byte {at} runs past the footer"))?;
        pos += RECORD_PREFIX_BYTES + body.len();
        let bad = |what: &str| format!("unreadable {what} record at byte {at}");
        match opcode {
            op::CHUNK_INDEX => {
                let entry = parse_chunk_index(body).ok_or_else(|| bad("chunk index"))?;
                push_capped(&mut summary.chunks, entry, "chunk index")?;
            }
            op::ATTACHMENT_INDEX => {
                let entry = parse_attachment_index(body).ok_or_else(|| bad("attachment index"))?;
                push_capped(&mut summary.attachments, entry, "attachment index")?;
            }
            op::METADATA_INDEX => {
                let entry = parse_metadata_index(body).ok_or_else(|| bad("metadata index"))?;
                push_capped(&mut summary.metadata, entry, "metadata index")?;
            }
            op::STATISTICS => {
                summary.statistics = Some(parse_statistics(body).ok_or_else(|| bad("statistics"))?);
            }
            op::SCHEMA | op::CHANNEL => {
                definition_bytes = definition_bytes.saturating_add(body.len() as u64);
                if body.len() as u64 > MAX_DEFINITION_RECORD_BYTES
                    || definition_bytes > MAX_DEFINITION_BYTES_TOTAL
                {
                    return Err(format!(
                        "definitions past MAX_DEFINITION_RECORD_BYTES / MAX_DEFINITION_BYTES_TOTAL at byte {at}"
                    ));
                }
                crate::container::check_structure(opcode, body)
                    .map_err(|reason| format!("{reason} at byte {at}"))?;
                match mcap::parse_record(opcode, body) {
                    Ok(Record::Schema { header, data }) => push_capped(
                        &mut summary.schemas,
                        SummarySchema {
                            id: header.id,
                            name: header.name,
                            encoding: header.encoding,
                            data: data.into_owned(),
                        },
                        "schema",
                    )?,
                    Ok(Record::Channel(channel)) => {
                        push_capped(&mut summary.channels, channel, "channel")?
                    }
                    _ => return Err(bad("schema or channel")),
                }
            }
            // Summary offsets and anything newer: not needed.
            _ => {}
        }
    }
    Ok(summary)
}
