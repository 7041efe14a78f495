//! Every frame accounted for, end to end: the capture queue, tracking and
//! each sink (a slow recorder above all), in the health, at the end and in
//! the recording's own metadata, read back with the mcap crate.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use padtrack_geometry::{Calibration, Camera, PadGeometry};
use padtrack_mcap::writer::{ImageOutput, POSES_TOPIC};
use padtrack_server::foxglove_sink::HEALTH_TOPIC;
use padtrack_server::health::{HealthSnapshot, SinkHealth};
use padtrack_server::pipeline::{
    FrameSink, HealthSource, Pipeline, PipelineConfig, PipelineReport, SinkItem, SinkStatus,
    Tracking,
};
use padtrack_server::record_sink::{DROPS_METADATA, RecordSink, Rotation};
use padtrack_server::sim_source::{SimPacing, SimSource};
use padtrack_server::source::FrameSource;
use padtrack_server::{RecordingError, Result};
use padtrack_sim::{Profile, RenderConfig, SimConfig};
use padtrack_types::{BedPose, Frame, RobotId};
use padtrack_vision::{Detector, DetectorConfig, Tracker, TrackerConfig};

/// Per-frame delay of the slow recorder: far longer than tracking takes.
const SLOW_SINK_DELAY: Duration = Duration::from_millis(15);

fn sim() -> (SimSource, Camera) {
    let render = RenderConfig::profile(Profile::Ideal);
    let camera = render.camera;
    let config = SimConfig {
        render,
        frame_rate_hz: 500.0,
        seed: 5,
        ..SimConfig::default()
    };
    let robots = [
        (RobotId(1), BedPose::new(800.0, 700.0, 0.2)),
        (RobotId(2), BedPose::new(1600.0, 1000.0, -1.0)),
    ];
    let source = SimSource::from_config(
        config,
        &robots,
        "ideal",
        "127.0.0.1:0".parse().unwrap(),
        SimPacing::FlatOut,
    )
    .unwrap();
    (source, camera)
}

fn tracking(camera: Camera) -> Tracking {
    Tracking::from_parts(
        Detector::new(camera, PadGeometry::default(), DetectorConfig::default()).unwrap(),
        Tracker::new(TrackerConfig::default(), &[]).unwrap(),
    )
}

/// The first `frames` frames of a source (`u64::MAX`: endless).
struct Limited {
    inner: SimSource,
    left: u64,
}

impl FrameSource for Limited {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        self.inner.next_frame()
    }

    fn describe(&self) -> String {
        "limited sim".into()
    }
}

/// A recorder on a slow disk: the real [`RecordSink`], each frame late.
struct SlowRecorder(RecordSink);

impl FrameSink for SlowRecorder {
    fn name(&self) -> String {
        self.0.name()
    }

    fn consume(&mut self, item: &SinkItem) -> Result<()> {
        std::thread::sleep(SLOW_SINK_DELAY);
        self.0.consume(item)
    }

    fn finish(self: Box<Self>) -> Result<()> {
        Box::new(self.0).finish()
    }

    fn status(&self) -> Option<Arc<SinkStatus>> {
        self.0.status()
    }

    fn attach_health(&mut self, health: HealthSource) {
        self.0.attach_health(health);
    }
}

fn assert_frames_accounted(h: &HealthSnapshot) {
    assert_eq!(
        h.frames_in,
        h.frames_processed + h.frames_dropped + h.frames_failed,
        "{h:?}"
    );
    assert_eq!(h.frames_in_flight(), 0);
    for sink in &h.sinks {
        assert_eq!(sink.handed, h.frames_processed, "{sink:?}");
        assert_eq!(
            sink.handed,
            sink.consumed + sink.queue_dropped + sink.failed + sink.after_stop,
            "{sink:?}"
        );
    }
    let by_name: Vec<(String, u64)> = h
        .sinks
        .iter()
        .map(|s| (s.name.clone(), s.queue_dropped))
        .collect();
    assert_eq!(h.sink_dropped, by_name);
}

fn record_of(report: &PipelineReport) -> SinkHealth {
    report
        .health
        .sinks
        .iter()
        .find(|s| s.name == "record")
        .cloned()
        .expect("a record sink")
}

