//! `--record FILE.mcap`: the live channels into an MCAP recording
//! (padtrack-mcap's writer), with optional rotation by size or duration.
//!
//! Rotated files are named `STEM-0001.mcap`, `STEM-0002.mcap`, … beside
//! the first; each is a complete recording (calibration, metadata,
//! summary). Every chunk is written whole and flushed as it closes, so a
//! hard kill loses at most the chunk being written; an unfinished
//! recording found where a file is about to be written is set aside, not
//! overwritten.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use padtrack_geometry::{Calibration, Camera};
use padtrack_mcap::codec::OpenCvCodec;
use padtrack_mcap::writer::{ImageOutput, RecordingOptions, RecordingWriter};

use crate::error::{Error, Result};
use crate::pipeline::{FrameSink, SinkItem};

/// When to start a new file.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Rotation {
    /// Bytes of image data after which a new file starts (0: never).
    pub max_bytes: u64,
    /// Recorded seconds after which a new file starts (0: never).
    pub max_seconds: f64,
}

/// A [`FrameSink`] writing an MCAP recording.
pub struct RecordSink {
    base: PathBuf,
    options: RecordingOptions,
    camera: Camera,
    calibration: Calibration,
    settings: BTreeMap<String, String>,
    rotation: Rotation,
    writer: Option<RecordingWriter<BufWriter<File>>>,
    codec: OpenCvCodec,
    part: u32,
    file_bytes: u64,
    file_start_ns: Option<u64>,
    /// Every file written so far.
    pub files: Vec<PathBuf>,
}

impl std::fmt::Debug for RecordSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordSink")
            .field("base", &self.base)
            .finish_non_exhaustive()
    }
}

fn part_path(base: &Path, part: u32) -> PathBuf {
    if part == 0 {
        return base.to_path_buf();
    }
    let stem = base
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording".into());
    base.with_file_name(format!("{stem}-{part:04}.mcap"))
}

impl RecordSink {
    /// Creates the first file now, so a bad path fails at start-up.
    pub fn create(
        path: &Path,
        images: ImageOutput,
        camera: Camera,
        calibration: Calibration,
        settings: BTreeMap<String, String>,
        rotation: Rotation,
    ) -> Result<Self> {
        let mut sink = Self {
            base: path.to_path_buf(),
            options: RecordingOptions {
                images,
                // lz4, not zstd: at 500 frames/s zstd of raw frames needs a
                // whole core and the recorder dropped ~90 % of the frames;
                // lz4 keeps ~98 % for a slightly larger file.
                compression: Some(padtrack_mcap::writer::Compression::Lz4),
                ..RecordingOptions::default()
            },
            camera,
            calibration,
            settings,
            rotation,
            writer: None,
            codec: OpenCvCodec::new(),
            part: 0,
            file_bytes: 0,
            file_start_ns: None,
            files: Vec::new(),
        };
        sink.open_next(crate::pipeline::unix_now_ns())?;
        Ok(sink)
    }

    /// The open recording, for messages beyond the pipeline's (the demo's
    /// commands and formation scene).
    pub fn writer_mut(&mut self) -> Option<&mut RecordingWriter<BufWriter<File>>> {
        self.writer.as_mut()
    }

    fn open_next(&mut self, log_time_ns: u64) -> Result<()> {
        let path = part_path(&self.base, self.part);
        // An unfinished recording of an earlier run is moved aside, never
        // overwritten (docs/recordings.md).
        if let Some(aside) = padtrack_mcap::writer::set_aside_unfinished(&path)
            .map_err(|e| Error::Recording(e.to_string()))?
        {
            tracing::warn!("{aside}");
        }
        let file = File::create(&path)
            .map_err(|e| Error::io(format!("creating recording {}", path.display()), e))?;
        let rec = |e: padtrack_mcap::Error| Error::Recording(format!("{}: {e}", path.display()));
        let mut writer =
            RecordingWriter::new(BufWriter::new(file), self.options.clone()).map_err(rec)?;
        let mut metadata = self.settings.clone();
        metadata.insert(
            "tool".into(),
            format!("padtrack {}", env!("CARGO_PKG_VERSION")),
        );
        metadata.insert("part".into(), self.part.to_string());
        writer.write_metadata("padtrack", metadata).map_err(rec)?;
        writer
            .write_calibration(&self.camera, &self.calibration, log_time_ns)
            .map_err(rec)?;
        self.files.push(path);
        self.writer = Some(writer);
        self.file_bytes = 0;
        self.file_start_ns = None;
        Ok(())
    }

