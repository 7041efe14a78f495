//! LZ4 frame decoding straight into one output buffer.
//!
//! MCAP's `lz4` chunk compression is the LZ4 *frame* format
//! (<https://github.com/lz4/lz4/blob/dev/doc/lz4_Frame_format.md>). The lz4
//! crate's streaming `Decoder` goes through two 32–64 KiB staging buffers,
//! which for a chunk of camera frames costs several copies of every byte:
//! replay of noisy 1.3 MB frames, which LZ4 stores as raw blocks, ran at
//! about 2 GB/s instead of memcpy speed. Here the whole chunk is in memory,
//! so each block is decoded (or, when stored raw, copied) once, into its
//! place in the output; linked blocks use the output already written as
//! their dictionary. Block decoding is lz4_flex's safe decoder. Against
//! the mcap crate's own chunk decoding (its `LinearReader`, liblz4) an lz4
//! replay is 2.2× faster end to end, measured in one run
//! (docs/benchmarks.md, `benches/replay.rs`).
//!
//! Checksums: the header checksum and block checksums are always verified;
//! the content checksum (xxHash32 of the whole output) only when the caller
//! asks, because an MCAP chunk's own CRC-32 covers the same bytes and
//! hashing 1.3 MB twice per frame shows in replay speed.

use xxhash_rust::xxh32::xxh32;

use crate::bytes::{read_u32, read_u64};

/// The LZ4 frame magic number, little endian on disk.
const FRAME_MAGIC: u32 = 0x184D_2204;
/// Skippable frames carry magic numbers 0x184D2A50..=0x184D2A5F.
const SKIPPABLE_MAGIC_MASK: u32 = 0xFFFF_FFF0;
const SKIPPABLE_MAGIC: u32 = 0x184D_2A50;
/// Frame format version carried in the top two bits of FLG.
const SUPPORTED_VERSION: u8 = 0b01;
/// A block size word with this bit set holds an uncompressed block.
const UNCOMPRESSED_BLOCK_BIT: u32 = 0x8000_0000;
/// How far back a linked block may reference earlier output, in bytes.
const LINKED_WINDOW_BYTES: usize = 64 * 1024;

/// Frame descriptor flags (the FLG byte).
const FLAG_BLOCK_INDEPENDENT: u8 = 0x20;
const FLAG_BLOCK_CHECKSUM: u8 = 0x10;
const FLAG_CONTENT_SIZE: u8 = 0x08;
const FLAG_CONTENT_CHECKSUM: u8 = 0x04;
const FLAG_RESERVED: u8 = 0x02;
const FLAG_DICT_ID: u8 = 0x01;

/// Decodes the LZ4 frame(s) in `input` into `output`, which must end up
/// exactly `expected_len` bytes long (the chunk's declared uncompressed
/// size, which also bounds the allocation). On error `output` holds
/// garbage.
///
/// Returns a message naming what is wrong on any damage.
pub fn decode_frames(
    input: &[u8],
    expected_len: usize,
    output: &mut Vec<u8>,
    verify_content_checksum: bool,
) -> Result<(), String> {
    // Sized to the declared length without clearing: a reused buffer is
    // only zero-filled where it grows, every byte is then overwritten by a
    // block, and a short frame is an error. The caller has checked the
    // length against its limits; a failed allocation is an error too.
    output
        .try_reserve_exact(expected_len.saturating_sub(output.len()))
        .map_err(|_| format!("cannot allocate {expected_len} bytes for the decompressed chunk"))?;
    output.resize(expected_len, 0);
    let mut written = 0usize;
    let frames = decode_into(input, output, &mut written, verify_content_checksum)?;
    if frames == 0 {
        return Err("lz4 data holds no frame".into());
    }
    if written != expected_len {
        return Err(format!(
            "lz4 data holds {written} bytes, the chunk declares {expected_len}"
        ));
    }
    Ok(())
}

/// Decodes as much of the LZ4 frame(s) at the start of `input` as holds,
/// at most `max_len` bytes, into `output` (cleared first): the blocks of a
/// chunk cut short by the end of a file. Returns the bytes decoded.
pub fn decode_prefix(input: &[u8], max_len: usize, output: &mut Vec<u8>) -> usize {
    output.clear();
    if output.try_reserve_exact(max_len).is_err() {
        return 0;
    }
    output.resize(max_len, 0);
    let mut written = 0usize;
    // The error only says where the data stops; the blocks before it
    // stand.
    let _ = decode_into(input, output, &mut written, false);
    output.truncate(written);
    written
}

