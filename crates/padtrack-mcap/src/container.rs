//! A forward scan over the records of an MCAP file held in memory (usually
//! a memory map), tolerant of damage.
//!
//! The mcap crate parses every record ([`mcap::parse_record`]); this module
//! only frames them (opcode `u8`, length `u64` LE, body) and decompresses
//! chunks into one reused buffer, for two reasons the crate's readers do
//! not cover:
//! - damage is local: a chunk that fails to decompress or fails its CRC is
//!   reported and skipped, and the scan goes on with the next record; a file
//!   cut mid-record yields everything before the cut;
//! - messages are lent straight out of the mapped file or the decompression
//!   buffer, with no copy and no allocation per chunk (replay reads about
//!   1.3 MB of pixels per frame, so copies show in the frame rate).
//!
//! Tests check it against [`mcap::MessageStream`] on intact files.

use std::borrow::Cow;
use std::fmt;
use std::ops::ControlFlow;

use mcap::records::{self, Record, op};

/// Bytes before each record's body: opcode (1) and body length (8).
const RECORD_PREFIX_BYTES: usize = 9;
/// Fixed part of a Message record body: channel id (2), sequence (4),
/// log time (8), publish time (8).
const MESSAGE_HEADER_BYTES: usize = 22;
/// Largest decompressed chunk accepted, in bytes (a hostile header could
/// otherwise ask for any allocation).
pub const MAX_CHUNK_UNCOMPRESSED_BYTES: u64 = 1 << 31;

/// One message, lent from the file or from the decompressed chunk.
#[derive(Debug, Clone, Copy)]
pub struct RawMessage<'a> {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
    /// Byte offset in the file of the record (or of its chunk).
    pub file_offset: u64,
}

/// What the scan found wrong; the scan goes on past everything but a
/// truncation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Damage {
    /// The file ends inside a record: written up to a crash or cut short.
    Truncated {
        record_offset: u64,
        record_bytes: u64,
        file_len: u64,
    },
    /// The data ends cleanly on a record boundary but there is no footer:
    /// the writer never finished (no summary or indexes).
    Unfinished { file_len: u64 },
    /// A chunk whose content could not be trusted: skipped whole.
    BadChunk {
        offset: u64,
        reason: String,
        /// Message records inside it, where they could still be counted.
        messages_lost: Option<u64>,
    },
    /// A record that could not be parsed.
    BadRecord {
        offset: u64,
        opcode: u8,
        reason: String,
    },
    /// The footer is not followed by the closing magic bytes.
    BadEndMagic { offset: u64 },
}

impl fmt::Display for Damage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Damage::Truncated {
                record_offset,
                record_bytes,
                file_len,
            } => write!(
                f,
                "file truncated: the record at byte {record_offset} needs {record_bytes} bytes but the file ends at byte {file_len} (everything before it was read)"
            ),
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
            Damage::BadEndMagic { offset } => {
                write!(f, "no MCAP end magic after the footer at byte {offset}")
            }
        }
    }
}

/// An attachment record, lent from the file.
#[derive(Debug, Clone, Copy)]
pub struct AttachmentRef<'a> {
    pub log_time: u64,
    pub create_time: u64,
    pub name: &'a str,
    pub media_type: &'a str,
    pub data: &'a [u8],
}

/// Parses an Attachment record body (log time, create time, name, media
/// type, `u64` data length, data, CRC), checking every length.
fn parse_attachment(body: &[u8]) -> Option<AttachmentRef<'_>> {
    let mut pos = 0usize;
    let mut take = |n: usize| -> Option<&[u8]> {
        let end = pos.checked_add(n)?;
        let slice = body.get(pos..end)?;
        pos = end;
        Some(slice)
    };
    let u64_at = |b: &[u8]| -> Option<u64> { Some(u64::from_le_bytes(b.try_into().ok()?)) };
    let log_time = u64_at(take(8)?)?;
    let create_time = u64_at(take(8)?)?;
    let name_len = u32::from_le_bytes(take(4)?.try_into().ok()?) as usize;
    let name = std::str::from_utf8(take(name_len)?).ok()?;
    let media_len = u32::from_le_bytes(take(4)?.try_into().ok()?) as usize;
    let media_type = std::str::from_utf8(take(media_len)?).ok()?;
    let data_len = usize::try_from(u64_at(take(8)?)?).ok()?;
    let data = take(data_len)?;
    Some(AttachmentRef {
        log_time,
        create_time,
        name,
        media_type,
        data,
    })
}

