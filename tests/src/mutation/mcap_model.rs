//! An MCAP file as a list of records, for mutations that know the layout:
//! record and field lengths, chunk headers, duplicated and reordered
//! records, decompression bombs.
//!
//! Record framing (MCAP spec): opcode `u8`, body length `u64` LE, body.
//! A chunk's body is message start and end time (`u64` each), uncompressed
//! size (`u64`), uncompressed CRC-32 (`u32`, 0 = none), compression
//! (string: `u32` length + bytes), then the compressed records with a
//! `u64` length prefix. [`length_fields`] knows where every length, size
//! and offset field of every record type lies.
//!
//! Parsing is only ever applied to seeds this crate wrote, so it may be
//! strict; serialising re-compresses chunks with their own compression and
//! recomputes their size and CRC (unless a mutation says otherwise), so a
//! mutation inside a chunk reaches the records instead of stopping at the
//! chunk's CRC.

use std::io::{Read, Write};

/// Bytes before each record's body: opcode and length.
pub const RECORD_PREFIX_BYTES: usize = 9;
/// MCAP magic at both ends of a file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// MCAP opcodes.
pub mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const ATTACHMENT: u8 = 0x09;
    pub const ATTACHMENT_INDEX: u8 = 0x0A;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// One record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Record {
    pub op: u8,
    pub body: Vec<u8>,
}

/// A chunk with its records decompressed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Chunk {
    pub start_time: u64,
    pub end_time: u64,
    pub compression: String,
    /// Whether the writer stored a CRC (it is recomputed when serialising).
    pub has_crc: bool,
    pub records: Vec<Record>,
    /// Replaces the serialised inner records (a mutation of their bytes).
    pub raw_records: Option<Vec<u8>>,
    /// Replaces the compressed data (a bomb); with its declared size.
    pub raw_compressed: Option<(Vec<u8>, u64)>,
}

/// A top-level item.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Item {
    Record(Record),
    Chunk(Chunk),
}

/// A whole file: the records between the two magics.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Model {
    pub items: Vec<Item>,
    /// Whether the file ended with the closing magic.
    pub end_magic: bool,
}

/// Where a serialised top-level record landed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Placed {
    pub op: u8,
    /// Offset of the opcode byte.
    pub offset: usize,
    pub body_len: usize,
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

/// Splits concatenated records.
pub fn split_records(bytes: &[u8]) -> Option<Vec<Record>> {
    let mut out = Vec::new();
    let mut pos = 0;
    while pos < bytes.len() {
        let op = *bytes.get(pos)?;
        let len = usize::try_from(u64_at(bytes, pos + 1)?).ok()?;
        let start = pos + RECORD_PREFIX_BYTES;
        let body = bytes.get(start..start.checked_add(len)?)?.to_vec();
        out.push(Record { op, body });
        pos = start + len;
    }
    Some(out)
}

/// Concatenates records.
pub fn join_records(records: &[Record]) -> Vec<u8> {
    let mut out = Vec::new();
    for r in records {
        out.push(r.op);
        out.extend_from_slice(&(r.body.len() as u64).to_le_bytes());
        out.extend_from_slice(&r.body);
    }
    out
}

/// Compresses chunk records as `compression` ("", "zstd", "lz4").
pub fn compress(compression: &str, data: &[u8]) -> Vec<u8> {
    match compression {
        "zstd" => zstd::bulk::compress(data, 3).unwrap_or_default(),
        "lz4" => {
            let mut out = Vec::new();
            let encoder = lz4::EncoderBuilder::new().level(1).build(&mut out);
            if let Ok(mut e) = encoder {
                let ok = e.write_all(data).is_ok();
                let (_, result) = e.finish();
                if !(ok && result.is_ok()) {
                    return Vec::new();
                }
            }
            out
        }
        _ => data.to_vec(),
    }
}

/// Decompresses chunk records.
pub fn decompress(compression: &str, data: &[u8], size: u64) -> Option<Vec<u8>> {
    match compression {
        "zstd" => zstd::bulk::decompress(data, usize::try_from(size).ok()?).ok(),
        "lz4" => {
            let mut out = Vec::new();
            lz4::Decoder::new(data).ok()?.read_to_end(&mut out).ok()?;
            Some(out)
        }
        "" => Some(data.to_vec()),
        _ => None,
    }
}

impl Model {
    /// Parses a file this crate wrote.
    pub fn parse(file: &[u8]) -> Option<Model> {
        let inner = file.strip_prefix(MAGIC)?;
        let (inner, end_magic) = match inner.strip_suffix(MAGIC) {
            Some(i) => (i, true),
            None => (inner, false),
        };
        let mut items = Vec::new();
        for record in split_records(inner)? {
            if record.op == op::CHUNK {
                items.push(Item::Chunk(parse_chunk(&record.body)?));
            } else {
                items.push(Item::Record(record));
            }
        }
        Some(Model { items, end_magic })
    }

