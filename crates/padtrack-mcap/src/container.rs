//! A forward scan over the records of an MCAP file held in memory (usually
//! a memory map), tolerant of damage and of hostile input.
//!
//! The scanner frames records itself (opcode `u8`, length `u64` LE, body),
//! checks each against the structure its opcode implies, and decompresses
//! chunks into one reused buffer:
//! - damage is local: a chunk that fails to decompress or fails its CRC is
//!   reported and skipped; a record whose length cannot be right is
//!   reported and the scan resynchronises (below); a file cut mid-record
//!   yields everything before the cut, and the complete records of a chunk
//!   cut short;
//! - every size read from the file is checked before anything is allocated
//!   ([`MAX_CHUNK_UNCOMPRESSED_BYTES`], [`MAX_ATTACHMENT_BYTES`],
//!   [`MAX_DEFINITION_RECORD_BYTES`], and what the compressed bytes can
//!   hold: [`LZ4_MAX_EXPANSION`], zstd's block structure), and allocations
//!   go through `try_reserve`, so a memory limit (RLIMIT_AS) yields an
//!   error, never an abort;
//! - messages are lent straight out of the mapped file or the decompression
//!   buffer, with no copy and no allocation per chunk (replay reads about
//!   1.3 MB of pixels per frame, so copies show in the frame rate).
//!
//! Resynchronisation: when the record at byte `p` is impossible (it runs
//! past the end of the file, its length disagrees with its own structure,
//! its opcode is not an MCAP record), the scan resumes at the first offset
//! `q > p` where a record holds: a known opcode, a length that fits, a body
//! whose structure matches that length exactly, a chunk whose CRC holds,
//! and a next record that fits too. The next chunk start listed by the
//! file's summary (read with bounds by [`crate::summary`]) caps the search,
//! so with a readable summary no chunk after the damage is ever missed. A
//! record that runs past the end with nothing readable after it is a
//! truncation (the file was cut); one with a readable record after it is a
//! bad length. One damaged byte so costs at most the chunk it lies in.
//!
//! Tests check it against [`mcap::MessageStream`] on intact files.

use std::fmt;
use std::io::Read as _;
use std::ops::ControlFlow;

use mcap::records::{self, Record, op};

use crate::bytes::{read_u32, read_u64};
use crate::summary::{Fields, Summary, SummaryRead, read_summary};

/// Bytes before each record's body: opcode (1) and body length (8).
pub(crate) const RECORD_PREFIX_BYTES: usize = 9;
/// Fixed part of a Message record body: channel id (2), sequence (4),
/// log time (8), publish time (8).
const MESSAGE_HEADER_BYTES: usize = 22;
/// Largest decompressed chunk accepted, bytes. padtrack writes chunks of
/// about [`crate::writer::DEFAULT_CHUNK_BYTES`] (4 MiB); one raw 768×576
/// frame is 1.3 MB and a raw 4K bgr8 frame 25 MB, so 64 MiB holds any
/// chunk a camera recorder writes while a hostile header cannot ask for
/// more.
pub const MAX_CHUNK_UNCOMPRESSED_BYTES: u64 = 64 << 20;
/// LZ4's largest expansion: a sequence of `3 + k` bytes (token, 2-byte
/// offset, `k` length bytes) copies at most `19 + 255·k` bytes, and
/// literals copy 1:1, so a block never decodes to more than 255 times its
/// size.
pub const LZ4_MAX_EXPANSION: u64 = 255;
/// A zstd block holds at most 128 KiB of content (RFC 8878,
/// Block_Maximum_Size).
const ZSTD_MAX_BLOCK_BYTES: u64 = 128 * 1024;
/// zstd window accepted by the streaming decoder of cut chunks: 2^26 B =
/// 64 MiB, the chunk limit.
const ZSTD_WINDOW_LOG_MAX: u32 = 26;
/// Largest attachment accepted, bytes (a calibration is a few kB).
pub const MAX_ATTACHMENT_BYTES: u64 = 256 << 20;
/// Largest Schema, Channel or Metadata record accepted, bytes: their
/// content is copied into memory (schemas are kB).
pub const MAX_DEFINITION_RECORD_BYTES: u64 = 16 << 20;
/// Body length of a DataEnd record (its data section CRC).
const DATA_END_BODY_BYTES: usize = 4;
/// Body length of a Footer record.
const FOOTER_BODY_BYTES: usize = 20;
/// Body length of a SummaryOffset record: opcode (1), offset, length.
const SUMMARY_OFFSET_BODY_BYTES: usize = 17;
/// One MessageIndex entry: log time and offset.
const MESSAGE_INDEX_ENTRY_BYTES: usize = 16;
/// Opcodes from this one up are private records (MCAP spec).
const FIRST_PRIVATE_OPCODE: u8 = 0x80;
/// zstd frame magic number (RFC 8878), little endian on disk.
const ZSTD_MAGIC: u32 = 0xFD2F_B528;
/// zstd and LZ4 skippable frames: magic 0x184D2A50..=0x184D2A5F.
const SKIPPABLE_MAGIC_MASK: u32 = 0xFFFF_FFF0;
const SKIPPABLE_MAGIC: u32 = 0x184D_2A50;

/// One message, lent from the file or from the decompressed chunk.
#[derive(Debug, Clone, Copy)]
pub struct RawMessage<'a> {
    /// The channel it was published on.
    pub channel_id: u16,
    /// The publisher's sequence number.
    pub sequence: u32,
    /// When it was logged, ns.
    pub log_time: u64,
    /// When it was published, ns.
    pub publish_time: u64,
    /// The payload, in the channel's message encoding.
    pub data: &'a [u8],
    /// Byte offset in the file of the record (or of its chunk).
    pub file_offset: u64,
}

/// How the scan found its way past a bad record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resync {
    /// At a chunk listed in the file's summary.
    ChunkIndex,
    /// At the next record found by scanning forward.
    Scan,
}