    fn finish_current(&mut self) -> Result<()> {
        if let Some(writer) = self.writer.take() {
            writer
                .finish()
                .map_err(|e| Error::Recording(format!("finishing the recording: {e}")))?;
        }
        Ok(())
    }

    fn rotation_due(&self, stamp_ns: u64) -> bool {
        let by_size = self.rotation.max_bytes > 0 && self.file_bytes >= self.rotation.max_bytes;
        let by_time = self.rotation.max_seconds > 0.0
            && self.file_start_ns.is_some_and(|start| {
                stamp_ns.saturating_sub(start) as f64 * 1e-9 >= self.rotation.max_seconds
            });
        by_size || by_time
    }
}

impl FrameSink for RecordSink {
    fn name(&self) -> String {
        "record".into()
    }

    fn consume(&mut self, item: &SinkItem) -> Result<()> {
        let stamp_ns = item.frame.meta.capture_ns;
        if self.rotation_due(stamp_ns) {
            self.finish_current()?;
            self.part += 1;
            self.open_next(item.publish_ns)?;
        }
        self.file_start_ns.get_or_insert(stamp_ns);
        let Some(writer) = self.writer.as_mut() else {
            return Err(Error::Recording("no open recording".into()));
        };
        let rec = |e: padtrack_mcap::Error| Error::Recording(e.to_string());
        writer
            .write_image(
                item.publish_ns,
                stamp_ns,
                &item.frame.image,
                &mut self.codec,
            )
            .map_err(rec)?;
        writer
            .write_tracking(item.publish_ns, stamp_ns, &item.robots, &item.pads)
            .map_err(rec)?;
        self.file_bytes += item.frame.image.data.len() as u64;
        Ok(())
    }

    fn finish(mut self: Box<Self>) -> Result<()> {
        self.finish_current()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use padtrack_types::{Frame, FrameMeta, ImageBgr8};
    use std::sync::Arc;

    fn item(stamp_ns: u64) -> SinkItem {
        let image = ImageBgr8::new(64, 48);
        SinkItem {
            frame: Arc::new(Frame {
                meta: FrameMeta {
                    seq: 0,
                    capture_ns: stamp_ns,
                    width: 64,
                    height: 48,
                },
                image,
            }),
            robots: Vec::new(),
            pads: Vec::new(),
            publish_ns: 1_000 + stamp_ns,
            health: None,
        }
    }

    #[test]
    fn rotation_by_duration_writes_complete_files() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("live.mcap");
        let mut sink = RecordSink::create(
            &base,
            ImageOutput::Raw,
            Camera::default(),
            Calibration::default(),
            BTreeMap::new(),
            Rotation {
                max_bytes: 0,
                max_seconds: 1.0,
            },
        )
        .unwrap();
        // 0.25 s apart: a new file every four frames.
        for i in 0..10u64 {
            sink.consume(&item(i * 250_000_000)).unwrap();
        }
        let files = sink.files.clone();
        Box::new(sink).finish().unwrap();
        assert_eq!(files.len(), 3, "{files:?}");
        assert_eq!(files[1], dir.path().join("live-0001.mcap"));
        for f in &files {
            let bytes = std::fs::read(f).unwrap();
            let summary = padtrack_mcap::summary::read_summary(&bytes)
                .into_readable()
                .expect("summary written");
            assert!(summary.statistics.unwrap().message_count > 0);
        }
    }

    #[test]
    fn rotated_parts_are_numbered_beside_the_first() {
        let base = Path::new("/tmp/run/live.mcap");
        assert_eq!(part_path(base, 0), base);
        assert_eq!(part_path(base, 3), Path::new("/tmp/run/live-0003.mcap"));
    }
}
