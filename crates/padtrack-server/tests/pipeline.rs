//! The live pipeline on a simulated camera: poses reach a UDP client, a
//! failing source is retried, a slow sink never stalls tracking.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use padtrack_geometry::PadGeometry;
use padtrack_protocol::client::PoseClient;
use padtrack_server::pipeline::{FrameSink, Pipeline, PipelineConfig, SinkItem, Tracking};
use padtrack_server::sim_source::{SimPacing, SimSource};
use padtrack_server::source::FrameSource;
use padtrack_server::{Result, SourceError};
use padtrack_sim::{Profile, RenderConfig, SimConfig};
use padtrack_types::{BedPose, Frame, RobotId};
use padtrack_vision::{Detector, DetectorConfig, Tracker, TrackerConfig};

const ROBOT_POSES: [(f64, f64, f64); 2] = [(700.0, 600.0, 0.3), (1700.0, 1100.0, -2.0)];

fn sim_source(frames_per_s: f64) -> (SimSource, padtrack_geometry::Camera) {
    let render = RenderConfig::profile(Profile::Realistic);
    let camera = render.camera;
    let config = SimConfig {
        render,
        frame_rate_hz: frames_per_s,
        seed: 7,
        ..SimConfig::default()
    };
    let robots: Vec<(RobotId, BedPose)> = ROBOT_POSES
        .iter()
        .enumerate()
        .map(|(i, &(x, y, t))| (RobotId(i as u32 + 1), BedPose::new(x, y, t)))
        .collect();
    let source = SimSource::from_config(
        config,
        &robots,
        "realistic",
        "127.0.0.1:0".parse().unwrap(),
        SimPacing::FlatOut,
    )
    .unwrap();
    (source, camera)
}

fn tracking(camera: padtrack_geometry::Camera) -> Tracking {
    Tracking::from_parts(
        Detector::new(camera, PadGeometry::default(), DetectorConfig::default()).unwrap(),
        Tracker::new(TrackerConfig::default(), &[]).unwrap(),
    )
}

/// Runs a finite source through tracking and one sink to its end.
fn run_with_sink(
    source: Box<dyn FrameSource>,
    camera: padtrack_geometry::Camera,
    sink: Box<dyn FrameSink>,
    config: PipelineConfig,
) -> padtrack_server::pipeline::PipelineReport {
    Pipeline::start(source, tracking(camera), vec![sink], config)
        .unwrap()
        .run_to_end()
}

/// A source of `frames` frames that fails `failures` times in the middle.
struct FlakySource {
    inner: SimSource,
    produced: u32,
    frames: u32,
    fail_after: u32,
    failures_left: u32,
    reopened: Arc<AtomicU32>,
}

impl FrameSource for FlakySource {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        if self.produced >= self.frames {
            return Ok(None);
        }
        if self.produced == self.fail_after && self.failures_left > 0 {
            self.failures_left -= 1;
            return Err(SourceError::Invalid("camera unplugged".into()).into());
        }
        self.produced += 1;
        self.inner.next_frame()
    }

    fn describe(&self) -> String {
        "flaky".into()
    }

    fn reopen(&mut self) -> Result<()> {
        self.reopened.fetch_add(1, Ordering::SeqCst);
        Ok(())
    }
}

/// A sink that takes far longer per frame than tracking does.
struct SlowSink {
    seen: Arc<AtomicU32>,
}

impl FrameSink for SlowSink {
    fn name(&self) -> String {
        "slow".into()
    }