/// What the scan found wrong; the scan goes on past everything but a
/// truncation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Damage {
    /// The file ends inside a record: written up to a crash or cut short.
    /// The complete records of a chunk cut short are still read.
    Truncated {
        /// Byte offset of the cut record.
        record_offset: u64,
        /// Bytes the record declares (prefix included).
        record_bytes: u64,
        /// Bytes in the file.
        file_len: u64,
        /// Messages read from the cut chunk's complete records.
        salvaged_messages: u64,
    },
    /// The data ends cleanly on a record boundary but there is no footer:
    /// the writer never finished (no summary or indexes).
    Unfinished {
        /// Bytes in the file.
        file_len: u64,
    },
    /// A chunk whose content could not be trusted: skipped whole.
    BadChunk {
        /// Byte offset of the chunk record.
        offset: u64,
        /// What is wrong with it.
        reason: String,
        /// Message records inside it, where they could still be counted.
        messages_lost: Option<u64>,
    },
    /// A record that could not be parsed; skipped.
    BadRecord {
        /// Byte offset of the record.
        offset: u64,
        /// Its opcode.
        opcode: u8,
        /// What is wrong with it.
        reason: String,
    },
    /// A record whose length cannot be right: the bytes from `offset` to
    /// `resumed_at` were skipped (to the end of the file when `resumed_at`
    /// is `None`).
    BadLength {
        /// Byte offset of the record.
        offset: u64,
        /// Its opcode.
        opcode: u8,
        /// The length it declares, bytes.
        length: u64,
        /// Why that length cannot be right.
        reason: String,
        /// Where reading went on, when it could.
        resumed_at: Option<u64>,
        /// How that place was found.
        via: Option<Resync>,
        /// Messages of the chunks skipped, when their indexes tell.
        messages_lost: Option<u64>,
    },
    /// The footer is not followed by the closing magic bytes.
    BadEndMagic {
        /// Byte offset where the magic should start.
        offset: u64,
    },
    /// The footer points at a summary that cannot be used; the data
    /// section is read without it.
    BadSummary {
        /// What is wrong with it.
        reason: String,
    },
}

impl Damage {
    /// Whether this only says the writer did not finish (nothing lost).
    pub fn is_unfinished_only(&self) -> bool {
        matches!(self, Damage::Unfinished { .. })
    }

    /// Messages this damage is known to have cost.
    pub fn messages_lost(&self) -> Option<u64> {
        match self {
            Damage::BadChunk { messages_lost, .. } | Damage::BadLength { messages_lost, .. } => {
                *messages_lost
            }
            _ => None,
        }
    }
}

impl fmt::Display for Damage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Damage::Truncated {
                record_offset,
                record_bytes,
                file_len,
                salvaged_messages,
            } => {
                write!(
                    f,
                    "file truncated: the record at byte {record_offset} needs {record_bytes} bytes but the file ends at byte {file_len}"
                )?;
                if *salvaged_messages > 0 {
                    write!(
                        f,
                        " ({salvaged_messages} messages read from its complete part)"
                    )?;
                }
                write!(f, "; everything before it was read")
            }
            Damage::Unfinished { file_len } => write!(
                f,
                "recording not finished: no footer or summary after byte {file_len} (every complete record was read)"
            ),
            Damage::BadChunk {
                offset,
                reason,
                messages_lost,
            } => {
                write!(f, "corrupt chunk at byte {offset}: {reason}; chunk skipped")?;
                if let Some(n) = messages_lost {
                    write!(f, " ({n} messages lost)")?;
                }
                Ok(())
            }
            Damage::BadRecord {
                offset,
                opcode,
                reason,
            } => write!(
                f,
                "bad record (opcode {opcode:#04x}) at byte {offset}: {reason}"
            ),
            Damage::BadLength {
                offset,
                opcode,
                length,
                reason,
                resumed_at,
                via,
                messages_lost,
            } => {
                write!(
                    f,
                    "bad record length at byte {offset} (opcode {opcode:#04x}, length {length}): {reason}; "
                )?;
                match (resumed_at, via) {
                    (Some(at), Some(Resync::ChunkIndex)) => write!(
                        f,
                        "bytes {offset}..{at} skipped, reading resumed at the chunk the summary lists at byte {at}"
                    )?,
                    (Some(at), _) => write!(
                        f,
                        "bytes {offset}..{at} skipped, reading resumed at the next valid record (byte {at})"
                    )?,
                    (None, _) => {
                        write!(f, "no valid record after it, the rest of the file skipped")?
                    }
                }
                if let Some(n) = messages_lost {
                    write!(f, " ({n} messages lost)")?;
                }
                Ok(())
            }
            Damage::BadEndMagic { offset } => {
                write!(f, "no MCAP end magic after the footer at byte {offset}")
            }
            Damage::BadSummary { reason } => write!(
                f,
                "summary unusable ({reason}); the data section was read record by record"
            ),
        }
    }
}

/// An attachment record, lent from the file.
#[derive(Debug, Clone, Copy)]
pub struct AttachmentRef<'a> {
    /// When it was logged, ns.
    pub log_time: u64,
    /// When the attached file was made, ns.
    pub create_time: u64,
    /// Its name (`padtrack-calibration.json`).
    pub name: &'a str,
    /// Its media type (`application/json`).
    pub media_type: &'a str,
    /// Its bytes.
    pub data: &'a [u8],
}

/// Parses an Attachment record body (log time, create time, name, media
/// type, `u64` data length, data, CRC-32 of everything before it), which
/// must end exactly at the CRC; with `verify_crc`, a non-zero CRC must
/// hold.
pub(crate) fn parse_attachment(body: &[u8], verify_crc: bool) -> Result<AttachmentRef<'_>, String> {
    let mut f = Fields::new(body);
    let short = || "attachment lengths run past the record".to_owned();
    let log_time = f.u64().ok_or_else(short)?;
    let create_time = f.u64().ok_or_else(short)?;
    let name = f.string().ok_or_else(short)?;
    let media_type = f.string().ok_or_else(short)?;
    let data_len = f.u64().ok_or_else(short)?;
    if data_len > MAX_ATTACHMENT_BYTES {
        return Err(format!(
            "attachment `{name}` declares {data_len} bytes (limit MAX_ATTACHMENT_BYTES = {MAX_ATTACHMENT_BYTES})"
        ));
    }
    let data = f.take(data_len as usize).ok_or_else(short)?;
    let crc_at = body.len() - f.rest().len();
    let crc = f.u32().ok_or_else(short)?;
    if !f.at_end() {
        return Err(format!(
            "attachment `{name}` ends {} bytes before its record",
            f.rest().len()
        ));
    }
    if verify_crc && crc != 0 {
        let computed = crc32fast::hash(&body[..crc_at]);
        if computed != crc {
            return Err(format!(
                "attachment `{name}` CRC mismatch (stored {crc:08x}, computed {computed:08x})"
            ));
        }
    }
    Ok(AttachmentRef {
        log_time,
        create_time,
        name,
        media_type,
        data,
    })
}

