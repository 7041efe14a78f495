//! The seeded mutation harness (docs/testing.md): formats, their seeds,
//! and the mutant of each (format, run seed, index).
//!
//! A mutant is a pure function of its format, the run seed and its index:
//! the child process (`padtrack-mutant`) regenerates the seeds and the
//! mutant itself, so the parent only hands out index ranges, and one
//! mutant can be rebuilt and re-run alone from the three numbers.

pub mod bombs;
pub mod cases;
pub mod mcap_model;
pub mod mutate;
pub mod seeds;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use mcap_model::{FieldKind, Item, Model, Record, length_fields, op, op_name};
use mutate::{TextSyntax, interesting_values, mutate_bytes, mutate_bytes_in, mutate_text, put_le};
use seeds::{Layout, Seed};

/// Every input format the harness feeds to its parser.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Format {
    McapUncompressed,
    McapLz4,
    McapZstd,
    McapUnchunked,
    CameraInfo,
    Calibration,
    Colours,
    Formation,
    Daemon,
    NoiseCsv,
    PoseDatagram,
    CommandFrame,
    CommandStream,
}

impl Format {
    pub const ALL: [Format; 13] = [
        Format::McapUncompressed,
        Format::McapLz4,
        Format::McapZstd,
        Format::McapUnchunked,
        Format::CameraInfo,
        Format::Calibration,
        Format::Colours,
        Format::Formation,
        Format::Daemon,
        Format::NoiseCsv,
        Format::PoseDatagram,
        Format::CommandFrame,
        Format::CommandStream,
    ];

    /// The name used on the command line, in reports and in allow lists.
    pub fn name(self) -> &'static str {
        match self {
            Format::McapUncompressed => "mcap-none",
            Format::McapLz4 => "mcap-lz4",
            Format::McapZstd => "mcap-zstd",
            Format::McapUnchunked => "mcap-unchunked",
            Format::CameraInfo => "camera-info",
            Format::Calibration => "calibration",
            Format::Colours => "colours",
            Format::Formation => "formation",
            Format::Daemon => "daemon",
            Format::NoiseCsv => "noise-csv",
            Format::PoseDatagram => "pose-datagram",
            Format::CommandFrame => "command-frame",
            Format::CommandStream => "command-stream",
        }
    }

    pub fn from_name(name: &str) -> Option<Format> {
        Format::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The recording layout of an MCAP format.
    pub fn layout(self) -> Option<Layout> {
        match self {
            Format::McapUncompressed => Some(Layout::Uncompressed),
            Format::McapLz4 => Some(Layout::Lz4),
            Format::McapZstd => Some(Layout::Zstd),
            Format::McapUnchunked => Some(Layout::Unchunked),
            _ => None,
        }
    }

    /// The text syntax of a text format.
    pub fn syntax(self) -> Option<TextSyntax> {
        match self {
            Format::CameraInfo => Some(TextSyntax::Yaml),
            Format::Calibration | Format::Colours | Format::Formation | Format::Daemon => {
                Some(TextSyntax::Toml)
            }
            Format::NoiseCsv => Some(TextSyntax::Csv),
            Format::PoseDatagram => Some(TextSyntax::Json),
            _ => None,
        }
    }

    /// Generates the valid inputs of this format.
    pub fn seeds(self) -> Vec<Seed> {
        if let Some(layout) = self.layout() {
            return seeds::mcap_seeds(layout);
        }
        match self {
            Format::CameraInfo => seeds::camera_info_seeds(),
            Format::Calibration => seeds::calibration_seeds(),
            Format::Colours => seeds::colours_seeds(),
            Format::Formation => seeds::formation_seeds(),
            Format::Daemon => seeds::daemon_seeds(),
            Format::NoiseCsv => seeds::noise_csv_seeds(),
            Format::PoseDatagram => seeds::pose_datagram_seeds(),
            Format::CommandFrame => seeds::command_frame_seeds(),
            _ => seeds::command_stream_seeds(),
        }
    }
}

/// A format's seeds, parsed once per process.
#[derive(Debug)]
pub struct SeedSet {
    pub format: Format,
    pub seeds: Vec<Seed>,
    /// The record model of each MCAP seed.
    models: Vec<Option<Model>>,
}

impl SeedSet {
    pub fn new(format: Format) -> SeedSet {
        Self::from_seeds(format, format.seeds())
    }