    fn consume(&mut self, _item: &SinkItem) -> Result<()> {
        std::thread::sleep(Duration::from_millis(20));
        self.seen.fetch_add(1, Ordering::SeqCst);
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<()> {
        Ok(())
    }
}

#[test]
fn poses_reach_a_udp_client_with_ids_and_sequence() {
    let (source, camera) = sim_source(50.0);
    let mut client = PoseClient::bind("127.0.0.1:0".parse().unwrap()).unwrap();
    let config = PipelineConfig {
        destinations: vec![client.local_addr().unwrap()],
        // Every frame processed: the test asserts on each one.
        frame_queue: 64,
        ..PipelineConfig::default()
    };
    let source = FlakySource {
        inner: source,
        produced: 0,
        frames: 30,
        fail_after: 10,
        failures_left: 2,
        reopened: Arc::new(AtomicU32::new(0)),
    };
    let reopened = Arc::clone(&source.reopened);
    let config = PipelineConfig {
        retry_initial: Duration::from_millis(5),
        ..config
    };
    let pipeline = Pipeline::start(Box::new(source), tracking(camera), Vec::new(), config).unwrap();
    let mut datagrams = Vec::new();
    for _ in 0..200 {
        match client.recv_timeout(Duration::from_secs(5)).unwrap() {
            Some(d) => {
                datagrams.push(d);
                if datagrams.len() == 30 {
                    break;
                }
            }
            None => break,
        }
    }
    let report = pipeline.run_to_end();
    assert_eq!(datagrams.len(), 30, "{:?}", report.health);
    for (i, d) in datagrams.iter().enumerate() {
        assert_eq!(d.seq, i as u64);
        assert_eq!(d.robots.len(), 2, "frame {i}: {:?}", d.robots);
    }
    let first_ids: Vec<u32> = datagrams[0].robots.iter().map(|r| r.id).collect();
    for d in &datagrams {
        let mut ids: Vec<u32> = d.robots.iter().map(|r| r.id).collect();
        ids.sort_unstable();
        let mut expected = first_ids.clone();
        expected.sort_unstable();
        assert_eq!(ids, expected, "identities stay stable");
    }
    assert_eq!(report.health.source_errors, 2);
    assert_eq!(reopened.load(Ordering::SeqCst), 2);
    assert_eq!(report.health.frames_processed, 30);
    assert_eq!(client.stats.sequence.lost, 0);
}

#[test]
fn a_slow_sink_drops_its_oldest_items_and_never_stalls_tracking() {
    let (source, camera) = sim_source(500.0);
    let source = FlakySource {
        inner: source,
        produced: 0,
        frames: 60,
        fail_after: u32::MAX,
        failures_left: 0,
        reopened: Arc::new(AtomicU32::new(0)),
    };
    let seen = Arc::new(AtomicU32::new(0));
    let sink = SlowSink {
        seen: Arc::clone(&seen),
    };
    let config = PipelineConfig {
        frame_queue: 64,
        sink_queue: 2,
        ..PipelineConfig::default()
    };
    let report = run_with_sink(Box::new(source), camera, Box::new(sink), config);
    assert_eq!(report.health.frames_processed, 60);
    let dropped: u64 = report.health.sink_dropped.iter().map(|(_, n)| n).sum();
    assert!(dropped > 0, "the slow sink must have dropped frames");
    assert_eq!(u64::from(seen.load(Ordering::SeqCst)) + dropped, 60);
}

/// Notes the CPUs its thread may run on.
struct AffinitySink {
    cpus: Arc<std::sync::Mutex<Vec<usize>>>,
}

impl FrameSink for AffinitySink {
    fn name(&self) -> String {
        "affinity".into()
    }

    fn consume(&mut self, _item: &SinkItem) -> Result<()> {
        *self.cpus.lock().unwrap() = padtrack_server::sched::allowed_cpus();
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<()> {
        Ok(())
    }
}

/// Wraps a source, noting the CPUs the capture thread may run on.
struct AffinitySource {
    inner: SimSource,
    left: u32,
    cpus: Arc<std::sync::Mutex<Vec<usize>>>,
}

impl FrameSource for AffinitySource {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        *self.cpus.lock().unwrap() = padtrack_server::sched::allowed_cpus();
        self.inner.next_frame()
    }