/// Records handed out by [`Scanner::scan`].
pub trait RecordVisitor {
    /// A Schema record (top level or in a chunk).
    fn schema(&mut self, _id: u16, _name: &str, _encoding: &str, _data: &[u8]) {}
    /// A Channel record (top level or in a chunk).
    fn channel(&mut self, _channel: &records::Channel) {}
    /// A top-level Metadata record.
    fn metadata(&mut self, _metadata: &records::Metadata) {}
    /// A top-level attachment; return `Break` to end the scan early.
    fn attachment(&mut self, _attachment: &AttachmentRef<'_>) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
    /// Return `Break` to end the scan early.
    fn message(&mut self, message: &RawMessage<'_>) -> ControlFlow<()>;
}

/// Why a file could not be scanned at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartError {
    /// The file holds no bytes.
    Empty,
    /// The file does not start with the MCAP magic.
    NotMcap,
}

/// How a scan ended.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ScanOutcome {
    /// Every damage found, in file order (at most [`MAX_DAMAGE_LISTED`]).
    pub damage: Vec<Damage>,
    /// Footer and end magic seen: the writer finished the file.
    pub finished: bool,
    /// The visitor asked to stop.
    pub stopped: bool,
    /// Chunks read.
    pub chunks: u64,
    /// Messages handed to the visitor.
    pub messages: u64,
    /// Damages past [`MAX_DAMAGE_LISTED`], counted only.
    pub damage_not_listed: u64,
}

/// Most damages listed one by one; past it they are only counted, so a
/// file of nothing but broken records cannot fill memory with reports.
pub const MAX_DAMAGE_LISTED: usize = 1000;

impl ScanOutcome {
    /// Whether anything was lost or could not be trusted (an unfinished
    /// but otherwise complete file is not damaged).
    pub fn is_damaged(&self) -> bool {
        self.damage.iter().any(|d| !d.is_unfinished_only()) || self.damage_not_listed > 0
    }

    /// Lists a damage, or counts it past [`MAX_DAMAGE_LISTED`].
    fn note(&mut self, damage: Damage) {
        if self.damage.len() < MAX_DAMAGE_LISTED {
            self.damage.push(damage);
        } else {
            self.damage_not_listed += 1;
        }
    }
}

/// Scans MCAP bytes; keeps its decompression state between scans.
pub struct Scanner {
    decompressed: Vec<u8>,
    zstd: Option<zstd::bulk::Decompressor<'static>>,
    /// Check each chunk's CRC of its uncompressed records (on by default).
    pub verify_chunk_crcs: bool,
    /// Walk over chunks without opening them (top-level records only).
    pub skip_chunks: bool,
}

impl fmt::Debug for Scanner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Scanner")
            .field("verify_chunk_crcs", &self.verify_chunk_crcs)
            .finish_non_exhaustive()
    }
}

impl Default for Scanner {
    fn default() -> Self {
        Self {
            decompressed: Vec::new(),
            zstd: None,
            verify_chunk_crcs: true,
            skip_chunks: false,
        }
    }
}

/// Splits the record at `pos`: `Ok((opcode, body))`, or `Err(needed)` with
/// the bytes the record claims when it runs past the end of `bytes`.
pub(crate) fn frame_at(bytes: &[u8], pos: usize) -> Result<(u8, &[u8]), u64> {
    let remaining = bytes.len().saturating_sub(pos);
    if remaining < RECORD_PREFIX_BYTES {
        return Err(RECORD_PREFIX_BYTES as u64);
    }
    let opcode = bytes[pos];
    let len = read_u64(bytes, pos + 1).unwrap_or(u64::MAX);
    let total = len.saturating_add(RECORD_PREFIX_BYTES as u64);
    if total > remaining as u64 {
        return Err(total);
    }
    let start = pos + RECORD_PREFIX_BYTES;
    Ok((opcode, &bytes[start..start + len as usize]))
}

fn parse_message(body: &[u8], file_offset: u64) -> Option<RawMessage<'_>> {
    if body.len() < MESSAGE_HEADER_BYTES {
        return None;
    }
    Some(RawMessage {
        channel_id: u16::from_le_bytes([body[0], body[1]]),
        sequence: u32::from_le_bytes([body[2], body[3], body[4], body[5]]),
        log_time: read_u64(body, 6)?,
        publish_time: read_u64(body, 14)?,
        data: &body[MESSAGE_HEADER_BYTES..],
        file_offset,
    })
}

/// A chunk record's header, parsed by hand so its lengths are checked.
#[derive(Debug, Clone, Copy)]
struct ChunkHeader<'a> {
    uncompressed_size: u64,
    uncompressed_crc: u32,
    compression: &'a str,
    compressed_size: u64,
}

/// Parses the header of a chunk body; returns it and the bytes after it
/// (all of them: the caller checks them against `compressed_size`).
fn chunk_header(body: &[u8]) -> Option<(ChunkHeader<'_>, &[u8])> {
    let mut f = Fields::new(body);
    let _message_start_time = f.u64()?;
    let _message_end_time = f.u64()?;
    let uncompressed_size = f.u64()?;
    let uncompressed_crc = f.u32()?;
    let compression = f.string()?;
    let compressed_size = f.u64()?;
    Some((
        ChunkHeader {
            uncompressed_size,
            uncompressed_crc,
            compression,
            compressed_size,
        },
        f.rest(),
    ))
}

/// A chunk whose record length matches its header exactly.
fn parse_chunk(body: &[u8]) -> Result<(ChunkHeader<'_>, &[u8]), String> {
    let (header, data) = chunk_header(body).ok_or("chunk header runs past the record")?;
    if header.compressed_size != data.len() as u64 {
        return Err(format!(
            "the chunk header declares {} compressed bytes, the record holds {}",
            header.compressed_size,
            data.len()
        ));
    }
    Ok((header, data))
}

/// Whether `opcode` is a record of the MCAP spec (0x01..=0x0F).
fn is_known_opcode(opcode: u8) -> bool {
    (op::HEADER..=op::DATA_END).contains(&opcode)
}

