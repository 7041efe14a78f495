//! Replay speed: a RawImage recording of padtrack-sim's realistic camera
//! (768×576 bgr8, 4 robots driving, zstd chunks) read, decompressed,
//! decoded, tracked, and the poses written to an MCAP in memory (no
//! images), on one thread. The stages are timed on their own too, so the
//! report says where the time goes.
//!
//! On the lz4 recording the same replay also runs through the mcap crate's
//! own reader and chunk decoding (`*_mcap_crate`: its sans-io
//! `LinearReader`, whose lz4 chunks go through liblz4's `LZ4F_decompress`)
//! instead of padtrack's `Scanner` and LZ4 frame decoder, in the same run,
//! with the per-frame work after it unchanged; a paired run alternating
//! the two prints their ratio at the end (docs/benchmarks.md).
//!
//! `cargo bench -p padtrack-mcap --bench replay` (pin it with `taskset -c 1`
//! on a busy machine; `-- replay_realistic_lz4` runs the lz4 comparison
//! only). `PADTRACK_BENCH_PAIRED_ROUNDS` sets the paired rounds (default
//! 21).

// A measuring harness: a failed setup step should stop it loudly.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::hint::black_box;
use std::io::Cursor;
use std::ops::ControlFlow;

use criterion::{Criterion, Throughput};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use padtrack_geometry::{Calibration, Camera};
use padtrack_mcap::container::{RawMessage, RecordVisitor, Scanner};
use padtrack_mcap::video::decode_image;
use padtrack_mcap::writer::{ImageOutput, RecordingOptions, RecordingWriter};
use padtrack_mcap::{
    ImageKind, McapFile, NoCodec, VideoOptions, VideoTopic, read_video, select_video_topic,
};
use padtrack_sim::world::WorldConfig;
use padtrack_sim::{Profile, RenderConfig, SimConfig, Simulation, quantise_speed, random_poses};
use padtrack_types::{ImageBgr8, RobotId, WheelCommand};
use padtrack_vision::{Detector, DetectorConfig, Tracker, TrackerConfig};

/// Frames in the recording (about 150 MB of pixels).
const FRAMES: u64 = 120;
const ROBOTS: usize = 4;
const FPS: f64 = 25.0;
/// Rounds of the paired own-vs-mcap-crate lz4 replay, unless
/// `PADTRACK_BENCH_PAIRED_ROUNDS` says otherwise.
const PAIRED_ROUNDS_DEFAULT: usize = 21;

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

/// Every frame of `topic` read through the mcap crate's own reader: its
/// sans-io `LinearReader` fed the file as it asks (that copy is part of
/// its design), chunks decompressed by its built-in decoders, chunk CRCs
/// checked when `verify_crcs`. Each frame is decoded by the same
/// `decode_image` as `read_video` and handed to `on_frame` with its log
/// time and capture time. Returns the frames read.
fn mcap_crate_frames(
    bytes: &[u8],
    topic: &VideoTopic,
    verify_crcs: bool,
    mut on_frame: impl FnMut(u64, u64, &ImageBgr8),
) -> u64 {
    let kind: ImageKind = topic.kind;
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_validate_chunk_crcs(verify_crcs),
    );
    let mut rest = bytes;
    let mut image = ImageBgr8::default();
    let mut frames = 0;
    while let Some(event) = reader.next_event() {
        match event.expect("the mcap crate reads the recording") {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
            }
            LinearReadEvent::Record { data, opcode } => {
                if opcode != mcap::records::op::MESSAGE {
                    continue;
                }
                let mcap::records::Record::Message { header, data } =
                    mcap::parse_record(opcode, data).expect("message")
                else {
                    continue;
                };
                if header.channel_id != topic.channel.id {
                    continue;
                }
                let stamp = decode_image(kind, &data, &mut NoCodec, &mut image).expect("image");
                on_frame(
                    header.log_time,
                    stamp.stamp_ns.unwrap_or(header.log_time),
                    &image,
                );
                frames += 1;
            }
        }
    }
    frames
}

/// Replay of the whole recording, end to end (read, decompress, decode,
/// track, poses written to an in-memory MCAP), through padtrack's reader
/// (`own`) or the mcap crate's.
fn replay_once(file: &McapFile, topic: &VideoTopic, detector: &Detector, own: bool) -> u64 {
    let mut tracker = Tracker::new(TrackerConfig::default(), &[]).unwrap();
    let mut out = RecordingWriter::new(
        Cursor::new(Vec::with_capacity(1 << 20)),
        RecordingOptions {
            images: ImageOutput::None,
            ..Default::default()
        },
    )
    .unwrap();
    let mut track = |log_time_ns: u64, capture_ns: u64, image: &ImageBgr8| {
        let step = tracker.process(detector, image, capture_ns).unwrap();
        let poses: Vec<_> = step
            .robots
            .iter()
            .map(|r| r.to_robot_pose(capture_ns))
            .collect();
        let pads: Vec<_> = step.robots.iter().map(|r| r.detection.pad).collect();
        out.write_tracking(log_time_ns, capture_ns, &poses, &pads)
            .unwrap();
    };
    let frames = if own {
        read_video(file, topic, &VideoOptions::default(), &mut NoCodec, |f| {
            track(f.log_time_ns, f.capture_ns(), f.image);
            ControlFlow::Continue(())
        })
        .unwrap()
        .frames
    } else {
        mcap_crate_frames(file.bytes(), topic, true, &mut track)
    };
    black_box(out.finish().unwrap());
    frames
}