    /// The seeds, from `cache_dir` when an earlier process stored them
    /// there (rendering and encoding the recordings takes most of a child's
    /// start-up), else generated and stored. Seeds are a pure function of
    /// the format, so a cache can only be stale across code changes: the
    /// harness keys its directory by the child binary's modification time.
    pub fn cached(format: Format, cache_dir: &std::path::Path) -> SeedSet {
        let path = cache_dir.join(format!("{}.seeds", format.name()));
        if let Some(seeds) = std::fs::read(&path).ok().and_then(|b| decode_seeds(&b)) {
            return Self::from_seeds(format, seeds);
        }
        let seeds = format.seeds();
        let tmp = cache_dir.join(format!("{}.seeds.{}", format.name(), std::process::id()));
        if std::fs::write(&tmp, encode_seeds(&seeds)).is_ok() {
            let _ = std::fs::rename(&tmp, &path);
        }
        Self::from_seeds(format, seeds)
    }

    fn from_seeds(format: Format, seeds: Vec<Seed>) -> SeedSet {
        let models = seeds
            .iter()
            .map(|s| format.layout().and_then(|_| Model::parse(&s.bytes)))
            .collect();
        SeedSet {
            format,
            seeds,
            models,
        }
    }
}

/// Seeds as bytes: per seed, `u64` name length, name, `u64` length, bytes.
fn encode_seeds(seeds: &[Seed]) -> Vec<u8> {
    let mut out = Vec::new();
    for s in seeds {
        for part in [s.name.as_bytes(), &s.bytes] {
            out.extend_from_slice(&(part.len() as u64).to_le_bytes());
            out.extend_from_slice(part);
        }
    }
    out
}

fn decode_seeds(mut bytes: &[u8]) -> Option<Vec<Seed>> {
    let mut take = || -> Option<Vec<u8>> {
        let (len, rest) = bytes.split_at_checked(8)?;
        let len = usize::try_from(u64::from_le_bytes(len.try_into().ok()?)).ok()?;
        let (part, rest) = rest.split_at_checked(len)?;
        bytes = rest;
        Some(part.to_vec())
    };
    let mut seeds = Vec::new();
    while let Some(name) = take() {
        seeds.push(Seed {
            name: String::from_utf8(name).ok()?,
            bytes: take()?,
        });
    }
    Some(seeds)
}

/// One mutant: its bytes and how they were made.
#[derive(Debug, Clone)]
pub struct Mutant {
    pub index: u64,
    pub seed_name: String,
    pub bytes: Vec<u8>,
    pub steps: Vec<String>,
}

impl Mutant {
    pub fn describe(&self) -> String {
        format!("seed `{}`; {}", self.seed_name, self.steps.join("; then "))
    }
}

/// The random stream of one mutant: a mix of format, run seed and index.
pub fn mutant_rng(format: Format, run_seed: u64, index: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&run_seed.to_le_bytes());
    key[8..16].copy_from_slice(&index.to_le_bytes());
    let name = format.name().as_bytes();
    for (i, b) in name.iter().take(16).enumerate() {
        key[16 + i] = *b;
    }
    ChaCha8Rng::from_seed(key)
}

/// Mutant `index` of a run with `run_seed`.
pub fn mutant(set: &SeedSet, run_seed: u64, index: u64) -> Mutant {
    let mut rng = mutant_rng(set.format, run_seed, index);
    if set.seeds.is_empty() {
        return Mutant {
            index,
            seed_name: "(no seeds)".into(),
            bytes: Vec::new(),
            steps: vec!["empty input".into()],
        };
    }
    let which = rng.random_range(0..set.seeds.len());
    let seed = &set.seeds[which];
    let mut bytes = seed.bytes.clone();
    let mut steps = Vec::new();
    match (&set.models[which], set.format) {
        (Some(model), _) => steps.push(mutate_mcap(&mut rng, model, &mut bytes)),
        (None, Format::CommandFrame) => {
            steps.push(mutate_bytes(&mut rng, &mut bytes));
            if rng.random_bool(0.5) && seeds::reseal_command_frame(&mut bytes) {
                steps.push("CRC recomputed".into());
            }
        }
        (None, format) => {
            let syntax = format.syntax();
            let stacked =
                1 + usize::from(rng.random_bool(0.25)) + usize::from(rng.random_bool(0.1));
            for _ in 0..stacked {
                let step = match syntax {
                    Some(s) if rng.random_bool(0.6) => mutate_text(&mut rng, &mut bytes, s),
                    _ => mutate_bytes(&mut rng, &mut bytes),
                };
                steps.push(step);
            }
        }
    }
    // A few MCAP mutants get byte damage on top of a structural change.
    if set.format.layout().is_some() && rng.random_bool(0.1) {
        steps.push(mutate_bytes(&mut rng, &mut bytes));
    }
    Mutant {
        index,
        seed_name: seed.name.clone(),
        bytes,
        steps,
    }
}

