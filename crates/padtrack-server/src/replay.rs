//! Offline tracking of a recorded video: every frame of one video topic, in
//! file order, through [`Tracking`], into a padtrack recording (poses, pad
//! overlays, robot transforms and, when asked, the original image
//! messages byte for byte).
//!
//! The calibration is, in order: the one given (flags), the one the
//! recording carries, the paper's default. Frames that cannot be decoded
//! or have another size than the calibration are skipped and counted in
//! the [`ReadReport`]; damage to the file is reported there too, and
//! everything readable is still processed.

use std::collections::BTreeMap;
use std::io::Write;
use std::ops::ControlFlow;
use std::path::Path;

use padtrack_geometry::{Calibration, Camera};
use padtrack_mcap::writer::{self, RecordingWriter};
use padtrack_mcap::{
    McapFile, OpenCvCodec, ReadReport, VideoOptions, VideoTopic, read_video, select_video_topic,
};
use padtrack_types::{Progress, RobotPose};

use crate::error::{Error, Result};
use crate::tracking::{Tracking, TrackingSettings};

/// Where a replay's calibration came from (stored in its output's
/// metadata as `calibration_source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationSource {
    /// Given by the caller (`--calibration`, `--camera-info`).
    Given,
    /// The calibration attachment of the recording itself.
    Recording,
    /// Neither: the paper's mm-per-pixel scale.
    PaperDefault,
}

impl CalibrationSource {
    /// The words used in metadata and messages.
    pub fn name(self) -> &'static str {
        match self {
            CalibrationSource::Given => "command line",
            CalibrationSource::Recording => "recording",
            CalibrationSource::PaperDefault => "paper default",
        }
    }
}

/// One replay, resolved: the recording and its video topic, the
/// calibration, the tracker's settings and what the output keeps.
#[derive(Debug)]
pub struct Replay {
    /// The recording read.
    pub file: McapFile,
    /// Its video topic.
    pub topic: VideoTopic,
    /// Bed mapping, pad geometry and robots.
    pub calibration: Calibration,
    /// The lens.
    pub camera: Camera,
    /// Where [`Replay::calibration`] came from.
    pub calibration_source: CalibrationSource,
    /// The tracker's settings.
    pub tracking: TrackingSettings,
    /// Copy the original image messages into the output.
    pub keep_images: bool,
}

impl Replay {
    /// Opens `input` and picks its video topic (`topic`, or its only one);
    /// the calibration is `given`, else the recording's, else the paper's.
    pub fn open(
        input: &Path,
        topic: Option<&str>,
        given: Option<(Calibration, Camera)>,
        tracking: TrackingSettings,
        keep_images: bool,
    ) -> Result<Self> {
        let refused = |source| Error::McapFile {
            path: input.to_path_buf(),
            source,
        };
        let file = McapFile::open(input)?;
        let topic = select_video_topic(&file, topic).map_err(refused)?;
        let (calibration, camera, calibration_source) = match given {
            Some((calibration, camera)) => (calibration, camera, CalibrationSource::Given),
            // read_calibration checks the attachment's sizes and numbers.
            None => match writer::read_calibration(&file) {
                Some(found) => {
                    let (calibration, camera) = found.map_err(refused)?;
                    (calibration, camera, CalibrationSource::Recording)
                }
                None => (
                    Calibration::default(),
                    Camera::default(),
                    CalibrationSource::PaperDefault,
                ),
            },
        };
        Ok(Self {
            file,
            topic,
            calibration,
            camera,
            calibration_source,
            tracking,
            keep_images,
        })
    }

    /// What the output's metadata says of the replay's input, beside the
    /// caller's own entries (tool, version, tracker settings).
    pub fn metadata(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            ("input".into(), self.file.path().display().to_string()),
            ("topic".into(), self.topic.topic.clone()),
            (
                "calibration_source".into(),
                self.calibration_source.name().into(),
            ),
        ])
    }

    /// Tracks every frame into `out` (calibration first, at time 0), and
    /// hands each frame's log time and robots to `on_frame`, which may stop
    /// the run with `Break` (its caller then knows why). `progress` hears
    /// of every frame. A tracking or write failure stops the run:
    /// [`Error::ReplayStopped`], with the frames done. `out` is left for
    /// the caller to finish either way, so what was written stays readable.
    pub fn run<W: Write>(
        &self,
        out: &mut RecordingWriter<W>,
        progress: &dyn Progress,
        mut on_frame: impl FnMut(u64, &[RobotPose]) -> ControlFlow<()>,
    ) -> Result<ReadReport> {
        let mut pipeline = Tracking::new(&self.calibration, self.camera, &self.tracking)?;
        out.write_calibration(&self.camera, &self.calibration, 0)?;
        let options = VideoOptions {
            expected_size: Some((self.camera.width, self.camera.height)),
            ..VideoOptions::default()
        };
        let total = self.topic.message_count;
        let mut done = 0;
        let mut failure: Option<Error> = None;
        let report = read_video(
            &self.file,
            &self.topic,
            &options,
            &mut OpenCvCodec::new(),
            |frame| {
                let step = (|| -> Result<ControlFlow<()>> {
                    let capture = frame.capture_ns();
                    let (robots, pads) = pipeline.process(frame.image, capture)?;
                    if self.keep_images {
                        out.copy_message(
                            &self.topic.channel,
                            frame.log_time_ns,
                            frame.publish_time_ns,
                            frame.sequence,
                            frame.message_data,
                        )?;
                    }
                    out.write_tracking(frame.log_time_ns, capture, &robots, &pads)?;
                    Ok(on_frame(frame.log_time_ns, &robots))
                })();
                done += 1;
                progress.report(done, total);
                step.unwrap_or_else(|e| {
                    failure = Some(e);
                    ControlFlow::Break(())
                })
            },
        )?;
        match failure {
            Some(source) => Err(Error::ReplayStopped {
                frames: report.frames,
                source: Box::new(source),
            }),
            None => Ok(report),
        }
    }
}