    /// Serialises, returning the bytes and where each top-level record is.
    pub fn serialise(&self) -> (Vec<u8>, Vec<Placed>) {
        let mut out = MAGIC.to_vec();
        let mut placed = Vec::new();
        for item in &self.items {
            let (op, body) = match item {
                Item::Record(r) => (r.op, r.body.clone()),
                Item::Chunk(c) => (op::CHUNK, chunk_body(c)),
            };
            placed.push(Placed {
                op,
                offset: out.len(),
                body_len: body.len(),
            });
            out.push(op);
            out.extend_from_slice(&(body.len() as u64).to_le_bytes());
            out.extend_from_slice(&body);
        }
        if self.end_magic {
            out.extend_from_slice(MAGIC);
        }
        (out, placed)
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        self.serialise().0
    }

    /// Indices of the chunks.
    pub fn chunk_indices(&self) -> Vec<usize> {
        (0..self.items.len())
            .filter(|&i| matches!(self.items[i], Item::Chunk(_)))
            .collect()
    }

    /// Every record, top-level or inside a chunk: (item, inner index).
    pub fn record_paths(&self) -> Vec<(usize, Option<usize>)> {
        let mut out = Vec::new();
        for (i, item) in self.items.iter().enumerate() {
            match item {
                Item::Record(_) => out.push((i, None)),
                Item::Chunk(c) => out.extend((0..c.records.len()).map(|j| (i, Some(j)))),
            }
        }
        out
    }

    /// The record at a path from [`Model::record_paths`].
    pub fn record_mut(&mut self, path: (usize, Option<usize>)) -> Option<&mut Record> {
        match (self.items.get_mut(path.0)?, path.1) {
            (Item::Record(r), None) => Some(r),
            (Item::Chunk(c), Some(j)) => c.records.get_mut(j),
            _ => None,
        }
    }

    /// Schema name of each channel id (from Schema and Channel records
    /// anywhere in the file).
    pub fn channel_schemas(&self) -> std::collections::BTreeMap<u16, String> {
        let mut schemas = std::collections::BTreeMap::new();
        let mut channels = Vec::new();
        let mut visit = |r: &Record| match r.op {
            op::SCHEMA => {
                if let (Some(id), Some(name)) = (
                    r.body.get(0..2),
                    string_at(&r.body, 2).map(|(s, _)| s.to_owned()),
                ) {
                    schemas.insert(u16::from_le_bytes([id[0], id[1]]), name);
                }
            }
            op::CHANNEL => {
                if let (Some(id), Some(schema)) = (r.body.get(0..2), r.body.get(2..4)) {
                    channels.push((
                        u16::from_le_bytes([id[0], id[1]]),
                        u16::from_le_bytes([schema[0], schema[1]]),
                    ));
                }
            }
            _ => {}
        };
        for item in &self.items {
            match item {
                Item::Record(r) => visit(r),
                Item::Chunk(c) => c.records.iter().for_each(&mut visit),
            }
        }
        channels
            .into_iter()
            .filter_map(|(c, s)| Some((c, schemas.get(&s)?.clone())))
            .collect()
    }
}

fn string_at(b: &[u8], at: usize) -> Option<(&str, usize)> {
    let len = u32_at(b, at)? as usize;
    let s = std::str::from_utf8(b.get(at + 4..at + 4 + len)?).ok()?;
    Some((s, at + 4 + len))
}

fn parse_chunk(body: &[u8]) -> Option<Chunk> {
    let start_time = u64_at(body, 0)?;
    let end_time = u64_at(body, 8)?;
    let size = u64_at(body, 16)?;
    let crc = u32_at(body, 24)?;
    let (compression, at) = string_at(body, 28)?;
    let len = usize::try_from(u64_at(body, at)?).ok()?;
    let data = body.get(at + 8..at + 8 + len)?;
    let records = split_records(&decompress(compression, data, size)?)?;
    Some(Chunk {
        start_time,
        end_time,
        compression: compression.to_owned(),
        has_crc: crc != 0,
        records,
        raw_records: None,
        raw_compressed: None,
    })
}