/// Sizes a bomb truly expands to: above the child's 1 GiB address-space
/// limit, below the 2 GiB per-chunk limit of today's reader.
const BOMB_BYTES: u64 = 1536 * 1024 * 1024;
/// Uncompressed sizes a chunk header is made to claim.
const CLAIMED_SIZES: &[u64] = &[
    0,
    1,
    1 << 20,
    1 << 30,
    1 << 31,
    (1 << 31) + 1,
    1 << 32,
    1 << 40,
    u64::MAX / 2,
    u64::MAX,
];

fn pick<'a, T>(rng: &mut ChaCha8Rng, items: &'a [T]) -> Option<&'a T> {
    if items.is_empty() {
        None
    } else {
        items.get(rng.random_range(0..items.len()))
    }
}

fn hostile_value(rng: &mut ChaCha8Rng, width: usize, current: u64, kind: FieldKind) -> u64 {
    let mut values = interesting_values(width, current);
    if kind == FieldKind::Crc {
        values.push(current ^ 1);
    }
    values[rng.random_range(0..values.len())]
}

/// One structure-aware mutation of an MCAP seed; `bytes` becomes the
/// mutant. Returns its description.
fn mutate_mcap(rng: &mut ChaCha8Rng, seed: &Model, bytes: &mut Vec<u8>) -> String {
    let mut model = seed.clone();
    let roll = rng.random_range(0..100u32);
    match roll {
        // Bytes anywhere.
        0..=11 => {
            *bytes = model.to_bytes();
            mutate_bytes(rng, bytes)
        }
        // Bytes in a record's prefix and first body bytes.
        12..=23 => {
            let (out, placed) = model.serialise();
            *bytes = out;
            let Some(p) = pick(rng, &placed).copied() else {
                return "no records".into();
            };
            let end = p.offset + 9 + p.body_len.min(48);
            let what = mutate_bytes_in(rng, bytes, p.offset..end);
            format!("{} at byte {}: {what}", op_name(p.op), p.offset)
        }
        // A top-level length, size or offset field.
        24..=41 => {
            let (out, placed) = model.serialise();
            *bytes = out;
            let Some(p) = pick(rng, &placed).copied() else {
                return "no records".into();
            };
            let body = &bytes[p.offset + 9..p.offset + 9 + p.body_len];
            let mut fields = length_fields(p.op, body);
            let record_length = fields.is_empty() || rng.random_bool(0.3);
            let (name, at, width, kind) = if record_length {
                ("record length", p.offset + 1, 8, FieldKind::Length)
            } else {
                let f = fields.swap_remove(rng.random_range(0..fields.len()));
                (f.name, p.offset + 9 + f.offset, f.width, f.kind)
            };
            let current = mutate::get_le(bytes, at, width);
            let value = hostile_value(rng, width, current, kind);
            put_le(bytes, at, width, value);
            format!(
                "{} at byte {}: {name} {current} -> {value}",
                op_name(p.op),
                p.offset
            )
        }
        // A length field of a record inside a chunk (chunk resealed).
        42..=53 => {
            let chunks = model.chunk_indices();
            let Some(&ci) = pick(rng, &chunks) else {
                return top_level_record_edit(rng, &mut model, bytes);
            };
            let Item::Chunk(chunk) = &mut model.items[ci] else {
                return "not a chunk".into();
            };
            let mut inner = mcap_model::join_records(&chunk.records);
            let mut offsets = Vec::new();
            let mut at = 0;
            for r in &chunk.records {
                offsets.push((at, r.op, r.body.len()));
                at += 9 + r.body.len();
            }
            let Some(&(off, rop, len)) = pick(rng, &offsets) else {
                return "empty chunk".into();
            };
            let mut fields = length_fields(rop, &inner[off + 9..off + 9 + len]);
            let (name, at, width, kind) = if fields.is_empty() || rng.random_bool(0.4) {
                ("record length", off + 1, 8, FieldKind::Length)
            } else {
                let f = fields.swap_remove(rng.random_range(0..fields.len()));
                (f.name, off + 9 + f.offset, f.width, f.kind)
            };
            let current = mutate::get_le(&inner, at, width);
            let value = hostile_value(rng, width, current, kind);
            put_le(&mut inner, at, width, value);
            chunk.raw_records = Some(inner);
            *bytes = model.to_bytes();
            format!(
                "chunk {ci}, inner {} at byte {off}: {name} {current} -> {value} (chunk resealed)",
                op_name(rop)
            )
        }
        // Bytes of a chunk's records (chunk resealed: size and CRC agree).
        54..=63 => {
            let chunks = model.chunk_indices();
            let Some(&ci) = pick(rng, &chunks) else {
                return top_level_record_edit(rng, &mut model, bytes);
            };
            let Item::Chunk(chunk) = &mut model.items[ci] else {
                return "not a chunk".into();
            };
            let mut inner = mcap_model::join_records(&chunk.records);
            let what = mutate_bytes(rng, &mut inner);
            chunk.raw_records = Some(inner);
            *bytes = model.to_bytes();
            format!("chunk {ci} records: {what} (chunk resealed)")
        }
        // A message payload: images, poses.
        64..=75 => {
            let schemas = model.channel_schemas();
            let paths: Vec<_> = model
                .record_paths()
                .into_iter()
                .filter(|&p| {
                    let r = match (&model.items[p.0], p.1) {
                        (Item::Record(r), None) => Some(r),
                        (Item::Chunk(c), Some(j)) => c.records.get(j),
                        _ => None,
                    };
                    r.is_some_and(|r| r.op == op::MESSAGE)
                })
                .collect();
            let Some(&path) = pick(rng, &paths) else {
                return "no messages".into();
            };
            let Some(record) = model.record_mut(path) else {
                return "no message".into();
            };
            let channel = u16::from_le_bytes([record.body[0], record.body[1]]);
            let schema = schemas.get(&channel).cloned().unwrap_or_default();
            let mut payload = record.body.split_off(22);
            let what = if rng.random_bool(0.5) {
                payload_tweak(rng, &schema, &mut payload)
                    .unwrap_or_else(|| mutate_bytes(rng, &mut payload))
            } else {
                mutate_bytes(rng, &mut payload)
            };
            record.body.extend_from_slice(&payload);
            *bytes = model.to_bytes();
            format!("message on channel {channel} ({schema}): {what}")
        }
        // The calibration attachment's JSON or the metadata.
        76..=81 => {
            let found = model.items.iter().position(
                |i| matches!(i, Item::Record(r) if r.op == op::ATTACHMENT || r.op == op::METADATA),
            );
            let Some(i) = found else {
                return top_level_record_edit(rng, &mut model, bytes);
            };
            let Item::Record(r) = &mut model.items[i] else {
                return "not a record".into();
            };
            let what = if r.op == op::ATTACHMENT {
                match attachment_parts(&r.body) {
                    Some((head, mut data)) => {
                        let what = mutate_text(rng, &mut data, TextSyntax::Json);
                        r.body = rebuild_attachment(&head, &data);
                        format!("calibration attachment JSON: {what} (lengths and CRC fixed)")
                    }
                    None => mutate_bytes(rng, &mut r.body),
                }
            } else {
                let what = mutate_text(rng, &mut r.body, TextSyntax::Yaml);
                format!("metadata record body: {what}")
            };
            *bytes = model.to_bytes();
            what
        }
        // Duplicated, deleted, reordered records.
        82..=89 => top_level_or_inner_edit(rng, &mut model, bytes),
        // Chunk header claims.
        90..=97 => {
            let chunks = model.chunk_indices();
            let Some(&ci) = pick(rng, &chunks) else {
                return top_level_record_edit(rng, &mut model, bytes);
            };
            let (out, placed) = model.serialise();
            *bytes = out;
            let p = placed[ci];
            let header = p.offset + 9;
            match rng.random_range(0..3u32) {
                0 => {
                    let size = *pick(rng, CLAIMED_SIZES).unwrap_or(&u64::MAX);
                    put_le(bytes, header + 16, 8, size);
                    format!(
                        "chunk {ci} at byte {}: claims {size} uncompressed bytes",
                        p.offset
                    )
                }
                1 => {
                    bytes[header + 24] ^= 0x01;
                    format!("chunk {ci} at byte {}: CRC corrupted", p.offset)
                }
                _ => {
                    let Item::Chunk(c) = &mut model.items[ci] else {
                        return "not a chunk".into();
                    };
                    let to = *pick(rng, &["zstd", "lz4", "", "gzip", "ZSTD"]).unwrap_or(&"");
                    let from = std::mem::replace(&mut c.compression, to.to_owned());
                    // Keep the data as compressed before: only the name lies.
                    let inner = mcap_model::join_records(&c.records);
                    let data = mcap_model::compress(&from, &inner);
                    c.raw_compressed = Some((data, inner.len() as u64));
                    *bytes = model.to_bytes();
                    format!("chunk {ci}: compression `{from}` relabelled `{to}`")
                }
            }
        }
        // Decompression bombs (rare: today each one costs the CPU limit).
        _ => {
            let chunks = model.chunk_indices();
            let ci = match pick(rng, &chunks) {
                Some(&ci) => ci,
                None => {
                    // An unchunked file gets a chunk of its own.
                    model.items.insert(
                        1.min(model.items.len()),
                        Item::Chunk(mcap_model::Chunk {
                            start_time: 0,
                            end_time: 0,
                            compression: "zstd".into(),
                            has_crc: false,
                            records: Vec::new(),
                            raw_records: None,
                            raw_compressed: None,
                        }),
                    );
                    1.min(model.items.len() - 1)
                }
            };
            let Item::Chunk(c) = &mut model.items[ci] else {
                return "not a chunk".into();
            };
            let zstd = match c.compression.as_str() {
                "zstd" => true,
                "lz4" => false,
                _ => rng.random_bool(0.5),
            };
            let (data, truth) = if zstd {
                (bombs::zstd_rle_frame(BOMB_BYTES, 0), BOMB_BYTES)
            } else {
                let blocks = (BOMB_BYTES / bombs::LZ4_BOMB_BLOCK_BYTES) as usize;
                (
                    bombs::lz4_zero_frame(blocks),
                    blocks as u64 * bombs::LZ4_BOMB_BLOCK_BYTES,
                )
            };
            let claim = if rng.random_bool(0.5) {
                truth
            } else {
                *pick(rng, CLAIMED_SIZES).unwrap_or(&0)
            };
            c.compression = if zstd { "zstd" } else { "lz4" }.into();
            let compressed = data.len();
            c.raw_compressed = Some((data, claim));
            *bytes = model.to_bytes();
            format!(
                "chunk {ci}: {} bomb of {compressed} bytes expanding to {truth}, claiming {claim}",
                if zstd { "zstd" } else { "lz4" }
            )
        }
    }
}

