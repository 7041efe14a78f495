//! `padtrack record`'s recording: one MCAP file written frame by frame on
//! the caller's thread (no queue, no rotation: every frame the source
//! gives is kept), behind the same fuse and with the same cut-and-seal on
//! failure as the daemon's [`crate::record_sink`].
//!
//! [`RecordSettings`] is what `record` runs with, checked once;
//! [`FrameRecording`] owns the file from its header to its summary.
//! Chunks are flushed as they fill and at least every [`FLUSH_EVERY_NS`]
//! of capture time, so a hard kill loses only the chunk being written.
//! When a write fails the file is cut back to its last complete record and
//! finished there ([`crate::record_sink::CutPlan`]); the error names the
//! file, says what was kept and carries the cause.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use padtrack_geometry::{Calibration, Camera};
use padtrack_mcap::codec::OpenCvCodec;
use padtrack_mcap::writer::{
    self, Compression, ImageOutput, POSES_TOPIC, RecordingOptions, RecordingWriter, SetAside,
};
use padtrack_types::{ImageBgr8, Nanos, PadDetection, RobotPose};

use crate::error::{Error, Result, error_chain};
use crate::record_sink::{CutPlan, DROPS_METADATA, FusedFile, Recording};
use crate::source::{SourceOptions, SourceUri};
use crate::tracking::TrackingSettings;

/// Finish the current chunk at least this often (capture time), ns:
/// bounds what a hard kill can lose.
pub const FLUSH_EVERY_NS: u64 = 1_000_000_000;
/// Most frames one recording takes.
pub const MAX_RECORD_FRAMES: u64 = 100_000_000;

/// Everything `padtrack record` runs with, checked once.
#[derive(Debug, Clone)]
pub struct RecordSettings {
    /// The frame source.
    pub source: SourceUri,
    /// How it is opened ([`crate::source::open`]).
    pub source_options: SourceOptions,
    /// The recording file.
    pub out: PathBuf,
    /// Raw or compressed frames.
    pub images: ImageOutput,
    /// Chunk compression (`None`: uncompressed chunks).
    pub chunk_compression: Option<Compression>,
    /// Stop after this much capture time, ns.
    pub duration_ns: Option<Nanos>,
    /// Stop after this many frames (at most [`MAX_RECORD_FRAMES`]).
    pub max_frames: u64,
    /// The tracker's settings.
    pub tracking: TrackingSettings,
}

/// The drop counts stored in the recording: `record` takes every frame in
/// turn, so frames are only ever lost to a failed write.
fn drops_entries(frames_in: u64, recorded: u64) -> BTreeMap<String, String> {
    let dropped = frames_in.saturating_sub(recorded);
    BTreeMap::from([
        ("frames_in".to_owned(), frames_in.to_string()),
        ("frames_processed".to_owned(), frames_in.to_string()),
        ("frames_dropped".to_owned(), "0".to_owned()),
        ("frames_failed".to_owned(), "0".to_owned()),
        ("recorder.handed".to_owned(), frames_in.to_string()),
        ("recorder.consumed".to_owned(), recorded.to_string()),
        ("recorder.lost".to_owned(), dropped.to_string()),
        ("frames_in_file".to_owned(), recorded.to_string()),
    ])
}

/// A recording being written frame by frame.
pub struct FrameRecording {
    path: PathBuf,
    /// `None` once a write failed or the file was finished.
    out: Option<Recording>,
    codec: OpenCvCodec,
    frames: u64,
    last_flush_ns: Nanos,
}