#[test]
fn a_slow_recorder_accounts_for_every_frame_in_the_health_and_the_file() {
    const FRAMES: u64 = 150;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("slow.mcap");
    let (inner, camera) = sim();
    let recorder = RecordSink::create(
        &path,
        ImageOutput::Raw,
        camera,
        Calibration::default(),
        BTreeMap::new(),
        Rotation::default(),
    )
    .unwrap();
    let config = PipelineConfig {
        sink_queue: 2,
        health_every: Duration::from_millis(100),
        ..PipelineConfig::default()
    };
    let report = Pipeline::start(
        Box::new(Limited {
            inner,
            left: FRAMES,
        }),
        tracking(camera),
        vec![Box::new(SlowRecorder(recorder))],
        config,
    )
    .unwrap()
    .run_to_end();
    assert!(report.sink_errors.is_empty(), "{:?}", report.sink_errors);
    let h = &report.health;
    assert_eq!(h.frames_in, FRAMES);
    assert_frames_accounted(h);
    let record = record_of(&report);
    assert!(
        record.queue_dropped > 0,
        "the slow recorder dropped nothing: {record:?}"
    );
    assert_eq!((record.failed, record.after_stop, record.lost), (0, 0, 0));
    assert!(record.stopped.is_none());
    // The exit line says it all.
    let line = h.counts_line();
    assert!(
        line.contains(&format!(
            "record: {} handed, {} kept, {} dropped (queue full)",
            record.handed,
            record.kept(),
            record.queue_dropped
        )),
        "{line}"
    );

    // The file, read by the mcap crate: one pose message per kept frame,
    // and the same counts in its padtrack-drops metadata.
    let bytes = std::fs::read(&path).unwrap();
    let mut poses = 0u64;
    let mut health_messages = 0u64;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        match message.channel.topic.as_str() {
            POSES_TOPIC => poses += 1,
            HEALTH_TOPIC => {
                let json: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
                assert!(json["sinks"].is_array(), "{json}");
                health_messages += 1;
            }
            _ => {}
        }
    }
    assert_eq!(poses, record.kept());
    assert_eq!(poses, h.frames_processed - record.not_kept());
    let metadata = metadata_named(&bytes, DROPS_METADATA);
    let expect = |key: &str, value: u64| {
        assert_eq!(
            metadata.get(key),
            Some(&value.to_string()),
            "{key}: {metadata:?}"
        );
    };
    expect("frames_in", h.frames_in);
    expect("frames_processed", h.frames_processed);
    expect("frames_dropped", h.frames_dropped);
    expect("frames_failed", h.frames_failed);
    expect("recorder.handed", record.handed);
    expect("recorder.consumed", record.consumed);
    expect("recorder.queue_dropped", record.queue_dropped);
    expect("frames_in_file", poses);
    // Snapshots went to the recorder every 100 ms; those its queue kept
    // are in the file.
    assert!(health_messages <= poses);
}

fn metadata_named(bytes: &[u8], name: &str) -> BTreeMap<String, String> {
    let summary = mcap::Summary::read(bytes).unwrap().expect("a summary");
    let index = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == name)
        .unwrap_or_else(|| panic!("no {name} metadata"));
    mcap::read::metadata(bytes, index).unwrap().metadata
}

/// A stop in the middle of a run (a signal) leaves no frame unaccounted:
/// frames taken while stopping are processed or counted dropped.
#[test]
fn stopping_mid_run_leaves_no_frame_unaccounted() {
    for attempt in 0..3 {
        let (inner, camera) = sim();
        let pipeline = Pipeline::start(
            Box::new(Limited {
                inner,
                left: u64::MAX,
            }),
            tracking(camera),
            Vec::new(),
            PipelineConfig::default(),
        )
        .unwrap();
        std::thread::sleep(Duration::from_millis(150 + 40 * attempt));
        let report = pipeline.join();
        assert!(report.health.frames_in > 0);
        assert_frames_accounted(&report.health);
    }
}

/// A sink that fails every other frame and then gives up for good.
struct Failing {
    taken: u64,
    stop_after: u64,
    status: Arc<SinkStatus>,
    seen_after_stop: Arc<AtomicU64>,
}

impl FrameSink for Failing {
    fn name(&self) -> String {
        "failing".into()
    }

    fn consume(&mut self, _item: &SinkItem) -> Result<()> {
        if self.status.is_stopped() {
            self.seen_after_stop.fetch_add(1, Ordering::SeqCst);
            return Ok(());
        }
        self.taken += 1;
        if self.taken == self.stop_after {
            self.status.stop("the disk went away");
            return Err(RecordingError::Refused("the disk went away".into()).into());
        }
        if self.taken.is_multiple_of(2) {
            return Err(RecordingError::Refused(format!("frame {} refused", self.taken)).into());
        }
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<()> {
        Ok(())
    }

    fn status(&self) -> Option<Arc<SinkStatus>> {
        Some(Arc::clone(&self.status))
    }
}

/// A sink's failures and its stop are counted apart from its queue drops,
/// its stop is in the health with why, and tracking goes on without it.
#[test]
fn a_sink_that_fails_then_stops_is_counted_and_tracking_goes_on() {
    const FRAMES: u64 = 80;
    let (inner, camera) = sim();
    let seen_after_stop = Arc::new(AtomicU64::new(0));
    let sink = Failing {
        taken: 0,
        stop_after: 20,
        status: Arc::new(SinkStatus::default()),
        seen_after_stop: Arc::clone(&seen_after_stop),
    };
    let config = PipelineConfig {
        // Every frame reaches the sink: the counts are exact.
        frame_queue: 128,
        sink_queue: 128,
        ..PipelineConfig::default()
    };
    let report = Pipeline::start(
        Box::new(Limited {
            inner,
            left: FRAMES,
        }),
        tracking(camera),
        vec![Box::new(sink)],
        config,
    )
    .unwrap()
    .run_to_end();
    let h = &report.health;
    assert_eq!(h.frames_processed, FRAMES);
    assert_frames_accounted(h);
    let sink = &h.sinks[0];
    // Frames 2, 4, …, 18 refused, frame 20 the last failure; 1, 3, …, 19 kept.
    assert_eq!(
        (sink.consumed, sink.failed, sink.queue_dropped),
        (10, 10, 0)
    );
    assert_eq!(sink.after_stop, FRAMES - 20);
    assert_eq!(seen_after_stop.load(Ordering::SeqCst), FRAMES - 20);
    assert_eq!(sink.stopped.as_deref(), Some("the disk went away"));
    assert!(h.counts_line().contains("60 after it stopped; STOPPED"));
    assert_eq!(h.stopped_sinks().count(), 1);
    // The first error is the one reported.
    assert_eq!(
        report.sink_errors,
        vec!["recording: frame 2 refused".to_owned()]
    );
}