fn top_level_or_inner_edit(rng: &mut ChaCha8Rng, model: &mut Model, bytes: &mut Vec<u8>) -> String {
    let chunks = model.chunk_indices();
    if !chunks.is_empty() && rng.random_bool(0.4) {
        let ci = chunks[rng.random_range(0..chunks.len())];
        if let Item::Chunk(c) = &mut model.items[ci] {
            let what = list_edit(rng, &mut c.records);
            *bytes = model.to_bytes();
            return format!("inside chunk {ci}: {what} (chunk resealed)");
        }
    }
    top_level_record_edit(rng, model, bytes)
}

fn top_level_record_edit(rng: &mut ChaCha8Rng, model: &mut Model, bytes: &mut Vec<u8>) -> String {
    let what = list_edit(rng, &mut model.items);
    *bytes = model.to_bytes();
    format!("top level: {what}")
}

/// Duplicates, deletes, swaps or moves one element.
fn list_edit<T: Clone>(rng: &mut ChaCha8Rng, list: &mut Vec<T>) -> String {
    if list.is_empty() {
        return "nothing to edit".into();
    }
    let n = list.len();
    let a = rng.random_range(0..n);
    let b = rng.random_range(0..n);
    match rng.random_range(0..4u32) {
        0 => {
            let copy = list[a].clone();
            list.insert(b, copy);
            format!("record {a} duplicated at {b}")
        }
        1 => {
            list.remove(a);
            format!("record {a} deleted")
        }
        2 => {
            list.swap(a, b);
            format!("records {a} and {b} swapped")
        }
        _ => {
            let item = list.remove(a);
            list.insert(b.min(list.len()), item);
            format!("record {a} moved to {b}")
        }
    }
}

