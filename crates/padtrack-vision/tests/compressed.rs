//! Compressed cameras (issue 21): the realistic profile's frames through
//! JPEG at qualities 90 and 75 (4:2:0) and through FFmpeg's MPEG-4 part 2
//! and H.264 encoders (padtrack-codec, OpenCV's own codecs), measured
//! against the simulator's exact truth with the colour soft mask (before)
//! and with the channel the frame's own chroma evidence picks (after:
//! the luma and chroma edge fits, docs/vision.md "Compressed frames").
//!
//! `cargo test -p padtrack-vision --test compressed -- --nocapture`
//! prints each set's figures.

#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use common::room::RoomStats;
use common::{MATCH_MM, SimFrame, realistic_camera, sim_frames};
use padtrack_codec::{JpegCamera, VideoCodec, video_round_trip};
use padtrack_geometry::wrap_angle;
use padtrack_sim::{Profile, RenderConfig, Renderer};
use padtrack_types::{BedPose, ImageBgr8, RobotId};
use padtrack_vision::{
    Detector, DetectorConfig, EdgeChannel, EdgeMode, RobotDetection, chroma_evidence,
};

/// Frames of each still set (4 robots each: 120 robots, as the issue's).
const STILL_FRAMES: usize = 30;
/// Frames of each video clip (4 robots driving).
const CLIP_FRAMES: usize = 30;
/// Robot speed in the clips, mm per frame (25 frames/s: 50 mm/s).
const CLIP_STEP_MM: f64 = 2.0;
/// Issue 21's targets: position RMS at JPEG quality 90 and at 75, mm.
const JPEG90_MAX_RMS_MM: f64 = 0.07;
const JPEG75_MAX_RMS_MM: f64 = 0.15;
/// Mean NEES of (x, y, θ) accepted on a hard condition (issue 16's band).
const NEES_RANGE: (f64, f64) = (2.0, 4.0);
/// Frames of each profile the chroma evidence is tried on.
const EVIDENCE_FRAMES: usize = 4;

#[derive(Default)]
struct Figures {
    stats: RoomStats,
    heading_sq_sum: f64,
}

impl Figures {
    fn of(set: &[SimFrame], detector: &Detector) -> Self {
        let mut figures = Figures::default();
        for frame in set {
            let found = detector.detect(&frame.image).expect("frame");
            figures.add(frame, &found.robots);
        }
        figures
    }

    fn add(&mut self, frame: &SimFrame, detections: &[RobotDetection]) {
        self.stats.add(&frame.robots, detections);
        for t in &frame.robots {
            if let Some(d) = detections
                .iter()
                .find(|d| d.pose.position().distance(&t.pose.position()) < MATCH_MM)
            {
                let dh = wrap_angle(d.pose.theta_rad - t.pose.theta_rad);
                self.heading_sq_sum += dh * dh;
            }
        }
    }

    fn rms(&self) -> f64 {
        self.stats.position_rms_mm()
    }

    fn heading_rms(&self) -> f64 {
        (self.heading_sq_sum / self.stats.found.max(1) as f64).sqrt()
    }

    fn all_found_none_false(&self) -> bool {
        self.stats.found == self.stats.robots && self.stats.false_robots == 0
    }

    fn row(&self, name: &str) -> String {
        format!(
            "{name:<24} found {}/{} false {} | position RMS {:.4} mm max {:.4} mm | heading RMS {:.5} rad | NEES {:.2}",
            self.stats.found,
            self.stats.robots,
            self.stats.false_robots,
            self.rms(),
            self.stats.position_max_mm,
            self.heading_rms(),
            self.stats.mean_nees()
        )
    }
}

/// The realistic profile and its detector.
fn setup() -> (RenderConfig, Detector) {
    let (config, camera) = realistic_camera();
    let detector = Detector::new(camera, config.pad, DetectorConfig::default()).expect("valid");
    (config, detector)
}

/// `detector` measuring in the channel `auto` picks for `set`'s first frame.
fn auto(detector: &Detector, set: &[SimFrame]) -> (EdgeChannel, Detector) {
    let channel = EdgeMode::Auto.channel_for(&set[0].image, EdgeChannel::Colour);
    let chosen = detector
        .with_config(DetectorConfig {
            edges: channel,
            ..detector.config().clone()
        })
        .expect("valid");
    (channel, chosen)
}

/// `frames` through JPEG at `quality`.
fn jpeg(frames: &[SimFrame], quality: u8) -> Vec<SimFrame> {
    let mut camera = JpegCamera::new(quality).unwrap();
    frames
        .iter()
        .map(|f| {
            let mut image = f.image.clone();
            camera.round_trip(&mut image).unwrap();
            SimFrame {
                image,
                robots: f.robots.clone(),
            }
        })
        .collect()
}

