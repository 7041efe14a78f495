//! The compressed cameras on padtrack-sim frames: sizes kept, pixels
//! changed as a lossy codec changes them, every frame of a clip back.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use padtrack_codec::{Compression, JpegCamera, VideoCodec, video_round_trip};
use padtrack_types::ImageBgr8;

/// Test pattern: a noisy gradient with a few coloured discs.
fn frame(seed: u32) -> ImageBgr8 {
    let (w, h) = (768u32, 576u32);
    let mut data = Vec::with_capacity((3 * w * h) as usize);
    let mut state = seed.wrapping_mul(2_654_435_761).max(1);
    for v in 0..h {
        for u in 0..w {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            let noise = (state % 7) as i32 - 3;
            let (du, dv) = (u as i32 % 96 - 48, v as i32 % 96 - 48);
            let px = if du * du + dv * dv < 400 {
                [200, 90, 30]
            } else {
                [100 + (u / 8) as i32 % 50, 120, 140]
            };
            data.extend(px.map(|c| (c + noise).clamp(0, 255) as u8));
        }
    }
    ImageBgr8::from_bytes(w, h, data).unwrap()
}

fn mean_abs_difference(a: &ImageBgr8, b: &ImageBgr8) -> f64 {
    let sum: u64 = a
        .data()
        .iter()
        .zip(b.data())
        .map(|(x, y)| u64::from(x.abs_diff(*y)))
        .sum();
    sum as f64 / a.data().len() as f64
}

#[test]
fn jpeg_changes_pixels_less_at_higher_quality() {
    let original = frame(1);
    let mut errors = Vec::new();
    let mut sizes = Vec::new();
    for quality in [95u8, 75, 30] {
        let mut image = original.clone();
        let bytes = JpegCamera::new(quality)
            .unwrap()
            .round_trip(&mut image)
            .unwrap();
        assert_eq!((image.width(), image.height()), (768, 576));
        errors.push(mean_abs_difference(&original, &image));
        sizes.push(bytes);
    }
    assert!(errors[0] > 0.0, "JPEG is lossy: {errors:?}");
    assert!(errors.windows(2).all(|e| e[0] < e[1]), "{errors:?}");
    assert!(sizes.windows(2).all(|s| s[0] > s[1]), "{sizes:?}");
}

#[test]
fn every_frame_of_a_clip_comes_back_from_each_codec() {
    let frames: Vec<ImageBgr8> = (0..6).map(frame).collect();
    let dir = tempfile::tempdir().unwrap();
    for codec in VideoCodec::ALL {
        let back = video_round_trip(&frames, codec, dir.path())
            .unwrap_or_else(|e| panic!("{}: {e}", codec.name()));
        assert_eq!(back.len(), frames.len(), "{}", codec.name());
        for (a, b) in frames.iter().zip(&back) {
            let d = mean_abs_difference(a, b);
            assert!(d > 0.0 && d < 20.0, "{}: mean |Δ| {d}", codec.name());
        }
    }
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "clip files removed"
    );
}

#[test]
fn a_clip_of_frames_of_two_sizes_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let err = video_round_trip(
        &[frame(1), ImageBgr8::new(64, 48)],
        VideoCodec::Mpeg4,
        dir.path(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("64x48"), "{err}");
}

#[test]
fn compressions_are_named_in_config_files() {
    let c: Compression = serde_json::from_str(r#"{"kind":"jpeg","quality":90}"#).unwrap();
    assert_eq!(c, Compression::Jpeg { quality: 90 });
    let v: Compression = serde_json::from_str(r#"{"kind":"video","codec":"h264"}"#).unwrap();
    assert_eq!(v.label(), "h264");
}