/// Splits an Attachment body into everything before the data and the data.
fn attachment_parts(body: &[u8]) -> Option<(Vec<u8>, Vec<u8>)> {
    let mut at = 16usize;
    for _ in 0..2 {
        let len = u32::from_le_bytes(body.get(at..at + 4)?.try_into().ok()?) as usize;
        at += 4 + len;
    }
    let len = usize::try_from(u64::from_le_bytes(body.get(at..at + 8)?.try_into().ok()?)).ok()?;
    let data = body.get(at + 8..at + 8 + len)?.to_vec();
    Some((body[..at].to_vec(), data))
}

fn rebuild_attachment(head: &[u8], data: &[u8]) -> Vec<u8> {
    let mut body = head.to_vec();
    body.extend_from_slice(&(data.len() as u64).to_le_bytes());
    body.extend_from_slice(data);
    let crc = crc32fast::hash(&body);
    body.extend_from_slice(&crc.to_le_bytes());
    body
}

/// Field-level changes of decoded messages: image sizes, steps,
/// encodings, formats, pose values. `None` when the schema has none.
fn payload_tweak(rng: &mut ChaCha8Rng, schema: &str, payload: &mut Vec<u8>) -> Option<String> {
    use foxglove::messages::{CompressedImage, PoseInFrame, PosesInFrame, RawImage};
    use foxglove::{Decode, Encode};
    let size = |rng: &mut ChaCha8Rng, current: u32| -> u32 {
        let v = interesting_values(4, u64::from(current));
        let extra = [100_000u64, 65_536, 1 << 16 | 1, 3];
        let all: Vec<u64> = v.into_iter().chain(extra).collect();
        all[rng.random_range(0..all.len())] as u32
    };
    let encodings = [
        "bgr8",
        "rgb8",
        "mono8",
        "bayer_rggb8",
        "bayer_bggr8",
        "bayer_gbrg8",
        "bayer_grbg8",
        "16UC1",
        "yuv422",
        "",
        "BGR8",
        "bgra8",
    ];
    let formats = ["jpeg", "png", "jpg", "gif", "", "JPEG", "png; compressed"];
    let hostile_f64 = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e308,
        -1e308,
        0.0,
        5e-324,
    ];
    match schema {
        "foxglove.RawImage" => {
            let mut m = RawImage::decode(&payload[..]).ok()?;
            let what = match rng.random_range(0..5u32) {
                0 => {
                    m.width = size(rng, m.width);
                    format!("width {}", m.width)
                }
                1 => {
                    m.height = size(rng, m.height);
                    format!("height {}", m.height)
                }
                2 => {
                    m.step = size(rng, m.step);
                    format!("step {}", m.step)
                }
                3 => {
                    m.encoding = (*pick(rng, &encodings)?).into();
                    format!("encoding `{}`", m.encoding)
                }
                _ => {
                    let mut data = m.data.to_vec();
                    let cut = rng.random_range(0..=data.len());
                    data.truncate(cut);
                    m.data = data.into();
                    format!("pixel data cut to {cut} bytes")
                }
            };
            payload.clear();
            m.encode(payload).ok()?;
            Some(format!("RawImage {what}"))
        }
        "foxglove.CompressedImage" => {
            let mut m = CompressedImage::decode(&payload[..]).ok()?;
            let what = if rng.random_bool(0.3) {
                m.format = (*pick(rng, &formats)?).into();
                format!("format `{}`", m.format)
            } else {
                let mut data = m.data.to_vec();
                let what = mutate_bytes(rng, &mut data);
                m.data = data.into();
                format!("compressed data: {what}")
            };
            payload.clear();
            m.encode(payload).ok()?;
            Some(format!("CompressedImage {what}"))
        }
        "sensor_msgs/msg/Image" => {
            let m = padtrack_mcap::cdr::read_image(payload).ok()?;
            let le = payload.get(1) == Some(&1);
            let (mut width, mut height, mut step) = (m.width, m.height, m.step);
            let mut encoding = m.encoding.to_owned();
            let mut data = m.data.to_vec();
            let what = match rng.random_range(0..5u32) {
                0 => {
                    width = size(rng, width);
                    format!("width {width}")
                }
                1 => {
                    height = size(rng, height);
                    format!("height {height}")
                }
                2 => {
                    step = size(rng, step);
                    format!("step {step}")
                }
                3 => {
                    encoding = (*pick(rng, &encodings)?).into();
                    format!("encoding `{encoding}`")
                }
                _ => {
                    let cut = rng.random_range(0..=data.len());
                    data.truncate(cut);
                    format!("pixel data cut to {cut} bytes")
                }
            };
            let out = padtrack_mcap::cdr::write_image(
                &padtrack_mcap::cdr::RosImage {
                    header: m.header,
                    height,
                    width,
                    encoding: &encoding,
                    is_bigendian: m.is_bigendian,
                    step,
                    data: &data,
                },
                le,
            );
            *payload = out;
            Some(format!("ROS Image {what}"))
        }
        "foxglove.PoseInFrame" | "foxglove.PosesInFrame" => {
            let v = *pick(rng, &hostile_f64)?;
            let axis = rng.random_range(0..7u32);
            let set = |p: &mut foxglove::messages::Pose| {
                if let (Some(pos), Some(q)) = (p.position.as_mut(), p.orientation.as_mut()) {
                    match axis {
                        0 => pos.x = v,
                        1 => pos.y = v,
                        2 => pos.z = v,
                        3 => q.x = v,
                        4 => q.y = v,
                        5 => q.z = v,
                        _ => q.w = v,
                    }
                }
            };
            if schema == "foxglove.PoseInFrame" {
                let mut m = PoseInFrame::decode(&payload[..]).ok()?;
                if let Some(p) = m.pose.as_mut() {
                    set(p);
                }
                payload.clear();
                m.encode(payload).ok()?;
            } else {
                let mut m = PosesInFrame::decode(&payload[..]).ok()?;
                m.poses.iter_mut().for_each(set);
                if rng.random_bool(0.2) {
                    let copy = m.poses.clone();
                    m.poses.extend(copy);
                }
                payload.clear();
                m.encode(payload).ok()?;
            }
            Some(format!("pose component {axis} set to {v}"))
        }
        _ => None,
    }
}