/// Four robots driving straight (two forwards, two backwards) across
/// [`CLIP_FRAMES`] frames at 25 frames/s, through `codec`.
fn clip(config: &RenderConfig, codec: VideoCodec, seed: u64) -> Vec<SimFrame> {
    let start = sim_frames(config, 1, 4, 0, seed);
    let poses: Vec<BedPose> = start[0].robots.iter().map(|r| r.pose).collect();
    let mut renderer = Renderer::new(config.clone(), seed).expect("valid");
    let raw: Vec<SimFrame> = (0..CLIP_FRAMES as u64)
        .map(|k| {
            let robots: Vec<(RobotId, BedPose)> = poses
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                    let s = sign * CLIP_STEP_MM * k as f64;
                    let moved = BedPose {
                        x_mm: p.x_mm + s * p.theta_rad.cos(),
                        y_mm: p.y_mm + s * p.theta_rad.sin(),
                        theta_rad: p.theta_rad,
                    };
                    (RobotId(i as u32 + 1), moved)
                })
                .collect();
            let mut data = vec![0u8; renderer.frame_len()];
            let truth = renderer
                .render_poses(&robots, k * 40_000_000, k, &mut data)
                .expect("renders");
            SimFrame {
                image: ImageBgr8::from_bytes(config.camera.width, config.camera.height, data)
                    .unwrap(),
                robots: truth.robots,
            }
        })
        .collect();
    let images: Vec<ImageBgr8> = raw.iter().map(|f| f.image.clone()).collect();
    let dir = tempfile::tempdir().unwrap();
    let decoded = video_round_trip(&images, codec, dir.path())
        .unwrap_or_else(|e| panic!("{}: {e}", codec.name()));
    decoded
        .into_iter()
        .zip(raw)
        .map(|(image, f)| SimFrame {
            image,
            robots: f.robots,
        })
        .collect()
}

/// Before (colour) and after (auto) on one set, printed.
fn before_and_after(name: &str, set: &[SimFrame], detector: &Detector) -> (Figures, Figures) {
    let before = Figures::of(set, detector);
    let (channel, chosen) = auto(detector, set);
    let after = Figures::of(set, &chosen);
    println!("{}", before.row(&format!("{name}, colour")));
    println!("{}", after.row(&format!("{name}, auto ({channel:?})")));
    (before, after)
}

#[test]
fn chroma_evidence_tells_compressed_frames_from_full_ones() {
    for profile in Profile::ALL {
        let config = RenderConfig::profile(profile);
        let frames = sim_frames(&config, EVIDENCE_FRAMES, 4, 2, 77);
        for f in &frames {
            let e = chroma_evidence(&f.image);
            assert_eq!(e.subsampled(), Some(false), "{profile}: {e:?}");
        }
        for quality in [95u8, 90, 75, 50] {
            for f in jpeg(&frames, quality) {
                let e = chroma_evidence(&f.image);
                assert_eq!(
                    e.subsampled(),
                    Some(true),
                    "{profile} JPEG {quality}: {e:?}"
                );
            }
        }
    }
    let (config, _) = setup();
    for codec in VideoCodec::ALL {
        for f in clip(&config, codec, 2102) {
            let e = chroma_evidence(&f.image);
            assert_eq!(e.subsampled(), Some(true), "{}: {e:?}", codec.name());
        }
    }
}

#[test]
fn uncompressed_frames_keep_the_colour_measurement() {
    let (config, detector) = setup();
    let frames = sim_frames(&config, STILL_FRAMES, 4, 0, 2101);
    let (channel, chosen) = auto(&detector, &frames);
    assert_eq!(channel, EdgeChannel::Colour);
    for f in &frames {
        assert_eq!(
            detector.detect(&f.image).unwrap().robots,
            chosen.detect(&f.image).unwrap().robots
        );
    }
    println!("{}", Figures::of(&frames, &detector).row("uncompressed"));
}

/// JPEG at `quality` against the position target `max_rms_mm`: every
/// robot found, none false, better than the colour measurement, NEES in
/// range.
fn jpeg_target(quality: u8, max_rms_mm: f64) {
    let (config, detector) = setup();
    let frames = jpeg(&sim_frames(&config, STILL_FRAMES, 4, 0, 2101), quality);
    let name = format!("JPEG {quality}");
    let (before, after) = before_and_after(&name, &frames, &detector);
    assert!(after.all_found_none_false(), "{}", after.row(&name));
    assert!(after.rms() <= max_rms_mm, "{}", after.row(&name));
    assert!(after.rms() < before.rms() && after.heading_rms() < before.heading_rms());
    let nees = after.stats.mean_nees();
    assert!(
        (NEES_RANGE.0..=NEES_RANGE.1).contains(&nees),
        "{name}: NEES {nees}"
    );
}

#[test]
fn jpeg_quality_90_meets_its_targets() {
    jpeg_target(90, JPEG90_MAX_RMS_MM);
}

#[test]
fn jpeg_quality_75_meets_its_targets() {
    jpeg_target(75, JPEG75_MAX_RMS_MM);
}

#[test]
fn video_frames_lose_no_robot_and_report_no_false_one() {
    let (config, detector) = setup();
    for codec in VideoCodec::ALL {
        let frames = clip(&config, codec, 2102);
        let (before, after) = before_and_after(codec.name(), &frames, &detector);
        assert!(
            before.all_found_none_false(),
            "{}",
            before.row(codec.name())
        );
        assert!(after.all_found_none_false(), "{}", after.row(codec.name()));
        assert!(after.rms() < before.rms(), "{}", after.row(codec.name()));
    }
}

/// `record --compress jpeg` and the live view write JPEG at
/// padtrack-mcap's `DEFAULT_JPEG_QUALITY` (95): a replay of such a
/// recording measures as well as quality 90 promises.
#[test]
fn jpeg_quality_95_as_record_and_the_live_view_write_it() {
    jpeg_target(95, JPEG90_MAX_RMS_MM);
}
