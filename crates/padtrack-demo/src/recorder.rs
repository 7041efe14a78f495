//! The demo's recording: padtrack-server's [`RecordSink`] (video, poses,
//! pad overlays, transforms, calibration) plus the controller's messages
//! (commands as JSON and the formation scene), written on the sink's own
//! thread after each frame, so one writer owns the file.

use std::sync::mpsc::Receiver;

use padtrack_server::Result as ServerResult;
use padtrack_server::pipeline::{FrameSink, SinkItem};
use padtrack_server::record_sink::RecordSink;

use crate::control_node::{COMMANDS_SCHEMA, RecordExtra};
use crate::scene::FORMATION_TOPIC;

/// A [`RecordSink`] that also writes the controller's messages.
pub struct DemoRecordSink {
    inner: RecordSink,
    extras: Receiver<RecordExtra>,
}

impl std::fmt::Debug for DemoRecordSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DemoRecordSink").finish_non_exhaustive()
    }
}

impl DemoRecordSink {
    pub fn new(inner: RecordSink, extras: Receiver<RecordExtra>) -> Self {
        Self { inner, extras }
    }

    fn write_extras(&mut self) -> ServerResult<()> {
        let Some(writer) = self.inner.writer_mut() else {
            return Ok(());
        };
        let rec = |e: padtrack_mcap::Error| padtrack_server::Error::Recording(e.to_string());
        while let Ok(extra) = self.extras.try_recv() {
            match extra {
                RecordExtra::Json {
                    topic,
                    log_ns,
                    json,
                } => writer
                    .write_json(
                        topic,
                        "padtrack.Commands",
                        COMMANDS_SCHEMA.as_bytes(),
                        &json,
                        log_ns,
                    )
                    .map_err(rec)?,
                RecordExtra::Scene { log_ns, scene } => writer
                    .write_message(FORMATION_TOPIC, &scene, log_ns)
                    .map_err(rec)?,
            }
        }
        Ok(())
    }
}

impl FrameSink for DemoRecordSink {
    fn name(&self) -> String {
        "record".into()
    }

    fn consume(&mut self, item: &SinkItem) -> ServerResult<()> {
        self.inner.consume(item)?;
        self.write_extras()
    }

    fn finish(mut self: Box<Self>) -> ServerResult<()> {
        self.write_extras()?;
        Box::new(self.inner).finish()
    }
}
