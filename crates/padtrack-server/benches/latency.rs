//! Pose latency on loopback: from a frame handed to the pipeline to its pose
//! datagram received by a UDP client on 127.0.0.1, at 500 frames/s with 4
//! robots, a Foxglove WebSocket client connected and recording on.
//!
//! A percentile measurement, not a throughput one, so it has its own
//! harness (criterion reports means of repeated iterations; latency needs
//! the distribution of single frames under a steady frame rate). Run with
//! `cargo bench -p padtrack-server --bench latency`; it prints p50, p99 and
//! max, and the same for the pipeline's internal handed → sent latency.

// A bench's set-up failing is a bench failure: panicking says why.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use futures_util::{SinkExt, StreamExt};
use padtrack_geometry::PadGeometry;
use padtrack_mcap::writer::ImageOutput;
use padtrack_protocol::client::PoseClient;
use padtrack_server::foxglove_sink::FoxgloveSink;
use padtrack_server::pipeline::{FrameSink, Pipeline, PipelineConfig, Tracking};
use padtrack_server::record_sink::{RecordSink, Rotation};
use padtrack_server::source::FrameSource;
use padtrack_sim::{Profile, RenderConfig, SimConfig, Simulation, WorldConfig, random_poses};
use padtrack_types::{Frame, FrameMeta, ImageBgr8, RobotId};
use padtrack_vision::{Detector, DetectorConfig, Tracker, TrackerConfig};

const FRAME_RATE_HZ: f64 = 500.0;
const ROBOTS: usize = 4;
const WARM_UP_FRAMES: u64 = 250;
/// 15 s at 500 frames/s: p99 then rests on 75 frames, not 25, so one
/// stall of the (virtual) machine does not decide it alone.
const MEASURED_FRAMES: u64 = 7500;
const PRE_RENDERED_FRAMES: usize = 50;
/// Busy-wait only this close to a frame's due time.
const SPIN_WINDOW: Duration = Duration::from_micros(150);

/// Replays pre-rendered frames at a fixed rate, noting when each is handed.
struct PacedFrames {
    frames: Vec<ImageBgr8>,
    next: u64,
    total: u64,
    start: Option<Instant>,
    handed: Arc<Mutex<HashMap<u64, Instant>>>,
}

impl FrameSource for PacedFrames {
    fn next_frame(&mut self) -> padtrack_server::Result<Option<Frame>> {
        if self.next >= self.total {
            return Ok(None);
        }
        let start = *self.start.get_or_insert_with(Instant::now);
        let due = start + Duration::from_secs_f64(self.next as f64 / FRAME_RATE_HZ);
        // Sleep most of the wait, spin the last stretch: punctual without
        // burning a core the pipeline needs.
        let now = Instant::now();
        if due > now + SPIN_WINDOW {
            std::thread::sleep(due - now - SPIN_WINDOW);
        }
        while Instant::now() < due {
            std::hint::spin_loop();
        }
        let seq = self.next;
        self.next += 1;
        let image = self.frames[seq as usize % self.frames.len()].clone();
        if let Ok(mut h) = self.handed.lock() {
            h.insert(seq, Instant::now());
        }
        Ok(Some(Frame {
            meta: FrameMeta {
                seq,
                capture_ns: (seq as f64 * 1e9 / FRAME_RATE_HZ) as u64,
                width: image.width(),
                height: image.height(),
            },
            image,
        }))
    }