/// Where a crash happened, from a Rust backtrace: the first frame in
/// padtrack's own crates (not the harness), with the first frame outside
/// the standard library when that is elsewhere (a dependency).
pub fn backtrace_site(backtrace: &str) -> String {
    let frames: Vec<&str> = backtrace
        .lines()
        .map(str::trim)
        .filter_map(|l| l.strip_prefix("at "))
        .filter(|l| !l.starts_with("/rustc/") && !l.contains("/library/std/"))
        .collect();
    let harness = |f: &&&str| {
        f.contains("padtrack-mutant/main.rs") || f.contains("padtrack-mutant/targets.rs")
    };
    let ours = frames
        .iter()
        .find(|f| f.contains("crates/") && !f.contains("/registry/") && !harness(f));
    let first = frames.iter().find(|f| !harness(f));
    match (ours, first) {
        (Some(o), Some(f)) if short_path(o) != short_path(f) => {
            format!("{} (in {})", short_path(o), short_path(f))
        }
        (Some(o), _) => short_path(o),
        (None, Some(f)) => short_path(f),
        (None, None) => "no backtrace".to_owned(),
    }
}

/// `crates/…` for the workspace, `CRATE-VERSION/src/…` for dependencies.
pub fn short_path(frame: &str) -> String {
    if !frame.contains("/registry/") {
        if let Some((_, p)) = frame.rsplit_once("/crates/") {
            return format!("crates/{p}");
        }
    }
    match frame.rsplit_once("/src/") {
        Some((a, p)) => format!("{}/src/{p}", a.rsplit('/').next().unwrap_or(a)),
        None => frame.to_owned(),
    }
}

/// A record of `op` with `body`, for crafted files.
pub fn record(op: u8, body: Vec<u8>) -> Record {
    Record { op, body }
}