/// Builds a chunk body: header fields, then the compressed records.
pub fn chunk_body(c: &Chunk) -> Vec<u8> {
    let inner = c
        .raw_records
        .clone()
        .unwrap_or_else(|| join_records(&c.records));
    let (data, size, crc) = match &c.raw_compressed {
        Some((data, size)) => (data.clone(), *size, 0),
        None => (
            compress(&c.compression, &inner),
            inner.len() as u64,
            if c.has_crc {
                crc32fast::hash(&inner)
            } else {
                0
            },
        ),
    };
    let mut out = Vec::with_capacity(data.len() + 64);
    out.extend_from_slice(&c.start_time.to_le_bytes());
    out.extend_from_slice(&c.end_time.to_le_bytes());
    out.extend_from_slice(&size.to_le_bytes());
    out.extend_from_slice(&crc.to_le_bytes());
    out.extend_from_slice(&(c.compression.len() as u32).to_le_bytes());
    out.extend_from_slice(c.compression.as_bytes());
    out.extend_from_slice(&(data.len() as u64).to_le_bytes());
    out.extend_from_slice(&data);
    out
}

/// What a field holds, for choosing hostile values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldKind {
    /// A length prefix of a string, byte array, array or map.
    Length,
    /// A size, count or offset another part of the file must agree with.
    SizeOrOffset,
    /// A time stamp.
    Time,
    /// A CRC.
    Crc,
}

/// A numeric field inside a record body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    pub name: &'static str,
    pub offset: usize,
    pub width: usize,
    pub kind: FieldKind,
}