/// Checks that a record body has exactly the structure its opcode says;
/// `Err` names what is wrong. Private records (0x80 and up) pass.
pub(crate) fn check_structure(opcode: u8, body: &[u8]) -> Result<(), String> {
    let exact = |f: &Fields<'_>| {
        if f.at_end() {
            Ok(())
        } else {
            Err(format!(
                "{} bytes left over after the record's fields",
                f.rest().len()
            ))
        }
    };
    let short = || "its fields run past the record".to_owned();
    let bounded = |limit: u64| {
        if body.len() as u64 > limit {
            Err(format!(
                "a {} byte record (limit MAX_DEFINITION_RECORD_BYTES = {limit})",
                body.len()
            ))
        } else {
            Ok(())
        }
    };
    let mut f = Fields::new(body);
    match opcode {
        op::HEADER => {
            f.string().ok_or_else(short)?;
            f.string().ok_or_else(short)?;
            exact(&f)
        }
        op::FOOTER if body.len() == FOOTER_BODY_BYTES => Ok(()),
        op::DATA_END if body.len() == DATA_END_BODY_BYTES => Ok(()),
        op::SUMMARY_OFFSET if body.len() == SUMMARY_OFFSET_BODY_BYTES => Ok(()),
        op::FOOTER | op::DATA_END | op::SUMMARY_OFFSET => Err(format!(
            "{} bytes is not the length of this record",
            body.len()
        )),
        op::SCHEMA => {
            bounded(MAX_DEFINITION_RECORD_BYTES)?;
            f.u16().ok_or_else(short)?;
            f.string().ok_or_else(short)?;
            f.string().ok_or_else(short)?;
            let len = f.u32().ok_or_else(short)? as usize;
            f.take(len).ok_or_else(short)?;
            exact(&f)
        }
        op::CHANNEL => {
            bounded(MAX_DEFINITION_RECORD_BYTES)?;
            f.u16().ok_or_else(short)?;
            f.u16().ok_or_else(short)?;
            f.string().ok_or_else(short)?;
            f.string().ok_or_else(short)?;
            f.string_map().ok_or_else(short)?;
            exact(&f)
        }
        op::METADATA => {
            bounded(MAX_DEFINITION_RECORD_BYTES)?;
            f.string().ok_or_else(short)?;
            f.string_map().ok_or_else(short)?;
            exact(&f)
        }
        op::MESSAGE if body.len() >= MESSAGE_HEADER_BYTES => Ok(()),
        op::MESSAGE => Err(format!(
            "a message record of {} bytes is shorter than a message header",
            body.len()
        )),
        op::CHUNK => parse_chunk(body).map(|_| ()),
        op::MESSAGE_INDEX => {
            f.u16().ok_or_else(short)?;
            let len = f.u32().ok_or_else(short)? as usize;
            if !len.is_multiple_of(MESSAGE_INDEX_ENTRY_BYTES) {
                return Err(format!("message index entries of {len} bytes"));
            }
            f.take(len).ok_or_else(short)?;
            exact(&f)
        }
        op::ATTACHMENT => parse_attachment(body, false).map(|_| ()),
        op::CHUNK_INDEX | op::ATTACHMENT_INDEX | op::STATISTICS | op::METADATA_INDEX => Ok(()),
        o if o >= FIRST_PRIVATE_OPCODE => Ok(()),
        o => Err(format!("{o:#04x} is not an MCAP record opcode")),
    }
}

/// Whether a record with a known (or private) opcode and a length that
/// fits starts at `pos`, or `pos` is the end of the data.
fn next_fits(bytes: &[u8], pos: usize) -> bool {
    if pos == bytes.len() {
        return true;
    }
    match frame_at(bytes, pos) {
        Ok((opcode, _)) => is_known_opcode(opcode) || opcode >= FIRST_PRIVATE_OPCODE,
        Err(_) => false,
    }
}

/// Messages in a chunk's records (`None` when they do not frame).
fn count_messages(records: &[u8]) -> Option<u64> {
    let mut pos = 0;
    let mut count = 0;
    while pos < records.len() {
        let (opcode, body) = frame_at(records, pos).ok()?;
        count += u64::from(opcode == op::MESSAGE);
        pos += RECORD_PREFIX_BYTES + body.len();
    }
    Some(count)
}

/// Entries of a MessageIndex record body (one per message).
fn message_index_entries(body: &[u8]) -> Option<u64> {
    let len = read_u32(body, 2)? as usize;
    Some((len / MESSAGE_INDEX_ENTRY_BYTES) as u64)
}

/// Messages of a chunk the summary lists, from its MessageIndex records.
fn indexed_message_count(file: &[u8], chunk: &crate::summary::ChunkEntry) -> Option<u64> {
    let mut total = 0u64;
    for &(_, offset) in &chunk.message_index_offsets {
        let (opcode, body) = frame_at(file, usize::try_from(offset).ok()?).ok()?;
        if opcode != op::MESSAGE_INDEX {
            return None;
        }
        total = total.checked_add(message_index_entries(body)?)?;
    }
    Some(total)
}

/// The most bytes `data` can decompress to, from its format's structure;
/// `Err` when the data cannot be a stream of that format at all.
fn expansion_bound(compression: &str, data: &[u8]) -> Result<u64, String> {
    match compression {
        "" => Ok(data.len() as u64),
        "lz4" => Ok((data.len() as u64).saturating_mul(LZ4_MAX_EXPANSION)),
        "zstd" => zstd_content_bound(data),
        other => Err(format!("unsupported compression `{other}`")),
    }
}

