//! Little-endian integers read from untrusted bytes, bounds checked: the
//! one place the record scanner, the summary reader and the LZ4 frame
//! decoder take them from.

/// The little-endian u64 at `at`, if the bytes hold one there.
pub(crate) fn read_u64(bytes: &[u8], at: usize) -> Option<u64> {
    let b: [u8; 8] = bytes.get(at..at.checked_add(8)?)?.try_into().ok()?;
    Some(u64::from_le_bytes(b))
}

/// The little-endian u32 at `at`, if the bytes hold one there.
pub(crate) fn read_u32(bytes: &[u8], at: usize) -> Option<u32> {
    let b: [u8; 4] = bytes.get(at..at.checked_add(4)?)?.try_into().ok()?;
    Some(u32::from_le_bytes(b))
}