    fn describe(&self) -> String {
        "paced pre-rendered sim frames".into()
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[i]
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` passes nothing we need.
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    // SCHED_FIFO for capture, tracking and the client unless
    // PADTRACK_BENCH_REALTIME=0 (to measure plain CFS/EEVDF scheduling).
    let realtime = match std::env::var("PADTRACK_BENCH_REALTIME").as_deref() {
        Ok("0") => None,
        _ => Some(padtrack_server::sched::SUGGESTED_REALTIME_PRIORITY),
    };
    // The capture, tracking and client threads on CPU 0, sinks elsewhere,
    // unless PADTRACK_BENCH_CPU says another CPU or `none`.
    let latency_cpu = match std::env::var("PADTRACK_BENCH_CPU").as_deref() {
        Ok("none") => None,
        Ok(c) => Some(
            c.parse()
                .expect("PADTRACK_BENCH_CPU: a CPU number or `none`"),
        ),
        Err(_) => Some(0),
    };
    let render = RenderConfig::profile(Profile::Realistic);
    let camera = render.camera;
    let world = WorldConfig::default();
    let poses = random_poses(ROBOTS, 11, &world, &render, 150.0, 40.0).expect("poses");
    let mut sim = Simulation::new(SimConfig {
        world,
        render,
        frame_rate_hz: FRAME_RATE_HZ,
        seed: 11,
    })
    .expect("sim");
    for (i, p) in poses.into_iter().enumerate() {
        sim.add_robot(RobotId(i as u32 + 1), p).expect("robot");
    }
    let frames: Vec<ImageBgr8> = (0..PRE_RENDERED_FRAMES)
        .map(|_| {
            let mut image = ImageBgr8::new(camera.width, camera.height);
            sim.next_frame(image.data_mut()).expect("frame");
            image
        })
        .collect();

    let handed = Arc::new(Mutex::new(HashMap::new()));
    let source = PacedFrames {
        frames,
        next: 0,
        total: WARM_UP_FRAMES + MEASURED_FRAMES,
        start: None,
        handed: Arc::clone(&handed),
    };
    let mut client = PoseClient::bind("127.0.0.1:0".parse().expect("addr")).expect("client");
    let foxglove =
        FoxgloveSink::start("127.0.0.1:0".parse().expect("addr"), camera, 10.0).expect("foxglove");
    let ws_port = foxglove.port().expect("port");
    let dir = tempfile::tempdir().expect("tempdir");
    let record = RecordSink::create(
        &dir.path().join("bench.mcap"),
        ImageOutput::Raw,
        camera,
        padtrack_geometry::Calibration::default(),
        Default::default(),
        Rotation::default(),
    )
    .expect("record");

    // A Foxglove client subscribed to every channel, on its own thread.
    let ws_thread = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        rt.block_on(async move {
            use tokio_tungstenite::tungstenite::Message;
            use tokio_tungstenite::tungstenite::client::IntoClientRequest;
            let mut request = format!("ws://127.0.0.1:{ws_port}")
                .into_client_request()
                .expect("request");
            request.headers_mut().insert(
                "Sec-WebSocket-Protocol",
                "foxglove.sdk.v1".parse().expect("header"),
            );
            let (mut ws, _) = tokio_tungstenite::connect_async(request)
                .await
                .expect("connect");
            let mut next_sub = 1;
            let budget = Instant::now() + Duration::from_secs(60);
            while Instant::now() < budget {
                let message = tokio::time::timeout(Duration::from_secs(2), ws.next()).await;
                let Ok(Some(Ok(message))) = message else {
                    break;
                };
                if let Message::Text(text) = message {
                    let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
                    if v["op"] == "advertise" {
                        let subs: Vec<serde_json::Value> = v["channels"]
                            .as_array()
                            .into_iter()
                            .flatten()
                            .map(|c| {
                                next_sub += 1;
                                serde_json::json!({"id": next_sub, "channelId": c["id"]})
                            })
                            .collect();
                        let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                        let _ = ws.send(Message::Text(msg.to_string().into())).await;
                    }
                }
            }
        });
    });

    let tracking = Tracking::from_parts(
        Detector::new(camera, PadGeometry::default(), DetectorConfig::default()).expect("detector"),
        Tracker::new(TrackerConfig::default(), &[]).expect("tracker"),
    );
    let sinks: Vec<Box<dyn FrameSink>> = vec![Box::new(foxglove), Box::new(record)];
    // Give the WebSocket client time to connect and subscribe.
    std::thread::sleep(Duration::from_millis(300));
    let pipeline = Pipeline::start(
        Box::new(source),
        tracking,
        sinks,
        PipelineConfig {
            destinations: vec![client.local_addr().expect("addr")],
            realtime_priority: realtime,
            latency_cpu,
            ..PipelineConfig::default()
        },
    )
    .expect("pipeline");

    // The receiving client is a controller: latency-critical like tracking.
    padtrack_server::sched::apply_latency_settings(realtime, latency_cpu, "client");
    let mut latencies_ms = Vec::new();
    let mut robots_seen = 0usize;
    while let Ok(Some(d)) = client.recv_timeout(Duration::from_secs(2)) {
        let received = Instant::now();
        if d.frame < WARM_UP_FRAMES {
            continue;
        }
        robots_seen = robots_seen.max(d.robots.len());
        if let Some(at) = handed.lock().ok().and_then(|h| h.get(&d.frame).copied()) {
            latencies_ms.push((received - at).as_secs_f64() * 1e3);
        }
    }
    let report = pipeline.join();
    let _ = ws_thread.join();
    latencies_ms.sort_by(f64::total_cmp);
    if latencies_ms.is_empty() {
        eprintln!("no datagram received");
        std::process::exit(1);
    }
    let h = &report.health;
    println!(
        "pose latency, frame handed -> datagram received on 127.0.0.1 ({} frames at {FRAME_RATE_HZ} fps, {robots_seen} robots, Foxglove client + recording, real-time priority {realtime:?}, latency CPU {latency_cpu:?}):",
        latencies_ms.len()
    );
    println!(
        "  p50 {:.3} ms   p99 {:.3} ms   max {:.3} ms",
        percentile(&latencies_ms, 0.5),
        percentile(&latencies_ms, 0.99),
        latencies_ms[latencies_ms.len() - 1]
    );
    println!(
        "  pipeline handed -> sent: p50 {:.3} ms p99 {:.3} ms; tracking p50 {:.3} ms; frames dropped {}; sink drops {:?}",
        h.total_latency.p50_ms,
        h.total_latency.p99_ms,
        h.track_latency.p50_ms,
        h.frames_dropped,
        h.sink_dropped
    );
}
