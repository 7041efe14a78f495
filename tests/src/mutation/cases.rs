//! Issue 14's crafted reproductions as harness cases: each one is run
//! through the parser of its format exactly like a mutant.

use std::path::PathBuf;

use crate::crafted;

use super::Format;

/// What a crafted case feeds to the parser.
#[derive(Debug, Clone)]
pub enum CraftedInput {
    /// File contents (written to a regular file first).
    Bytes(Vec<u8>),
    /// A path read as it is (a device).
    Path(PathBuf),
}

/// One crafted case.
#[derive(Debug, Clone)]
pub struct CraftedCase {
    pub name: &'static str,
    /// The parser it goes to (an MCAP format means every MCAP reader).
    pub target: Format,
    pub input: CraftedInput,
    pub finding: &'static str,
}

fn bytes(name: &'static str, target: Format, input: Vec<u8>, finding: &'static str) -> CraftedCase {
    CraftedCase {
        name,
        target,
        input: CraftedInput::Bytes(input),
        finding,
    }
}

/// Every crafted case, in a fixed order.
pub fn crafted_cases() -> Vec<CraftedCase> {
    let seed_recording = super::seeds::mcap_seeds(super::seeds::Layout::Zstd)
        .into_iter()
        .next()
        .map(|s| s.bytes)
        .unwrap_or_default();
    let sample = std::fs::read(crafted::sample_recording_path()).unwrap_or_default();
    let mut cases = vec![
        bytes(
            "calibration-image-u32max",
            Format::Calibration,
            crafted::calibration_with_image_size(
                crafted::OVERFLOWING_SIDE_PX,
                crafted::OVERFLOWING_SIDE_PX,
            )
            .into_bytes(),
            "a 4294967295 x 4294967295 calibration panicked in padtrack-vision map.rs",
        ),
        bytes(
            "calibration-image-100000",
            Format::Calibration,
            crafted::calibration_with_image_size(crafted::HUGE_SIDE_PX, crafted::HUGE_SIDE_PX)
                .into_bytes(),
            "a 100000 x 100000 calibration aborted allocating 240 GB",
        ),
        bytes(
            "recording-calibration-u32max",
            Format::McapZstd,
            crafted::recording_with_calibration_size(
                crafted::OVERFLOWING_SIDE_PX,
                crafted::OVERFLOWING_SIDE_PX,
                &[],
            ),
            "a recording whose calibration attachment says 4294967295 x 4294967295 panicked replay with no flag",
        ),
        bytes(
            "recording-calibration-100000",
            Format::McapZstd,
            crafted::recording_with_calibration_size(
                crafted::HUGE_SIDE_PX,
                crafted::HUGE_SIDE_PX,
                &[],
            ),
            "a recording whose calibration attachment says 100000 x 100000",
        ),
        bytes(
            "message-index-length-max",
            Format::McapZstd,
            crafted::message_index_length_max(&seed_recording).unwrap_or_default(),
            "a MessageIndex length of 2^64-1 panicked the mcap crate's linear reader (noise)",
        ),
        bytes(
            "lz4-chunk-claiming-2^31",
            Format::McapLz4,
            crafted::lz4_chunk_claiming(crafted::LZ4_CLAIM_BYTES),
            "a tiny lz4 chunk claiming 2^31 bytes made info and replay zero-fill 2.1 GB",
        ),
        bytes(
            "sample-first-message-index-length-max",
            Format::McapZstd,
            crafted::message_index_length_max(&sample).unwrap_or_default(),
            "one bad length in sample.mcap's first MessageIndex hid all 40 frames from replay",
        ),
        bytes(
            "killed-recording",
            Format::McapZstd,
            crafted::killed_json_recording(2000),
            "a recording cut by kill -9: open chunk with placeholder length, no footer",
        ),
    ];
    for (device, target, finding) in [
        (
            crafted::DEVICE_INPUTS[0],
            Format::Colours,
            "detect --colours /dev/zero grew to 19.8 GB",
        ),
        (
            crafted::DEVICE_INPUTS[1],
            Format::Calibration,
            "--calibration /dev/urandom grew to 2-3 GB",
        ),
        (
            crafted::DEVICE_INPUTS[1],
            Format::CameraInfo,
            "--camera-info /dev/urandom grew to 2-3 GB",
        ),
        (
            crafted::DEVICE_INPUTS[0],
            Format::Daemon,
            "track --config /dev/zero (read whole like the others)",
        ),
        (
            crafted::DEVICE_INPUTS[0],
            Format::NoiseCsv,
            "noise /dev/zero (a CSV read whole)",
        ),
    ] {
        cases.push(CraftedCase {
            name: match target {
                Format::Colours => "colours-dev-zero",
                Format::Calibration => "calibration-dev-urandom",
                Format::CameraInfo => "camera-info-dev-urandom",
                Format::Daemon => "daemon-config-dev-zero",
                _ => "noise-csv-dev-zero",
            },
            target,
            input: CraftedInput::Path(PathBuf::from(device)),
            finding,
        });
    }
    cases
}
