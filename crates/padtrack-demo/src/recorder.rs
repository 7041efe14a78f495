//! The demo's recording. padtrack-server's [`RecordSink`] owns the file
//! (metadata, calibration, summary); this sink writes into it, on the
//! pipeline's sink thread, so one writer owns the file:
//!
//! - every frame's tracking (poses, pad overlays, transforms);
//! - the camera image, JPEG, at most every `image_period_ns` of capture time
//!   (the bulk of the file: the noisy 768×576 frames take ~120 kB each);
//! - the bed outline (`/padtrack/scene`, as the live view's), once;
//! - the controller's command batches (JSON, `/padtrack/commands`) and the
//!   formation scene (`/padtrack/formation`).
//!
//! A write that fails for good (a full disk) stops the recording through
//! [`RecordSink::write_with`]: the file is finished with what fit, the
//! frames the cut cost are counted, and the run goes on.
//!
//! Log times are the frames' capture times (simulated time from 0, the
//! calibration's log time too), so the recording plays back in Foxglove at
//! the simulated speed however fast the run went, and a lockstep run
//! records the same messages every time.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use padtrack_server::pipeline::{HealthSource, SinkStatus};
use std::sync::mpsc::Receiver;

use foxglove::messages::SceneUpdate;
use padtrack_mcap::OpenCvCodec;
use padtrack_server::Result as ServerResult;
use padtrack_server::foxglove_sink::SCENE_TOPIC;
use padtrack_server::pipeline::{FrameSink, SinkItem};
use padtrack_server::record_sink::RecordSink;

use crate::control_node::{COMMANDS_SCHEMA, RecordExtra};
use crate::scene::FORMATION_TOPIC;

/// A sink writing the demo's recording into a [`RecordSink`]'s file.
pub struct DemoRecordSink {
    inner: RecordSink,
    extras: Receiver<RecordExtra>,
    consumed: Arc<AtomicU64>,
    codec: OpenCvCodec,
    image_period_ns: u64,
    next_image_ns: u64,
    /// The bed outline, written with the first frame.
    outline: Option<SceneUpdate>,
}

impl std::fmt::Debug for DemoRecordSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DemoRecordSink").finish_non_exhaustive()
    }
}

impl DemoRecordSink {
    /// `image_period_ns`: shortest capture-time interval between two
    /// recorded images (0: every frame); `outline`: the bed outline scene.
    pub fn new(
        inner: RecordSink,
        extras: Receiver<RecordExtra>,
        image_period_ns: u64,
        outline: SceneUpdate,
    ) -> Self {
        Self {
            inner,
            extras,
            consumed: Arc::new(AtomicU64::new(0)),
            codec: OpenCvCodec::new(),
            image_period_ns,
            next_image_ns: 0,
            outline: Some(outline),
        }
    }

    /// Frames taken so far (written or failed), to pace the simulator by.
    pub fn consumed(&self) -> Arc<AtomicU64> {
        Arc::clone(&self.consumed)
    }

    fn write_frame(&mut self, item: &SinkItem) -> ServerResult<()> {
        let stamp_ns = item.frame.meta.capture_ns;
        if let Some(outline) = self.outline.take() {
            self.inner
                .write_with(false, |w| w.write_message(SCENE_TOPIC, &outline, stamp_ns))?;
        }
        if stamp_ns >= self.next_image_ns {
            self.next_image_ns = stamp_ns.saturating_add(self.image_period_ns);
            let codec = &mut self.codec;
            self.inner.write_with(false, |w| {
                w.write_image(stamp_ns, stamp_ns, &item.frame.image, codec)
            })?;
        }
        self.inner.write_with(true, |w| {
            w.write_tracking(stamp_ns, stamp_ns, &item.robots, &item.pads)
        })?;
        Ok(())
    }

    fn write_extras(&mut self) -> ServerResult<()> {
        // Taken even once the recording has stopped: the controller's
        // channel must not fill up.
        while let Ok(extra) = self.extras.try_recv() {
            match extra {
                RecordExtra::Json {
                    topic,
                    log_ns,
                    json,
                } => self.inner.write_with(false, |w| {
                    w.write_json(
                        topic,
                        "padtrack.Commands",
                        COMMANDS_SCHEMA.as_bytes(),
                        &json,
                        log_ns,
                    )
                })?,
                RecordExtra::Scene { log_ns, scene } => self
                    .inner
                    .write_with(false, |w| w.write_message(FORMATION_TOPIC, &scene, log_ns))?,
            };
        }
        Ok(())
    }
}

impl FrameSink for DemoRecordSink {
    fn name(&self) -> String {
        "record".into()
    }

    fn consume(&mut self, item: &SinkItem) -> ServerResult<()> {
        let written = self.write_frame(item);
        self.consumed.fetch_add(1, Ordering::Release);
        written?;
        self.write_extras()
    }

    fn status(&self) -> Option<Arc<SinkStatus>> {
        self.inner.status()
    }

    fn attach_health(&mut self, health: HealthSource) {
        self.inner.attach_health(health);
    }

    fn finish(mut self: Box<Self>) -> ServerResult<()> {
        self.write_extras()?;
        Box::new(self.inner).finish()
    }
}