impl std::fmt::Debug for FrameRecording {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameRecording")
            .field("path", &self.path)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl FrameRecording {
    /// Creates `path` and writes the header, `metadata`, the camera and
    /// calibration, and flushes them. An unfinished recording of an
    /// earlier run found at `path` is moved aside first, never
    /// overwritten (returned, to be reported).
    pub fn create(
        path: &Path,
        images: ImageOutput,
        compression: Option<Compression>,
        metadata: BTreeMap<String, String>,
        camera: &Camera,
        calibration: &Calibration,
    ) -> Result<(Self, Option<SetAside>)> {
        let aside = writer::set_aside_unfinished(path).map_err(|source| Error::RecordingFile {
            path: path.to_owned(),
            doing: "cannot be checked".into(),
            source,
        })?;
        let file = File::create(path)
            .map_err(|e| Error::io(format!("{}: cannot be created", path.display()), e))?;
        let mut recording = Self {
            path: path.to_owned(),
            out: None,
            codec: OpenCvCodec::new(),
            frames: 0,
            last_flush_ns: 0,
        };
        let started = RecordingWriter::new(
            BufWriter::new(FusedFile::new(file)),
            RecordingOptions {
                images,
                compression,
                ..RecordingOptions::default()
            },
        )
        .and_then(|mut out| {
            let written = out
                .write_metadata(writer::METADATA_NAME, metadata)
                .and_then(|()| out.write_calibration(camera, calibration, 0))
                .and_then(|()| out.flush());
            // On a failure the writer is dropped before the file is cut.
            written.map(|()| out)
        });
        match started {
            Ok(out) => recording.out = Some(out),
            Err(e) => return Err(recording.stopped(e)),
        }
        Ok((recording, aside))
    }

    /// Frames recorded so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Records one frame captured at `capture_ns`: the image, the robots
    /// and their pads; the chunk is flushed when [`FLUSH_EVERY_NS`] have
    /// passed since the last flush. A failed write ends the recording
    /// (see [`FrameRecording::stopped`]).
    pub fn write_frame(
        &mut self,
        capture_ns: Nanos,
        image: &ImageBgr8,
        robots: &[RobotPose],
        pads: &[PadDetection],
    ) -> Result<()> {
        let Some(out) = self.out.as_mut() else {
            return Err(Error::Settings(format!(
                "{}: the recording has already ended",
                self.path.display()
            )));
        };
        let last_flush_ns = &mut self.last_flush_ns;
        let written = out
            .write_image(capture_ns, capture_ns, image, &mut self.codec)
            .and_then(|()| out.write_tracking(capture_ns, capture_ns, robots, pads))
            .and_then(|()| {
                if capture_ns.saturating_sub(*last_flush_ns) >= FLUSH_EVERY_NS {
                    *last_flush_ns = capture_ns;
                    out.flush()
                } else {
                    Ok(())
                }
            });
        match written {
            Ok(()) => {
                self.frames += 1;
                Ok(())
            }
            Err(e) => Err(self.stopped(e)),
        }
    }

    /// Writes the drop counts and the summary, and syncs the file; returns
    /// the frames recorded.
    pub fn finish(mut self) -> Result<u64> {
        let frames = self.frames;
        let Some(mut out) = self.out.take() else {
            return Ok(frames);
        };
        if let Err(e) = out.write_metadata(DROPS_METADATA, drops_entries(frames, frames)) {
            self.out = Some(out);
            return Err(self.stopped(e));
        }
        let path = self.path.clone();
        let finished = out.finish().and_then(|w| {
            w.into_inner()
                .map_err(|e| e.into_error())
                .and_then(|f| f.into_inner().sync_all())
                .map_err(|e| padtrack_mcap::Error::Io { path, source: e })
        });
        match finished {
            Ok(()) => Ok(frames),
            // The writer is gone: what reached the file is cut back and
            // finished.
            Err(e) => Err(self.stopped(e)),
        }
    }

    /// A write failed after `self.frames` frames: drops the writer, cuts
    /// the file back to its last complete record and finishes it there;
    /// the error names the file, says what was kept and carries the cause.
    fn stopped(&mut self, error: padtrack_mcap::Error) -> Error {
        // Dropping the writer tries to finish the file; on a full disk that
        // fails too and the cut below finishes it instead.
        drop(self.out.take());
        let frames = self.frames;
        let kept = match CutPlan::new(&self.path, POSES_TOPIC) {
            Ok(plan) => {
                let mut entries = drops_entries(frames, plan.frames);
                entries.insert("stopped.record".to_owned(), error_chain(&error));
                match plan.apply(&entries) {
                    Ok(sealed) if sealed.already_finished => {
                        format!("the file is finished with {} frames", plan.frames)
                    }
                    Ok(_) => format!(
                        "the file was finished with the {} frames that fit ({} lost)",
                        plan.frames,
                        frames.saturating_sub(plan.frames)
                    ),
                    Err(e) => format!(
                        "its {} complete frames could not be finished ({}; `padtrack recover` \
                         may still read them)",
                        plan.frames,
                        error_chain(&e)
                    ),
                }
            }
            Err(e) => format!("the file could not be read back ({})", error_chain(&e)),
        };
        Error::RecordingFile {
            path: self.path.clone(),
            doing: format!("stopped after {frames} frames; {kept}"),
            source: error,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_drop_counts_say_what_a_failed_write_cost() {
        let entries = drops_entries(10, 7);
        assert_eq!(entries["frames_in"], "10");
        assert_eq!(entries["recorder.consumed"], "7");
        assert_eq!(entries["recorder.lost"], "3");
        assert_eq!(entries["frames_in_file"], "7");
        assert_eq!(entries["frames_dropped"], "0");
    }

    #[test]
    fn a_recording_round_trips_its_frames_and_counts() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames.mcap");
        let camera = Camera::default();
        let (mut recording, aside) = FrameRecording::create(
            &path,
            ImageOutput::Raw,
            None,
            BTreeMap::from([("tool".to_owned(), "test".to_owned())]),
            &camera,
            &Calibration::default(),
        )
        .unwrap();
        assert!(aside.is_none());
        let image = ImageBgr8::new(camera.width, camera.height);
        for i in 0..3u64 {
            recording
                .write_frame(i * 40_000_000, &image, &[], &[])
                .unwrap();
        }
        assert_eq!(recording.frames(), 3);
        assert_eq!(recording.finish().unwrap(), 3);
        let file = padtrack_mcap::McapFile::open(&path).unwrap();
        let summary = mcap::Summary::read(file.bytes())
            .unwrap()
            .expect("a summary");
        let poses = summary
            .channels
            .values()
            .find(|c| c.topic == POSES_TOPIC)
            .expect("the poses channel");
        let stats = summary.stats.expect("statistics");
        assert_eq!(stats.channel_message_counts[&poses.id], 3);
        let drops = summary
            .metadata_indexes
            .iter()
            .any(|m| m.name == DROPS_METADATA);
        assert!(drops, "{:?}", summary.metadata_indexes);
    }
}