    fn describe(&self) -> String {
        "affinity".into()
    }
}

#[test]
fn latency_settings_pin_capture_and_keep_sinks_off_its_cpu() {
    let allowed = padtrack_server::sched::allowed_cpus();
    let latency_cpu = allowed[0];
    let (inner, camera) = sim_source(500.0);
    let capture_cpus = Arc::new(std::sync::Mutex::new(Vec::new()));
    let sink_cpus = Arc::new(std::sync::Mutex::new(Vec::new()));
    let source = AffinitySource {
        inner,
        left: 20,
        cpus: Arc::clone(&capture_cpus),
    };
    let config = PipelineConfig {
        frame_queue: 64,
        // Granted or refused (an unprivileged run): the pipeline runs.
        realtime_priority: Some(padtrack_server::sched::SUGGESTED_REALTIME_PRIORITY),
        latency_cpu: Some(latency_cpu),
        ..PipelineConfig::default()
    };
    let sink = AffinitySink {
        cpus: Arc::clone(&sink_cpus),
    };
    let report = run_with_sink(Box::new(source), camera, Box::new(sink), config);
    assert_eq!(report.health.frames_processed, 20);
    assert_eq!(*capture_cpus.lock().unwrap(), vec![latency_cpu]);
    let sink_cpus = sink_cpus.lock().unwrap().clone();
    if allowed.len() > 1 {
        assert!(!sink_cpus.contains(&latency_cpu), "{sink_cpus:?}");
        assert_eq!(sink_cpus.len(), allowed.len() - 1);
    } else {
        assert_eq!(sink_cpus, allowed, "one CPU: sinks share it");
    }
}

/// Under a white-balance cast the daemon's tracking (`Tracking::with_robots`,
/// which follows the light) finds both robots in every frame, and the health
/// snapshot (also published on Foxglove's `/padtrack/health`) shows the
/// colour model it learnt: gains that undo the cast.
#[test]
fn health_shows_the_colour_model_learnt_under_a_cast() {
    let cast_bgr = [1.25, 1.0, 0.8];
    let mut render = RenderConfig::profile(Profile::Realistic);
    render.room.cast = Some(padtrack_sim::ColourCast {
        gain_bgr: cast_bgr,
        drift_to_bgr: None,
        drift_period_s: 240.0,
    });
    let camera = render.camera;
    let config = SimConfig {
        render,
        frame_rate_hz: 50.0,
        seed: 7,
        ..SimConfig::default()
    };
    let robots: Vec<(RobotId, BedPose)> = ROBOT_POSES
        .iter()
        .enumerate()
        .map(|(i, &(x, y, t))| (RobotId(i as u32 + 1), BedPose::new(x, y, t)))
        .collect();
    let source = SimSource::from_config(
        config,
        &robots,
        "realistic",
        "127.0.0.1:0".parse().unwrap(),
        SimPacing::FlatOut,
    )
    .unwrap();
    let source = FlakySource {
        inner: source,
        produced: 0,
        frames: 20,
        fail_after: u32::MAX,
        failures_left: 0,
        reopened: Arc::new(AtomicU32::new(0)),
    };
    let tracking = Tracking::with_robots(
        camera,
        PadGeometry::default(),
        &[],
        &padtrack_server::tracking::TrackingSettings::default(),
    )
    .unwrap();
    let config = PipelineConfig {
        frame_queue: 64,
        ..PipelineConfig::default()
    };
    let report = Pipeline::start(Box::new(source), tracking, Vec::new(), config)
        .unwrap()
        .run_to_end();
    let health = &report.health;
    assert_eq!(health.frames_processed, 20, "{health:?}");
    assert_eq!(health.robots_tracked, 2, "{health:?}");
    let model = health
        .colour_model
        .expect("the colour model is in the health");
    assert!(model.learnt && model.updates > 0, "{model:?}");
    // g ⊙ cast is uniform when the cast is undone (within 5 % per channel).
    let undone: Vec<f64> = (0..3).map(|k| model.gain_bgr[k] * cast_bgr[k]).collect();
    let mean = undone.iter().sum::<f64>() / 3.0;
    assert!(
        undone.iter().all(|u| (u / mean - 1.0).abs() < 0.05),
        "{model:?}"
    );
    let json = serde_json::to_value(health).unwrap();
    assert!(json["colour_model"]["gain_bgr"].is_array(), "{json}");
    assert!(
        json["colour_model"]["yellow"]["balanced_hue_deg"].is_number(),
        "{json}"
    );
}
