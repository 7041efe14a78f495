//! Replay speed: a RawImage recording of padtrack-sim's realistic camera
//! (768×576 bgr8, 4 robots driving, zstd chunks) read, decompressed,
//! decoded, tracked, and the poses written to an MCAP in memory (no
//! images), on one thread. The stages are timed on their own too, so the
//! report says where the time goes.
//!
//! `cargo bench -p padtrack-mcap --bench replay` (pin it with `taskset -c 1`
//! on a busy machine).

// A measuring harness: a failed setup step should stop it loudly.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::hint::black_box;
use std::io::Cursor;
use std::ops::ControlFlow;

use criterion::{Criterion, Throughput};
use padtrack_geometry::{Calibration, Camera};
use padtrack_mcap::container::{RawMessage, RecordVisitor, Scanner};
use padtrack_mcap::writer::{ImageOutput, RecordingOptions, RecordingWriter};
use padtrack_mcap::{McapFile, NoCodec, VideoOptions, read_video, select_video_topic};
use padtrack_sim::world::WorldConfig;
use padtrack_sim::{Profile, RenderConfig, SimConfig, Simulation, quantise_speed, random_poses};
use padtrack_types::{ImageBgr8, RobotId, WheelCommand};
use padtrack_vision::{Detector, DetectorConfig, Tracker, TrackerConfig};

/// Frames in the recording (about 150 MB of pixels).
const FRAMES: u64 = 120;
const ROBOTS: usize = 4;
const FPS: f64 = 25.0;

fn make_recording(
    path: &std::path::Path,
    profile: Profile,
    compression: Option<mcap::Compression>,
) -> Camera {
    let render = RenderConfig::profile(profile);
    let camera = render.camera;
    let world = WorldConfig::default();
    let poses = random_poses(ROBOTS, 7, &world, &render, 60.0, 40.0).expect("poses");
    let mut sim = Simulation::new(SimConfig {
        world,
        render,
        frame_rate_hz: FPS,
        seed: 7,
    })
    .expect("sim");
    for (i, p) in poses.iter().enumerate() {
        sim.add_robot(RobotId(i as u32), *p).expect("robot");
    }
    let file = std::fs::File::create(path).expect("create");
    let options = RecordingOptions {
        compression,
        ..Default::default()
    };
    let mut w = RecordingWriter::new(std::io::BufWriter::new(file), options).expect("writer");
    let mut buffer = vec![0; sim.frame_len()];
    for n in 0..FRAMES {
        for i in 0..ROBOTS {
            sim.apply(&WheelCommand {
                robot: RobotId(i as u32),
                seq: n as u32,
                left: quantise_speed(0.05).command,
                right: quantise_speed(0.06).command,
            })
            .expect("command");
        }
        let seq = sim.next_seq();
        sim.next_frame(&mut buffer).expect("frame");
        let t = sim.capture_ns(seq);
        let image =
            ImageBgr8::from_bytes(camera.width, camera.height, buffer.clone()).expect("image");
        w.write_image(t, t, &image, &mut NoCodec).expect("write");
    }
    w.finish().expect("finish");
    camera
}

struct Nop;
impl RecordVisitor for Nop {
    fn message(&mut self, m: &RawMessage<'_>) -> ControlFlow<()> {
        black_box(m.data.len());
        ControlFlow::Continue(())
    }
}

fn main() {
    let mut c = Criterion::default()
        .configure_from_args()
        .sample_size(10)
        .warm_up_time(std::time::Duration::from_secs(1))
        .measurement_time(std::time::Duration::from_secs(4));
    let layouts = [
        (
            "realistic_zstd",
            Profile::Realistic,
            Some(mcap::Compression::Zstd),
        ),
        (
            "realistic_lz4",
            Profile::Realistic,
            Some(mcap::Compression::Lz4),
        ),
        ("realistic_uncompressed", Profile::Realistic, None),
        ("ideal_zstd", Profile::Ideal, Some(mcap::Compression::Zstd)),
    ];
    for (name, profile, compression) in layouts {
        bench_layout(&mut c, name, profile, compression, name == "realistic_zstd");
    }
    c.final_summary();
}

