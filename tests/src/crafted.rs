//! Crafted hostile inputs: the reproductions of issue 14's "What was
//! found", as small generators for regression tests.
//!
//! This file depends only on `std` and the `mcap` crate, so any crate's
//! tests can use it without depending on `padtrack-tests`:
//!
//! ```ignore
//! #[path = "../../../tests/src/crafted.rs"]
//! mod crafted;
//! let file = crafted::lz4_chunk_claiming(crafted::LZ4_CLAIM_BYTES);
//! ```
//!
//! (from `crates/<crate>/tests/*.rs`; `padtrack-tests` code uses
//! `padtrack_tests::crafted`). The mutation harness runs every case here
//! through the parsers under memory and time limits (docs/testing.md,
//! `crafted_cases` in tests/tests/mutation.rs).

#![allow(dead_code)]

use std::borrow::Cow;
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::io::{Cursor, Seek, SeekFrom, Write};
use std::path::PathBuf;
use std::rc::Rc;

/// MCAP opcodes used here.
pub const OP_CHUNK: u8 = 0x06;
pub const OP_MESSAGE_INDEX: u8 = 0x07;
/// Bytes before each MCAP record's body: opcode and `u64` length.
pub const RECORD_PREFIX_BYTES: usize = 9;
/// The MCAP magic.
pub const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// The image side that overflowed `width × height × …` in padtrack-vision.
pub const OVERFLOWING_SIDE_PX: u64 = u32::MAX as u64;
/// The image side whose maps need 240 GB.
pub const HUGE_SIDE_PX: u64 = 100_000;
/// The uncompressed size the crafted lz4 chunk claims: 2^31 bytes.
pub const LZ4_CLAIM_BYTES: u64 = 1 << 31;
/// Devices given as config files (read whole, they never end or never
/// stop growing the buffer).
pub const DEVICE_INPUTS: [&str; 2] = ["/dev/zero", "/dev/urandom"];
/// Name of the calibration attachment padtrack writes and reads.
pub const CALIBRATION_ATTACHMENT: &str = "padtrack-calibration.json";

/// A calibration TOML for `width × height` images (the paper's bed
/// otherwise). Values above `u32::MAX` are written as they are.
pub fn calibration_with_image_size(width: u64, height: u64) -> String {
    format!(
        "[image]\nwidth = {width}\nheight = {height}\n\n[bed]\nmm_per_px = [3.229, 3.177]\norigin_px = [0.0, 575.0]\n"
    )
}

/// The calibration attachment document for `width × height` images with
/// the paper's scale (the layout `padtrack_mcap::writer::calibration_document`
/// writes).
pub fn calibration_document_json(width: u64, height: u64) -> String {
    format!(
        "{{\n  \"image_width\": {width},\n  \"image_height\": {height},\n  \"bed\": {{\"type\": \"scale\", \"origin_px\": [0.0, {}], \"mm_per_px\": [3.229, 3.177]}},\n  \"pad\": {{\"circle_diameter_mm\": 65.0, \"centre_distance_mm\": 75.0}}\n}}\n",
        height.saturating_sub(1)
    )
}

/// A finished recording with a `foxglove.RawImage` topic `/camera/image`
/// whose calibration attachment says `width × height`: `replay` with no
/// flag reads that calibration. `image_messages` are encoded RawImage
/// payloads (may be empty: the topic alone makes `replay` build its
/// detector).
pub fn recording_with_calibration_size(
    width: u64,
    height: u64,
    image_messages: &[Vec<u8>],
) -> Vec<u8> {
    let build = || -> Result<Vec<u8>, mcap::McapError> {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(Cursor::new(Vec::new()))?;
        let doc = calibration_document_json(width, height);
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: CALIBRATION_ATTACHMENT.into(),
            media_type: "application/json".into(),
            data: Cow::Owned(doc.into_bytes()),
        })?;
        let schema = w.add_schema("foxglove.RawImage", "protobuf", b"")?;
        let channel = w.add_channel(schema, "/camera/image", "protobuf", &BTreeMap::new())?;
        for (i, payload) in image_messages.iter().enumerate() {
            let t = 1_000_000_000 + i as u64 * 40_000_000;
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: i as u32,
                    log_time: t,
                    publish_time: t,
                },
                payload,
            )?;
        }
        w.finish()?;
        Ok(w.into_inner().into_inner())
    };
    build().unwrap_or_default()
}