/// Decodes frames into `output[written..]`; returns the frames decoded.
fn decode_into(
    input: &[u8],
    output: &mut [u8],
    written: &mut usize,
    verify_content_checksum: bool,
) -> Result<usize, String> {
    let mut pos = 0usize;
    let mut frames = 0usize;
    while pos < input.len() {
        let magic = read_u32(input, pos).ok_or("lz4 data ends inside a frame magic number")?;
        if magic & SKIPPABLE_MAGIC_MASK == SKIPPABLE_MAGIC {
            let len = read_u32(input, pos + 4).ok_or("lz4 skippable frame cut short")? as usize;
            pos = (pos + 8)
                .checked_add(len)
                .filter(|&end| end <= input.len())
                .ok_or("lz4 skippable frame runs past the chunk")?;
            continue;
        }
        if magic != FRAME_MAGIC {
            return Err(format!(
                "lz4 frame {frames} at byte {pos} starts with {magic:#010x}, not the LZ4 magic number"
            ));
        }
        pos = decode_frame(input, pos + 4, output, written, verify_content_checksum)
            .map_err(|e| format!("lz4 frame {frames}: {e}"))?;
        frames += 1;
    }
    Ok(frames)
}

/// Decodes one frame whose descriptor starts at `pos`; returns the position
/// after it.
fn decode_frame(
    input: &[u8],
    mut pos: usize,
    output: &mut [u8],
    written: &mut usize,
    verify_content_checksum: bool,
) -> Result<usize, String> {
    let descriptor_start = pos;
    let flags = *input.get(pos).ok_or("descriptor cut short")?;
    let block_descriptor = *input.get(pos + 1).ok_or("descriptor cut short")?;
    pos += 2;
    if flags >> 6 != SUPPORTED_VERSION {
        return Err(format!("unsupported frame version {}", flags >> 6));
    }
    if flags & FLAG_RESERVED != 0 || block_descriptor & 0x8F != 0 {
        return Err("reserved descriptor bits are set".into());
    }
    let max_block = match (block_descriptor >> 4) & 0x7 {
        4 => 64 * 1024,
        5 => 256 * 1024,
        6 => 1024 * 1024,
        7 => 4 * 1024 * 1024,
        other => return Err(format!("invalid maximum block size code {other}")),
    };
    let frame_start = *written;
    let mut content_size = None;
    if flags & FLAG_CONTENT_SIZE != 0 {
        content_size = Some(read_u64(input, pos).ok_or("descriptor cut short")?);
        pos += 8;
    }
    if flags & FLAG_DICT_ID != 0 {
        return Err("frames that need an external dictionary are not supported".into());
    }
    let header_checksum = *input.get(pos).ok_or("descriptor cut short")?;
    let expected = (xxh32(&input[descriptor_start..pos], 0) >> 8) as u8;
    if header_checksum != expected {
        return Err(format!(
            "header checksum {header_checksum:#04x} does not match the descriptor ({expected:#04x})"
        ));
    }
    pos += 1;
    let linked = flags & FLAG_BLOCK_INDEPENDENT == 0;
    let block_checksums = flags & FLAG_BLOCK_CHECKSUM != 0;
    loop {
        let word = read_u32(input, pos).ok_or("data ends before the end mark")?;
        pos += 4;
        if word == 0 {
            break;
        }
        let stored_raw = word & UNCOMPRESSED_BLOCK_BIT != 0;
        let len = (word & !UNCOMPRESSED_BLOCK_BIT) as usize;
        if len > max_block {
            return Err(format!(
                "block of {len} bytes exceeds the frame's {max_block}-byte maximum"
            ));
        }
        let block = input
            .get(pos..pos + len)
            .ok_or("a block runs past the chunk")?;
        pos += len;
        if block_checksums {
            let stored = read_u32(input, pos).ok_or("block checksum cut short")?;
            pos += 4;
            if xxh32(block, 0) != stored {
                return Err("block checksum mismatch".into());
            }
        }
        let start = *written;
        let room = output.len() - start;
        let produced = if stored_raw {
            if len > room {
                return Err("blocks hold more bytes than the chunk declares".into());
            }
            output[start..start + len].copy_from_slice(block);
            len
        } else {
            let (before, after) = output.split_at_mut(start);
            let dictionary = if linked {
                &before[before.len().saturating_sub(LINKED_WINDOW_BYTES)..]
            } else {
                &[][..]
            };
            let window = &mut after[..room.min(max_block)];
            lz4_flex::block::decompress_into_with_dict(block, window, dictionary)
                .map_err(|e| format!("corrupt block at byte {}: {e}", pos - len))?
        };
        *written += produced;
    }
    let frame_bytes = &output[frame_start..*written];
    if content_size.is_some_and(|size| size != frame_bytes.len() as u64) {
        return Err(format!(
            "frame declares {} bytes of content but holds {}",
            content_size.unwrap_or_default(),
            frame_bytes.len()
        ));
    }
    if flags & FLAG_CONTENT_CHECKSUM != 0 {
        let stored = read_u32(input, pos).ok_or("content checksum cut short")?;
        pos += 4;
        if verify_content_checksum && xxh32(frame_bytes, 0) != stored {
            return Err("content checksum mismatch".into());
        }
    }
    Ok(pos)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use std::io::Write;

    /// Bytes with both repetitive stretches (compressed blocks, matches
    /// reaching into earlier blocks) and noise (raw blocks).
    fn sample(len: usize) -> Vec<u8> {
        let mut state = 0x2545_F491_u32;
        (0..len)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                if (i / 100_000) % 2 == 0 {
                    (i % 251) as u8
                } else {
                    state as u8
                }
            })
            .collect()
    }

    fn encode(data: &[u8], mode: lz4::BlockMode, size: lz4::BlockSize, checksum: bool) -> Vec<u8> {
        let mut encoder = lz4::EncoderBuilder::new()
            .block_mode(mode)
            .block_size(size)
            .checksum(if checksum {
                lz4::ContentChecksum::ChecksumEnabled
            } else {
                lz4::ContentChecksum::NoChecksum
            })
            .build(Vec::new())
            .unwrap();
        encoder.write_all(data).unwrap();
        let (bytes, result) = encoder.finish();
        result.unwrap();
        bytes
    }

    #[test]
    fn decodes_what_the_reference_library_encodes() {
        let data = sample(700_000);
        for mode in [lz4::BlockMode::Linked, lz4::BlockMode::Independent] {
            for size in [lz4::BlockSize::Max64KB, lz4::BlockSize::Max4MB] {
                for checksum in [false, true] {
                    let frame = encode(&data, mode.clone(), size.clone(), checksum);
                    let mut out = Vec::new();
                    decode_frames(&frame, data.len(), &mut out, true).unwrap();
                    assert!(out == data, "{mode:?} {size:?} checksum {checksum}");
                }
            }
        }
    }

    #[test]
    fn concatenated_and_skippable_frames() {
        let a = sample(150_000);
        let b = sample(90_000);
        let mut input = encode(&a, lz4::BlockMode::Linked, lz4::BlockSize::Max64KB, true);
        input.extend_from_slice(&SKIPPABLE_MAGIC.to_le_bytes());
        input.extend_from_slice(&3u32.to_le_bytes());
        input.extend_from_slice(b"pad");
        input.extend(encode(
            &b,
            lz4::BlockMode::Linked,
            lz4::BlockSize::Max64KB,
            false,
        ));
        let mut out = Vec::new();
        decode_frames(&input, a.len() + b.len(), &mut out, true).unwrap();
        assert_eq!(&out[..a.len()], &a[..]);
        assert_eq!(&out[a.len()..], &b[..]);
    }

    #[test]
    fn damage_is_reported_never_panics() {
        let data = sample(300_000);
        let frame = encode(&data, lz4::BlockMode::Linked, lz4::BlockSize::Max64KB, true);
        let mut out = Vec::new();
        // A wrong declared size in either direction.
        assert!(decode_frames(&frame, data.len() - 1, &mut out, true).is_err());
        assert!(decode_frames(&frame, data.len() + 1, &mut out, true).is_err());
        // Every truncation.
        for cut in (0..frame.len()).step_by(997) {
            assert!(decode_frames(&frame[..cut], data.len(), &mut out, true).is_err());
        }
        // Flipped bytes: an error, or (in literals) a content mismatch that
        // the content checksum catches.
        for at in (0..frame.len()).step_by(1009) {
            let mut bad = frame.clone();
            bad[at] ^= 0x5A;
            assert!(
                decode_frames(&bad, data.len(), &mut out, true).is_err(),
                "flip at byte {at} went unnoticed"
            );
        }
        // Not LZ4 at all.
        let err = decode_frames(b"PK\x03\x04 not lz4", 10, &mut out, true).unwrap_err();
        assert!(err.contains("magic"), "{err}");
    }

    #[test]
    fn content_checksum_skipped_on_request() {
        let data = sample(200_000);
        let mut frame = encode(&data, lz4::BlockMode::Linked, lz4::BlockSize::Max64KB, true);
        let last = frame.len() - 1;
        frame[last] ^= 0xFF;
        let mut out = Vec::new();
        assert!(decode_frames(&frame, data.len(), &mut out, true).is_err());
        decode_frames(&frame, data.len(), &mut out, false).unwrap();
        assert!(out == data);
    }
}