/// Records handed out by [`Scanner::scan`].
pub trait RecordVisitor {
    fn schema(&mut self, _id: u16, _name: &str, _encoding: &str, _data: &[u8]) {}
    fn channel(&mut self, _channel: &records::Channel) {}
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
    Empty,
    NotMcap,
}

/// How a scan ended.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ScanOutcome {
    pub damage: Vec<Damage>,
    /// Footer and end magic seen: the writer finished the file.
    pub finished: bool,
    /// The visitor asked to stop.
    pub stopped: bool,
    pub chunks: u64,
    pub messages: u64,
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

/// The little-endian u64 at `at`, if the bytes hold one there.
pub(crate) fn read_u64(bytes: &[u8], at: usize) -> Option<u64> {
    let b: [u8; 8] = bytes.get(at..at.checked_add(8)?)?.try_into().ok()?;
    Some(u64::from_le_bytes(b))
}

/// Splits the record at `pos`: `Ok((opcode, body))`, or `Err(needed)` with
/// the bytes the record claims when it runs past the end of `bytes`.
fn frame_at(bytes: &[u8], pos: usize) -> Result<(u8, &[u8]), u64> {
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

/// Handles a record that may appear both at top level and inside chunks.
fn visit_record(
    visitor: &mut impl RecordVisitor,
    opcode: u8,
    body: &[u8],
    offset: u64,
    outcome: &mut ScanOutcome,
) -> ControlFlow<()> {
    match opcode {
        op::MESSAGE => match parse_message(body, offset) {
            Some(message) => {
                outcome.messages += 1;
                return visitor.message(&message);
            }
            None => outcome.damage.push(Damage::BadRecord {
                offset,
                opcode,
                reason: format!("message record of {} bytes is too short", body.len()),
            }),
        },
        op::SCHEMA | op::CHANNEL => match mcap::parse_record(opcode, body) {
            Ok(Record::Schema { header, data }) => {
                visitor.schema(header.id, &header.name, &header.encoding, &data)
            }
            Ok(Record::Channel(channel)) => visitor.channel(&channel),
            Ok(_) => {}
            Err(e) => outcome.damage.push(Damage::BadRecord {
                offset,
                opcode,
                reason: e.to_string(),
            }),
        },
        _ => {}
    }
    ControlFlow::Continue(())
}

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

impl Scanner {
    pub fn new() -> Self {
        Self::default()
    }

    /// Decompresses a chunk's records into `self.decompressed`; returns an
    /// error message for the damage report.
    fn decompress(&mut self, header: &records::ChunkHeader, data: &[u8]) -> Result<(), String> {
        let size = header.uncompressed_size;
        if size > MAX_CHUNK_UNCOMPRESSED_BYTES {
            return Err(format!(
                "declares {size} uncompressed bytes (limit {MAX_CHUNK_UNCOMPRESSED_BYTES})"
            ));
        }
        let size = size as usize;
        match header.compression.as_str() {
            "zstd" => {
                let decoder = match &mut self.zstd {
                    Some(d) => d,
                    None => self.zstd.insert(
                        zstd::bulk::Decompressor::new()
                            .map_err(|e| format!("cannot start zstd: {e}"))?,
                    ),
                };
                self.decompressed.clear();
                self.decompressed.reserve(size);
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
        let mut pos = mcap::MAGIC.len();
        let mut in_summary = false;
        while pos < file.len() {
            let offset = pos as u64;
            let (opcode, body) = match frame_at(file, pos) {
                Ok(frame) => frame,
                Err(needed) => {
                    outcome.damage.push(Damage::Truncated {
                        record_offset: offset,
                        record_bytes: needed,
                        file_len: file.len() as u64,
                    });
                    return Ok(outcome);
                }
            };
            pos += RECORD_PREFIX_BYTES + body.len();
            match opcode {
                op::FOOTER => {
                    if file.get(pos..pos + mcap::MAGIC.len()) == Some(mcap::MAGIC) {
                        outcome.finished = true;
                    } else {
                        outcome.damage.push(Damage::BadEndMagic { offset });
                    }
                    return Ok(outcome);
                }
                op::DATA_END => in_summary = true,
                // The summary repeats schemas and channels already seen.
                _ if in_summary => {}
                op::CHUNK if self.skip_chunks => outcome.chunks += 1,
                op::ATTACHMENT => match parse_attachment(body) {
                    Some(a) => {
                        if visitor.attachment(&a).is_break() {
                            outcome.stopped = true;
                            return Ok(outcome);
                        }
                    }
                    None => outcome.damage.push(Damage::BadRecord {
                        offset,
                        opcode,
                        reason: "attachment lengths run past the record".into(),
                    }),
                },
                op::CHUNK => {
                    outcome.chunks += 1;
                    if self
                        .scan_chunk(body, offset, visitor, &mut outcome)
                        .is_break()
                    {
                        outcome.stopped = true;
                        return Ok(outcome);
                    }
                }
                op::METADATA => match mcap::parse_record(opcode, body) {
                    Ok(Record::Metadata(m)) => visitor.metadata(&m),
                    Ok(_) => {}
                    Err(e) => outcome.damage.push(Damage::BadRecord {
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
        outcome.damage.push(Damage::Unfinished {
            file_len: file.len() as u64,
        });
        Ok(outcome)
    }

    fn scan_chunk(
        &mut self,
        body: &[u8],
        offset: u64,
        visitor: &mut impl RecordVisitor,
        outcome: &mut ScanOutcome,
    ) -> ControlFlow<()> {
        let (header, data) = match mcap::parse_record(op::CHUNK, body) {
            Ok(Record::Chunk { header, data }) => (header, data),
            Ok(_) => return ControlFlow::Continue(()),
            Err(e) => {
                outcome.damage.push(Damage::BadChunk {
                    offset,
                    reason: format!("unreadable chunk header: {e}"),
                    messages_lost: None,
                });
                return ControlFlow::Continue(());
            }
        };
        let data: &[u8] = match &data {
            Cow::Borrowed(d) => d,
            Cow::Owned(d) => d.as_slice(),
        };
        let records: &[u8] = if header.compression.is_empty() {
            if data.len() as u64 != header.uncompressed_size {
                outcome.damage.push(Damage::BadChunk {
                    offset,
                    reason: format!(
                        "uncompressed chunk holds {} bytes, its header declares {}",
                        data.len(),
                        header.uncompressed_size
                    ),
                    messages_lost: None,
                });
                return ControlFlow::Continue(());
            }
            data
        } else {
            if let Err(reason) = self.decompress(&header, data) {
                outcome.damage.push(Damage::BadChunk {
                    offset,
                    reason,
                    messages_lost: None,
                });
                return ControlFlow::Continue(());
            }
            &self.decompressed
        };
        if self.verify_chunk_crcs && header.uncompressed_crc != 0 {
            let computed = crc32fast::hash(records);
            if computed != header.uncompressed_crc {
                outcome.damage.push(Damage::BadChunk {
                    offset,
                    reason: format!(
                        "CRC mismatch (stored {:08x}, computed {computed:08x})",
                        header.uncompressed_crc
                    ),
                    messages_lost: count_messages(records),
                });
                return ControlFlow::Continue(());
            }
        }
        let mut pos = 0;
        while pos < records.len() {
            let (opcode, body) = match frame_at(records, pos) {
                Ok(frame) => frame,
                Err(needed) => {
                    outcome.damage.push(Damage::BadChunk {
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