/// Offsets of the top-level records of an MCAP file, in file order:
/// (offset of the opcode, opcode). Stops at the first record that does
/// not fit.
pub fn record_offsets(file: &[u8]) -> Vec<(usize, u8)> {
    let mut out = Vec::new();
    let mut pos = MCAP_MAGIC.len();
    while pos + RECORD_PREFIX_BYTES <= file.len() {
        let op = file[pos];
        let mut len = [0u8; 8];
        len.copy_from_slice(&file[pos + 1..pos + 9]);
        let Ok(len) = usize::try_from(u64::from_le_bytes(len)) else {
            break;
        };
        let Some(end) = (pos + RECORD_PREFIX_BYTES).checked_add(len) else {
            break;
        };
        if end > file.len() {
            break;
        }
        out.push((pos, op));
        pos = end;
    }
    out
}

/// `file` with the record length of its first top-level record of
/// `opcode` set to `length`; `None` when it has none.
pub fn with_first_record_length(file: &[u8], opcode: u8, length: u64) -> Option<Vec<u8>> {
    let (at, _) = record_offsets(file)
        .into_iter()
        .find(|&(_, op)| op == opcode)?;
    let mut out = file.to_vec();
    out[at + 1..at + 9].copy_from_slice(&length.to_le_bytes());
    Some(out)
}

/// `file` with its first MessageIndex claiming 2^64 − 1 bytes: the mcap
/// crate's linear reader (`padtrack noise`) overflowed adding it.
pub fn message_index_length_max(file: &[u8]) -> Option<Vec<u8>> {
    with_first_record_length(file, OP_MESSAGE_INDEX, u64::MAX)
}

/// The repository's sample recording (40 frames), for
/// [`with_first_record_length`]: one bad length in its first MessageIndex
/// hid every frame from `replay`.
pub fn sample_recording_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("recordings")
        .join("sample.mcap")
}

/// The smallest LZ4 frame: header, no blocks, end mark (0 bytes out).
fn empty_lz4_frame() -> Vec<u8> {
    // Magic, FLG (version 01, independent blocks), BD (64 KiB blocks),
    // header checksum of FLG+BD (second byte of their xxh32; the lz4
    // tool's own header for these flags), end mark.
    let mut f = 0x184D_2204u32.to_le_bytes().to_vec();
    f.extend_from_slice(&[0x60, 0x40, 0x82]);
    f.extend_from_slice(&0u32.to_le_bytes());
    f
}

/// A tiny MCAP whose one lz4 chunk claims `uncompressed_size` bytes but
/// holds an empty LZ4 frame: readers that size their buffer from the claim
/// before decoding zero-fill that many bytes.
pub fn lz4_chunk_claiming(uncompressed_size: u64) -> Vec<u8> {
    let data = empty_lz4_frame();
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes()); // message start time
    chunk.extend_from_slice(&0u64.to_le_bytes()); // message end time
    chunk.extend_from_slice(&uncompressed_size.to_le_bytes());
    chunk.extend_from_slice(&0u32.to_le_bytes()); // no CRC
    chunk.extend_from_slice(&3u32.to_le_bytes());
    chunk.extend_from_slice(b"lz4");
    chunk.extend_from_slice(&(data.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&data);
    let mut file = MCAP_MAGIC.to_vec();
    // Header: empty profile and library.
    file.push(0x01);
    file.extend_from_slice(&8u64.to_le_bytes());
    file.extend_from_slice(&[0; 8]);
    file.push(OP_CHUNK);
    file.extend_from_slice(&(chunk.len() as u64).to_le_bytes());
    file.extend_from_slice(&chunk);
    // DataEnd (no CRC) and a footer without summary.
    file.push(0x0F);
    file.extend_from_slice(&4u64.to_le_bytes());
    file.extend_from_slice(&[0; 4]);
    file.push(0x02);
    file.extend_from_slice(&20u64.to_le_bytes());
    file.extend_from_slice(&[0; 20]);
    file.extend_from_slice(MCAP_MAGIC);
    file
}