/// Walks the zstd frames of `data` (RFC 8878): a frame that declares its
/// content size counts that, any other counts its raw and RLE blocks'
/// sizes and at most [`ZSTD_MAX_BLOCK_BYTES`] per compressed block.
/// Nothing is decompressed.
fn zstd_content_bound(data: &[u8]) -> Result<u64, String> {
    let mut pos = 0usize;
    let mut total = 0u64;
    let cut = |what: &str| format!("zstd data cut inside a frame's {what}");
    while pos < data.len() {
        let magic = read_u32(data, pos).ok_or_else(|| cut("magic number"))?;
        if magic & SKIPPABLE_MAGIC_MASK == SKIPPABLE_MAGIC {
            let len = read_u32(data, pos + 4).ok_or_else(|| cut("skippable length"))?;
            pos = (pos + 8)
                .checked_add(len as usize)
                .filter(|&end| end <= data.len())
                .ok_or_else(|| cut("skippable content"))?;
            continue;
        }
        if magic != ZSTD_MAGIC {
            return Err(format!(
                "zstd data corrupt: {magic:#010x} at byte {pos} is not a frame magic number"
            ));
        }
        pos += 4;
        let descriptor = *data.get(pos).ok_or_else(|| cut("header"))?;
        pos += 1;
        let content_size_flag = descriptor >> 6;
        let single_segment = descriptor & 0x20 != 0;
        if descriptor & 0x08 != 0 {
            return Err("zstd data corrupt: reserved frame header bit set".into());
        }
        let has_checksum = descriptor & 0x04 != 0;
        let dictionary_bytes = [0, 1, 2, 4][usize::from(descriptor & 0x03)];
        let content_size_bytes = match (content_size_flag, single_segment) {
            (0, false) => 0,
            (0, true) => 1,
            (1, _) => 2,
            (2, _) => 4,
            _ => 8,
        };
        pos += usize::from(!single_segment) + dictionary_bytes;
        let field = data
            .get(pos..pos + content_size_bytes)
            .ok_or_else(|| cut("header"))?;
        pos += content_size_bytes;
        let mut le = [0u8; 8];
        le[..content_size_bytes].copy_from_slice(field);
        let declared = match content_size_bytes {
            0 => None,
            // The 2-byte field is stored minus 256 (RFC 8878 3.1.1.1.4).
            2 => Some(u64::from_le_bytes(le) + 256),
            _ => Some(u64::from_le_bytes(le)),
        };
        let mut blocks = 0u64;
        loop {
            let header = data.get(pos..pos + 3).ok_or_else(|| cut("block header"))?;
            pos += 3;
            let header =
                u32::from(header[0]) | u32::from(header[1]) << 8 | u32::from(header[2]) << 16;
            let last = header & 1 != 0;
            let size = u64::from(header >> 3);
            let (stored, content) = match (header >> 1) & 3 {
                0 => (size, size),
                1 => (1, size),
                2 => (size, ZSTD_MAX_BLOCK_BYTES),
                _ => return Err("zstd data corrupt: reserved block type".into()),
            };
            if size > ZSTD_MAX_BLOCK_BYTES {
                return Err(format!(
                    "zstd data corrupt: a block of {size} bytes (at most {ZSTD_MAX_BLOCK_BYTES})"
                ));
            }
            pos = pos
                .checked_add(stored as usize)
                .filter(|&end| end <= data.len())
                .ok_or_else(|| cut("block"))?;
            blocks = blocks.saturating_add(content);
            if last {
                break;
            }
        }
        if has_checksum {
            pos = pos
                .checked_add(4)
                .filter(|&end| end <= data.len())
                .ok_or_else(|| cut("checksum"))?;
        }
        total = total.saturating_add(declared.map_or(blocks, |d| d.min(blocks)));
    }
    Ok(total)
}

/// Makes `buf` hold at least `len` bytes of capacity without aborting on
/// allocation failure.
fn reserve(buf: &mut Vec<u8>, len: usize) -> Result<(), String> {
    buf.clear();
    buf.try_reserve_exact(len)
        .map_err(|_| format!("cannot allocate {len} bytes for the decompressed chunk"))
}

/// Handles a record that may appear both at top level and inside chunks.
fn visit_record(
    visitor: &mut impl RecordVisitor,
    opcode: u8,
    body: &[u8],
    offset: u64,
    outcome: &mut ScanOutcome,
) -> ControlFlow<()> {
    let bad = |reason: String| Damage::BadRecord {
        offset,
        opcode,
        reason,
    };
    match opcode {
        op::MESSAGE => match parse_message(body, offset) {
            Some(message) => {
                outcome.messages += 1;
                return visitor.message(&message);
            }
            None => outcome.note(bad(format!(
                "message record of {} bytes is too short",
                body.len()
            ))),
        },
        op::SCHEMA | op::CHANNEL => {
            if let Err(reason) = check_structure(opcode, body) {
                outcome.note(bad(reason));
                return ControlFlow::Continue(());
            }
            match mcap::parse_record(opcode, body) {
                Ok(Record::Schema { header, data }) => {
                    visitor.schema(header.id, &header.name, &header.encoding, &data)
                }
                Ok(Record::Channel(channel)) => visitor.channel(&channel),
                Ok(_) => {}
                Err(e) => outcome.note(bad(e.to_string())),
            }
        }
        _ => {}
    }
    ControlFlow::Continue(())
}

/// A record the scan could not accept at some offset.
struct Rejected {
    opcode: u8,
    length: u64,
    reason: String,
    /// The record runs past the end of the file.
    past_end: bool,
}

impl Scanner {
    /// A scanner that checks chunk CRCs and opens every chunk.
    pub fn new() -> Self {
        Self::default()
    }

    /// Decompresses a chunk's records into `self.decompressed`; returns an
    /// error message for the damage report. The declared size is checked
    /// against [`MAX_CHUNK_UNCOMPRESSED_BYTES`] and against what the
    /// compressed bytes can hold before anything is allocated.
    fn decompress(&mut self, header: &ChunkHeader<'_>, data: &[u8]) -> Result<(), String> {
        let size = header.uncompressed_size;
        if size > MAX_CHUNK_UNCOMPRESSED_BYTES {
            return Err(format!(
                "declares {size} uncompressed bytes (limit MAX_CHUNK_UNCOMPRESSED_BYTES = {MAX_CHUNK_UNCOMPRESSED_BYTES})"
            ));
        }
        let bound = expansion_bound(header.compression, data)?;
        if size > bound {
            return Err(format!(
                "declares {size} uncompressed bytes, but its {} bytes of {} data can hold at most {bound}",
                data.len(),
                header.compression
            ));
        }
        let size = size as usize;
        match header.compression {
            "zstd" => {
                let decoder = match &mut self.zstd {
                    Some(d) => d,
                    None => self.zstd.insert(
                        zstd::bulk::Decompressor::new()
                            .map_err(|e| format!("cannot start zstd: {e}"))?,
                    ),
                };
                reserve(&mut self.decompressed, size)?;
                let written = decoder
                    .decompress_to_buffer(data, &mut self.decompressed)
                    .map_err(|e| format!("zstd data corrupt: {e}"))?;
                if written != size {
                    return Err(format!(
                        "zstd data holds {written} bytes, the chunk declares {size}"
                    ));
                }
            }
            "lz4" => {
                // The chunk CRC, when present and checked, covers the same
                // bytes as the frame's content checksum: hash them once.
                let chunk_crc_checked = self.verify_chunk_crcs && header.uncompressed_crc != 0;
                crate::lz4_frame::decode_frames(
                    data,
                    size,
                    &mut self.decompressed,
                    !chunk_crc_checked,
                )?;
            }
            other => return Err(format!("unsupported compression `{other}`")),
        }
        Ok(())
    }

