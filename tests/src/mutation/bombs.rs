//! Real decompression bombs: tiny compressed data that truly expands to
//! gigabytes, built directly in the frame formats (compressing gigabytes of
//! zeros would take seconds per mutant).
//!
//! - zstd (RFC 8878): one frame of RLE blocks. Each block header is 3 bytes
//!   LE, `last | type << 1 | size << 3` with type 1 (RLE) and size the
//!   repeat count (at most 128 KiB), followed by the one byte repeated:
//!   4 bytes per 128 KiB, a ratio of 32768:1.
//! - LZ4 frame: independent blocks of 4 MiB of zeros, each the same lz4
//!   block (one literal and one long match, about 16 KiB): a ratio of
//!   about 255:1.
//!
//! Both are checked against the reference decoders (zstd, lz4) in tests.

use xxhash_rust::xxh32::xxh32;

/// zstd frame magic, little endian on disk.
const ZSTD_MAGIC: u32 = 0xFD2F_B528;
/// Largest zstd block, bytes.
const ZSTD_MAX_BLOCK_BYTES: u64 = 128 * 1024;
/// Frame header descriptor: 8-byte content size, window descriptor present.
const ZSTD_FHD_FCS8: u8 = 0xC0;
/// Window descriptor for a 128 KiB window (exponent 7: 2^(10+7)).
const ZSTD_WINDOW_128K: u8 = 7 << 3;
const ZSTD_BLOCK_RLE: u32 = 1;

/// LZ4 frame magic, little endian on disk.
const LZ4_MAGIC: u32 = 0x184D_2204;
/// FLG: version 01, independent blocks, content size present.
const LZ4_FLG_INDEPENDENT_SIZED: u8 = 0x40 | 0x20 | 0x08;
/// BD: 4 MiB maximum block size.
const LZ4_BD_4M: u8 = 7 << 4;
const LZ4_BLOCK_BYTES: usize = 4 * 1024 * 1024;

/// A zstd frame that decompresses to `size` bytes of `byte`.
pub fn zstd_rle_frame(size: u64, byte: u8) -> Vec<u8> {
    let blocks = size.div_ceil(ZSTD_MAX_BLOCK_BYTES).max(1);
    let mut out = Vec::with_capacity(14 + 4 * blocks as usize);
    out.extend_from_slice(&ZSTD_MAGIC.to_le_bytes());
    out.push(ZSTD_FHD_FCS8);
    out.push(ZSTD_WINDOW_128K);
    out.extend_from_slice(&size.to_le_bytes());
    let mut left = size;
    for i in 0..blocks {
        let n = left.min(ZSTD_MAX_BLOCK_BYTES) as u32;
        left -= u64::from(n);
        let last = u32::from(i + 1 == blocks);
        let header = last | ZSTD_BLOCK_RLE << 1 | n << 3;
        out.extend_from_slice(&header.to_le_bytes()[..3]);
        out.push(byte);
    }
    out
}

/// An LZ4 frame that decompresses to `blocks` × 4 MiB of zeros.
pub fn lz4_zero_frame(blocks: usize) -> Vec<u8> {
    let block = lz4_flex::block::compress(&vec![0u8; LZ4_BLOCK_BYTES]);
    let content = (blocks * LZ4_BLOCK_BYTES) as u64;
    let mut out = Vec::with_capacity(19 + blocks * (block.len() + 4));
    out.extend_from_slice(&LZ4_MAGIC.to_le_bytes());
    let mut descriptor = vec![LZ4_FLG_INDEPENDENT_SIZED, LZ4_BD_4M];
    descriptor.extend_from_slice(&content.to_le_bytes());
    let checksum = (xxh32(&descriptor, 0) >> 8) as u8;
    out.extend_from_slice(&descriptor);
    out.push(checksum);
    for _ in 0..blocks {
        out.extend_from_slice(&(block.len() as u32).to_le_bytes());
        out.extend_from_slice(&block);
    }
    out.extend_from_slice(&0u32.to_le_bytes());
    out
}

/// Bytes of one LZ4 bomb block's output.
pub const LZ4_BOMB_BLOCK_BYTES: u64 = LZ4_BLOCK_BYTES as u64;

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    #[test]
    fn the_zstd_bomb_is_a_valid_frame() {
        let size = 3 * ZSTD_MAX_BLOCK_BYTES + 17;
        let frame = zstd_rle_frame(size, 0);
        let out = zstd::bulk::decompress(&frame, size as usize).unwrap();
        assert_eq!(out.len() as u64, size);
        assert!(out.iter().all(|&b| b == 0));
        assert!(frame.len() < 40, "{} bytes", frame.len());
    }

    #[test]
    fn the_lz4_bomb_is_a_valid_frame() {
        let frame = lz4_zero_frame(3);
        let mut out = Vec::new();
        lz4::Decoder::new(&frame[..])
            .unwrap()
            .read_to_end(&mut out)
            .unwrap();
        assert_eq!(out.len(), 3 * LZ4_BLOCK_BYTES);
        assert!(out.iter().all(|&b| b == 0));
        assert!(frame.len() * 200 < out.len(), "{} bytes", frame.len());
    }
}