/// A file that an [`mcap::Writer`] writes into, readable after the writer
/// is gone (what a killed process leaves: every byte it handed the OS).
#[derive(Debug, Clone, Default)]
pub struct SharedFile(Rc<RefCell<Cursor<Vec<u8>>>>);

impl SharedFile {
    pub fn bytes(&self) -> Vec<u8> {
        self.0.borrow().get_ref().clone()
    }
}

impl Write for SharedFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for SharedFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.0.borrow_mut().seek(pos)
    }
}

/// The bytes a recording process leaves behind when `kill -9` stops it
/// after `write` returns: the writer is dropped without `finish`, so the
/// chunk in progress keeps its placeholder length (u64::MAX) and there is
/// no summary or footer.
pub fn killed_recording(
    options: mcap::WriteOptions,
    write: impl FnOnce(&mut mcap::Writer<SharedFile>) -> Result<(), mcap::McapError>,
) -> Vec<u8> {
    let file = SharedFile::default();
    let Ok(mut writer) = options.create(file.clone()) else {
        return Vec::new();
    };
    let _ = write(&mut writer);
    // No finish, no drop (which would finish): the process is gone.
    std::mem::forget(writer);
    file.bytes()
}

/// A killed recording of `messages` JSON messages on `/chatter` in zstd
/// chunks of 4 KiB (a chunk is in progress at the kill).
pub fn killed_json_recording(messages: u32) -> Vec<u8> {
    let options = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(4096))
        .compression_threads(0);
    killed_recording(options, |w| {
        let channel = w.add_channel(0, "/chatter", "json", &BTreeMap::new())?;
        for i in 0..messages {
            let t = u64::from(i) * 10_000_000;
            let payload = format!("{{\"i\": {i}, \"text\": \"message number {i}\"}}");
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: i,
                    log_time: t,
                    publish_time: t,
                },
                payload.as_bytes(),
            )?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lz4_claim_is_a_well_framed_file_with_a_valid_lz4_frame() {
        let file = lz4_chunk_claiming(LZ4_CLAIM_BYTES);
        let ops: Vec<u8> = record_offsets(&file).iter().map(|r| r.1).collect();
        assert_eq!(ops, [0x01, OP_CHUNK, 0x0F, 0x02]);
        assert!(file.ends_with(MCAP_MAGIC));
        assert!(file.len() < 160, "{} bytes", file.len());
        // The frame itself is valid (its header checksum holds).
        let mut out = Vec::new();
        let frame = empty_lz4_frame();
        let mut d = lz4::Decoder::new(&frame[..]).unwrap();
        std::io::Read::read_to_end(&mut d, &mut out).unwrap();
        assert!(out.is_empty());
    }

    #[test]
    fn a_killed_recording_keeps_the_placeholder_length_and_has_no_footer() {
        let file = killed_json_recording(500);
        assert!(file.starts_with(MCAP_MAGIC));
        assert!(!file.ends_with(MCAP_MAGIC));
        // Finished chunks, then the open one whose length is still u64::MAX.
        let chunks: Vec<usize> = (8..file.len().saturating_sub(9))
            .filter(|&i| file[i] == OP_CHUNK && file[i + 1..i + 9] == [0xFF; 8])
            .collect();
        assert!(!chunks.is_empty(), "no open chunk in {} bytes", file.len());
        let complete = record_offsets(&file)
            .iter()
            .filter(|r| r.1 == OP_CHUNK)
            .count();
        assert!(complete >= 2, "{complete} complete chunks");
    }

    #[test]
    fn the_first_message_index_of_the_sample_gets_the_length() {
        let sample = std::fs::read(sample_recording_path()).unwrap();
        let bad = message_index_length_max(&sample).unwrap();
        let first = record_offsets(&sample)
            .into_iter()
            .find(|r| r.1 == OP_MESSAGE_INDEX)
            .unwrap()
            .0;
        assert_eq!(bad[first + 1..first + 9], [0xFF; 8]);
        assert_eq!(bad.len(), sample.len());
        let diff = bad.iter().zip(&sample).filter(|(a, b)| a != b).count();
        assert!(diff <= 8);
    }
}