    /// The records of a chunk (decompressed into `self.decompressed` when
    /// compressed), CRC checked when asked; `Err((reason, messages))`.
    fn open_chunk<'s>(
        &'s mut self,
        header: &ChunkHeader<'_>,
        data: &'s [u8],
    ) -> Result<&'s [u8], (String, Option<u64>)> {
        let records: &[u8] = if header.compression.is_empty() {
            if data.len() as u64 != header.uncompressed_size {
                return Err((
                    format!(
                        "uncompressed chunk holds {} bytes, its header declares {}",
                        data.len(),
                        header.uncompressed_size
                    ),
                    None,
                ));
            }
            data
        } else {
            self.decompress(header, data).map_err(|r| (r, None))?;
            &self.decompressed
        };
        if self.verify_chunk_crcs && header.uncompressed_crc != 0 {
            let computed = crc32fast::hash(records);
            if computed != header.uncompressed_crc {
                return Err((
                    format!(
                        "CRC mismatch (stored {:08x}, computed {computed:08x})",
                        header.uncompressed_crc
                    ),
                    count_messages(records),
                ));
            }
        }
        Ok(records)
    }

    /// Whether a valid record starts at `pos`: see the module docs. A chunk
    /// must decompress and, when it has one, match its CRC.
    fn holds_at(&mut self, file: &[u8], pos: usize, chunked: bool) -> bool {
        let Some(&opcode) = file.get(pos) else {
            return false;
        };
        // Cheap tests first: this runs at every byte of a damaged stretch.
        if !is_known_opcode(opcode) || opcode == op::HEADER || (chunked && opcode == op::MESSAGE) {
            return false;
        }
        let Ok((_, body)) = frame_at(file, pos) else {
            return false;
        };
        if check_structure(opcode, body).is_err()
            || !next_fits(file, pos + RECORD_PREFIX_BYTES + body.len())
        {
            return false;
        }
        if opcode == op::FOOTER {
            let end = pos + RECORD_PREFIX_BYTES + body.len();
            return file.get(end..) == Some(mcap::MAGIC);
        }
        if opcode == op::ATTACHMENT {
            return parse_attachment(body, true).is_ok();
        }
        if opcode == op::CHUNK {
            let verify = std::mem::replace(&mut self.verify_chunk_crcs, true);
            let ok = match parse_chunk(body) {
                Ok((header, data)) => self.open_chunk(&header, data).is_ok(),
                Err(_) => false,
            };
            self.verify_chunk_crcs = verify;
            return ok;
        }
        true
    }

    /// Where to resume after a bad record at `from`: the first offset past
    /// it where a record holds, searched up to the next chunk the summary
    /// lists (which is taken when nothing holds before it).
    fn resync(
        &mut self,
        file: &[u8],
        from: usize,
        summary: Option<&Summary>,
        chunked: bool,
    ) -> Option<(usize, Resync)> {
        let listed = summary.and_then(|s| {
            s.chunks
                .iter()
                .filter_map(|c| usize::try_from(c.start).ok())
                .chain(usize::try_from(s.summary_start).ok())
                .filter(|&c| c > from && c < file.len())
                .min()
        });
        let limit = listed.unwrap_or(file.len());
        for q in from + 1..limit {
            if self.holds_at(file, q, chunked) {
                return Some((q, Resync::Scan));
            }
        }
        listed.map(|c| (c, Resync::ChunkIndex))
    }

    /// Messages in the chunks the summary lists within `start..end`.
    fn lost_in(file: &[u8], summary: Option<&Summary>, start: u64, end: u64) -> Option<u64> {
        let summary = summary?;
        let mut total = 0u64;
        let mut any = false;
        for chunk in summary
            .chunks
            .iter()
            .filter(|c| c.start >= start && c.start < end)
        {
            total = total.checked_add(indexed_message_count(file, chunk)?)?;
            any = true;
        }
        any.then_some(total)
    }

    /// Checks the record at `pos`: `Ok((opcode, body))` when it can be
    /// read, `Err` naming why not.
    fn accept(file: &[u8], pos: usize) -> Result<(u8, &[u8]), Rejected> {
        let opcode = file[pos];
        let length = read_u64(file, pos + 1).unwrap_or(u64::MAX);
        let reject = |reason: String, past_end: bool| Rejected {
            opcode,
            length,
            reason,
            past_end,
        };
        let (_, body) = frame_at(file, pos).map_err(|needed| {
            reject(
                format!(
                    "the record needs {needed} bytes, {} remain in the file",
                    file.len() - pos
                ),
                true,
            )
        })?;
        check_structure(opcode, body).map_err(|r| reject(r, false))?;
        // Messages and private records have no structure to check their
        // length against: the record after them must fit.
        let end = pos + RECORD_PREFIX_BYTES + body.len();
        if (opcode == op::MESSAGE || opcode >= FIRST_PRIVATE_OPCODE) && !next_fits(file, end) {
            return Err(reject(
                format!("no valid record follows it at byte {end}"),
                false,
            ));
        }
        Ok((opcode, body))
    }

    /// Scans `file` (a whole MCAP file) from start to end.
    pub fn scan(
        &mut self,
        file: &[u8],
        visitor: &mut impl RecordVisitor,
    ) -> Result<ScanOutcome, StartError> {
        if file.is_empty() {
            return Err(StartError::Empty);
        }
        if !file.starts_with(mcap::MAGIC) {
            return Err(StartError::NotMcap);
        }
        let mut outcome = ScanOutcome::default();
        let summary_read = read_summary(file);
        if let SummaryRead::Damaged(reason) = &summary_read {
            outcome.note(Damage::BadSummary {
                reason: reason.clone(),
            });
        }
        let summary = summary_read.readable();
        if let Some(s) = summary {
            // Definitions first, so that messages whose chunk of
            // definitions is damaged can still be told apart.
            for schema in &s.schemas {
                visitor.schema(schema.id, &schema.name, &schema.encoding, &schema.data);
            }
            for channel in &s.channels {
                visitor.channel(channel);
            }
        }
        let data_end = summary.map_or(file.len(), |s| s.summary_start as usize);
        let mut chunked = summary.is_some_and(|s| !s.chunks.is_empty());
        let mut pos = mcap::MAGIC.len();
        let mut in_summary = false;
        // A skipped chunk whose message count its MessageIndex records,
        // which follow it, can still tell.
        let mut counting_lost: Option<usize> = None;
        while pos < file.len() {
            if pos >= data_end {
                in_summary = true;
            }
            let offset = pos as u64;
            let (opcode, body) = match Self::accept(file, pos) {
                Ok(record) => record,
                // The summary was read with bounds and its CRC or structure
                // held (read_summary checked the footer and end magic too).
                Err(_) if in_summary && summary.is_some() => {
                    outcome.finished = true;
                    return Ok(outcome);
                }
                Err(rejected) => {
                    match self.reject(file, pos, rejected, summary, chunked, visitor, &mut outcome)
                    {
                        Some(next) => {
                            pos = next;
                            continue;
                        }
                        None => return Ok(outcome),
                    }
                }
            };
            pos += RECORD_PREFIX_BYTES + body.len();
            if opcode != op::MESSAGE_INDEX {
                counting_lost = None;
            }
            match opcode {
                op::FOOTER => {
                    if file.get(pos..) == Some(mcap::MAGIC) {
                        outcome.finished = true;
                        return Ok(outcome);
                    }
                    if file.get(pos..pos + mcap::MAGIC.len()) == Some(mcap::MAGIC) {
                        // Another recording appended after this one: the
                        // first is finished; what follows is not read.
                        outcome.finished = true;
                        return Ok(outcome);
                    }
                    outcome.note(Damage::BadEndMagic { offset });
                }
                op::DATA_END => in_summary = true,
                // The summary repeats schemas and channels already seen.
                _ if in_summary => {}
                op::MESSAGE_INDEX => {
                    if let Some(i) = counting_lost
                        && let Some(Damage::BadChunk { messages_lost, .. }) =
                            outcome.damage.get_mut(i)
                    {
                        *messages_lost = Some(
                            messages_lost.unwrap_or(0) + message_index_entries(body).unwrap_or(0),
                        );
                    }
                }
                op::CHUNK if self.skip_chunks => {
                    outcome.chunks += 1;
                    chunked = true;
                }
                op::ATTACHMENT => match parse_attachment(body, true) {
                    Ok(a) => {
                        if visitor.attachment(&a).is_break() {
                            outcome.stopped = true;
                            return Ok(outcome);
                        }
                    }
                    Err(reason) => outcome.note(Damage::BadRecord {
                        offset,
                        opcode,
                        reason,
                    }),
                },
                op::CHUNK => {
                    outcome.chunks += 1;
                    chunked = true;
                    let damage_before = outcome.damage.len();
                    if self
                        .scan_chunk(body, offset, visitor, &mut outcome)
                        .is_break()
                    {
                        outcome.stopped = true;
                        return Ok(outcome);
                    }
                    if matches!(
                        outcome.damage.get(damage_before),
                        Some(Damage::BadChunk {
                            messages_lost: None,
                            ..
                        })
                    ) {
                        counting_lost = Some(damage_before);
                    }
                }
                op::METADATA => match mcap::parse_record(opcode, body) {
                    Ok(Record::Metadata(m)) => visitor.metadata(&m),
                    Ok(_) => {}
                    Err(e) => outcome.note(Damage::BadRecord {
                        offset,
                        opcode,
                        reason: e.to_string(),
                    }),
                },
                _ => {
                    if visit_record(visitor, opcode, body, offset, &mut outcome).is_break() {
                        outcome.stopped = true;
                        return Ok(outcome);
                    }
                }
            }
        }
        outcome.note(Damage::Unfinished {
            file_len: file.len() as u64,
        });
        Ok(outcome)
    }

    /// Deals with a record [`Self::accept`] refused at `pos`: reads a
    /// chunk by its header when only its length field is wrong, reads what
    /// a cut chunk holds, or resynchronises. Returns where to go on, or
    /// `None` when the scan is over.
    #[allow(clippy::too_many_arguments)]
    fn reject(
        &mut self,
        file: &[u8],
        pos: usize,
        rejected: Rejected,
        summary: Option<&Summary>,
        chunked: bool,
        visitor: &mut impl RecordVisitor,
        outcome: &mut ScanOutcome,
    ) -> Option<usize> {
        let offset = pos as u64;
        let after_prefix = file.get(pos + RECORD_PREFIX_BYTES..).unwrap_or_default();
        if rejected.opcode == op::CHUNK
            && let Some((header, data)) = chunk_header(after_prefix)
        {
            let header_bytes = (after_prefix.len() - data.len()) as u64;
            let implied = header_bytes.saturating_add(header.compressed_size);
            // A placeholder left by a writer that never came back to it
            // (mcap's seeking writer, killed), or a length that agrees
            // with the header: a chunk cut by the end of the file.
            let placeholder = rejected.length == u64::MAX && header.compressed_size == u64::MAX;
            if rejected.past_end && (placeholder || implied == rejected.length) {
                let salvaged = self.salvage_cut_chunk(&header, data, offset, visitor, outcome);
                outcome.note(Damage::Truncated {
                    record_offset: offset,
                    record_bytes: rejected.length.saturating_add(RECORD_PREFIX_BYTES as u64),
                    file_len: file.len() as u64,
                    salvaged_messages: salvaged,
                });
                return None;
            }
            // Only the length field is wrong: the header says where the
            // chunk ends, and the chunk read so holds (CRC included).
            let end = (implied as usize).checked_add(pos + RECORD_PREFIX_BYTES);
            if implied != rejected.length
                && let Some(end) = end.filter(|&e| e <= file.len() && next_fits(file, e))
            {
                let body = &file[pos + RECORD_PREFIX_BYTES..end];
                let verify = std::mem::replace(&mut self.verify_chunk_crcs, true);
                let holds = parse_chunk(body)
                    .is_ok_and(|(header, data)| self.open_chunk(&header, data).is_ok());
                self.verify_chunk_crcs = verify;
                if holds {
                    outcome.note(Damage::BadRecord {
                        offset,
                        opcode: op::CHUNK,
                        reason: format!(
                            "record length {} disagrees with the chunk header ({implied}); read by the header",
                            rejected.length
                        ),
                    });
                    outcome.chunks += 1;
                    if self.scan_chunk(body, offset, visitor, outcome).is_break() {
                        outcome.stopped = true;
                        return None;
                    }
                    return Some(end);
                }
            }
        }
        match self.resync(file, pos, summary, chunked) {
            Some((resume, via)) => {
                outcome.note(Damage::BadLength {
                    offset,
                    opcode: rejected.opcode,
                    length: rejected.length,
                    reason: rejected.reason,
                    resumed_at: Some(resume as u64),
                    via: Some(via),
                    messages_lost: Self::lost_in(file, summary, offset, resume as u64),
                });
                Some(resume)
            }
            None if rejected.past_end => {
                outcome.note(Damage::Truncated {
                    record_offset: offset,
                    record_bytes: rejected.length.saturating_add(RECORD_PREFIX_BYTES as u64),
                    file_len: file.len() as u64,
                    salvaged_messages: 0,
                });
                None
            }
            None => {
                outcome.note(Damage::BadLength {
                    offset,
                    opcode: rejected.opcode,
                    length: rejected.length,
                    reason: rejected.reason,
                    resumed_at: None,
                    via: None,
                    messages_lost: Self::lost_in(file, summary, offset, file.len() as u64),
                });
                None
            }
        }
    }

    /// Reads the complete records at the start of a chunk cut by the end
    /// of the file (no CRC can be checked: it covers the whole chunk).
    /// Returns the messages read.
    fn salvage_cut_chunk(
        &mut self,
        header: &ChunkHeader<'_>,
        data: &[u8],
        offset: u64,
        visitor: &mut impl RecordVisitor,
        outcome: &mut ScanOutcome,
    ) -> u64 {
        let declared = header.uncompressed_size.min(MAX_CHUNK_UNCOMPRESSED_BYTES);
        let Ok(bound) = expansion_bound(header.compression, data).or_else(|e| {
            // A zstd frame cut short fails the walk: bound it by its
            // blocks' maximum instead.
            if header.compression == "zstd" {
                Ok((data.len() as u64 / 4 + 1).saturating_mul(ZSTD_MAX_BLOCK_BYTES))
            } else {
                Err(e)
            }
        }) else {
            return 0;
        };
        let cap = declared.min(bound) as usize;
        let records: &[u8] = match header.compression {
            "" => &data[..cap.min(data.len())],
            "lz4" => {
                if reserve(&mut self.decompressed, cap).is_err() {
                    return 0;
                }
                crate::lz4_frame::decode_prefix(data, cap, &mut self.decompressed);
                &self.decompressed
            }
            "zstd" => {
                if reserve(&mut self.decompressed, cap).is_err() {
                    return 0;
                }
                let Ok(mut decoder) = zstd::stream::read::Decoder::with_buffer(data) else {
                    return 0;
                };
                if decoder.window_log_max(ZSTD_WINDOW_LOG_MAX).is_err() {
                    return 0;
                }
                // Reads until the data runs out; what came before stays.
                let _ = decoder.take(cap as u64).read_to_end(&mut self.decompressed);
                &self.decompressed
            }
            _ => return 0,
        };
        let before = outcome.messages;
        let mut pos = 0;
        while let Ok((opcode, body)) = frame_at(records, pos) {
            pos += RECORD_PREFIX_BYTES + body.len();
            if visit_record(visitor, opcode, body, offset, outcome).is_break() {
                outcome.stopped = true;
                break;
            }
        }
        outcome.messages - before
    }

    fn scan_chunk(
        &mut self,
        body: &[u8],
        offset: u64,
        visitor: &mut impl RecordVisitor,
        outcome: &mut ScanOutcome,
    ) -> ControlFlow<()> {
        let (header, data) = match parse_chunk(body) {
            Ok(chunk) => chunk,
            Err(reason) => {
                outcome.note(Damage::BadChunk {
                    offset,
                    reason: format!("unreadable chunk header: {reason}"),
                    messages_lost: None,
                });
                return ControlFlow::Continue(());
            }
        };
        // Borrow juggling: the records may live in `self.decompressed`,
        // and the loop below needs `self` no more.
        let records = match self.open_chunk(&header, data) {
            Ok(records) => records,
            Err((reason, messages_lost)) => {
                outcome.note(Damage::BadChunk {
                    offset,
                    reason,
                    messages_lost,
                });
                return ControlFlow::Continue(());
            }
        };
        let mut pos = 0;
        while pos < records.len() {
            let (opcode, body) = match frame_at(records, pos) {
                Ok(frame) => frame,
                Err(needed) => {
                    outcome.note(Damage::BadChunk {
                        offset,
                        reason: format!(
                            "a record at byte {pos} of the chunk needs {needed} bytes, {} remain",
                            records.len() - pos
                        ),
                        messages_lost: None,
                    });
                    return ControlFlow::Continue(());
                }
            };
            pos += RECORD_PREFIX_BYTES + body.len();
            visit_record(visitor, opcode, body, offset, outcome)?;
        }
        ControlFlow::Continue(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use std::io::Write;

    #[test]
    fn zstd_bound_reads_the_declared_content_size() {
        let data = vec![7u8; 300_000];
        let mut compressed = Vec::new();
        let mut encoder = zstd::stream::write::Encoder::new(&mut compressed, 3).unwrap();
        encoder
            .set_pledged_src_size(Some(data.len() as u64))
            .unwrap();
        encoder.include_contentsize(true).unwrap();
        encoder.write_all(&data).unwrap();
        encoder.finish().unwrap();
        assert_eq!(zstd_content_bound(&compressed).unwrap(), data.len() as u64);
        // Without a declared size: at most one full block per block.
        let streamed = zstd::bulk::compress(&data, 3).unwrap();
        let bound = zstd_content_bound(&streamed).unwrap();
        assert!(bound >= data.len() as u64, "{bound}");
        // Cut frames and other data are refused.
        assert!(zstd_content_bound(&compressed[..compressed.len() - 1]).is_err());
        assert!(zstd_content_bound(b"not zstd at all").is_err());
    }

    #[test]
    fn every_record_type_checks_its_own_length() {
        assert!(check_structure(op::DATA_END, &[0; 4]).is_ok());
        assert!(check_structure(op::DATA_END, &[0; 5]).is_err());
        assert!(check_structure(op::FOOTER, &[0; 19]).is_err());
        assert!(check_structure(op::MESSAGE, &[0; 21]).is_err());
        assert!(check_structure(op::MESSAGE, &[0; 22]).is_ok());
        assert!(check_structure(0x00, &[]).is_err());
        assert!(check_structure(0x42, &[]).is_err());
        assert!(check_structure(0x80, &[1, 2, 3]).is_ok());
        // A message index of one entry, then one stray byte.
        let mut index = vec![1, 0, 16, 0, 0, 0];
        index.extend([0u8; 16]);
        assert!(check_structure(op::MESSAGE_INDEX, &index).is_ok());
        index.push(0);
        assert!(check_structure(op::MESSAGE_INDEX, &index).is_err());
    }
}