/// Own and mcap-crate replay alternated `rounds` times on the same file:
/// the ratio of each pair is immune to the load drifting between benches.
fn paired_lz4_ratio(file: &McapFile, topic: &VideoTopic, detector: &Detector, rounds: usize) {
    let mut ratios = Vec::with_capacity(rounds);
    let (mut own_ms, mut crate_ms) = (Vec::new(), Vec::new());
    for round in 0..rounds {
        // Alternate which goes first, so neither always runs on a warm cache.
        let time = |own: bool| {
            let start = std::time::Instant::now();
            assert_eq!(replay_once(file, topic, detector, own), FRAMES);
            start.elapsed().as_secs_f64() * 1e3
        };
        let (own, other) = if round % 2 == 0 {
            let own = time(true);
            (own, time(false))
        } else {
            let other = time(false);
            (time(true), other)
        };
        own_ms.push(own);
        crate_ms.push(other);
        ratios.push(other / own);
    }
    let quartiles = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        (at(0.25), at(0.5), at(0.75))
    };
    let (r1, r2, r3) = quartiles(&mut ratios);
    let (_, own_median, _) = quartiles(&mut own_ms);
    let (_, crate_median, _) = quartiles(&mut crate_ms);
    eprintln!(
        "paired lz4 replay, {rounds} rounds: own {own_median:.1} ms, mcap crate {crate_median:.1} ms (medians); \
         mcap crate / own = {r2:.3} (quartiles {r1:.3}-{r3:.3})"
    );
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
    let paired_rounds = std::env::var("PADTRACK_BENCH_PAIRED_ROUNDS")
        .ok()
        .map(|v| v.parse().expect("PADTRACK_BENCH_PAIRED_ROUNDS: a count"))
        .unwrap_or(PAIRED_ROUNDS_DEFAULT);
    // Recordings are only made for the layouts the filter selects.
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    for (name, profile, compression) in layouts {
        if filter
            .as_ref()
            .is_some_and(|f| !format!("replay_{name}").contains(f.as_str()))
        {
            continue;
        }
        bench_layout(&mut c, name, profile, compression, paired_rounds);
    }
    c.final_summary();
}

fn bench_layout(
    c: &mut Criterion,
    name: &str,
    profile: Profile,
    compression: Option<mcap::Compression>,
    paired_rounds: usize,
) {
    let stages = name == "realistic_zstd" || name == "realistic_lz4";
    let lz4 = name == "realistic_lz4";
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
        b.iter(|| assert_eq!(replay_once(&file, &topic, &detector, true), FRAMES))
    });
    if lz4 {
        g.bench_function("end_to_end_mcap_crate", |b| {
            b.iter(|| assert_eq!(replay_once(&file, &topic, &detector, false), FRAMES))
        });
    }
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
    if lz4 {
        g.bench_function("end_to_end_no_crc_mcap_crate", |b| {
            b.iter(|| {
                let mut tracker = Tracker::new(TrackerConfig::default(), &[]).unwrap();
                let mut poses_written = 0usize;
                let frames =
                    mcap_crate_frames(file.bytes(), &topic, false, |_, capture_ns, image| {
                        let step = tracker.process(&detector, image, capture_ns).unwrap();
                        poses_written += step.robots.len();
                    });
                assert_eq!(frames, FRAMES);
                black_box(poses_written);
            })
        });
    }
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
    if lz4 {
        // Read and decompress only, no image decode: the two readers alone.
        for (verify, bench) in [
            (true, "stage_scan_decompress_crc_mcap_crate"),
            (false, "stage_scan_decompress_no_crc_mcap_crate"),
        ] {
            g.bench_function(bench, |b| {
                b.iter(|| {
                    let mut reader = LinearReader::new_with_options(
                        LinearReaderOptions::default().with_validate_chunk_crcs(verify),
                    );
                    let mut rest = file.bytes();
                    let mut message_bytes = 0usize;
                    while let Some(event) = reader.next_event() {
                        match event.unwrap() {
                            LinearReadEvent::ReadRequest(need) => {
                                let n = need.min(rest.len());
                                reader.insert(n).copy_from_slice(&rest[..n]);
                                reader.notify_read(n);
                                rest = &rest[n..];
                            }
                            LinearReadEvent::Record { data, opcode } => {
                                if opcode == mcap::records::op::MESSAGE {
                                    message_bytes += data.len();
                                }
                            }
                        }
                    }
                    black_box(message_bytes)
                })
            });
        }
    }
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
    if lz4 && paired_rounds > 0 {
        paired_lz4_ratio(&file, &topic, &detector, paired_rounds);
    }
}