fn bench_layout(
    c: &mut Criterion,
    name: &str,
    profile: Profile,
    compression: Option<mcap::Compression>,
    stages: bool,
) {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bench.mcap");
    let camera = make_recording(&path, profile, compression);
    let file = McapFile::open(&path).expect("open");
    let topic = select_video_topic(&file, None).expect("topic");
    let calibration = Calibration::default();
    let detector =
        Detector::new(camera, calibration.pad, DetectorConfig::default()).expect("detector");
    eprintln!(
        "{name}: {FRAMES} frames, {:.1} MB on disk ({:.2} MB of pixels per frame)",
        file.bytes().len() as f64 / 1e6,
        f64::from(3 * camera.width * camera.height) / 1e6
    );
    let mut g = c.benchmark_group(format!("replay_{name}"));
    g.throughput(Throughput::Elements(FRAMES));
    g.bench_function("end_to_end", |b| {
        b.iter(|| {
            let mut tracker = Tracker::new(TrackerConfig::default(), &[]).unwrap();
            let mut out = RecordingWriter::new(
                Cursor::new(Vec::with_capacity(1 << 20)),
                RecordingOptions {
                    images: ImageOutput::None,
                    ..Default::default()
                },
            )
            .unwrap();
            let report = read_video(&file, &topic, &VideoOptions::default(), &mut NoCodec, |f| {
                let step = tracker.process(&detector, f.image, f.capture_ns()).unwrap();
                let poses: Vec<_> = step
                    .robots
                    .iter()
                    .map(|r| r.to_robot_pose(f.capture_ns()))
                    .collect();
                let pads: Vec<_> = step.robots.iter().map(|r| r.detection.pad).collect();
                out.write_tracking(f.log_time_ns, f.capture_ns(), &poses, &pads)
                    .unwrap();
                ControlFlow::Continue(())
            })
            .unwrap();
            assert_eq!(report.frames, FRAMES);
            black_box(out.finish().unwrap());
        })
    });
    let no_crc = VideoOptions {
        skip_chunk_crcs: true,
        ..VideoOptions::default()
    };
    g.bench_function("end_to_end_no_crc", |b| {
        b.iter(|| {
            let mut tracker = Tracker::new(TrackerConfig::default(), &[]).unwrap();
            let mut poses_written = 0usize;
            let report = read_video(&file, &topic, &no_crc, &mut NoCodec, |f| {
                let step = tracker.process(&detector, f.image, f.capture_ns()).unwrap();
                poses_written += step.robots.len();
                ControlFlow::Continue(())
            })
            .unwrap();
            assert_eq!(report.frames, FRAMES);
            black_box(poses_written);
        })
    });
    if !stages {
        g.finish();
        return;
    }
    let mut frames = Vec::new();
    read_video(&file, &topic, &VideoOptions::default(), &mut NoCodec, |f| {
        frames.push((f.capture_ns(), f.image.clone()));
        ControlFlow::Continue(())
    })
    .expect("read");
    g.bench_function("stage_scan_decompress_crc", |b| {
        b.iter(|| black_box(Scanner::new().scan(file.bytes(), &mut Nop).unwrap()))
    });
    g.bench_function("stage_scan_decompress_no_crc", |b| {
        b.iter(|| {
            let mut s = Scanner::new();
            s.verify_chunk_crcs = false;
            black_box(s.scan(file.bytes(), &mut Nop).unwrap())
        })
    });
    g.bench_function("stage_read_decode_bgr", |b| {
        b.iter(|| {
            read_video(&file, &topic, &VideoOptions::default(), &mut NoCodec, |f| {
                black_box(f.image.data().len());
                ControlFlow::Continue(())
            })
            .unwrap()
        })
    });
    g.bench_function("reference_mcap_message_stream", |b| {
        b.iter(|| {
            for m in mcap::MessageStream::new(file.bytes()).unwrap() {
                black_box(m.unwrap().data.len());
            }
        })
    });
    g.bench_function("stage_track", |b| {
        b.iter(|| {
            let mut tracker = Tracker::new(TrackerConfig::default(), &[]).unwrap();
            for (t, img) in &frames {
                black_box(tracker.process(&detector, img, *t).unwrap());
            }
        })
    });
    g.finish();
}