/// Walks a record body and lists its length, size, offset, time and CRC
/// fields (as far as the body is well formed).
pub fn length_fields(op: u8, body: &[u8]) -> Vec<Field> {
    use FieldKind::*;
    let mut f = Vec::new();
    let mut at = 0usize;
    let fixed = |f: &mut Vec<Field>, at: &mut usize, name, width, kind| {
        f.push(Field {
            name,
            offset: *at,
            width,
            kind,
        });
        *at += width;
    };
    // A u32-prefixed string or byte array; false when the body ends.
    let prefixed = |f: &mut Vec<Field>, at: &mut usize, name| -> bool {
        let Some(len) = u32_at(body, *at) else {
            return false;
        };
        f.push(Field {
            name,
            offset: *at,
            width: 4,
            kind: Length,
        });
        *at += 4 + len as usize;
        *at <= body.len()
    };
    match op {
        op::HEADER => {
            let _ = prefixed(&mut f, &mut at, "header.profile length")
                && prefixed(&mut f, &mut at, "header.library length");
        }
        op::FOOTER => {
            fixed(&mut f, &mut at, "footer.summary_start", 8, SizeOrOffset);
            fixed(
                &mut f,
                &mut at,
                "footer.summary_offset_start",
                8,
                SizeOrOffset,
            );
            fixed(&mut f, &mut at, "footer.summary_crc", 4, Crc);
        }
        op::SCHEMA => {
            at = 2;
            let _ = prefixed(&mut f, &mut at, "schema.name length")
                && prefixed(&mut f, &mut at, "schema.encoding length")
                && prefixed(&mut f, &mut at, "schema.data length");
        }
        op::CHANNEL => {
            at = 4;
            let _ = prefixed(&mut f, &mut at, "channel.topic length")
                && prefixed(&mut f, &mut at, "channel.message_encoding length")
                && prefixed(&mut f, &mut at, "channel.metadata map length");
        }
        op::MESSAGE => {
            at = 6;
            fixed(&mut f, &mut at, "message.log_time", 8, Time);
            fixed(&mut f, &mut at, "message.publish_time", 8, Time);
        }
        op::CHUNK => {
            fixed(&mut f, &mut at, "chunk.message_start_time", 8, Time);
            fixed(&mut f, &mut at, "chunk.message_end_time", 8, Time);
            fixed(&mut f, &mut at, "chunk.uncompressed_size", 8, SizeOrOffset);
            fixed(&mut f, &mut at, "chunk.uncompressed_crc", 4, Crc);
            if prefixed(&mut f, &mut at, "chunk.compression length") {
                fixed(&mut f, &mut at, "chunk.records length", 8, Length);
            }
        }
        op::MESSAGE_INDEX => {
            at = 2;
            let _ = prefixed(&mut f, &mut at, "message_index.records length");
            // The first entry's offset into the chunk.
            if body.len() >= 2 + 4 + 16 {
                f.push(Field {
                    name: "message_index.records[0].offset",
                    offset: 2 + 4 + 8,
                    width: 8,
                    kind: SizeOrOffset,
                });
            }
        }
        op::CHUNK_INDEX => {
            fixed(&mut f, &mut at, "chunk_index.message_start_time", 8, Time);
            fixed(&mut f, &mut at, "chunk_index.message_end_time", 8, Time);
            fixed(
                &mut f,
                &mut at,
                "chunk_index.chunk_start_offset",
                8,
                SizeOrOffset,
            );
            fixed(&mut f, &mut at, "chunk_index.chunk_length", 8, SizeOrOffset);
            if prefixed(&mut f, &mut at, "chunk_index.message_index_offsets length") {
                fixed(
                    &mut f,
                    &mut at,
                    "chunk_index.message_index_length",
                    8,
                    SizeOrOffset,
                );
                if prefixed(&mut f, &mut at, "chunk_index.compression length") {
                    fixed(
                        &mut f,
                        &mut at,
                        "chunk_index.compressed_size",
                        8,
                        SizeOrOffset,
                    );
                    fixed(
                        &mut f,
                        &mut at,
                        "chunk_index.uncompressed_size",
                        8,
                        SizeOrOffset,
                    );
                }
            }
        }
        op::ATTACHMENT => {
            fixed(&mut f, &mut at, "attachment.log_time", 8, Time);
            fixed(&mut f, &mut at, "attachment.create_time", 8, Time);
            if prefixed(&mut f, &mut at, "attachment.name length")
                && prefixed(&mut f, &mut at, "attachment.media_type length")
            {
                let len = u64_at(body, at).unwrap_or(0);
                fixed(&mut f, &mut at, "attachment.data length", 8, Length);
                at = at.saturating_add(usize::try_from(len).unwrap_or(usize::MAX));
                if at.saturating_add(4) <= body.len() {
                    fixed(&mut f, &mut at, "attachment.crc", 4, Crc);
                }
            }
        }
        op::ATTACHMENT_INDEX => {
            fixed(&mut f, &mut at, "attachment_index.offset", 8, SizeOrOffset);
            fixed(&mut f, &mut at, "attachment_index.length", 8, SizeOrOffset);
            fixed(&mut f, &mut at, "attachment_index.log_time", 8, Time);
            fixed(&mut f, &mut at, "attachment_index.create_time", 8, Time);
            fixed(
                &mut f,
                &mut at,
                "attachment_index.data_size",
                8,
                SizeOrOffset,
            );
            let _ = prefixed(&mut f, &mut at, "attachment_index.name length")
                && prefixed(&mut f, &mut at, "attachment_index.media_type length");
        }
        op::STATISTICS => {
            fixed(&mut f, &mut at, "statistics.message_count", 8, SizeOrOffset);
            fixed(&mut f, &mut at, "statistics.schema_count", 2, SizeOrOffset);
            fixed(&mut f, &mut at, "statistics.channel_count", 4, SizeOrOffset);
            fixed(
                &mut f,
                &mut at,
                "statistics.attachment_count",
                4,
                SizeOrOffset,
            );
            fixed(
                &mut f,
                &mut at,
                "statistics.metadata_count",
                4,
                SizeOrOffset,
            );
            fixed(&mut f, &mut at, "statistics.chunk_count", 4, SizeOrOffset);
            fixed(&mut f, &mut at, "statistics.message_start_time", 8, Time);
            fixed(&mut f, &mut at, "statistics.message_end_time", 8, Time);
            let _ = prefixed(&mut f, &mut at, "statistics.channel_message_counts length");
        }
        op::METADATA => {
            let _ = prefixed(&mut f, &mut at, "metadata.name length")
                && prefixed(&mut f, &mut at, "metadata.map length");
        }
        op::METADATA_INDEX => {
            fixed(&mut f, &mut at, "metadata_index.offset", 8, SizeOrOffset);
            fixed(&mut f, &mut at, "metadata_index.length", 8, SizeOrOffset);
            let _ = prefixed(&mut f, &mut at, "metadata_index.name length");
        }
        op::SUMMARY_OFFSET => {
            at = 1;
            fixed(
                &mut f,
                &mut at,
                "summary_offset.group_start",
                8,
                SizeOrOffset,
            );
            fixed(
                &mut f,
                &mut at,
                "summary_offset.group_length",
                8,
                SizeOrOffset,
            );
        }
        op::DATA_END => {
            fixed(&mut f, &mut at, "data_end.data_section_crc", 4, Crc);
        }
        _ => {}
    }
    f.retain(|x| x.offset + x.width <= body.len());
    f
}

/// A readable name of an opcode.
pub fn op_name(op: u8) -> &'static str {
    match op {
        op::HEADER => "Header",
        op::FOOTER => "Footer",
        op::SCHEMA => "Schema",
        op::CHANNEL => "Channel",
        op::MESSAGE => "Message",
        op::CHUNK => "Chunk",
        op::MESSAGE_INDEX => "MessageIndex",
        op::CHUNK_INDEX => "ChunkIndex",
        op::ATTACHMENT => "Attachment",
        op::ATTACHMENT_INDEX => "AttachmentIndex",
        op::STATISTICS => "Statistics",
        op::METADATA => "Metadata",
        op::METADATA_INDEX => "MetadataIndex",
        op::SUMMARY_OFFSET => "SummaryOffset",
        op::DATA_END => "DataEnd",
        _ => "unknown",
    }
}
